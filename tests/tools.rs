//! The tool tasks' physics and rules: tools settle where they are released, the per-step
//! conditions hold in goal configurations and fail for near misses, every randomised tool is
//! reachable, and seeds determine resets and noisy rollouts.

use dexforge_envs::Env;
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;

const TASKS: [(&str, &str, &str); 4] = [
    ("pan", "pan", "pan_handle"),
    ("brush", "brush", "brush_handle"),
    ("drill", "drill", "drill_handle"),
    ("iron", "iron", "iron_handle"),
];
const BASE: [&str; 6] = ["ARTx", "ARTy", "ARTz", "ARRx", "ARRy", "ARRz"];

fn body(env: &Env, name: &str) -> usize {
    env.model()
        .name_to_id(MjtObjBase::mjOBJ_BODY, name)
        .unwrap()
}

fn site_pos(env: &Env, name: &str) -> [f64; 3] {
    env.data().site_xpos()[env
        .model()
        .name_to_id(MjtObjBase::mjOBJ_SITE, name)
        .unwrap()]
}

fn quat_angle(a: [f64; 4], b: [f64; 4]) -> f64 {
    let d = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3])
        .abs()
        .min(1.0);
    2.0 * d.acos()
}

/// Keeps the hand up and back, fingers open, for `steps` control steps.
fn hand_away(env: &mut Env, steps: usize, mut each: impl FnMut(&Env)) {
    let mut a = vec![0.0; 30];
    a[1] = 1.0; // ARTy: up
    a[2] = -1.0; // ARTz: back
    for _ in 0..steps {
        env.step(&a).unwrap();
        each(env);
    }
}

#[test]
fn released_tools_settle_on_the_table() {
    for (task, tool, _) in TASKS {
        for seed in [0, 1, 2] {
            let mut env = Env::new(task).unwrap();
            env.set_action_noise(0.0).unwrap();
            env.reset(seed);
            let b = body(&env, tool);
            let (p0, q0) = (env.data().xpos()[b], env.data().xquat()[b]);
            let mut deepest = 0.0f64;
            hand_away(&mut env, 200, |e| {
                // Contacts of the tool (or, for fixtures holding it, of anything it touches).
                for c in e.data().contact() {
                    let bodies = c.geom.map(|g| e.model().geom_bodyid()[g as usize] as usize);
                    if bodies.contains(&b) {
                        deepest = deepest.max(-c.dist);
                    }
                }
            });
            let (p1, q1) = (env.data().xpos()[b], env.data().xquat()[b]);
            let dist =
                ((p1[0] - p0[0]).powi(2) + (p1[1] - p0[1]).powi(2) + (p1[2] - p0[2]).powi(2))
                    .sqrt();
            let turn = quat_angle(q0, q1).to_degrees();
            eprintln!(
                "{task} seed {seed}: moved {:.2} mm, turned {turn:.2} deg, deepest contact {:.2} mm",
                dist * 1e3,
                deepest * 1e3
            );
            assert!(dist < 0.005, "{task} seed {seed}: moved {dist} m");
            assert!(turn < 2.0, "{task} seed {seed}: turned {turn} deg");
            assert!(
                deepest < 0.002,
                "{task} seed {seed}: contact {deepest} m deep"
            );
        }
    }
}

#[test]
fn the_pan_is_light_enough_to_carry_by_its_handle() {
    // A 2 kg steel pan rolls over in the Adroit hand's grip; the task's pan is aluminium.
    let env = Env::new("pan").unwrap();
    let mass = env.model().body_mass()[body(&env, "pan")];
    assert!((0.5..1.0).contains(&mass), "pan mass {mass} kg");
}

#[test]
fn the_iron_handle_lies_across_the_fingers_within_the_base_turn() {
    // The hand comes over the table fingers along +y; a handle is grasped across them (along
    // x). The base turns the hand about the vertical by at most ARRy's range, and every turn
    // swings the palm about the forearm's origin, so the handle must start within a modest
    // turn of x: the iron's nominal yaw points its nose (and handle) along x.
    let mut env = Env::new("iron").unwrap();
    let iron = body(&env, "iron");
    for seed in 0..20 {
        env.reset(seed);
        let r = env.data().xmat()[iron];
        let along = [r[0], r[3]]; // the iron's body x axis, in the horizontal plane
        let off_x = along[1].atan2(along[0]).abs();
        let off_x = off_x.min(std::f64::consts::PI - off_x).to_degrees();
        assert!(
            off_x <= 30.0 + 1e-9,
            "seed {seed}: handle {off_x} deg off x"
        );
    }
}

#[test]
fn every_randomised_tool_handle_is_reachable() {
    for (task, _, handle) in TASKS {
        let mut env = Env::new(task).unwrap();
        for seed in 0..20 {
            env.reset(seed);
            let target = site_pos(&env, handle);
            let left = env.reach("S_grasp", target, &BASE).unwrap();
            assert!(
                left < 0.02,
                "{task} seed {seed}: palm stays {left} m from {handle}"
            );
        }
    }
}

#[test]
fn seeds_fix_resets_and_noisy_rollouts() {
    for (task, _, _) in TASKS {
        let mut a = Env::new(task).unwrap();
        let mut b = Env::new(task).unwrap();
        assert!(a.action_noise() > 0.0, "noise is on by default");
        a.reset(3);
        b.reset(3);
        assert_eq!(a.get_state(), b.get_state());
        let act = vec![0.2; 30];
        for _ in 0..20 {
            assert_eq!(a.step(&act).unwrap(), b.step(&act).unwrap());
        }
        b.reset(4);
        a.reset(3);
        assert_ne!(
            a.get_state().qpos,
            b.get_state().qpos,
            "{task}: another seed, another pose"
        );
        assert_eq!(
            a.observation().len(),
            52,
            "{task}: the tool tasks' observation"
        );
    }
}

/// Places a free body: position and yaw, then recomputes the state.
fn place(env: &mut Env, joint: &str, pos: [f64; 3], quat: [f64; 4]) {
    let j = env
        .model()
        .name_to_id(MjtObjBase::mjOBJ_JOINT, joint)
        .unwrap();
    let adr = env.model().jnt_qposadr()[j] as usize;
    let mut s = env.get_state();
    s.qpos[adr..adr + 3].copy_from_slice(&pos);
    s.qpos[adr + 3..adr + 7].copy_from_slice(&quat);
    s.qvel.iter_mut().for_each(|v| *v = 0.0);
    env.set_state(&s).unwrap();
}

fn yaw(a: f64) -> [f64; 4] {
    [(a / 2.0).cos(), 0.0, 0.0, (a / 2.0).sin()]
}

fn holds(env: &mut Env) -> (bool, Vec<(&'static str, bool, f64)>) {
    let c = env.evaluate();
    (
        c.iter().all(|c| c.holds),
        c.iter().map(|c| (c.name, c.holds, c.value)).collect(),
    )
}

/// Moves the hand well away from everything.
fn park_hand(env: &mut Env) {
    env.reach("S_grasp", [-0.35, -0.45, 0.45], &BASE).unwrap();
}

#[test]
fn pan_rule_both_ways() {
    let mut env = Env::new("pan").unwrap();
    env.reset(0);
    park_hand(&mut env);
    let plate = site_pos(&env, "plate_center");
    place(
        &mut env,
        "pan_free",
        [plate[0], plate[1], plate[2] + 0.001],
        yaw(0.5),
    );
    let (ok, why) = holds(&mut env);
    assert!(ok, "on the plate, hand away: {why:?}");
    place(
        &mut env,
        "pan_free",
        [plate[0] + 0.07, plate[1], plate[2] + 0.001],
        yaw(0.5),
    );
    assert!(!holds(&mut env).0, "2 cm beyond the plate's 5 cm radius");
    place(
        &mut env,
        "pan_free",
        [plate[0], plate[1], plate[2] + 0.04],
        yaw(0.5),
    );
    assert!(!holds(&mut env).0, "2 cm above the accepted height");
}

#[test]
fn brush_rule_both_ways() {
    let mut env = Env::new("brush").unwrap();
    env.reset(0);
    let face = site_pos(&env, "board_face");
    // The brush horizontal, bristles towards +y (at the board), tip 1 mm into the face.
    let along_y = [
        std::f64::consts::FRAC_1_SQRT_2,
        -std::f64::consts::FRAC_1_SQRT_2,
        0.0,
        0.0,
    ];
    let brush = dexforge_assets::tools::build("brush", &[]).unwrap();
    let tip = brush.site("brush_tip").unwrap()[2];
    let put = |env: &mut Env, gap: f64| {
        place(
            env,
            "brush_free",
            [face[0], face[1] - tip - gap, face[2]],
            along_y,
        )
    };
    put(&mut env, -0.001);
    let handle = site_pos(&env, "brush_handle");
    let left = env
        .reach("S_grasp", [handle[0], handle[1], handle[2] + 0.03], &BASE)
        .unwrap();
    assert!(left < 0.02, "{left}");
    let (ok, why) = holds(&mut env);
    assert!(ok, "tip on the board, palm at the handle: {why:?}");
    put(&mut env, 0.02);
    let (ok, why) = holds(&mut env);
    assert!(
        !ok && why[0].0 == "tip_on_board" && !why[0].1,
        "tip 2 cm short: {why:?}"
    );
    put(&mut env, -0.001);
    park_hand(&mut env);
    let (ok, why) = holds(&mut env);
    assert!(!ok && !why[1].1, "palm away from the handle: {why:?}");
}

#[test]
fn drill_rule_both_ways() {
    let mut env = Env::new("drill").unwrap();
    env.reset(0);
    let face = site_pos(&env, "board_face");
    let drill = dexforge_assets::tools::build("drill", &[]).unwrap();
    let tip = drill.site("drill_bit_tip").unwrap();
    // Bit along +y at the face; the drill stands on the table.
    let put = |env: &mut Env, gap: f64| {
        place(
            env,
            "drill_free",
            [face[0], face[1] - tip[0] - gap, 0.0],
            yaw(std::f64::consts::FRAC_PI_2),
        )
    };
    put(&mut env, 0.01);
    let trigger = site_pos(&env, "drill_trigger");
    let left = env.reach("S_fftip", trigger, &BASE).unwrap();
    assert!(left < 0.02, "fingertip stays {left} m from the trigger");
    let (ok, why) = holds(&mut env);
    assert!(
        ok,
        "finger on the trigger, bit 1 cm from the board: {why:?}"
    );
    put(&mut env, 0.04);
    let (ok, why) = holds(&mut env);
    assert!(
        !ok && !why[1].1 && why[0].1,
        "bit 2 cm short of the 2 cm band: {why:?}"
    );
    put(&mut env, 0.01);
    park_hand(&mut env);
    let (ok, why) = holds(&mut env);
    assert!(!ok && !why[0].1, "finger away from the trigger: {why:?}");
}

#[test]
fn iron_rule_counts_distinct_markers_passed_while_grasped() {
    let mut env = Env::new("iron").unwrap();
    env.reset(0);
    let visit = |env: &mut Env, k: usize, grasp: bool| {
        let m = site_pos(env, &format!("leg_marker_{k}"));
        place(
            env,
            "iron_free",
            [m[0], m[1], m[2] + 0.0005],
            yaw(std::f64::consts::FRAC_PI_2),
        );
        if grasp {
            let h = site_pos(env, "iron_handle");
            let left = env
                .reach("S_grasp", [h[0], h[1], h[2] + 0.03], &BASE)
                .unwrap();
            assert!(left < 0.02, "{left}");
        } else {
            park_hand(env);
        }
        holds(env)
    };
    // Each visit places the iron through get_state/set_state, which carry the visited markers.
    let (ok, why) = visit(&mut env, 0, true);
    assert!(!ok && why[1].2 == 1.0, "{why:?}");
    let (ok, why) = visit(&mut env, 0, true);
    assert!(
        !ok && why[1].2 == 1.0,
        "the same marker twice counts once: {why:?}"
    );
    let (ok, why) = visit(&mut env, 3, false);
    assert!(
        !ok && why[1].2 == 1.0,
        "a pass without the hand on the handle does not count: {why:?}"
    );
    let (ok, why) = visit(&mut env, 2, true);
    assert!(!ok && why[1].2 == 2.0, "only 2 markers visited: {why:?}");
    let (ok, why) = visit(&mut env, 5, true);
    assert!(ok && why[1].2 == 3.0, "the third marker: {why:?}");
}

#[test]
fn random_flailing_never_makes_a_tool_task_diverge() {
    let mut rng = dexforge_envs::rng::Rng::new(1);
    for (task, _, _) in TASKS {
        let mut env = Env::new(task).unwrap();
        for ep in 0..3 {
            env.reset(ep);
            for _ in 0..750 {
                let a: Vec<f64> = (0..30).map(|_| rng.uniform(-1.0, 1.0)).collect();
                let s = env.step(&a).unwrap();
                assert!(
                    !s.info.terminated,
                    "{task} episode {ep}: {:?}",
                    s.info.divergence
                );
                assert!(s.obs.iter().all(|x| x.is_finite()));
            }
        }
    }
}

#[test]
fn tool_rewards_are_shaped_by_reach_and_placement_or_sparse_on_request() {
    let mut env = Env::new("pan").unwrap();
    env.set_action_noise(0.0).unwrap();
    env.reset(2);
    let step = env.step(&[0.0; 30]).unwrap();
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let o = &step.obs;
    let expected =
        -norm(&o[43..46]) - norm(&o[49..52]) + if step.info.goal_achieved { 10.0 } else { 0.0 };
    assert_eq!(step.reward, expected);
    // Bringing the palm to the handle raises the reward.
    let far = step.reward;
    let joints = ["ARTx", "ARTy", "ARTz"];
    let handle = env.data().site_xpos()
        [dexforge_envs::task::id(env.model(), MjtObjBase::mjOBJ_SITE, "pan_handle").unwrap()];
    env.reach("S_grasp", handle, &joints).unwrap();
    let state = env.get_state();
    env.set_state(&state).unwrap();
    let near = env.step(&[0.0; 30]).unwrap();
    assert!(near.reward > far, "{} <= {far}", near.reward);
    env.set_reward(dexforge_envs::RewardKind::Sparse);
    let s = env.step(&[0.0; 30]).unwrap();
    assert_eq!(s.reward, if s.info.goal_achieved { 10.0 } else { -0.1 });
}
