//! The environment API: determinism, exact replay from saved states, batches that match
//! single environments, divergence handling, bad input, success rules, rendering.

use dexforge_envs::{
    ActionAt, Batch, Env, EnvError, Quality, RenderOptions, Seeding, StateProblem, rng::Rng,
};

fn random_actions(n: usize, dim: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| (0..dim).map(|_| rng.uniform(-1.0, 1.0)).collect())
        .collect()
}

#[test]
fn resets_follow_the_reference_randomisation_and_the_seed() {
    let mut env = Env::new("door").unwrap();
    let mut seen = Vec::new();
    for seed in 0..20 {
        env.reset(seed);
        let p = env.get_state().scene["door_body_pos"].clone();
        assert!(
            (-0.3..-0.2).contains(&p[0])
                && (0.25..0.35).contains(&p[1])
                && (0.252..0.35).contains(&p[2]),
            "{p:?}"
        );
        assert!(
            env.data()
                .qpos()
                .iter()
                .chain(env.data().qvel())
                .all(|x| *x == 0.0)
        );
        seen.push(p);
    }
    seen.dedup();
    assert_eq!(seen.len(), 20, "different seeds give different doors");
    env.reset(5);
    let a = env.get_state();
    env.reset(6);
    env.reset(5);
    assert_eq!(a, env.get_state());

    let mut pen = Env::new("pen").unwrap();
    pen.reset(1);
    let q = pen.get_state().scene["desired_orien"].clone();
    let norm: f64 = q.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((norm - 1.0).abs() < 1e-12);
    let e = dexforge_envs::math::quat_to_euler([q[0], q[1], q[2], q[3]]);
    assert!(
        e[0].abs() <= 1.0 && e[1].abs() <= 1.0 && e[2].abs() < 1e-12,
        "{e:?}"
    );

    let mut relocate = Env::new("relocate").unwrap();
    relocate.reset(2);
    let s = relocate.get_state();
    let (b, t) = (&s.scene["obj_pos"], &s.scene["target_pos"]);
    assert!((-0.15..0.15).contains(&b[0]) && (-0.15..0.3).contains(&b[1]));
    assert!(
        (-0.2..0.2).contains(&t[0]) && (-0.2..0.2).contains(&t[1]) && (0.15..0.35).contains(&t[2])
    );
}

#[test]
fn same_seed_and_actions_give_the_same_rollout() {
    for task in dexforge_envs::task_names() {
        let mut a = Env::new(task).unwrap();
        let mut b = Env::new(task).unwrap();
        let acts = random_actions(40, a.spec().action_dim, 9);
        a.reset(4);
        b.reset(4);
        for act in &acts {
            let (sa, sb) = (a.step(act).unwrap(), b.step(act).unwrap());
            assert_eq!(sa, sb, "{task}");
        }
    }
}

#[test]
fn a_saved_state_replays_the_episode_exactly() {
    for task in dexforge_envs::task_names() {
        let mut env = Env::new(task).unwrap();
        env.reset(11);
        let acts = random_actions(30, env.spec().action_dim, 3);
        for act in &acts[..10] {
            env.step(act).unwrap();
        }
        let saved = env.get_state();
        let first: Vec<_> = acts[10..]
            .iter()
            .map(|a| env.step(a).unwrap().obs)
            .collect();
        // A fresh environment, reset with another seed, restored from the saved state.
        let mut other = Env::new(task).unwrap();
        other.reset(999);
        other.set_state(&saved).unwrap();
        let second: Vec<_> = acts[10..]
            .iter()
            .map(|a| other.step(a).unwrap().obs)
            .collect();
        assert_eq!(first, second, "{task}");
        // The state survives a JSON round trip (what replay files hold).
        let json = serde_json::to_string(&saved).unwrap();
        assert_eq!(
            serde_json::from_str::<dexforge_envs::EnvState>(&json).unwrap(),
            saved
        );
    }
}

/// What `run` gives with a batch on 1, 2 and 3 threads, checked to be the same each time.
fn same_on_thread_counts<T: PartialEq + std::fmt::Debug>(run: impl Fn(usize) -> T) -> T {
    let one = run(1);
    for threads in [2, 3] {
        assert_eq!(run(threads), one, "{threads} threads against 1");
    }
    one
}

#[test]
fn a_batch_matches_single_environments_on_any_thread_count() {
    let n = 5;
    let task = "relocate";
    let spec = dexforge_envs::spec(task).unwrap();
    let acts = random_actions(25, spec.action_dim * n, 21);
    let results = same_on_thread_counts(|threads| {
        let mut batch = Batch::new(task, n, Some(threads)).unwrap();
        let obs0 = batch.reset(77);
        let mut steps = vec![obs0];
        for a in &acts {
            steps.push(batch.step(a).unwrap().obs);
        }
        steps
    });
    for i in 0..n {
        let mut env = Env::new(task).unwrap();
        env.reset(Batch::env_seed(77, i));
        let d = spec.obs_dim;
        assert_eq!(env.observation(), &results[0][i * d..(i + 1) * d]);
        for (k, a) in acts.iter().enumerate() {
            let s = env
                .step(&a[i * spec.action_dim..(i + 1) * spec.action_dim])
                .unwrap();
            assert_eq!(
                s.obs,
                results[k + 1][i * d..(i + 1) * d],
                "env {i} step {k}"
            );
        }
    }
}

#[test]
fn masked_steps_match_on_any_thread_count() {
    // As in an evaluation: environments drop out of the mask one by one, so the ones still
    // stepped are spread unevenly over the threads.
    let n = 7;
    let task = "relocate";
    let spec = dexforge_envs::spec(task).unwrap();
    let acts = random_actions(14, spec.action_dim * n, 5);
    same_on_thread_counts(|threads| {
        let mut batch = Batch::new(task, n, Some(threads)).unwrap();
        batch.reset(9);
        acts.iter()
            .enumerate()
            .map(|(k, a)| {
                let active: Vec<bool> = (0..n).map(|i| i % 3 == 0 || k < 2 * i).collect();
                let s = batch.step_masked(a, Some(&active)).unwrap();
                (s.obs, s.reward, s.info)
            })
            .collect::<Vec<_>>()
    });
}

#[test]
fn a_diverging_simulation_ends_the_episode_without_nan() {
    let mut env = Env::new("relocate").unwrap();
    env.reset(0);
    let mut s = env.get_state();
    // The fastest state set_state takes (beyond it is refused): every joint flung at 1e9.
    for v in s.qvel.iter_mut() {
        *v = 1e9;
    }
    env.set_state(&s).unwrap();
    let step = env.step(&vec![0.0; 30]).unwrap();
    assert!(step.info.terminated, "{:?}", step.info);
    let why = step.info.divergence.clone().unwrap();
    assert!(
        why.contains("unstable") || why.contains("non-finite"),
        "{why}"
    );
    assert!(step.obs.iter().all(|x| x.is_finite()));
    assert!(!step.info.goal_achieved);
}

#[test]
fn bad_input_gives_clear_errors() {
    let e = Env::new("fly").err().unwrap().to_string();
    assert!(
        e.contains("unknown task 'fly'") && e.contains("door"),
        "{e}"
    );
    let mut env = Env::new("hammer").unwrap();
    let e = env.step(&[0.0; 3]).unwrap_err();
    assert!(
        matches!(
            e,
            EnvError::ActionLen {
                task: "hammer",
                at: ActionAt::One,
                got: 3,
                expected: 26
            }
        ),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(e.contains("3 values") && e.contains("26 actuators"), "{e}");
    let mut a = vec![0.0; 26];
    a[4] = f64::NAN;
    let e = env.step(&a).unwrap_err();
    assert!(
        matches!(e, EnvError::ActionNotFinite { index: 4, value, .. } if value.is_nan()),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(e.contains("value 4 is NaN"), "{e}");
    let mut s = env.get_state();
    s.scene.clear();
    let e = env.set_state(&s).unwrap_err().to_string();
    assert!(e.contains("missing key 'board_pos'"), "{e}");
    let e = env
        .render("nope", 64, 64, RenderOptions::default())
        .unwrap_err();
    assert!(
        matches!(e, EnvError::UnknownCamera { .. }) && e.to_string().contains("view_1"),
        "{e}"
    );
    let mut batch = Batch::new("door", 2, None).unwrap();
    let e = batch.step(&[0.0; 28]).unwrap_err().to_string();
    assert!(e.contains("2 environments"), "{e}");
    // An index past the batch is an error, not a panic.
    for e in [
        batch.reset_env(2, 0).unwrap_err(),
        batch.observation(5).unwrap_err(),
    ] {
        assert!(
            matches!(
                e,
                EnvError::NoSuchEnv {
                    index: 2 | 5,
                    len: 2
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("out of range (batch of 2)"), "{e}");
    }
    assert_eq!(batch.observation(1).unwrap().len(), 39);
}

#[test]
fn episode_success_needs_more_than_the_rule_s_goal_steps() {
    // The door held open from the start: the goal holds every step; success needs > 25.
    let mut env = Env::new("door").unwrap();
    env.reset(0);
    let mut s = env.get_state();
    let nq = s.qpos.len();
    s.qpos[nq - 2] = 1.5;
    env.set_state(&s).unwrap();
    let idle = vec![0.0; 28];
    for k in 1..=env.spec().horizon {
        let step = env.step(&idle).unwrap();
        assert!(step.info.goal_achieved, "step {k}");
        assert_eq!(step.info.success, k > 25, "step {k}");
        assert_eq!(step.info.truncated, k == 200, "step {k}");
        assert_eq!(step.info.conditions[0].name, "door_open");
    }
    // And closed, it never holds.
    env.reset(0);
    let step = env.step(&idle).unwrap();
    assert!(!step.info.goal_achieved && !step.info.success);
    assert_eq!(env.proprio().len(), 30);
}

#[test]
fn rendering_shows_the_scene_from_each_camera() {
    let mut env = Env::new("door").unwrap();
    env.reset(0);
    let top = env.render("top", 96, 64, RenderOptions::default()).unwrap();
    assert_eq!(
        (top.width, top.height, top.rgb.len()),
        (96, 64, 96 * 64 * 3)
    );
    let spread = top.rgb.iter().max().unwrap() - top.rgb.iter().min().unwrap();
    assert!(spread > 100, "an image with content, not a flat colour");
    let side = env
        .render("view_1", 96, 64, RenderOptions::default())
        .unwrap();
    assert_ne!(top.rgb, side.rgb);
    let depth = env
        .render(
            "fixed",
            64,
            64,
            RenderOptions {
                quality: Quality::Reference,
                depth: true,
            },
        )
        .unwrap()
        .depth
        .unwrap();
    assert!(depth.iter().all(|d| d.is_finite() && *d > 0.0));
    // The door seen from 'fixed' is nearer than the far floor.
    let (lo, hi) = depth
        .iter()
        .fold((f32::MAX, 0f32), |(a, b), d| (a.min(*d), b.max(*d)));
    assert!(lo < 1.5 && hi > lo, "{lo} {hi}");
}

#[test]
fn a_replay_that_fails_leaves_the_env_s_noise_level_as_it_was() {
    let mut env = Env::new("pen").unwrap();
    env.reset(0);
    env.set_action_noise(0.1).unwrap();
    let mut init_state = env.get_state();
    init_state.qpos.pop(); // one value short: set_state refuses it
    let demo = dexforge_envs::replay::Demo {
        init_state,
        actions: vec![vec![0.0; 24]; 3],
    };
    let e = dexforge_envs::replay::replay(&mut env, &demo).unwrap_err();
    assert!(
        matches!(
            e,
            EnvError::BadState {
                problem: StateProblem::Sizes { .. },
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(env.action_noise(), 0.1);
}

#[test]
fn batch_state_moves_between_environments_and_replays_exactly() {
    let mut batch = Batch::new("relocate", 3, Some(2)).unwrap();
    batch.reset(4);
    let mut rng = dexforge_envs::rng::Rng::new(2);
    let acts: Vec<f64> = (0..3 * 30).map(|_| rng.uniform(-1.0, 1.0)).collect();
    batch.step(&acts).unwrap();
    // Environment 2's state, restored into environment 0, continues exactly as 2 does.
    let state = batch.get_state(2).unwrap();
    batch.set_state(0, &state).unwrap();
    let same: Vec<f64> = [&acts[60..], &acts[30..60], &acts[60..]].concat();
    let out = batch.step(&same).unwrap();
    assert_eq!(out.obs[..39], out.obs[78..]);
    // And into a single environment.
    let mut env = Env::new("relocate").unwrap();
    env.set_state(&state).unwrap();
    assert_eq!(env.step(&acts[60..]).unwrap().obs, out.obs[78..]);
    let mut bad = state.clone();
    bad.qpos.pop();
    let e = batch.set_state(1, &bad).unwrap_err().to_string();
    assert!(e.contains("env 1") && e.contains("qpos/qvel"), "{e}");
    assert!(batch.get_state(3).is_err());
}

#[test]
fn one_action_rule_everywhere_names_env_and_index() {
    let mut env = Env::new("door").unwrap();
    let mut a = vec![0.0; 28];
    a[3] = f64::INFINITY;
    let e = env.step(&a).unwrap_err().to_string();
    assert!(e.contains("action value 3 is inf"), "{e}");
    let mut batch = Batch::new("door", 2, Some(1)).unwrap();
    let mut acts = vec![0.0; 56];
    acts[28 + 5] = f64::NEG_INFINITY;
    let e = batch.step(&acts).unwrap_err();
    assert!(
        matches!(
            e,
            EnvError::ActionNotFinite {
                at: ActionAt::Env(1),
                index: 5,
                ..
            }
        ),
        "{e:?}"
    );
    let e = e.to_string();
    assert!(e.contains("env 1: action value 5 is -inf"), "{e}");
    let e = batch.step(&acts[..30]).unwrap_err().to_string();
    assert!(
        e.contains("door: 30 action values for 2 environments of 28 actuators"),
        "{e}"
    );
    let demo = dexforge_envs::replay::Demo {
        init_state: env.get_state(),
        actions: vec![vec![0.0; 28], a],
    };
    let e = dexforge_envs::replay::replay(&mut env, &demo)
        .unwrap_err()
        .to_string();
    assert!(e.contains("action 1 value 3 is inf"), "{e}");
}

#[test]
fn sizes_past_the_gl_limits_or_the_memory_are_refused_up_front() {
    let mut env = Env::new("door").unwrap();
    env.reset(0);
    // MuJoCo would end the process ("Offscreen framebuffer is not complete").
    let limits = dexforge_envs::render::gl_limits().unwrap();
    // The same context names its device (the GPU check's EGL row).
    let device = dexforge_envs::render::gl_device().unwrap();
    assert!(
        !device.vendor.is_empty() && !device.renderer.is_empty(),
        "{device:?}"
    );
    let side = limits.renderbuffer as usize + 1;
    let e = env
        .render("top", side, 8, RenderOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(&format!("render size {side}x8")) && e.contains("limit"),
        "{e}"
    );
    // The renderer still works after the refusal.
    let img = env.render("top", 16, 16, RenderOptions::default()).unwrap();
    assert_eq!(img.rgb.len(), 16 * 16 * 3);
    let e = Batch::new("door", 1 << 40, Some(1))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("GB of memory") && e.contains("'door'"), "{e}");
}

#[test]
fn restored_states_must_be_a_scene_the_task_can_hold() {
    let mut env = Env::new("iron").unwrap();
    env.reset(0);
    let good = env.get_state();
    let refused = |edit: &dyn Fn(&mut dexforge_envs::EnvState)| {
        let mut s = good.clone();
        edit(&mut s);
        env_err(&mut Env::new("iron").unwrap(), &s)
    };
    fn env_err(env: &mut Env, s: &dexforge_envs::EnvState) -> String {
        env.set_state(s).unwrap_err().to_string()
    }
    let e = refused(&|s| s.qpos[0] = 1e200);
    assert!(e.contains("beyond"), "{e}");
    let e = refused(&|s| s.qvel[1] = -1e300);
    assert!(e.contains("beyond"), "{e}");
    let e = refused(&|s| s.task_memory = vec![1.0; 1_000_000]);
    assert!(e.contains("task_memory has 1000000 values"), "{e}");
    let e = refused(&|s| s.task_memory = vec![f64::NAN; 1]);
    assert!(e.contains("task_memory"), "{e}");
    let e = refused(&|s| s.noise_state = Some([0; 4]));
    assert!(e.contains("noise_state is all zero"), "{e}");
    let mut env = Env::new("door").unwrap();
    env.reset(0);
    let mut s = env.get_state();
    s.scene.get_mut("door_body_pos").unwrap()[0] = 1e300;
    let e = env_err(&mut env, &s);
    assert!(e.contains("beyond"), "{e}");
    // The state as saved restores.
    Env::new("iron").unwrap().set_state(&good).unwrap();
}

#[test]
fn gymnasium_seeding_is_offered_by_the_dapg_tasks_alone() {
    // A batch seeded so gives each environment what a single one gives for its seed.
    let mut batch = Batch::new("relocate", 3, Some(1)).unwrap();
    batch.set_seeding(Seeding::Gymnasium).unwrap();
    batch.reset(10);
    let mut env = Env::new("relocate").unwrap();
    env.set_seeding(Seeding::Gymnasium).unwrap();
    for i in 0..3 {
        env.reset(Batch::env_seed(10, i));
        assert_eq!(batch.get_state(i).unwrap(), env.get_state(), "env {i}");
    }
    // Back to dexforge's stream: the same seed gives dexforge's start again.
    let dexforge = Env::new("relocate").unwrap().get_state();
    env.set_seeding(Seeding::Dexforge).unwrap();
    env.reset(0);
    assert_eq!(env.get_state(), dexforge);
    // Tasks without a gymnasium-robotics reference refuse it, naming those that offer it.
    for task in ["pan", "orca-bottle"] {
        let mut env = Env::new(task).unwrap();
        let err = env.set_seeding(Seeding::Gymnasium).unwrap_err();
        assert!(
            matches!(err, EnvError::NoGymnasiumSeeding { task: t, .. } if t == task),
            "{task}: {err}"
        );
        assert!(
            err.to_string().contains("door, hammer, pen, relocate"),
            "{err}"
        );
        assert_eq!(env.seeding(), Seeding::Dexforge);
    }
}
