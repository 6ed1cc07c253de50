//! The MPC demonstrator ([`dexforge_demos::mpc`]) on task files: it solves the README's
//! cup-on-saucer tutorial task (`dexforge task new cup-saucer`) on a fixed seed, its stored
//! episode replays to the same success, and the same seed gives the same episodes on one
//! thread or two. A `[cost]` table with a misspelt key is refused with its file, line and
//! column.

use std::path::{Path, PathBuf};

use dexforge_demos::generate::{Options, generate};
use dexforge_demos::mpc::{self, MpcConfig};
use dexforge_demos::stored::{read_episode, read_episodes, replay_episode};
use dexforge_envs::taskfile::template::starting_file;
use dexforge_envs::{Env, EnvError};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dexforge-mpc-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The tutorial's task file, as `dexforge task new NAME` writes it (named apart for each test,
/// so that the tests' processes and threads do not share a registered task).
fn cup_saucer(dir: &Path, name: &str) -> String {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, starting_file(name)).unwrap();
    path.display().to_string()
}

/// Plans `n` episodes of `task` from `seed` on `threads` threads into a new store.
fn plan(task: &str, out: &Path, seed: u64, n: usize, threads: usize) {
    let config = MpcConfig::default();
    let make = move |env: &Env| mpc::make(env, &config);
    let mut opts = Options::new(n);
    opts.seed = seed;
    opts.threads = threads;
    opts.max_attempts = n;
    opts.source = mpc::SOURCE.into();
    let t = generate(task, &make, out, &opts, &mut |_| {}).unwrap();
    assert_eq!((t.attempts, t.successes), (n, n));
}

/// Seed 3 of the tutorial task: the planner pushes the cup onto the saucer in 79 steps (of
/// 400) with the default settings.
const CUP_SEED: u64 = 3;

#[test]
fn the_planner_puts_the_cup_on_the_saucer_and_the_episode_replays_to_success() {
    let dir = tmp("cup");
    let task = cup_saucer(&dir, "cup-saucer-mpc");
    let out = dir.join("cup.zarr");
    plan(&task, &out, CUP_SEED, 1, 1);
    let name = Env::new(&task).unwrap().spec().name;
    let ep = read_episode(&out, name, 0).unwrap();
    assert_eq!(ep.meta.source, "mpc");
    assert_eq!(ep.meta.seed, Some(CUP_SEED));
    assert!(ep.meta.success && ep.meta.goal_steps >= 10, "{:?}", ep.meta);
    let mut env = Env::new(&task).unwrap();
    let r = replay_episode(&mut env, &ep).unwrap();
    assert!(r.success, "the replay does not succeed: {r:?}");
    assert_eq!(
        (r.steps, r.goal_achieved_steps),
        (ep.meta.steps, ep.meta.goal_steps)
    );
}

#[test]
fn the_same_seed_plans_the_same_episodes_on_one_thread_or_two() {
    let dir = tmp("threads");
    let task = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../examples/tasks/push_block.toml"
    );
    let (one, two) = (dir.join("one.zarr"), dir.join("two.zarr"));
    plan(task, &one, 0, 2, 1);
    plan(task, &two, 0, 2, 2);
    let (a, b) = (
        read_episodes(&one, "push-block").unwrap(),
        read_episodes(&two, "push-block").unwrap(),
    );
    assert_eq!(a.len(), 2);
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.meta, y.meta);
        assert_eq!(x.actions, y.actions);
    }
}

#[test]
fn a_misspelt_cost_key_names_its_file_line_and_column() {
    let dir = tmp("bad-cost");
    let path = dir.join("bad_cost.toml");
    let text = format!(
        "{}\n[cost]\nchange = 0.1\nwieght = 2.0\n",
        starting_file("bad-cost")
    );
    std::fs::write(&path, &text).unwrap();
    let line = text.lines().position(|l| l.starts_with("wieght")).unwrap() + 1;
    let err = Env::new(&path.display().to_string())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains(&format!("bad_cost.toml:{line}:1: unknown field `wieght`")),
        "{err}"
    );
    // A term naming a condition the file does not have: its place, and the conditions.
    let text = format!(
        "{}\n[cost]\nterms = [{{ condition = \"cup_over_sacuer\" }}]\n",
        starting_file("bad-cost")
    );
    std::fs::write(&path, &text).unwrap();
    let line = text.lines().count();
    let err = Env::new(&path.display().to_string())
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains(&format!(
            "bad_cost.toml:{line}:24: cost.terms.condition: no condition 'cup_over_sacuer'; the conditions: cup_over_saucer, cup_on_saucer, cup_upright"
        )),
        "{err}"
    );
}

#[test]
fn a_task_without_a_planning_cost_is_refused() {
    let env = Env::new("door").unwrap();
    let err = mpc::make(&env, &MpcConfig::default())
        .err()
        .unwrap()
        .to_string();
    assert!(err.contains("task 'door' has no planning cost"), "{err}");
}

#[test]
fn settings_of_zero_samples_or_steps_are_refused() {
    let dir = tmp("zero-settings");
    let env = Env::new(&cup_saucer(&dir, "cup-saucer-zero")).unwrap();
    let mut config = MpcConfig::default();
    config.replan_every = 0;
    let err = mpc::make(&env, &config).err().unwrap();
    assert!(
        matches!(err, EnvError::BadSetting { must: "at least 1", ref got, .. } if got.contains("replan_every: 0")),
        "{err}"
    );
}
