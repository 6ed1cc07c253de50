//! The wrist transform and the base: retargeting a hand that moves through space, the Adroit
//! config's wrist rotation against the hand's geometry, and base joints that follow the wrist
//! in a real scene (checked against MuJoCo's kinematics).

use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;
use dexforge_retarget::config;
use dexforge_retarget::keypoints::Frame;
use dexforge_retarget::kinematics::{Kinematics, Pose};
use dexforge_retarget::vector::VectorRetargeter;
use dexforge_retarget::wrist::{self, BaseFollower, angle_between};

fn adroit() -> Kinematics {
    let model = dexforge_assets::adroit::hand_model()
        .unwrap()
        .compile()
        .unwrap();
    Kinematics::from_mujoco(&model, "wrist").unwrap()
}

const TASKS: [&str; 10] = [
    "S_thtip", "S_fftip", "S_mftip", "S_rftip", "S_lftip", "thmiddle", "ffmiddle", "mfmiddle",
    "rfmiddle", "lfmiddle",
];
const HUMAN: [usize; 10] = [4, 8, 12, 16, 20, 2, 6, 10, 14, 18];

/// Keypoints from the hand's own kinematics (in its base frame): the palm as the wrist, the
/// index and middle knuckles as the finger bases, and the config's task frames.
fn keypoints(k: &Kinematics, q: &[f64]) -> Frame {
    let poses = k.forward(q);
    let at = |name: &str| k.position(&poses, k.frame(name).unwrap()).into();
    let mut f = [[0.0; 3]; 21];
    f[0] = at("palm");
    f[5] = at("ffknuckle");
    f[9] = at("mfknuckle");
    for (t, h) in TASKS.iter().zip(HUMAN) {
        f[h] = at(t);
    }
    f
}

/// Deterministic pseudo-random numbers in [0, 1).
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

/// A random rigid motion: any rotation, up to a metre away.
fn random_motion(s: &mut u64) -> Pose {
    let axis = [lcg(s) - 0.5, lcg(s) - 0.5, lcg(s) - 0.5];
    let n = axis.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut m = Pose::about(axis.map(|x| x / n), std::f64::consts::PI * lcg(s), [0.0; 3]);
    m.pos = [lcg(s) - 0.5, lcg(s) - 0.5, lcg(s) - 0.5].into();
    m
}

fn adroit_config() -> config::Config {
    config::adroit().unwrap()
}

#[test]
fn the_adroit_config_s_wrist_rotation_is_the_hand_s_own_knuckle_frame() {
    let k = adroit();
    let w = wrist::wrist_pose(&keypoints(&k, &vec![0.0; k.dof()])).unwrap();
    let a = adroit_config().wrist_to_robot;
    for r in 0..3 {
        for c in 0..3 {
            assert!(
                (a[(r, c)] - w.rot[(r, c)]).abs() < 1e-9,
                "{a:?} vs {:?}",
                w.rot
            );
        }
    }
    // Fingers along the base frame's +z, the palm facing -y.
    assert!(a[(2, 2)] > 0.99 && a[(1, 0)] == -1.0);
}

#[test]
fn the_orca_config_s_wrist_rotation_is_the_hand_s_own_knuckle_frame() {
    let k = dexforge_retarget::hand::orca_hand().unwrap();
    let poses = k.forward(&vec![0.0; k.dof()]);
    let at = |name: &str| k.position(&poses, k.frame(name).unwrap()).into();
    let mut f = [[0.0; 3]; 21];
    f[0] = at("right_palm");
    f[5] = at("right_index_mp");
    f[9] = at("right_middle_mp");
    let w = wrist::wrist_pose(&f).unwrap();
    let a = config::orca().unwrap().wrist_to_robot;
    assert!(
        angle_between(&a, &w.rot) < 1e-6,
        "config {a:?} vs the hand's {:?}",
        w.rot
    );
    // Fingers along the base frame's +z, the palm facing +y.
    assert!(a[(2, 2)] > 0.99 && a[(1, 0)] > 0.99);
}

#[test]
fn a_hand_anywhere_in_the_room_retargets_to_its_own_joint_values() {
    let k = adroit();
    let mut cfg = adroit_config();
    // The robot's own keypoints are robot-sized and exact: no scaling, smoothing or filter.
    cfg.vector.scaling = 1.0;
    cfg.vector.norm_delta = 0.0;
    cfg.vector.low_pass_alpha = 1.0;
    let mut r = VectorRetargeter::new(k.clone(), cfg.vector).unwrap();
    let mid: Vec<f64> = k
        .joints
        .iter()
        .map(|j| 0.5 * (j.range[0] + j.range[1]))
        .collect();
    let mut s = 7u64;
    for seed in 0..5 {
        // The wrist joints are part of the wrist pose, not of the fingers: zero here.
        let truth: Vec<f64> = k
            .joints
            .iter()
            .map(|j| {
                let span = j.range[1] - j.range[0];
                let x = j.range[0] + span * (0.15 + 0.7 * lcg(&mut s));
                if j.name.starts_with("WRJ") { 0.0 } else { x }
            })
            .collect();
        let f = keypoints(&k, &truth);
        let m = random_motion(&mut s);
        let moved = f.map(|p| m.apply(p).into());
        let w = wrist::wrist_pose(&moved).unwrap();
        let expect = m.apply(f[0]);
        assert!((0..3).all(|c| (w.pos[c] - expect[c]).abs() < 1e-12));
        let seen = wrist::to_robot_frame(&moved, &w, &adroit_config().wrist_to_robot);
        // What the retargeter sees is the hand in its base frame, moved to the wrist keypoint.
        for kp in [4, 8, 12, 16, 20] {
            for c in 0..3 {
                let want = f[kp][c] - f[0][c];
                assert!(
                    (seen[kp][c] - want).abs() < 1e-9,
                    "seed {seed}, keypoint {kp}"
                );
            }
        }
        r.reset(&mid);
        let (q, report) = r.retarget(&seen).unwrap();
        let (worst, joint) = q
            .iter()
            .zip(&truth)
            .zip(&k.joints)
            .map(|((a, b), j)| ((a - b).abs(), j.name.clone()))
            .fold(
                (0.0, String::new()),
                |acc, x| if x.0 > acc.0 { x } else { acc },
            );
        assert!(report.loss < 1e-9, "seed {seed}: loss {}", report.loss);
        assert!(worst < 1e-3, "seed {seed}: {joint} off by {worst} rad");
    }
}

/// The body at the top of the tree that holds `body`, below the world.
fn top_of(model: &dexforge_mjcf::mujoco_rs::prelude::MjModel, body: &str) -> usize {
    let mut b = model.name_to_id(MjtObjBase::mjOBJ_BODY, body).unwrap();
    while model.body_parentid()[b] != 0 {
        b = model.body_parentid()[b] as usize;
    }
    b
}

#[test]
fn the_base_follows_the_wrist_in_a_scene_as_mujoco_places_it() {
    let mut env = dexforge_envs::Env::new("relocate").unwrap();
    env.reset(3);
    let model = env.model();
    let root = top_of(model, "wrist");
    let root_name = model.id_to_name(MjtObjBase::mjOBJ_BODY, root).unwrap();
    let qadr = |name: &str| {
        let j = model.name_to_id(MjtObjBase::mjOBJ_JOINT, name).unwrap();
        model.jnt_qposadr()[j] as usize
    };
    let hand: Vec<String> = adroit().joints.iter().map(|j| j.name.clone()).collect();
    let a = adroit_config().wrist_to_robot;
    let mut follower =
        BaseFollower::for_scene(model, env.data().qpos(), "wrist", &hand, a).unwrap();
    let base = follower.joints();
    assert_eq!(base, ["ARTx", "ARTy", "ARTz", "ARRx", "ARRy", "ARRz"]);
    // The person stands anywhere; the first pose only anchors the motion.
    let first = Pose::about([0.0, 0.6, 0.8], 0.9, [0.0; 3]).then(&Pose {
        rot: wrist::IDENTITY,
        pos: [1.5, -0.3, 1.2].into(),
    });
    let still = follower.follow(&first);
    let start: Vec<f64> = base.iter().map(|n| env.data().qpos()[qadr(n)]).collect();
    for (x, y) in still.q.iter().zip(&start) {
        assert!((x - y).abs() < 1e-9, "{:?} vs {start:?}", still.q);
    }
    // Then the hand turns 0.25 rad and moves 7 cm in its own frame.
    let n = (0.2f64 * 0.2 + 0.9 * 0.9 + 0.4 * 0.4).sqrt();
    let mut delta = Pose::about([0.2 / n, 0.9 / n, 0.4 / n], 0.25, [0.0; 3]);
    delta.pos = [0.03, -0.04, 0.05].into();
    let wrist_now = first.then(&delta);
    let t = follower.follow(&wrist_now);
    assert!(t.position_error < 1e-6 && t.rotation_error < 1e-6, "{t:?}");
    // MuJoCo's own placement of the wrist body (its joint at zero) agrees with the target...
    let mut data = model.make_data();
    data.qpos_mut().copy_from_slice(env.data().qpos());
    for (name, v) in base.iter().zip(&t.q) {
        data.qpos_mut()[qadr(name)] = *v;
    }
    data.qpos_mut()[qadr("WRJ1")] = 0.0;
    data.forward();
    let wrist_id = model.name_to_id(MjtObjBase::mjOBJ_BODY, "wrist").unwrap();
    let placed = Pose::from_quat(data.xpos()[wrist_id], data.xquat()[wrist_id]);
    let root_pose = Pose::from_quat(model.body_pos()[root], model.body_quat()[root]);
    let start_world = root_pose.then(&follower.start());
    let want = root_pose.then(&follower.target(&wrist_now));
    assert!(angle_between(&placed.rot, &want.rot) < 1e-6);
    assert!(
        (0..3).all(|c| (placed.pos[c] - want.pos[c]).abs() < 1e-6),
        "{placed:?} vs {want:?}"
    );
    // ...and that is the human's motion, seen in the robot's base frame: the displacement is
    // the wrist's own, turned by the config's rotation, and so is the turn.
    let seen = start_world.inverse().then(&placed);
    let mv = [0, 1, 2].map(|r| (0..3).map(|c| a[(r, c)] * delta.pos[c]).sum::<f64>());
    assert!(
        (0..3).all(|c| (seen.pos[c] - mv[c]).abs() < 1e-6),
        "{:?} vs {mv:?}",
        seen.pos
    );
    assert!((angle_between(&seen.rot, &wrist::IDENTITY) - 0.25).abs() < 1e-6);
    // Out of reach: the joints stop at their limits and the error says how far off it is.
    let mut far = first;
    far.pos[2] += 5.0;
    let t = follower.follow(&far);
    assert!(t.position_error > 4.0, "{t:?}");
    let kin = Kinematics::from_mujoco(model, root_name).unwrap();
    for (name, v) in base.iter().zip(&t.q) {
        let r = kin.joints[kin.joint_index(name).unwrap()].range;
        assert!(*v >= r[0] && *v <= r[1], "{name} = {v} outside {r:?}");
    }
}
