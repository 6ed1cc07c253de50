//! Glove readers on files the test writes: Rokoko JSON v3 and v2, BVH; and their errors.

use dexforge_retarget::glove::{self, Side, TIP_EXTENSION};
use serde_json::json;

const FINGERS: [&str; 5] = ["Thumb", "Index", "Middle", "Ring", "Little"];
const SEGS: [&str; 3] = ["Proximal", "Medial", "Distal"];

/// A flat hand in Rokoko's y-up frame: wrist at the origin, fingers along +z (forward).
fn bones(side: &str, scale: f64) -> serde_json::Map<String, serde_json::Value> {
    let mut m = serde_json::Map::new();
    let pos = |x: f64, y: f64, z: f64| json!({"position": {"x": x * scale, "y": y * scale, "z": z * scale}, "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}});
    m.insert(format!("{side}Hand"), pos(0.0, 0.0, 0.0));
    for (i, f) in FINGERS.iter().enumerate() {
        for (k, s) in SEGS.iter().enumerate() {
            m.insert(
                format!("{side}{f}{s}"),
                pos(-0.04 + 0.02 * i as f64, 0.01, 0.09 + 0.03 * k as f64),
            );
        }
    }
    m
}

fn dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("dexforge-glove-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn rokoko_v3_and_v2_give_the_same_keypoints_in_dexforge_s_frame() {
    let d = dir("rokoko");
    let meta = json!({"hasGloves": true, "hasLeftGlove": false, "hasRightGlove": true});
    let v3 = json!({"version": 3, "fps": 100, "scene": {"timestamp": 0, "actors": [{"name": "a", "meta": meta, "body": bones("right", 1.0)}]}});
    let mut actor = bones("right", 1.0);
    actor.insert("name".into(), json!("a"));
    actor.insert("meta".into(), meta.clone());
    let v2 = json!({"version": 2, "fps": 100, "actors": [actor]});
    std::fs::write(
        d.join("v3.json"),
        serde_json::to_string(&vec![v3.clone(), v3]).unwrap(),
    )
    .unwrap();
    std::fs::write(d.join("v2.json"), format!("{v2}\n{v2}\n")).unwrap();
    let a = glove::read_rokoko(&d.join("v3.json"), Side::Right, None).unwrap();
    let b = glove::read_rokoko(&d.join("v2.json"), Side::Right, Some("a")).unwrap();
    assert_eq!(a.len(), 2);
    assert_eq!(a, b);
    // Index proximal (y-up (-0.02, 0.01, 0.09)) becomes z-up (-0.02, 0.09, 0.01).
    assert_eq!(a[0][5], [-0.02, 0.09, 0.01]);
    // The tip extends the distal bone.
    let want_tip_y = 0.15 + TIP_EXTENSION * 0.03;
    assert!((a[0][8][1] - want_tip_y).abs() < 1e-12);
}

#[test]
fn rokoko_errors_name_the_frame_bone_hand_and_units() {
    let d = dir("rokoko_bad");
    let left_only = json!({"hasLeftGlove": true, "hasRightGlove": false});
    let p = json!({"version": 3, "scene": {"actors": [{"name": "a", "meta": left_only, "body": bones("left", 1.0)}]}});
    std::fs::write(d.join("left.json"), p.to_string()).unwrap();
    let e = glove::read_rokoko(&d.join("left.json"), Side::Right, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("frame 0") && e.contains("only a left glove"),
        "{e}"
    );
    let mut b = bones("right", 1.0);
    b.remove("rightRingMedial");
    let p = json!({"version": 3, "scene": {"actors": [{"name": "a", "meta": {}, "body": bones("right", 1.0)}]}});
    let q = json!({"version": 3, "scene": {"actors": [{"name": "a", "meta": {}, "body": b}]}});
    std::fs::write(
        d.join("missing.json"),
        serde_json::to_string(&vec![p, q]).unwrap(),
    )
    .unwrap();
    let e = glove::read_rokoko(&d.join("missing.json"), Side::Right, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("frame 1") && e.contains("rightRingMedial"),
        "{e}"
    );
    let cm = json!({"version": 3, "scene": {"actors": [{"name": "a", "meta": {}, "body": bones("right", 100.0)}]}});
    std::fs::write(d.join("cm.json"), cm.to_string()).unwrap();
    let e = glove::read_rokoko(&d.join("cm.json"), Side::Right, None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("units are wrong"), "{e}");
}

/// A BVH right hand: root with position and rotation channels, each finger three joints and
/// an End Site; offsets in centimetres.
fn bvh(frames: &[[f64; 6]]) -> String {
    let mut s = String::from(
        "HIERARCHY\nROOT RightHand\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n",
    );
    for (i, f) in FINGERS.iter().enumerate() {
        let x = -4.0 + 2.0 * i as f64;
        s += &format!(
            "  JOINT Right{f}Proximal\n  {{\n    OFFSET {x} 1 9\n    CHANNELS 3 Zrotation Xrotation Yrotation\n"
        );
        s += &format!(
            "    JOINT Right{f}Medial\n    {{\n      OFFSET 0 0 3\n      CHANNELS 3 Zrotation Xrotation Yrotation\n"
        );
        s += &format!(
            "      JOINT Right{f}Distal\n      {{\n        OFFSET 0 0 3\n        CHANNELS 3 Zrotation Xrotation Yrotation\n"
        );
        s +=
            "        End Site\n        {\n          OFFSET 0 0 2\n        }\n      }\n    }\n  }\n";
    }
    s += &format!("}}\nMOTION\nFrames: {}\nFrame Time: 0.01\n", frames.len());
    for f in frames {
        let mut row: Vec<String> = f.iter().map(|v| v.to_string()).collect();
        row.extend(std::iter::repeat_n("0".to_string(), 45));
        s += &(row.join(" ") + "\n");
    }
    s
}

#[test]
fn bvh_forward_kinematics_gives_tips_from_end_sites_and_honours_rotations() {
    let d = dir("bvh");
    // Frame 0: at rest; frame 1: the hand turned 90 degrees about y (Yrotation, the 6th channel).
    std::fs::write(
        d.join("h.bvh"),
        bvh(&[[0.0; 6], [0.0, 0.0, 0.0, 0.0, 0.0, 90.0]]),
    )
    .unwrap();
    let f = glove::read_bvh(&d.join("h.bvh"), Side::Right, 0.01).unwrap();
    // Index tip at rest: (-0.02, 0.01, 0.09 + 0.03 + 0.03 + 0.02) y-up -> z-up.
    let tip = f[0][8];
    for (c, w) in [-0.02, 0.17, 0.01].iter().enumerate() {
        assert!((tip[c] - w).abs() < 1e-12, "{tip:?}");
    }
    // Turned about y by 90 degrees, y-up (x, y, z) -> (z, y, -x): the index tip goes to
    // x = 0.17, z(y-up) = 0.02, i.e. z-up (0.17, 0.02, 0.01).
    let t = f[1][8];
    for (c, w) in [0.17, 0.02, 0.01].iter().enumerate() {
        assert!((t[c] - w).abs() < 1e-9, "{t:?}");
    }
}

#[test]
fn the_bvh_root_s_motion_is_the_wrist_pose_and_leaves_the_hand_unchanged() {
    use dexforge_retarget::kinematics::Pose;
    use dexforge_retarget::wrist::{IDENTITY, angle_between, to_robot_frame, wrist_pose};
    let d = dir("bvh_root");
    // Frame 1: the root moved by (10, -5, 20) cm and turned Z 30, X -20, Y 45 degrees.
    std::fs::write(
        d.join("h.bvh"),
        bvh(&[[0.0; 6], [10.0, -5.0, 20.0, 30.0, -20.0, 45.0]]),
    )
    .unwrap();
    let f = glove::read_bvh(&d.join("h.bvh"), Side::Right, 0.01).unwrap();
    let (w0, w1) = (wrist_pose(&f[0]).unwrap(), wrist_pose(&f[1]).unwrap());
    // y-up (10, -5, 20) cm is z-up (0.10, 0.20, -0.05) m.
    for (c, want) in [0.10, 0.20, -0.05].iter().enumerate() {
        assert!((w1.pos[c] - w0.pos[c] - want).abs() < 1e-12, "{:?}", w1.pos);
    }
    // The turn is the root's (the frame swap keeps a rotation's angle).
    let deg = std::f64::consts::PI / 180.0;
    let turn = Pose::about([0.0, 0.0, 1.0], 30.0 * deg, [0.0; 3])
        .then(&Pose::about([1.0, 0.0, 0.0], -20.0 * deg, [0.0; 3]))
        .then(&Pose::about([0.0, 1.0, 0.0], 45.0 * deg, [0.0; 3]));
    let want = angle_between(&IDENTITY, &turn.rot);
    assert!((angle_between(&w0.rot, &w1.rot) - want).abs() < 1e-9);
    // In the wrist frame, the hand is the same hand.
    let (a, b) = (
        to_robot_frame(&f[0], &w0, &IDENTITY),
        to_robot_frame(&f[1], &w1, &IDENTITY),
    );
    for k in 0..21 {
        for c in 0..3 {
            assert!((a[k][c] - b[k][c]).abs() < 1e-9, "keypoint {k}");
        }
    }
}

#[test]
fn bvh_errors_are_explained() {
    let d = dir("bvh_bad");
    let good = bvh(&[[0.0; 6]; 3]);
    let truncated = &good[..good.len() - 40];
    std::fs::write(d.join("t.bvh"), truncated).unwrap();
    let e = glove::read_bvh(&d.join("t.bvh"), Side::Right, 0.01)
        .unwrap_err()
        .to_string();
    assert!(e.contains("t.bvh") && e.contains("truncated"), "{e}");
    std::fs::write(d.join("cm.bvh"), &good).unwrap();
    let e = glove::read_bvh(&d.join("cm.bvh"), Side::Right, 1.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("units are wrong"), "{e}");
    let e = glove::read_bvh(&d.join("cm.bvh"), Side::Left, 0.01)
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 0") && e.contains("leftHand"), "{e}");
}

#[test]
fn bvh_counts_are_whole_numbers_and_bounded_by_the_file() {
    let d = dir("bvh_counts");
    let good = bvh(&[[0.0; 6]; 3]);
    let refused = |name: &str, text: String| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        glove::read_bvh(&p, Side::Right, 0.01)
            .unwrap_err()
            .to_string()
    };
    let e = refused("frac.bvh", good.replacen("CHANNELS 3 ", "CHANNELS 3.9 ", 1));
    assert!(
        e.contains("frac.bvh") && e.contains("'3.9' is not a whole number"),
        "{e}"
    );
    let e = refused(
        "huge.bvh",
        good.replacen("CHANNELS 3 ", "CHANNELS 1000000000000000000 ", 1),
    );
    assert!(e.contains("at most 6"), "{e}");
    let e = refused("neg.bvh", good.replace("Frames: 3", "Frames: -1"));
    assert!(e.contains("Frames '-1' is not a whole number"), "{e}");
    let e = refused("exp.bvh", good.replace("Frames: 3", "Frames: 1e19"));
    assert!(e.contains("Frames '1e19' is not a whole number"), "{e}");
    let e = refused(
        "big.bvh",
        good.replace("Frames: 3", "Frames: 18446744073709551615"),
    );
    assert!(e.contains("holds") && e.contains("3 whole frames"), "{e}");
    let e = refused(
        "inf.bvh",
        good.replacen("OFFSET 0 0 3", "OFFSET 0 0 inf", 1),
    );
    assert!(e.contains("not finite"), "{e}");
    // Two offsets of 1e308 along one finger (metres: scale 1) sum to inf on the bone chain.
    let p = d.join("overflow.bvh");
    std::fs::write(&p, good.replacen("OFFSET 0 0 3", "OFFSET 0 0 1e308", 2)).unwrap();
    let e = glove::read_bvh(&p, Side::Right, 1.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("not finite"), "{e}");
    let e = refused("short.bvh", good.replace("Frames: 3", "Frames: 2"));
    assert!(e.contains("frame count is wrong"), "{e}");
    // No channels at all, with a huge frame count: refused before any allocation.
    let none = good
        .lines()
        .filter(|l| !l.contains("CHANNELS"))
        .collect::<Vec<_>>()
        .join("\n")
        .replace("Frames: 3", "Frames: 1000000000000000");
    let e = refused("none.bvh", none);
    assert!(e.contains("no CHANNELS"), "{e}");
}
