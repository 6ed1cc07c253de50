//! Tests of the twin: the robot model, the controller, the aborts, the tasks' rules. Unit
//! tests of `envs/src/twin/` (compiled into it, as they read its crate-private numbers), kept
//! in the tests folder.

use super::control::{self, ControlConfig, quat_angle};
use super::robot;
use crate::Env;
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase as O;

fn bottle() -> Env {
    super::bottle_env(ControlConfig::default()).unwrap()
}

fn robot_bodies(env: &Env) -> Vec<bool> {
    let base = env
        .model()
        .name_to_id(O::mjOBJ_BODY, "panda0_link0")
        .unwrap();
    super::base::subtree(env.model(), base)
}

fn robot_hand(env: &Env) -> Vec<bool> {
    let tower = env
        .model()
        .name_to_id(O::mjOBJ_BODY, &robot::hand_joint("right_tower"))
        .unwrap();
    super::base::subtree(env.model(), tower)
}

#[test]
fn no_contacts_touch_the_robot_at_home() {
    for mut env in [
        bottle(),
        super::pan_env(Default::default(), true).unwrap(),
        super::sponge_env(Default::default(), false).unwrap(),
    ] {
        env.reset(3);
        let robot = robot_bodies(&env);
        let bodies = env.model().geom_bodyid();
        for c in env.data().contact() {
            let (a, b) = (
                bodies[c.geom[0] as usize] as usize,
                bodies[c.geom[1] as usize] as usize,
            );
            assert!(
                !robot[a] && !robot[b],
                "{}: contact between bodies {a} and {b}",
                env.spec().name
            );
        }
    }
}

#[test]
fn robot_inertias_and_actuator_limits_are_sane() {
    let env = bottle();
    let m = env.model();
    let robot = robot_bodies(&env);
    let mut arm = 0.0;
    let mut hand = 0.0;
    let tower = m
        .name_to_id(O::mjOBJ_BODY, &robot::hand_joint("right_tower"))
        .unwrap();
    for b in 0..m.ffi().nbody as usize {
        if !robot[b] {
            continue;
        }
        let mass = m.body_mass()[b];
        let [i1, i2, i3] = m.body_inertia()[b];
        if mass > 0.0 {
            assert!(i1 > 0.0 && i2 > 0.0 && i3 > 0.0, "body {b}");
            // Principal moments of a real body satisfy the triangle inequality.
            let tol = 1e-9;
            assert!(
                i1 + i2 + tol >= i3 && i2 + i3 + tol >= i1 && i1 + i3 + tol >= i2,
                "body {b}"
            );
        }
        let mut p = b;
        while p != 0 && p != tower {
            p = m.body_parentid()[p] as usize;
        }
        if p == tower {
            hand += mass;
        } else {
            arm += mass;
        }
    }
    assert!((hand - 1.12).abs() < 0.05, "hand mass {hand}");
    assert!((15.0..20.0).contains(&arm), "arm mass {arm}");
    // Arm servos: ctrlrange = joint range, forces 87 / 12 N m; hand servos +-1 N m.
    for (i, (a, j)) in dexforge_assets::panda::ACTUATORS
        .iter()
        .zip(dexforge_assets::panda::JOINTS)
        .enumerate()
    {
        let a = m.name_to_id(O::mjOBJ_ACTUATOR, a).unwrap();
        let j = m.name_to_id(O::mjOBJ_JOINT, j).unwrap();
        assert_eq!(m.actuator_ctrlrange()[a], m.jnt_range()[j]);
        let f = if i < 4 { 87.0 } else { 12.0 };
        assert_eq!(m.actuator_forcerange()[a], [-f, f]);
    }
    for j in dexforge_assets::orca::JOINTS {
        let a = m
            .name_to_id(
                O::mjOBJ_ACTUATOR,
                &robot::hand_joint(&format!("{j}_actuator")),
            )
            .unwrap();
        assert_eq!(m.actuator_forcerange()[a], [-1.0, 1.0]);
        let r = m.actuator_ctrlrange()[a];
        assert!(r[0] < r[1]);
    }
}

#[test]
fn the_servos_hold_a_static_pose() {
    let mut env = bottle();
    env.reset(0);
    let arm = control::Arm::bind(env.model(), ControlConfig::default()).unwrap();
    let hold = arm.hold_action(env.data());
    let q0 = arm.arm_qpos(env.data());
    let h0 = arm.hand_qpos(env.data());
    for _ in 0..30 {
        let s = env.step(&hold).unwrap();
        assert!(!s.info.terminated, "{:?}", s.info.abort);
    }
    let q = arm.arm_qpos(env.data());
    let h = arm.hand_qpos(env.data());
    let drift = q
        .iter()
        .zip(q0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let hdrift = h
        .iter()
        .zip(h0)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let p: [f64; 3] = arm.ee_pose(env.data()).0.into();
    let p0 = [hold[0], hold[1], hold[2]];
    assert!(drift < 2e-3, "arm drift {drift} rad over 3 s");
    assert!(hdrift < 2e-2, "hand drift {hdrift} rad over 3 s");
    assert!(
        dexforge_mjcf::math::dist(p, p0) < 2e-3,
        "end effector moved {} m",
        dexforge_mjcf::math::dist(p, p0)
    );
}

#[test]
fn the_arm_tracks_a_pose_trajectory() {
    let mut env = bottle();
    let (pe, oe) = super::track_circle(&mut env, 80).unwrap();
    let stats = |v: &[f64]| {
        [
            v.iter().sum::<f64>() / v.len() as f64,
            v.iter().cloned().fold(0.0, f64::max),
        ]
    };
    let (p, o) = (stats(&pe), stats(&oe));
    eprintln!(
        "tracking: position mean {:.4} m max {:.4} m; orientation mean {:.4} rad max {:.4} rad",
        p[0], p[1], o[0], o[1]
    );
    // The command moves 1.6 cm per 0.1 s step; the measured pose trails it by under a step.
    assert!(p[0] < 0.02 && p[1] < 0.03, "position error {p:?}");
    assert!(o[0] < 0.05 && o[1] < 0.15, "orientation error {o:?}");
}

#[test]
fn a_reached_pose_is_held_exactly() {
    let mut env = bottle();
    env.reset(0);
    let arm = control::Arm::bind(env.model(), ControlConfig::default()).unwrap();
    let mut a = arm.hold_action(env.data());
    a[0] += 0.08;
    a[2] -= 0.1;
    for _ in 0..30 {
        env.step(&a).unwrap();
    }
    let (p, q) = arm.ee_pose(env.data());
    let e = dexforge_mjcf::math::dist(p.into(), [a[0], a[1], a[2]]);
    assert!(e < 2e-3, "static position error {e}");
    let target = dexforge_mjcf::math::quat_from_wxyz([a[3], a[4], a[5], a[6]]);
    assert!(quat_angle(&q, &target) < 0.01);
}

fn run_until_abort(env: &mut Env, action: &[f64], steps: usize) -> Option<String> {
    for _ in 0..steps {
        let s = env.step(action).unwrap();
        if s.info.terminated {
            return s.info.abort;
        }
    }
    None
}

#[test]
fn each_abort_reason_is_triggered_by_a_crafted_action() {
    // Pushing the hand into the table: the servos fall behind their commands.
    let mut env = bottle();
    env.reset(0);
    let arm = control::Arm::bind(env.model(), ControlConfig::default()).unwrap();
    let mut a = arm.hold_action(env.data());
    a[2] = -0.2;
    let why = run_until_abort(&mut env, &a, 80).expect("no abort");
    assert!(why.starts_with("tracking error"), "{why}");
    // Turning the flange far about its axis drives joint 7 into its limit.
    env.reset(0);
    let mut a = arm.hold_action(env.data());
    let q = [a[3], a[4], a[5], a[6]];
    let t = 3.0f64; // rad about world z
    let r = [(t / 2.0).cos(), 0.0, 0.0, (t / 2.0).sin()];
    a[3] = r[0] * q[0] - r[3] * q[3];
    a[4] = r[0] * q[1] - r[3] * q[2];
    a[5] = r[0] * q[2] + r[3] * q[1];
    a[6] = r[0] * q[3] + r[3] * q[0];
    let why = run_until_abort(&mut env, &a, 80).expect("no abort");
    assert!(why.starts_with("joint limit"), "{why}");
    // The Panda's joint damping (100 / 10 N m s/rad) keeps the servos below the velocity
    // limits, so the check is shown with its threshold at a tenth of them and a far target.
    let fast = ControlConfig {
        abort_velocity_scale: 0.1,
        ..Default::default()
    };
    let mut env = super::bottle_env(fast).unwrap();
    env.reset(0);
    let mut a = arm.hold_action(env.data());
    a[1] += 0.4;
    let why = run_until_abort(&mut env, &a, 20).expect("no abort");
    assert!(why.starts_with("joint velocity"), "{why}");
    // A hold action never aborts.
    env.reset(0);
    let h = arm.hold_action(env.data());
    assert_eq!(run_until_abort(&mut env, &h, 20), None);
}

/// All five twin environments (three tasks, two zero-shot variants).
fn all_envs() -> Vec<Env> {
    let c = ControlConfig::default();
    vec![
        super::bottle_env(c).unwrap(),
        super::pan_env(c, false).unwrap(),
        super::pan_env(c, true).unwrap(),
        super::sponge_env(c, false).unwrap(),
        super::sponge_env(c, true).unwrap(),
    ]
}

/// Sets the free joint of body `body` to position `p` (identity orientation, at rest).
fn place(env: &mut Env, joint: &str, p: [f64; 3]) {
    let m = env.model();
    let j = m.name_to_id(O::mjOBJ_JOINT, joint).unwrap();
    let a = m.jnt_qposadr()[j] as usize;
    let mut s = env.get_state();
    s.qpos[a..a + 7].copy_from_slice(&[p[0], p[1], p[2], 1.0, 0.0, 0.0, 0.0]);
    s.qvel.iter_mut().for_each(|v| *v = 0.0);
    env.set_state(&s).unwrap();
}

fn holds(c: &[crate::Condition], name: &str) -> bool {
    c.iter()
        .find(|c| c.name == name)
        .unwrap_or_else(|| panic!("no condition {name}"))
        .holds
}

#[test]
fn bottle_success_both_ways() {
    let mut env = bottle();
    env.reset(1);
    let c = env.evaluate();
    assert!(!holds(&c, "cap_turned") && holds(&c, "attempts_left"));
    let m = env.model();
    let j = m.name_to_id(O::mjOBJ_JOINT, "cap_hinge").unwrap();
    let a = m.jnt_qposadr()[j] as usize;
    let mut s = env.get_state();
    s.qpos[a] = super::bottle::CAP_OPEN_ANGLE - 0.01;
    env.set_state(&s).unwrap();
    assert!(!holds(&env.evaluate(), "cap_turned"));
    s.qpos[a] = super::bottle::CAP_OPEN_ANGLE + 0.01;
    env.set_state(&s).unwrap();
    let c = env.evaluate();
    assert!(c.iter().all(|c| c.holds), "{c:?}");
    // Turned the wrong way: not opened.
    s.qpos[a] = -super::bottle::CAP_OPEN_ANGLE - 0.1;
    env.set_state(&s).unwrap();
    assert!(!holds(&env.evaluate(), "cap_turned"));
}

#[test]
fn bottle_reattempts_are_counted() {
    let mut env = bottle();
    env.reset(1);
    let palm_at = |env: &mut Env, near: bool| {
        // Put the cap near or far from the palm by moving the bottle (a scene parameter).
        let palm =
            env.data().site_xpos()[env.model().name_to_id(O::mjOBJ_SITE, "S_grasp").unwrap()];
        let mut s = env.get_state();
        let h = super::bottle::BOTTLE_SIZE[1] + 0.02 + super::bottle::CAP_SIZE[1];
        let p = if near {
            [palm[0], palm[1], palm[2] - h]
        } else {
            [palm[0] + 0.5, palm[1], 0.0]
        };
        s.scene.insert("bottle_pos".into(), p.to_vec());
        env.set_state(&s).unwrap();
        env.evaluate()
    };
    for k in 0..=super::bottle::MAX_REATTEMPTS {
        let c = palm_at(&mut env, true);
        assert!(holds(&c, "attempts_left"), "attempt {k}");
        palm_at(&mut env, false);
    }
    let c = palm_at(&mut env, true);
    assert!(!holds(&c, "attempts_left"), "{c:?}");
}

#[test]
fn pan_success_both_ways() {
    for distractor in [false, true] {
        let mut env = super::pan_env(ControlConfig::default(), distractor).unwrap();
        env.reset(2);
        let c = env.evaluate();
        assert!(!holds(&c, "lifted") && !holds(&c, "pan_over_plate"));
        // Lifted first, then set down on the plate: placed.
        let pan = env.data().xpos()[env.model().name_to_id(O::mjOBJ_BODY, "pan").unwrap()];
        place(&mut env, "pan_free", [pan[0], pan[1], pan[2] + 0.1]);
        assert!(holds(&env.evaluate(), "lifted"));
        let plate = env.data().site_xpos()[env
            .model()
            .name_to_id(O::mjOBJ_SITE, "plate_center")
            .unwrap()];
        let memory = env.get_state().task_memory;
        place(
            &mut env,
            "pan_free",
            [plate[0], plate[1], plate[2] + 0.005 + 0.005],
        );
        let mut s = env.get_state();
        s.task_memory = memory.clone();
        env.set_state(&s).unwrap();
        let c = env.evaluate();
        assert!(c.iter().all(|c| c.holds), "{c:?}");
        // Off the plate by more than the threshold: not placed.
        place(
            &mut env,
            "pan_free",
            [
                plate[0] + super::pan::PLATE_XY + 0.01,
                plate[1],
                plate[2] + 0.01,
            ],
        );
        let mut s = env.get_state();
        s.task_memory = memory.clone();
        env.set_state(&s).unwrap();
        assert!(!holds(&env.evaluate(), "pan_over_plate"));
        // Never lifted (slid there): not placed.
        env.reset(2);
        place(&mut env, "pan_free", [plate[0], plate[1], plate[2] + 0.01]);
        assert!(!holds(&env.evaluate(), "lifted"));
    }
}

#[test]
fn sponge_success_both_ways() {
    let arm: Vec<&str> = dexforge_assets::panda::JOINTS.to_vec();
    for unseen in [false, true] {
        let mut env = super::sponge_env(ControlConfig::default(), unseen).unwrap();
        env.reset(4);
        let c = env.evaluate();
        assert!(!c.iter().any(|c| c.holds), "{c:?}");
        let m = env.model();
        let plate = env.data().site_xpos()[m.name_to_id(O::mjOBJ_SITE, "plate_center").unwrap()];
        let sponge_body = m.name_to_id(O::mjOBJ_BODY, "sponge").unwrap();
        let sponge = env.data().xpos()[sponge_body];
        let hand = robot_hand(&env);
        // Carries the sponge round the plate by `turns`, the palm on it (`held`) or away.
        let circle = |env: &mut Env, turns: f64, held: bool| {
            let mut last = 0.0;
            for k in 0..=(turns * 16.0) as usize {
                let a = k as f64 / 16.0 * 2.0 * std::f64::consts::PI;
                let p = [
                    plate[0] + 0.05 * a.cos(),
                    plate[1] + 0.05 * a.sin(),
                    plate[2] + 0.025,
                ];
                let memory = env.get_state().task_memory;
                let palm = if held { p } else { [p[0], p[1], p[2] + 0.2] };
                env.reach("S_grasp", palm, &arm).unwrap();
                place(env, "sponge_free", p);
                let mut s = env.get_state();
                s.task_memory = memory;
                env.set_state(&s).unwrap();
                assert_eq!(
                    super::failure::hand_touches(env.data(), &hand, sponge_body),
                    held,
                    "step {k}"
                );
                let c = env.evaluate();
                last = c.iter().find(|c| c.name == "circles").unwrap().value;
                if k as f64 / 16.0 < super::sponge::CIRCLES - 0.1 {
                    assert!(!holds(&c, "circles"));
                }
            }
            (last, env.evaluate())
        };
        // Lifted first.
        place(
            &mut env,
            "sponge_free",
            [sponge[0], sponge[1], sponge[2] + 0.1],
        );
        assert!(holds(&env.evaluate(), "lifted"));
        let start = env.get_state();
        // Held, three and a bit turns: done.
        let (turns, c) = circle(&mut env, 3.1, true);
        assert!(turns >= 3.0 && c.iter().all(|c| c.holds), "{turns} {c:?}");
        // Not held: nothing counts.
        env.set_state(&start).unwrap();
        let (turns, _) = circle(&mut env, 3.1, false);
        assert!(turns < 0.01, "{turns}");
        // Held, but only two and a half turns: not done.
        env.set_state(&start).unwrap();
        let (turns, c) = circle(&mut env, 2.5, true);
        assert!(
            (2.3..2.7).contains(&turns) && !holds(&c, "circles"),
            "{turns}"
        );
    }
}

#[test]
fn evaluation_conditions_are_fixed_and_distinct() {
    for mut env in all_envs() {
        let mut seen: Vec<Vec<f64>> = Vec::new();
        for seed in super::EVAL_SEEDS {
            env.reset(seed);
            let a = env.observation().to_vec();
            env.reset(seed);
            assert_eq!(env.observation(), &a[..], "{}", env.spec().name);
            let s = env.get_state();
            let key: Vec<f64> = s
                .scene
                .values()
                .flatten()
                .copied()
                .chain(s.qpos.iter().copied())
                .collect();
            assert!(
                !seen.contains(&key),
                "{}: seed {seed} repeats a condition",
                env.spec().name
            );
            seen.push(key);
        }
    }
}

#[test]
fn both_cameras_render_at_the_real_image_size() {
    let mut env = bottle();
    env.reset(0);
    let (w, h) = super::IMAGE_SIZE;
    for cam in super::CAMERAS {
        let img = env
            .render(cam, w, h, crate::RenderOptions::default())
            .unwrap();
        assert_eq!((img.width, img.height), (w, h));
        // Not a blank frame.
        let px = &img.rgb;
        assert!(px.iter().any(|p| *p != px[0]), "{cam}");
    }
}

#[test]
fn each_scene_loads_standalone_in_python_mujoco() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let py = root.join(".dexforge/venv/bin/python");
    assert!(
        py.is_file(),
        "{} missing: run scripts/test.sh",
        py.display()
    );
    let dir = std::env::temp_dir().join(format!("dexforge-twin-{}", std::process::id()));
    let scenes = [
        ("orca-bottle", super::bottle::scene().unwrap()),
        ("orca-pan", super::pan::scene().unwrap()),
        (
            "orca-pan-distractor",
            super::pan::distractor_scene().unwrap(),
        ),
        ("orca-sponge", super::sponge::scene().unwrap()),
        ("orca-sponge-unseen", super::sponge::unseen_scene().unwrap()),
    ];
    for (name, scene) in scenes {
        let path = dir.join(name).join(format!("{name}.xml"));
        scene.save_with_assets(&path).unwrap();
        let ours = scene.compile().unwrap();
        let out = std::process::Command::new(&py)
            .arg("-c")
            .arg("import mujoco,sys; m=mujoco.MjModel.from_xml_path(sys.argv[1]); print(m.nq, m.nu, m.nbody, m.ncam)")
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let f = ours.ffi();
        let expect = format!("{} {} {} {}", f.nq, f.nu, f.nbody, f.ncam);
        assert_eq!(
            String::from_utf8_lossy(&out.stdout).trim(),
            expect,
            "{name}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The largest arm and hand joint drifts (rad) while holding the reset pose for 3 s.
fn hold_drift(env: &mut Env, config: ControlConfig) -> (f64, f64) {
    env.reset(0);
    let arm = control::Arm::bind(env.model(), config).unwrap();
    let hold = arm.hold_action(env.data());
    let (q0, h0) = (arm.arm_qpos(env.data()), arm.hand_qpos(env.data()));
    for _ in 0..30 {
        let s = env.step(&hold).unwrap();
        assert!(!s.info.terminated, "{:?}", s.info.abort);
    }
    let drift = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    };
    (
        drift(&arm.arm_qpos(env.data()), &q0),
        drift(&arm.hand_qpos(env.data()), &h0),
    )
}

#[test]
fn the_hand_s_gravity_compensation_is_an_option() {
    let gravcomp = |env: &Env| env.model().body_gravcomp().to_vec();
    let mut default = bottle();
    let (robot, hand) = (robot_bodies(&default), robot_hand(&default));
    let g = gravcomp(&default);
    assert!((0..g.len()).filter(|b| robot[*b]).all(|b| g[b] == 1.0));
    let off = ControlConfig {
        hand_gravcomp: 0.0,
        ..Default::default()
    };
    let mut env = super::bottle_env(off).unwrap();
    let g = gravcomp(&env);
    for b in 0..g.len() {
        let want = match (robot[b], hand[b]) {
            (_, true) => 0.0,
            (true, false) => 1.0,
            _ => g[b],
        };
        assert_eq!(g[b], want, "body {b}");
    }
    // The fingers now carry their weight, the arm the hand's: both still hold a pose, a
    // little lower.
    let on = hold_drift(&mut default, ControlConfig::default());
    let off = hold_drift(&mut env, off);
    eprintln!(
        "held 3 s, max drift (arm, hand): hand_gravcomp 1 {:.1e}, {:.1e} rad; 0 {:.1e}, {:.1e} rad",
        on.0, on.1, off.0, off.1
    );
    assert!(off.0 < 0.02 && off.1 < 0.05, "{off:?}");
    // A factor MJCF cannot hold is an error, not a panic.
    let bad = ControlConfig {
        hand_gravcomp: f64::NAN,
        ..Default::default()
    };
    let err = super::bottle_env(bad)
        .err()
        .expect("NaN refused")
        .to_string();
    assert!(err.contains("gravcomp"), "{err}");
}
