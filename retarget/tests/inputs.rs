//! URDF kinematics on a chain with a known answer, and the keypoint readers (good files and
//! bad ones).

use dexforge_retarget::keypoints::{self, KeypointError};
use dexforge_retarget::kinematics::Kinematics;

const TWO_LINK: &str = r#"<robot name="planar">
  <link name="base"/>
  <link name="upper"/>
  <link name="lower"/>
  <link name="tip"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="lower"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/>
  </joint>
  <joint name="wrist_fixed" type="fixed">
    <parent link="lower"/><child link="tip"/>
    <origin xyz="0.2 0 0" rpy="0 0 0"/>
  </joint>
</robot>"#;

#[test]
fn urdf_chain_forward_kinematics_is_the_planar_arm_formula() {
    let robot = urdf_rs::read_from_string(TWO_LINK).unwrap();
    let k = Kinematics::from_urdf(&robot).unwrap();
    assert_eq!(k.dof(), 2);
    assert_eq!(k.joints[1].range, [-2.0, 2.0]);
    for (a, b) in [(0.0, 0.0), (0.4, -0.7), (-1.2, 1.9)] {
        let p = k.position(&k.forward(&[a, b]), k.frame("tip").unwrap());
        let want = [
            0.3 * f64::cos(a) + 0.2 * f64::cos(a + b),
            0.3 * f64::sin(a) + 0.2 * f64::sin(a + b),
            0.1,
        ];
        for c in 0..3 {
            assert!((p[c] - want[c]).abs() < 1e-12, "{p:?} vs {want:?}");
        }
    }
    let bad = TWO_LINK.replace("type=\"fixed\"", "type=\"floating\"");
    let e = Kinematics::from_urdf(&urdf_rs::read_from_string(&bad).unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("wrist_fixed"), "{e}");
}

fn scratch(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dexforge-kp-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn frames(n: usize) -> Vec<keypoints::Frame> {
    (0..n)
        .map(|t| std::array::from_fn(|k| [t as f64, k as f64 * 0.01, 0.5]))
        .collect()
}

#[test]
fn the_three_formats_read_back_the_same_frames() {
    let d = scratch("formats");
    let f = frames(4);
    std::fs::write(d.join("k.npy"), keypoints::npy_bytes(&f)).unwrap();
    let rows: Vec<String> = f
        .iter()
        .map(|fr| {
            fr.iter()
                .flatten()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect();
    std::fs::write(d.join("k.csv"), format!("header\n{}\n", rows.join("\n"))).unwrap();
    std::fs::write(
        d.join("k.json"),
        serde_json::json!({ "keypoints": f }).to_string(),
    )
    .unwrap();
    for ext in ["npy", "csv", "json"] {
        assert_eq!(
            keypoints::read(&d.join(format!("k.{ext}"))).unwrap(),
            f,
            "{ext}"
        );
    }
}

#[test]
fn bad_keypoint_files_name_the_file_frame_and_keypoint() {
    let d = scratch("bad");
    let mut f = frames(3);
    f[2][7][1] = f64::NAN;
    std::fs::write(d.join("nan.npy"), keypoints::npy_bytes(&f)).unwrap();
    let e = keypoints::read(&d.join("nan.npy")).unwrap_err();
    assert!(
        matches!(
            e,
            KeypointError::NotFinite {
                frame: 2,
                keypoint: 7,
                ..
            }
        ),
        "{e}"
    );
    assert!(
        e.to_string().contains("nan.npy") && e.to_string().contains("frame 2, keypoint 7"),
        "{e}"
    );
    let mut bytes = keypoints::npy_bytes(&frames(2));
    bytes.truncate(bytes.len() - 16);
    std::fs::write(d.join("short.npy"), bytes).unwrap();
    assert!(
        keypoints::read(&d.join("short.npy"))
            .unwrap_err()
            .to_string()
            .contains("short.npy")
    );
    std::fs::write(d.join("few.csv"), "1,2,3\n").unwrap();
    assert!(
        keypoints::read(&d.join("few.csv"))
            .unwrap_err()
            .to_string()
            .contains("line 1: 3 values, expected 63")
    );
    std::fs::write(d.join("k.txt"), "").unwrap();
    assert!(
        keypoints::read(&d.join("k.txt"))
            .unwrap_err()
            .to_string()
            .contains("unknown keypoint format")
    );
    std::fs::write(d.join("odd.json"), "[[[1,2,3]]]").unwrap();
    assert!(
        keypoints::read(&d.join("odd.json"))
            .unwrap_err()
            .to_string()
            .contains("frame 0: expected 21 points")
    );
}

#[test]
fn urdf_numbers_that_describe_no_motion_are_refused_naming_the_joint() {
    let refused = |from: &str, to: &str| {
        let text = TWO_LINK.replacen(from, to, 1);
        Kinematics::from_urdf(&urdf_rs::read_from_string(&text).unwrap())
            .unwrap_err()
            .to_string()
    };
    let e = refused(r#"lower="-1.5""#, r#"lower="NaN""#);
    assert!(e.contains("'shoulder'") && e.contains("limits"), "{e}");
    let e = refused(r#"lower="-1.5" upper="1.5""#, r#"lower="1.5" upper="-1.5""#);
    assert!(
        e.contains("'shoulder'") && e.contains("not an interval"),
        "{e}"
    );
    let e = refused(r#"upper="2""#, r#"upper="inf""#);
    assert!(e.contains("'elbow'") && e.contains("limits"), "{e}");
    let e = refused(r#"xyz="0.3 0 0""#, r#"xyz="NaN 0 0""#);
    assert!(e.contains("'elbow'") && e.contains("origin"), "{e}");
    let e = refused(r#"rpy="0 0 0""#, r#"rpy="0 inf 0""#);
    assert!(e.contains("'shoulder'") && e.contains("origin"), "{e}");
    let e = refused(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#);
    assert!(e.contains("'shoulder'") && e.contains("axis"), "{e}");
    // upper -> lower -> upper: a cycle beside the root's chain.
    let cycle = TWO_LINK.replace(
        "</robot>",
        r#"<joint name="back" type="fixed"><parent link="lower"/><child link="upper"/></joint></robot>"#,
    );
    let e = Kinematics::from_urdf(&urdf_rs::read_from_string(&cycle).unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("'upper'") && e.contains("cycle"), "{e}");
    let detached = r#"<robot name="r"><link name="base"/><link name="a"/><link name="b"/>
      <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
      <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>"#;
    let e = Kinematics::from_urdf(&urdf_rs::read_from_string(detached).unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("cycle") && e.contains("\"a\""), "{e}");
}

#[test]
fn an_npy_header_shape_is_checked_against_the_reader_and_the_file() {
    let d = scratch("npy_shape");
    let good = keypoints::npy_bytes(&frames(2));
    // The same data under a header declaring another shape (npy 1.0: magic, version, header
    // length, the header padded to 64 bytes).
    let data_at = 10 + u16::from_le_bytes([good[8], good[9]]) as usize;
    let swap = |shape: &str| {
        let mut h = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}");
        while (10 + h.len() + 1) % 64 != 0 {
            h.push(' ');
        }
        h.push('\n');
        let mut b = b"\x93NUMPY\x01\x00".to_vec();
        b.extend_from_slice(&(h.len() as u16).to_le_bytes());
        b.extend_from_slice(h.as_bytes());
        b.extend_from_slice(&good[data_at..]);
        b
    };
    for (shape, want) in [
        ("(6, 7, 3)", "is not (frames, 21, 3)"),
        ("(2000000, 21, 3)", "truncated"),
        ("(-1, 21, 3)", "negative"),
    ] {
        let p = d.join("k.npy");
        std::fs::write(&p, swap(shape)).unwrap();
        let e = keypoints::read(&p).unwrap_err().to_string();
        assert!(e.contains("k.npy") && e.contains(want), "{shape}: {e}");
    }
}
