//! The twin's scripted experts solve their tasks through the action interface.

use dexforge_demos::{Expert, expert_for, run_episode, success_stats};
use dexforge_envs::Env;
use dexforge_envs::twin::ControlConfig;

/// The expert of task `name` on `env`.
fn expert(name: &str, env: &Env) -> Box<dyn Expert> {
    expert_for(name, env).unwrap().unwrap()
}

/// Asserts that `expert` solves `env` from every seed of `seeds`, and that the first seed
/// replays to the same episode.
fn solves(env: &mut Env, expert: &mut dyn Expert, seeds: &[u64]) {
    for (i, seed) in seeds.iter().enumerate() {
        let ep = run_episode(env, expert, *seed).unwrap();
        assert!(
            ep.success,
            "{} seed {seed}: {} steps, goal on {}",
            env.spec().name,
            ep.steps,
            ep.goal_steps
        );
        if i == 0 {
            let again = run_episode(env, expert, *seed).unwrap();
            assert_eq!(again.actions, ep.actions, "seed {seed}");
        }
    }
}

#[test]
fn the_sponge_expert_solves_orca_sponge_on_a_few_seeds() {
    let mut env = dexforge_envs::twin::sponge_env(ControlConfig::default(), false).unwrap();
    let mut expert = expert("orca-sponge", &env);
    // Not every seed: the expert's rate is in BENCHMARKS.md (seeds 10, 15 and 16 are among its
    // failures), and it rarely solves the unseen variant's round sponge. On seed 1 its first
    // grasp leaves the sponge on the table and it grasps again.
    for seed in [1, 2, 3] {
        let ep = run_episode(&mut env, &mut *expert, seed).unwrap();
        assert!(
            ep.success,
            "seed {seed}: {} steps, goal on {}",
            ep.steps, ep.goal_steps
        );
        // The same seed replays to the same episode.
        let again = run_episode(&mut env, &mut *expert, seed).unwrap();
        assert_eq!(again.actions, ep.actions, "seed {seed}");
    }
}

#[test]
fn the_bottle_expert_opens_the_cap_on_a_few_seeds() {
    let mut env = dexforge_envs::twin::bottle_env(ControlConfig::default()).unwrap();
    let mut expert = expert("orca-bottle", &env);
    solves(&mut env, &mut *expert, &[0, 1, 2]);
}

#[test]
fn the_pan_expert_places_the_pan_on_the_stove_on_a_few_seeds() {
    let mut env = dexforge_envs::twin::pan_env(ControlConfig::default(), false).unwrap();
    let mut expert = expert("orca-pan", &env);
    // Not every seed: its rate is in BENCHMARKS.md (seeds 0 and 5 are among its failures).
    solves(&mut env, &mut *expert, &[1, 2, 3]);
}

/// Success rate of a twin task's expert over seeds 0..N: the task from the environment
/// variable `TASK` (default `orca-sponge`; also `orca-bottle`, `orca-pan`, the variants), N
/// from `SEEDS` (default 100): `TASK=orca-pan cargo test --release -p dexforge-demos --test
/// orca expert_rate -- --ignored --nocapture`.
#[test]
#[ignore]
fn expert_rate() {
    let n: u64 = std::env::var("SEEDS").map_or(100, |s| s.parse().unwrap());
    let task = std::env::var("TASK").unwrap_or_else(|_| "orca-sponge".into());
    let s = success_stats(&task, 0..n, None).unwrap();
    println!("failed seeds: {:?}", s.failed_seeds);
    println!(
        "{task}: {}/{n} (mean {:.0} control steps)",
        s.successes, s.mean_steps
    );
}

#[test]
fn the_pan_expert_reads_what_to_do_off_the_state_alone() {
    // A learner of the observation can only copy a rule of the state: the pan expert keeps
    // no phase or clock, so an expert that sat out the first steps of an episode commands
    // what the one that ran them does, at every stage of the task.
    let mut env = dexforge_envs::twin::pan_env(ControlConfig::default(), false).unwrap();
    let mut ran = expert("orca-pan", &env);
    let ep = run_episode(&mut env, &mut *ran, 1).unwrap();
    assert!(ep.success, "seed 1: goal on {}", ep.goal_steps);
    for k in [0, ep.steps / 4, ep.steps / 2, ep.steps - 1] {
        env.reset(1);
        let mut ran = expert("orca-pan", &env);
        let mut late = expert("orca-pan", &env);
        ran.reset(&env).unwrap();
        late.reset(&env).unwrap();
        for _ in 0..k {
            let a = ran.act(&env).unwrap();
            env.step(&a).unwrap();
        }
        assert_eq!(late.act(&env).unwrap(), ran.act(&env).unwrap(), "step {k}");
    }
}
