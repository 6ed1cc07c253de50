//! The demonstration generator, the stored episodes and their replay, on a small task
//! registered here: a slider servoed to a target drawn at reset, with an expert that
//! commands the target. Targets beyond the servo's range cannot be reached, so some
//! attempts fail, as the physics decides.

use std::path::{Path, PathBuf};
use std::sync::Once;

use dexforge_datasets::{Column, Dataset};
use dexforge_demos::frames::episode_meta;
use dexforge_demos::generate::{Options, attempt_seed, generate};
use dexforge_demos::stored::{read_episode, replay_episode};
use dexforge_demos::{Expert, run_episode};
use dexforge_envs::registry::{self, TaskEntry};
use dexforge_envs::rng::Rng;
use dexforge_envs::task::{Data, StateKey, Target, TaskLogic, id};
use dexforge_envs::{Condition, Env, EnvError, Family, SuccessRule, TaskSpec};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use dexforge_mjcf::{Actuator, Body, Camera, Geom, Joint, Light, Mjcf, Site};

const TASK: &str = "slide-to-target";
/// The servo reaches +/- this (m); targets are drawn within +/- 1.5 times it.
const REACH: f64 = 0.2;

const SPEC: TaskSpec = TaskSpec {
    name: TASK,
    summary: "servo the slider onto the target",
    family: Family::User,
    action_dim: 1,
    obs_dim: 2,
    proprio_dim: 1,
    horizon: 40,
    success: SuccessRule::AtLeast(3),
    frame_skip: 5,
    cameras: &["top"],
    action_noise: 0.05,
    reference: None,
};

const KEYS: &[StateKey] = &[StateKey {
    key: "target_pos",
    target: Target::SitePos("target"),
}];

fn scene() -> Result<Mjcf, EnvError> {
    let mut m = Mjcf::new(TASK);
    let w = &mut m.worldbody();
    w.add(Light::new([0.0, 0.0, 2.0], [0.0, 0.0, -1.0]));
    w.add(Camera::new("top").pos([0.0, 0.0, 1.0]));
    w.add(Geom::plane([0.5, 0.5, 0.05]).rgba([0.8, 0.8, 0.75, 1.0]));
    w.add(Site::new("target").pos([0.0, 0.0, 0.001]).size(&[0.02]));
    w.add(
        Body::new("slider")
            .pos([0.0, 0.0, 0.03])
            .attr("gravcomp", 1.0)?
            .add(Joint::slide("slide_x").axis([1.0, 0.0, 0.0]).damping(30.0))
            .add(Geom::sphere(0.03).mass(0.5).rgba([0.2, 0.3, 0.9, 1.0])),
    );
    m.actuator()
        .add(Actuator::position("A_slide_x", "slide_x", 400.0).ctrlrange([-REACH, REACH]));
    Ok(m)
}

struct Slide {
    slider: usize,
    target: usize,
}

impl TaskLogic for Slide {
    fn state_keys(&self) -> &'static [StateKey] {
        KEYS
    }
    fn randomise(&self, rng: &mut Rng) -> Vec<Vec<f64>> {
        vec![vec![rng.uniform(-1.5 * REACH, 1.5 * REACH), 0.0, 0.001]]
    }
    fn observe(&self, d: &Data, out: &mut [f64]) {
        out.copy_from_slice(&[d.xpos()[self.slider][0], d.site_xpos()[self.target][0]]);
    }
    fn conditions(&self, d: &Data, _memory: &mut Vec<f64>) -> Vec<Condition> {
        let gap = (d.xpos()[self.slider][0] - d.site_xpos()[self.target][0]).abs();
        vec![Condition::new("on_target", gap, |g| g < 0.01)]
    }
}

fn bind(model: &MjModel) -> Result<Slide, EnvError> {
    Ok(Slide {
        slider: id(model, MjtObjBase::mjOBJ_BODY, "slider")?,
        target: id(model, MjtObjBase::mjOBJ_SITE, "target")?,
    })
}

/// Commands the target's position (clipped by the action rule when out of reach).
struct ToTarget;

impl Expert for ToTarget {
    fn reset(&mut self, _env: &Env) -> Result<(), EnvError> {
        Ok(())
    }
    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        Ok(vec![env.observation()[1] / REACH])
    }
}

fn make(_env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    Ok(Box::new(ToTarget))
}

fn setup() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        registry::register(TaskEntry::new(SPEC, scene, bind)).unwrap();
    });
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexforge-demos-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn options(n: usize, threads: usize) -> Options {
    Options {
        seed: 100,
        cameras: vec!["top".into()],
        size: 12,
        threads,
        ..Options::new(n)
    }
}

/// Every array and the attributes of a dataset.
fn contents(path: &Path) -> (Vec<(String, Column)>, serde_json::Value) {
    let d = Dataset::open_existing(path).unwrap();
    let arrays = d
        .arrays()
        .into_iter()
        .map(|(k, _, _)| {
            let c = d.read(&k).unwrap();
            (k, c)
        })
        .collect();
    (arrays, d.attrs().unwrap())
}

#[test]
fn the_same_seed_gives_the_same_dataset_whatever_the_threads_and_stored_episodes_replay() {
    setup();
    // What the generator must find: the first 4 successes in attempt order.
    let mut env = Env::new(TASK).unwrap();
    let outcomes: Vec<bool> = (0..40)
        .map(|k| {
            run_episode(&mut env, &mut ToTarget, attempt_seed(100, k))
                .unwrap()
                .success
        })
        .collect();
    let needed = outcomes
        .iter()
        .enumerate()
        .filter(|(_, s)| **s)
        .nth(3)
        .map(|(k, _)| k + 1)
        .expect("4 successes in 40 attempts");
    assert!(
        outcomes[..needed].contains(&false),
        "the seeds must include a failure for this test to mean something"
    );

    let (one, three) = (tmp("one.zarr"), tmp("three.zarr"));
    let mut seen = Vec::new();
    let t1 = generate(TASK, &make, &one, &options(4, 1), &mut |t| seen.push(*t)).unwrap();
    let t3 = generate(TASK, &make, &three, &options(4, 3), &mut |_| {}).unwrap();
    assert_eq!(t1, t3);
    assert_eq!((t1.attempts, t1.successes, t1.stored), (needed, 4, 4));
    assert_eq!(seen.len(), needed, "progress after every attempt");
    assert_eq!(contents(&one), contents(&three));

    let d = Dataset::open_existing(&one).unwrap();
    assert_eq!(d.episodes(), 4);
    let meta = episode_meta(&d, &one).unwrap();
    let success_seeds: Vec<u64> = (0..needed)
        .filter(|&k| outcomes[k])
        .map(|k| attempt_seed(100, k))
        .collect();
    assert_eq!(
        meta.iter()
            .map(|m| m.as_ref().unwrap().seed.unwrap())
            .collect::<Vec<_>>(),
        success_seeds
    );
    // Per step: the success flag rises on the last step of each stored episode.
    let Column::F64 { data: flags, .. } = d.read("success").unwrap() else {
        panic!("success is f64")
    };
    for (k, end) in d.episode_ends().iter().enumerate() {
        assert_eq!(flags[*end as usize - 1], 1.0, "episode {k}");
    }
    // The actions are the ones applied: with the task's noise, not the expert's clean ones.
    let Column::F64 { data: actions, .. } = d.read("action").unwrap() else {
        panic!("action is f64")
    };
    let first = read_episode(&one, TASK, 0).unwrap();
    let clean = first.meta.init_state.scene["target_pos"][0] / REACH;
    assert!((actions[0] - clean).abs() > 1e-6 && (actions[0] - clean).abs() < 0.3);

    // Every stored episode replays to its stored outcome (noise off, from its initial state).
    for k in 0..d.episodes() {
        let ep = read_episode(&one, TASK, k).unwrap();
        let r = replay_episode(&mut env, &ep).unwrap();
        assert_eq!(
            (r.success, r.goal_achieved_steps, r.steps),
            (ep.meta.success, ep.meta.goal_steps, ep.meta.steps),
            "episode {k}"
        );
        assert!(r.success);
    }

    // Appending more: the next run (another seed) adds its episodes after the first ones.
    let more = Options {
        seed: 500,
        ..options(2, 2)
    };
    generate(TASK, &make, &one, &more, &mut |_| {}).unwrap();
    let d = Dataset::open_existing(&one).unwrap();
    assert_eq!(d.episodes(), 6);
    let seeds: Vec<u64> = episode_meta(&d, &one).unwrap()[4..]
        .iter()
        .map(|m| m.as_ref().unwrap().seed.unwrap())
        .collect();
    assert!(seeds.iter().all(|s| *s >= 500), "{seeds:?}");
    assert!(
        read_episode(&one, TASK, 6)
            .unwrap_err()
            .to_string()
            .contains("no episode 6")
    );
    assert!(
        read_episode(&one, "door", 0)
            .unwrap_err()
            .to_string()
            .contains("not 'door'")
    );
}

#[test]
fn failed_attempts_are_kept_flagged_only_when_asked_and_other_features_are_refused() {
    setup();
    let out = tmp("failed.zarr");
    let opts = Options {
        keep_failed: true,
        ..options(3, 2)
    };
    let t = generate(TASK, &make, &out, &opts, &mut |_| {}).unwrap();
    assert_eq!(t.stored, t.attempts);
    let d = Dataset::open_existing(&out).unwrap();
    let meta: Vec<_> = episode_meta(&d, &out)
        .unwrap()
        .into_iter()
        .map(Option::unwrap)
        .collect();
    assert_eq!(meta.iter().filter(|m| m.success).count(), 3);
    assert_eq!(meta.iter().filter(|m| !m.success).count(), t.attempts - 3);
    assert!(
        meta.last().unwrap().success,
        "generation stops at the n-th success"
    );
    // A failed attempt runs to the horizon, and replays to the same failure.
    let mut env = Env::new(TASK).unwrap();
    let k = meta
        .iter()
        .position(|m| !m.success)
        .expect("a failed attempt");
    assert_eq!(meta[k].steps, SPEC.horizon);
    let r = replay_episode(&mut env, &read_episode(&out, TASK, k).unwrap()).unwrap();
    assert_eq!(
        (r.success, r.goal_achieved_steps),
        (false, meta[k].goal_steps)
    );

    // Other cameras or image sizes do not go into this dataset: refused before any attempt.
    let bigger = Options {
        size: 16,
        ..options(1, 1)
    };
    let e = generate(TASK, &make, &out, &bigger, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("img_top [16, 16, 3]") && e.contains("another folder"),
        "{e}"
    );
    let e = generate(
        TASK,
        &make,
        &tmp("cam.zarr"),
        &Options {
            cameras: vec!["side".into()],
            ..options(1, 1)
        },
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("has no camera 'side'"), "{e}");
    // An expert that never succeeds: generation gives up after max_attempts, saying so.
    let never = |_: &Env| -> Result<Box<dyn Expert>, EnvError> {
        struct Still;
        impl Expert for Still {
            fn reset(&mut self, _env: &Env) -> Result<(), EnvError> {
                Ok(())
            }
            fn act(&mut self, _env: &Env) -> Result<Vec<f64>, EnvError> {
                Ok(vec![1.0])
            }
        }
        Ok(Box::new(Still))
    };
    let few = Options {
        max_attempts: 3,
        cameras: vec![],
        ..options(2, 2)
    };
    let e = generate(TASK, &never, &tmp("never.zarr"), &few, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("0 successes in 3 attempts"), "{e}");
}

#[test]
fn an_entry_left_by_a_run_killed_before_its_commit_is_ignored_and_overwritten() {
    setup();
    let out = tmp("killed.zarr");
    let opts = Options {
        cameras: vec![],
        ..options(1, 1)
    };
    generate(TASK, &make, &out, &opts, &mut |_| {}).unwrap();
    // What a run killed between writing its entry and committing its episode leaves.
    let d = Dataset::open_existing(&out).unwrap();
    let mut attrs = d.attrs().unwrap();
    let mut stale = attrs["episodes"][0].clone();
    stale["seed"] = 999_999.into();
    attrs["episodes"].as_array_mut().unwrap().push(stale);
    d.set_attrs(&attrs).unwrap();
    assert_eq!(episode_meta(&d, &out).unwrap().len(), 1);
    let next = Options { seed: 300, ..opts };
    generate(TASK, &make, &out, &next, &mut |_| {}).unwrap();
    let d = Dataset::open_existing(&out).unwrap();
    let seeds: Vec<u64> = episode_meta(&d, &out)
        .unwrap()
        .into_iter()
        .map(|m| m.unwrap().seed.unwrap())
        .collect();
    assert_eq!(seeds.len(), 2);
    assert!(seeds[0] < 300 && seeds[1] >= 300, "{seeds:?}");
    assert_eq!(d.attrs().unwrap()["episodes"].as_array().unwrap().len(), 2);
}

#[test]
fn a_default_dataset_stores_float32_reals_and_bool_flags_and_its_episodes_replay_bit_for_bit() {
    use dexforge_envs::replay::{Demo, replay_observed};
    setup();
    let out = tmp("float32.zarr");
    let opts = options(3, 1);
    generate(TASK, &make, &out, &opts, &mut |_| {}).unwrap();
    let d = Dataset::open_existing(&out).unwrap();
    let dtypes: Vec<(String, String)> = d.arrays().into_iter().map(|(k, _, t)| (k, t)).collect();
    let want = [
        ("action", "<f4"),
        ("goal_achieved", "|b1"),
        ("img_top", "|u1"),
        ("proprio", "<f4"),
        ("reward", "<f4"),
        ("state", "<f8"),
        ("success", "|b1"),
    ];
    let want: Vec<(String, String)> = want
        .iter()
        .map(|(k, t)| (k.to_string(), t.to_string()))
        .collect();
    assert_eq!(dtypes, want);
    let Column::F64 { tail, data: states } = d.read("state").unwrap() else {
        panic!("state holds reals")
    };
    let width = tail[0];
    let mut env = Env::new(TASK).unwrap();
    for k in 0..d.episodes() {
        let ep = read_episode(&out, TASK, k).unwrap();
        let start = if k == 0 {
            0
        } else {
            d.episode_ends()[k - 1] as usize
        };
        // The states the replay passes through, before each action and after the last.
        let mut seen = Vec::new();
        let demo = Demo {
            init_state: ep.meta.init_state.clone(),
            actions: ep.actions.clone(),
        };
        let r = replay_observed(&mut env, &demo, &mut |e| {
            seen.push([e.data().qpos(), e.data().qvel()].concat());
            Ok(())
        })
        .unwrap();
        assert_eq!(
            (r.success, r.goal_achieved_steps),
            (ep.meta.success, ep.meta.goal_steps)
        );
        for (t, s) in seen[..ep.meta.steps].iter().enumerate() {
            let stored = &states[(start + t) * width..(start + t + 1) * width];
            assert_eq!(
                s.as_slice(),
                stored,
                "episode {k}, step {t}: the replay left the recording"
            );
        }
        // The recording itself, rerun with the task's noise: it ends where the replay ends.
        let seed = ep.meta.seed.unwrap();
        let mut original = Env::new(TASK).unwrap();
        original.set_f32_actions(true);
        let run = run_episode(&mut original, &mut ToTarget, seed).unwrap();
        assert_eq!(
            run.actions, ep.actions,
            "episode {k}: the stored actions are the executed ones"
        );
        let end = [original.data().qpos(), original.data().qvel()].concat();
        assert_eq!(seen.last().unwrap(), &end, "episode {k}: the final state");
        // Without the rounding, the float32 actions would not be the ones executed.
        let mut unrounded = Env::new(TASK).unwrap();
        let run = run_episode(&mut unrounded, &mut ToTarget, seed).unwrap();
        let rounded: Vec<Vec<f64>> = run
            .actions
            .iter()
            .map(|a| a.iter().map(|&x| x as f32 as f64).collect())
            .collect();
        assert_ne!(
            rounded, run.actions,
            "episode {k}: float32 rounds these actions"
        );
    }
    std::fs::remove_dir_all(&out).unwrap();
}
