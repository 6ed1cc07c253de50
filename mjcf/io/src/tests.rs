use super::limit::Capped;
use super::limit::*;
use super::output::*;
use std::io::Read;
use std::path::PathBuf;

/// A fresh folder for one test.
fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexforge-io-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

const SMALL: Limit = Limit {
    what: "a test file",
    bytes: 1000,
};

#[test]
fn reads_past_the_limit_are_refused_naming_it() {
    let d = tmp("limits");
    let at = d.join("at.bin");
    std::fs::write(&at, vec![7u8; 1000]).unwrap();
    assert_eq!(read(&at, SMALL).unwrap().len(), 1000);
    let past = d.join("past.bin");
    std::fs::write(&past, vec![7u8; 1001]).unwrap();
    let e = read(&past, SMALL).unwrap_err().to_string();
    assert_eq!(
        e,
        "1001 bytes: past the limit of 1000 bytes on a test file; refused"
    );
    // A stream without a size (a pipe, /proc) is cut one byte past the limit.
    let e = read_from(std::io::repeat(0), SMALL).unwrap_err();
    assert_eq!(e.kind(), std::io::ErrorKind::FileTooLarge);
    assert!(e.to_string().contains("1000 bytes on a test file"), "{e}");
    let mut r = Capped {
        inner: std::io::repeat(1),
        left: SMALL.bytes,
        limit: SMALL,
        over: false,
    };
    let mut sink = Vec::new();
    let e = r.read_to_end(&mut sink).unwrap_err();
    assert_eq!(sink.len(), 1000);
    assert!(e.to_string().contains("on a test file"), "{e}");
    // What fits is read whole through the capped reader.
    let mut got = Vec::new();
    reader(&at, SMALL).unwrap().read_to_end(&mut got).unwrap();
    assert_eq!(got.len(), 1000);
}

#[test]
fn a_link_to_dev_zero_is_refused_before_reading() {
    let d = tmp("zero");
    let z = d.join("zero.xml");
    std::os::unix::fs::symlink("/dev/zero", &z).unwrap();
    for e in [
        read(&z, MJCF).unwrap_err(),
        read_to_string(&z, TASK_FILE).unwrap_err(),
        reader(&z, CHECKPOINT).err().unwrap(),
    ] {
        let e = e.to_string();
        assert!(
            e.starts_with("a character device, not a file: refused"),
            "{e}"
        );
    }
    let e = read(&z, MJCF).unwrap_err().to_string();
    assert!(
        e.contains("an MJCF file is read whole, at most 64 MiB"),
        "{e}"
    );
}

#[test]
fn an_output_appears_whole_or_not_at_all() {
    let d = tmp("whole");
    let mut out = Output::new();
    out.stage(&d.join("scene/assets/a.stl"), b"solid").unwrap();
    out.stage(&d.join("scene/s.xml"), b"<mujoco/>").unwrap();
    // Nothing under a final name before the commit.
    assert!(!d.join("scene/s.xml").exists());
    out.commit().unwrap();
    assert_eq!(std::fs::read(d.join("scene/s.xml")).unwrap(), b"<mujoco/>");
    let left: Vec<_> = std::fs::read_dir(d.join("scene")).unwrap().collect();
    assert_eq!(left.len(), 2, "no temporary file stays");
    // Dropped before its commit: the folders it made are gone, an existing folder stays.
    let mut out = Output::new();
    out.stage(&d.join("scene/new/deeper/x.bin"), b"x").unwrap();
    drop(out);
    assert!(!d.join("scene/new").exists());
    assert!(d.join("scene/s.xml").exists());
    // A file in the way of a folder: the error names the folder.
    std::fs::write(d.join("plain"), b"").unwrap();
    let e = write(d.join("plain/x.bin"), b"x").unwrap_err();
    assert_eq!(e.path, d.join("plain"));
}

/// Set by the parent test for the child it runs under a file-size limit of 0.
const CHILD: &str = "DEXFORGE_IO_TEST_FULL_DISK";

#[test]
fn a_write_that_fails_leaves_nothing_new_and_the_old_file_whole() {
    let Some(dir) = std::env::var_os(CHILD) else {
        // The parent: runs this test again with every write of a byte failing (EFBIG), as
        // on a full disk.
        let d = tmp("full");
        std::fs::write(d.join("old.png"), b"old picture").unwrap();
        let run = std::process::Command::new("sh")
            .arg("-c")
            .arg("ulimit -f 0; trap '' XFSZ; exec \"$0\" \"$@\"")
            .arg(std::env::current_exe().unwrap())
            .args([
                "--exact",
                "tests::a_write_that_fails_leaves_nothing_new_and_the_old_file_whole",
                "--test-threads",
                "1",
            ])
            .env(CHILD, &d)
            .output()
            .unwrap();
        let said = String::from_utf8_lossy(&run.stdout);
        assert!(
            run.status.success(),
            "{said}{}",
            String::from_utf8_lossy(&run.stderr)
        );
        assert!(said.contains("1 passed"), "{said}");
        assert_eq!(std::fs::read(d.join("old.png")).unwrap(), b"old picture");
        let left: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, ["old.png"]);
        return;
    };
    let d = PathBuf::from(dir);
    let e = write(d.join("old.png"), vec![1u8; 10_000]).unwrap_err();
    assert_eq!(e.path, d.join("old.png"));
    assert!(e.to_string().contains("File too large"), "{e}");
    let mut out = Output::new();
    let e = out
        .stage(&d.join("new/scene.xml"), b"<mujoco/>")
        .unwrap_err();
    assert_eq!(e.path, d.join("new/scene.xml"));
}
