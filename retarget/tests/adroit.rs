//! Kinematics against MuJoCo's own on the Adroit hand, and retargeting recovering known joint
//! values from keypoints made by the hand's own forward kinematics.

use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use dexforge_retarget::kinematics::Kinematics;
use dexforge_retarget::vector::{VectorConfig, VectorRetargeter};

fn hand() -> MjModel {
    dexforge_assets::adroit::hand_model()
        .unwrap()
        .compile()
        .unwrap()
}

/// Deterministic pseudo-random numbers in [0, 1).
fn lcg(state: &mut u64) -> f64 {
    *state = state
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (*state >> 11) as f64 / (1u64 << 53) as f64
}

fn random_q(k: &Kinematics, seed: u64, margin: f64) -> Vec<f64> {
    let mut s = seed;
    k.joints
        .iter()
        .map(|j| {
            let span = j.range[1] - j.range[0];
            j.range[0] + margin * span + (1.0 - 2.0 * margin) * span * lcg(&mut s)
        })
        .collect()
}

#[test]
fn forward_kinematics_matches_mujoco_on_the_adroit_hand() {
    let model = hand();
    let k = Kinematics::from_mujoco(&model, "wrist").unwrap();
    assert_eq!(k.dof(), 24);
    let wrist = model.name_to_id(MjtObjBase::mjOBJ_BODY, "wrist").unwrap();
    let mut data = model.make_data();
    for seed in 0..10 {
        let q = random_q(&k, seed, 0.0);
        for (i, j) in k.joints.iter().enumerate() {
            let id = model.name_to_id(MjtObjBase::mjOBJ_JOINT, &j.name).unwrap();
            data.qpos_mut()[model.jnt_qposadr()[id] as usize] = q[i];
        }
        data.forward();
        let poses = k.forward(&q);
        // MuJoCo's positions expressed in our root frame: the wrist body's placement before
        // its own joint (the wrist hangs from the world in the hand model alone).
        assert_eq!(model.body_parentid()[wrist], 0);
        let w = dexforge_retarget::kinematics::Pose::from_quat(
            model.body_pos()[wrist],
            model.body_quat()[wrist],
        );
        let to_wrist = |p: [f64; 3]| {
            let d = [p[0] - w.pos[0], p[1] - w.pos[1], p[2] - w.pos[2]];
            [0, 1, 2].map(|c| w.rot[(0, c)] * d[0] + w.rot[(1, c)] * d[1] + w.rot[(2, c)] * d[2])
        };
        for site in [
            "S_grasp", "S_fftip", "S_mftip", "S_rftip", "S_lftip", "S_thtip",
        ] {
            let s = model.name_to_id(MjtObjBase::mjOBJ_SITE, site).unwrap();
            let ours = k.position(&poses, k.frame(site).unwrap());
            let theirs = to_wrist(data.site_xpos()[s]);
            for c in 0..3 {
                assert!(
                    (ours[c] - theirs[c]).abs() < 1e-12,
                    "{site} seed {seed}: {ours:?} vs {theirs:?}"
                );
            }
        }
    }
}

#[test]
fn analytic_jacobians_match_finite_differences() {
    let model = hand();
    let k = Kinematics::from_mujoco(&model, "wrist").unwrap();
    let q = random_q(&k, 3, 0.1);
    let frame = k.frame("S_thtip").unwrap();
    let poses = k.forward(&q);
    let p = k.position(&poses, frame);
    let jac = k.jacobian(&poses, &q, frame.0, &p);
    for j in 0..k.dof() {
        let mut qh = q.clone();
        qh[j] += 1e-7;
        let ph = k.position(&k.forward(&qh), frame);
        for c in 0..3 {
            let fd = (ph[c] - p[c]) / 1e-7;
            assert!(
                (fd - jac[j][c]).abs() < 1e-5,
                "joint {j} axis {c}: {fd} vs {}",
                jac[j][c]
            );
        }
    }
}

#[test]
fn retargeting_recovers_joint_values_from_the_robot_s_own_keypoints() {
    let model = hand();
    let k = Kinematics::from_mujoco(&model, "wrist").unwrap();
    // Origin: palm for every vector; tasks: fingertips and middle phalanges (the
    // dex-retargeting Shadow layout, on Adroit's names).
    let tasks = [
        "S_thtip", "S_fftip", "S_mftip", "S_rftip", "S_lftip", "thmiddle", "ffmiddle", "mfmiddle",
        "rfmiddle", "lfmiddle",
    ];
    let human = [4usize, 8, 12, 16, 20, 2, 6, 10, 14, 18];
    let cfg = VectorConfig {
        origin_frames: vec!["palm".into(); tasks.len()],
        task_frames: tasks.iter().map(|t| t.to_string()).collect(),
        human_pairs: human.iter().map(|h| (0, *h)).collect(),
        scaling: 1.0,
        huber_delta: 0.02,
        norm_delta: 0.0,
        low_pass_alpha: 1.0,
    };
    let mut r = VectorRetargeter::new(k.clone(), cfg).unwrap();
    for seed in 0..5 {
        let truth = random_q(&k, 100 + seed, 0.15);
        let poses = k.forward(&truth);
        let mut kp = [[0.0; 3]; 21];
        kp[0] = k.position(&poses, k.frame("palm").unwrap()).into();
        for (t, h) in tasks.iter().zip(human) {
            kp[h] = k.position(&poses, k.frame(t).unwrap()).into();
        }
        let mid: Vec<f64> = k
            .joints
            .iter()
            .map(|j| 0.5 * (j.range[0] + j.range[1]))
            .collect();
        r.reset(&mid);
        let (q, report) = r.retarget(&kp).unwrap();
        let worst = q
            .iter()
            .zip(&truth)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(report.loss < 1e-9, "seed {seed}: loss {}", report.loss);
        assert!(
            worst < 1e-3,
            "seed {seed}: worst joint error {worst} rad ({} iterations)",
            report.iterations
        );
    }
}
