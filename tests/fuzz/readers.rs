//! Every file reader of the command line, run in-process on one file, and the corpus of real
//! files each starts from.

use dexforge_assets::{decompose, mesh::Mesh};
use dexforge_datasets::{Column, Dataset};
use dexforge_envs::Env;
use dexforge_retarget::glove::{self, Side};
use dexforge_retarget::live::{self, RokokoReceiver};
use dexforge_retarget::{config, keypoints, kinematics::Kinematics};
use std::cell::RefCell;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// What a reader made of a file it accepted: the numbers it read (all must be finite) and a
/// property it should have refused, if one is broken.
#[derive(Default)]
pub struct Accepted {
    /// The numbers read.
    pub values: Vec<f64>,
    /// A consistency the file broke and the reader let through.
    pub wrong: Option<String>,
}

/// A reader's verdict on one file.
pub type Verdict = Result<Accepted, String>;

/// One file reader and the seed files it is fuzzed from.
pub struct Reader {
    /// Its name in the report.
    pub name: &'static str,
    /// Seed files (for a zarr store, the files inside the store).
    pub seeds: Vec<PathBuf>,
    /// The store the seed files belong to, for a reader of folders.
    pub store: Option<PathBuf>,
    /// Where a mutated case is written: the file the reader is given (kept beside the seed's
    /// folder, so that relative includes and meshes still resolve).
    pub run: fn(&Path) -> Verdict,
}

fn values(frames: &[[[f64; 3]; 21]]) -> Vec<f64> {
    frames.iter().flatten().flatten().copied().collect()
}

fn mjcf_parse(p: &Path) -> Verdict {
    let m = dexforge_mjcf::Mjcf::from_file(p).map_err(|e| e.to_string())?;
    let _ = m.to_xml();
    Ok(Accepted::default())
}

fn mjcf_compile(p: &Path) -> Verdict {
    let m = dexforge_mjcf::Mjcf::from_file(p).map_err(|e| e.to_string())?;
    let model = m.compile().map_err(|e| e.to_string())?;
    let opt = model.opt();
    let mut v = vec![opt.timestep];
    v.extend(opt.gravity);
    v.extend(model.body_pos().iter().flatten());
    v.extend(model.body_mass());
    v.extend(model.geom_size().iter().flatten());
    let wrong = (opt.timestep <= 0.0).then(|| format!("timestep {}", opt.timestep));
    Ok(Accepted { values: v, wrong })
}

fn stl(p: &Path) -> Verdict {
    // As `dexforge decompose` reports them: the mesh's path, then the reader's message.
    let at = |e: String| format!("{}: {e}", p.display());
    let bytes = dexforge_io::read(p, dexforge_io::MESH).map_err(|e| at(e.to_string()))?;
    let mesh = Mesh::from_stl(&bytes).map_err(|e| at(e.to_string()))?;
    let mut v: Vec<f64> = mesh.vertices.iter().flatten().copied().collect();
    // Small meshes go on through the decomposition (large ones would dominate the time).
    if mesh.faces.len() <= 1500 {
        let hulls = decompose::vhacd(&mesh, 8).map_err(|e| at(e.to_string()))?;
        v.extend(hulls.iter().flat_map(|h| h.vertices.iter().flatten()));
    } else {
        decompose::check_input(&mesh).map_err(|e| at(e.to_string()))?;
    }
    Ok(Accepted {
        values: v,
        wrong: None,
    })
}

fn keypoint_file(p: &Path) -> Verdict {
    let f = keypoints::read(p).map_err(|e| e.to_string())?;
    Ok(Accepted {
        values: values(&f),
        wrong: None,
    })
}

fn bvh(p: &Path) -> Verdict {
    let f = glove::read_bvh(p, Side::Right, 0.01).map_err(|e| e.to_string())?;
    Ok(Accepted {
        values: values(&f),
        wrong: None,
    })
}

fn rokoko(p: &Path) -> Verdict {
    let f = glove::read_rokoko(p, Side::Right, None).map_err(|e| e.to_string())?;
    Ok(Accepted {
        values: values(&f),
        wrong: None,
    })
}

fn urdf(p: &Path) -> Verdict {
    // As `retarget --hand X.urdf` reads it: bounded, then parsed.
    let text = dexforge_io::read_to_string(p, dexforge_io::URDF)
        .map_err(|e| format!("{}: {e}", p.display()))?;
    let robot = urdf_rs::read_from_string(&text).map_err(|e| format!("{}: {e}", p.display()))?;
    let k = Kinematics::from_urdf(&robot).map_err(|e| format!("{}: {e}", p.display()))?;
    let mut v = Vec::new();
    for j in &k.joints {
        v.extend(j.axis.iter());
        v.extend(j.range);
    }
    for l in &k.links {
        v.extend(l.offset.pos.iter());
        v.extend(l.offset.rot.iter());
    }
    let wrong = k
        .joints
        .iter()
        .find(|j| j.range[0] > j.range[1])
        .map(|j| format!("joint {} range {:?}", j.name, j.range));
    Ok(Accepted { values: v, wrong })
}

fn yaml(p: &Path) -> Verdict {
    let c = config::read(p).map_err(|e| e.to_string())?;
    let v = &c.vector;
    let mut values = vec![v.scaling, v.huber_delta, v.norm_delta, v.low_pass_alpha];
    values.extend(c.wrist_to_robot.iter());
    let wrong = (!(0.0..=1.0).contains(&v.low_pass_alpha) || v.scaling <= 0.0)
        .then(|| format!("alpha {} scaling {}", v.low_pass_alpha, v.scaling));
    Ok(Accepted { values, wrong })
}

/// The largest UDP payload over IPv4.
const MAX_DATAGRAM: usize = 65_507;

thread_local! {
    /// One live-stream receiver per thread on 127.0.0.1, with the socket that feeds it.
    static STREAM: RefCell<Option<(RokokoReceiver, std::net::UdpSocket)>> =
        const { RefCell::new(None) };
}

/// A packet of Rokoko Studio's live stream, sent through a receiver on 127.0.0.1 (a case too
/// large for one datagram goes to the receiver's decoder directly).
fn packet(p: &Path) -> Verdict {
    let at = |e: &dyn std::fmt::Display| format!("{}: {e}", p.display());
    let bytes = dexforge_io::read(p, dexforge_io::KEYPOINTS).map_err(|e| at(&e))?;
    if bytes.len() > MAX_DATAGRAM {
        let f = live::decode_frame(&bytes, Side::Right, None).map_err(|e| at(&e))?;
        return Ok(Accepted {
            values: values(&[f]),
            wrong: None,
        });
    }
    STREAM.with(|s| {
        let mut s = s.borrow_mut();
        if s.is_none() {
            let rx = RokokoReceiver::bind("127.0.0.1:0", Side::Right, 1).map_err(|e| at(&e))?;
            let tx = std::net::UdpSocket::bind("127.0.0.1:0").map_err(|e| at(&e))?;
            *s = Some((rx, tx));
        }
        let (rx, tx) = s.as_mut().expect("made above");
        let before = rx.packets();
        let addr = rx.local_addr().map_err(|e| at(&e))?;
        tx.send_to(&bytes, addr).map_err(|e| at(&e))?;
        for _ in 0..100 {
            if rx.packets() > before {
                break;
            }
            rx.poll(std::time::Duration::from_millis(50));
        }
        if rx.packets() == before {
            return Err(at(&"the packet did not arrive within 5 s"));
        }
        match rx.next_frame() {
            Some(f) => Ok(Accepted {
                values: values(&[f]),
                wrong: None,
            }),
            None => Err(at(&rx.errors().last().last().unwrap_or("no frame"))),
        }
    })
}

thread_local! {
    /// One door environment per thread, reused by every demo case.
    static DOOR: RefCell<Option<Env>> = const { RefCell::new(None) };
}

fn demo(p: &Path) -> Verdict {
    let demo = dexforge_envs::replay::read_demo(p).map_err(|e| e.to_string())?;
    DOOR.with(|d| {
        let mut d = d.borrow_mut();
        if d.is_none() {
            *d = Some(Env::new("door").map_err(|e| e.to_string())?);
        }
        let env = d.as_mut().expect("made above");
        let r = dexforge_envs::replay::replay(env, &demo)
            .map_err(|e| format!("{}: {e}", p.display()))?;
        Ok(Accepted {
            values: r.final_obs,
            wrong: None,
        })
    })
}

/// An evaluation spec, read and checked as `dexforge eval run` does before it runs.
fn eval_spec(p: &Path) -> Verdict {
    let s = dexforge_eval::EvalSpec::from_file(p).map_err(|e| e.to_string())?;
    let values = vec![
        s.train_steps as f64,
        s.rollouts as f64,
        s.horizon.unwrap_or(0) as f64,
    ];
    let wrong = (s.seeds.is_empty() || s.tasks.is_empty())
        .then(|| format!("{} seeds, {} tasks", s.seeds.len(), s.tasks.len()));
    Ok(Accepted { values, wrong })
}

/// The expansion budget of the harness's first pass over a pickle: a memo bomb reaches the
/// reader's default budget (512 MiB) in about a second, which would crowd out the other
/// readers; the same reader with a smaller budget refuses it in milliseconds. (The default
/// budget's refusal is tested in `envs/demos/tests/dapg_policy.rs`.)
const PICKLE_BUDGET: usize = 16 << 20;

/// DAPG's human demonstrations, through the restricted pickle reader: a first pass with
/// [`PICKLE_BUDGET`], then `read_dapg` as `dataset import-dapg` calls it.
fn dapg_pickle(p: &Path) -> Verdict {
    use dexforge_datasets::pickle;
    let at = |e: &dyn std::fmt::Display| format!("{}: {e}", p.display());
    let bytes = dexforge_io::read(p, dexforge_io::DEMO).map_err(|e| at(&e))?;
    pickle::read_with(&bytes, pickle::Allow::Data, PICKLE_BUDGET).map_err(|e| at(&e))?;
    let eps = dexforge_demos::dapg::read_dapg(p).map_err(|e| e.to_string())?;
    let values = eps
        .iter()
        .flat_map(|e| e.actions.iter().flatten().copied())
        .collect();
    Ok(Accepted {
        values,
        wrong: None,
    })
}

/// A pickle of 1 KB whose memo-shared lists expand to 10^30 values: a list, then 30 times a
/// list of ten references to the one before (protocol 2: MARK, BINGET 0 ten times, LIST,
/// BINPUT 0), as a list of one episode.
fn memo_bomb() -> Vec<u8> {
    let mut b = b"\x80\x02]q\x00".to_vec();
    for _ in 0..30 {
        b.push(b'(');
        for _ in 0..10 {
            b.extend(b"h\x00");
        }
        b.extend(b"lq\x00");
    }
    b.extend(b"h\x00\x85.");
    b
}

fn zarr(p: &Path) -> Verdict {
    let d = Dataset::open_existing(p).map_err(|e| e.to_string())?;
    let mut v = Vec::new();
    for (name, _, _) in d.arrays() {
        match d.read(&name).map_err(|e| e.to_string())? {
            Column::F64 { data, .. } => v.extend(data.iter().filter(|x| x.is_finite())),
            Column::U8 { data, .. } => v.push(data.len() as f64),
        }
    }
    let ends = d.episode_ends();
    let ordered = ends.windows(2).all(|w| w[0] <= w[1]) && ends.first().is_none_or(|&e| e >= 0);
    let wrong = (!ordered || ends.last().is_some_and(|&e| e as usize != d.len()))
        .then(|| format!("episode_ends {ends:?} for {} steps", d.len()));
    Ok(Accepted { values: v, wrong })
}

/// The folder beside the repository holding `benchmarks/` and `datasets/`.
fn shared() -> PathBuf {
    std::env::var_os("DEXFORGE_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared"))
}

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let target = to.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &target)?;
        } else {
            std::fs::copy(e.path(), &target)?;
        }
    }
    Ok(())
}

fn files(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .collect();
    v.sort();
    v
}

const FINGERS: [&str; 5] = ["Thumb", "Index", "Middle", "Ring", "Little"];

/// Dexforge's z-up metres to the y-up centimetres of a BVH export.
fn yup_cm(p: [f64; 3]) -> [f64; 3] {
    [100.0 * p[0], 100.0 * p[2], 100.0 * p[1]]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// The recorded hand as a BVH export: bone offsets from its first frame, the wrist's travel
/// as the root's position channels, the finger rotations at zero.
fn bvh_text(frames: &[keypoints::Frame]) -> String {
    let f0 = &frames[0];
    let off = |p: [f64; 3]| {
        let [x, y, z] = yup_cm(p);
        format!("{x} {y} {z}")
    };
    let mut s = String::from("HIERARCHY\nROOT RightHand\n{\n\tOFFSET 0 0 0\n");
    s += "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n";
    for (i, finger) in FINGERS.iter().enumerate() {
        let chain = [0, 1 + 4 * i, 2 + 4 * i, 3 + 4 * i, 4 + 4 * i];
        for (depth, seg) in ["Proximal", "Medial", "Distal"].iter().enumerate() {
            let pad = "\t".repeat(depth + 1);
            s += &format!("{pad}JOINT Right{finger}{seg}\n{pad}{{\n");
            s += &format!(
                "{pad}\tOFFSET {}\n",
                off(sub(f0[chain[depth + 1]], f0[chain[depth]]))
            );
            s += &format!("{pad}\tCHANNELS 3 Zrotation Xrotation Yrotation\n");
        }
        s += &format!(
            "\t\t\t\tEnd Site\n\t\t\t\t{{\n\t\t\t\t\tOFFSET {}\n\t\t\t\t}}\n",
            off(sub(f0[chain[4]], f0[chain[3]]))
        );
        s += "\t\t\t}\n\t\t}\n\t}\n";
    }
    s += &format!("}}\nMOTION\nFrames: {}\nFrame Time: 0.0333\n", frames.len());
    for f in frames {
        let mut row = vec![off(f[0])];
        row.extend(std::iter::repeat_n("0 0 0".to_string(), 16));
        s += &(row.join(" ") + "\n");
    }
    s
}

/// The recorded hand as a Rokoko Studio v3 recording (bones at the keypoints, y up).
fn rokoko_text(frames: &[keypoints::Frame]) -> String {
    let packets: Vec<serde_json::Value> = frames
        .iter()
        .enumerate()
        .map(|(t, f)| {
            let bone = |p: [f64; 3]| serde_json::json!({"position": {"x": p[0], "y": p[2], "z": p[1]}, "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}});
            let mut body = serde_json::Map::new();
            body.insert("rightHand".into(), bone(f[0]));
            for (i, finger) in FINGERS.iter().enumerate() {
                for (k, seg) in ["Proximal", "Medial", "Distal"].iter().enumerate() {
                    body.insert(format!("right{finger}{seg}"), bone(f[1 + 4 * i + k]));
                }
            }
            serde_json::json!({"version": 3, "fps": 30, "scene": {"timestamp": t, "actors": [{"name": "hand", "meta": {"hasGloves": true}, "body": body}]}})
        })
        .collect();
    serde_json::to_string_pretty(&packets).expect("plain JSON")
}

/// A small hand-like tree: a fixed palm, a finger with a revolute and a continuous joint, a
/// sliding finger.
const URDF: &str = r#"<robot name="gripper">
  <link name="mount"/><link name="palm"/><link name="f1a"/><link name="f1b"/><link name="f2"/>
  <joint name="mount_palm" type="fixed">
    <parent link="mount"/><child link="palm"/><origin xyz="0 0 0.05" rpy="0.1 0 0"/>
  </joint>
  <joint name="f1_base" type="revolute">
    <parent link="palm"/><child link="f1a"/><origin xyz="0.02 0 0.08"/><axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="1.6" effort="2" velocity="3"/>
  </joint>
  <joint name="f1_tip" type="continuous">
    <parent link="f1a"/><child link="f1b"/><origin xyz="0 0 0.04" rpy="0 0.2 0"/><axis xyz="0 1 0"/>
  </joint>
  <joint name="f2_slide" type="prismatic">
    <parent link="palm"/><child link="f2"/><origin xyz="-0.02 0 0.08"/><axis xyz="1 0 0"/>
    <limit lower="-0.01" upper="0.03" effort="5" velocity="0.1"/>
  </joint>
</robot>"#;

/// Writes the corpus under `dir` and lists every reader with its seeds.
pub fn corpus(dir: &Path) -> Result<Vec<Reader>, String> {
    let io = |p: &Path, e: std::io::Error| format!("{}: {e}", p.display());
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
    let write = |name: &str, bytes: &[u8]| -> Result<PathBuf, String> {
        let p = dir.join(name);
        std::fs::write(&p, bytes).map_err(|e| io(&p, e))?;
        Ok(p)
    };
    // MuJoCo's Adroit models as the project caches them, copied so that cases can sit beside
    // their includes and meshes.
    let adroit = dexforge_assets::adroit_dir().map_err(|e| e.to_string())?;
    let models = dir.join("adroit");
    copy_dir(&adroit, &models).map_err(|e| io(&models, e))?;
    let xml = files(&models, "xml");
    let mut meshes = files(&models.join("resources/meshes"), "stl");
    meshes.sort_by_key(|p| std::fs::metadata(p).map_or(0, |m| m.len()));
    meshes.truncate(8);
    // The hand motion the retargeting benchmark replays, and the same frames as CSV and JSON.
    let npy = Path::new(env!("CARGO_MANIFEST_DIR")).join("../retarget/bench/hand_motion.npy");
    let frames = keypoints::read(&npy).map_err(|e| e.to_string())?;
    let few = &frames[..frames.len().min(30)];
    let npy = write("hand.npy", &keypoints::npy_bytes(few))?;
    let csv: Vec<String> = few
        .iter()
        .map(|f| {
            f.iter()
                .flatten()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect();
    let csv = write("hand.csv", csv.join("\n").as_bytes())?;
    let json = write(
        "hand.json",
        serde_json::to_string(&few.iter().map(|f| f.to_vec()).collect::<Vec<_>>())
            .expect("plain JSON")
            .as_bytes(),
    )?;
    // Studio's live packets for the same hand: JSON v3, v2, and v3 LZ4-compressed.
    let lz4 = |bytes: &[u8]| {
        let mut e = lz4_flex::frame::FrameEncoder::new(Vec::new());
        std::io::Write::write_all(&mut e, bytes)
            .and_then(|()| e.finish().map_err(std::io::Error::other))
    };
    let packet_json = |t: usize, v: u8| {
        glove::rokoko_packet(&few[t], Side::Right, v, t as f64 / 30.0).to_string()
    };
    let v3 = packet_json(0, 3);
    let packets = vec![
        write("packet_v3.json", v3.as_bytes())?,
        write("packet_v2.json", packet_json(1, 2).as_bytes())?,
        write("packet.lz4", &lz4(v3.as_bytes()).map_err(|e| io(dir, e))?)?,
    ];
    let mut urdfs = vec![write("gripper.urdf", URDF.as_bytes())?];
    let allegro = shared().join("benchmarks/hands/allegro_hand");
    for p in files(&allegro, "urdf") {
        let name = format!("allegro_{}", p.file_name().unwrap().to_string_lossy());
        let text = std::fs::read(&p).map_err(|e| io(&p, e))?;
        urdfs.push(write(&name, &text)?);
    }
    let cfg = write("adroit.yml", config::ADROIT.as_bytes())?;
    // The shipped eval specs (their relative paths resolve from the corpus folder as they
    // would from their own) and DAPG's demonstration excerpt, with a memo bomb beside it.
    let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples");
    let mut specs = Vec::new();
    for p in files(&examples.join("eval"), "toml") {
        let text = std::fs::read(&p).map_err(|e| io(&p, e))?;
        let name = format!("spec_{}", p.file_name().unwrap().to_string_lossy());
        specs.push(write(&name, &text)?);
    }
    let excerpt = examples.join("data/door-v0_demos_excerpt.pickle");
    let excerpt_bytes = std::fs::read(&excerpt).map_err(|e| io(&excerpt, e))?;
    let pickles = vec![
        write("door_demos.pickle", &excerpt_bytes)?,
        write("memo_bomb.pickle", &memo_bomb())?,
    ];
    // A door demonstration from its reset state.
    let mut env = Env::new("door").map_err(|e| e.to_string())?;
    env.reset(3);
    let door_demo = dexforge_envs::replay::Demo {
        init_state: env.get_state(),
        actions: (0..4)
            .map(|t| {
                (0..env.spec().action_dim)
                    .map(|i| ((t * 7 + i) as f64 * 0.37).sin())
                    .collect()
            })
            .collect(),
    };
    let door_demo = write(
        "door_demo.json",
        serde_json::to_string_pretty(&door_demo)
            .expect("plain JSON")
            .as_bytes(),
    )?;
    // A dataset of two short episodes (reals and an image), in the project's own layout.
    let store = dir.join("seed.zarr");
    {
        let mut d = Dataset::open(&store).map_err(|e| e.to_string())?;
        for ep in 0..2 {
            let steps = 5 + ep;
            let mut cols = BTreeMap::new();
            cols.insert(
                "action".to_string(),
                Column::F64 {
                    tail: vec![3],
                    data: (0..3 * steps).map(|i| i as f64 * 0.1).collect(),
                },
            );
            cols.insert(
                "img".to_string(),
                Column::U8 {
                    tail: vec![4, 4, 3],
                    data: (0..48 * steps).map(|i| i as u8).collect(),
                },
            );
            d.append_episode(&cols).map_err(|e| e.to_string())?;
        }
    }
    let mut store_files = Vec::new();
    let mut stack = vec![store.clone()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).map_err(|e| io(&d, e))?.flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            } else {
                store_files.push(e.path());
            }
        }
    }
    store_files.sort();
    let reader = |name, seeds, run| Reader {
        name,
        seeds,
        store: None,
        run,
    };
    Ok(vec![
        reader(
            "mjcf parse",
            xml.clone(),
            mjcf_parse as fn(&Path) -> Verdict,
        ),
        reader("mjcf compile", xml, mjcf_compile),
        reader("stl + decompose", meshes, stl),
        reader("keypoints", vec![npy, csv, json], keypoint_file),
        reader(
            "bvh",
            vec![write("hand.bvh", bvh_text(&few[..8]).as_bytes())?],
            bvh,
        ),
        reader(
            "rokoko",
            vec![write(
                "hand_rokoko.json",
                rokoko_text(&few[..4]).as_bytes(),
            )?],
            rokoko,
        ),
        reader("rokoko packet", packets, packet),
        reader("urdf", urdfs, urdf),
        reader("retarget config", vec![cfg], yaml),
        reader("demo json", vec![door_demo], demo),
        reader("eval spec", specs, eval_spec),
        reader("dapg pickle", pickles, dapg_pickle),
        Reader {
            name: "zarr store",
            seeds: store_files,
            store: Some(store),
            run: zarr,
        },
    ])
}
