//! The twin's scripted experts solve their tasks through the action interface.

use dexforge_demos::{experts::orca_sponge::OrcaSponge, run_episode};
use dexforge_envs::twin::{control::ControlConfig, sponge::Sponge};

#[test]
fn the_sponge_expert_solves_orca_sponge_on_a_few_seeds() {
    let mut env = Sponge::env(ControlConfig::default(), false).unwrap();
    let mut expert = OrcaSponge::new(&env).unwrap();
    // Not every seed: the expert's rate is in BENCHMARKS.md (seeds 0, 1 and 8 are among its failures),
    // and it does not solve the unseen variant's round sponge.
    for seed in [2, 3, 4] {
        let ep = run_episode(&mut env, &mut expert, seed).unwrap();
        assert!(
            ep.success,
            "seed {seed}: {} steps, goal on {}",
            ep.steps, ep.goal_steps
        );
        // The same seed replays to the same episode.
        let again = run_episode(&mut env, &mut expert, seed).unwrap();
        assert_eq!(again.actions, ep.actions, "seed {seed}");
    }
}

/// Success rate of the sponge expert over seeds 0..N (N from the environment variable
/// `SEEDS`, default 100; `UNSEEN=1` for the unseen-object variant): `cargo test --release -p
/// dexforge-demos --test orca sponge_expert_rate -- --ignored --nocapture`.
#[test]
#[ignore]
fn sponge_expert_rate() {
    let n: u64 = std::env::var("SEEDS").map_or(100, |s| s.parse().unwrap());
    let unseen = std::env::var_os("UNSEEN").is_some();
    {
        let mut env = Sponge::env(ControlConfig::default(), unseen).unwrap();
        let mut expert = OrcaSponge::new(&env).unwrap();
        let failed: Vec<u64> = (0..n)
            .filter(|s| !run_episode(&mut env, &mut expert, *s).unwrap().success)
            .collect();
        let ok = n as usize - failed.len();
        println!("failed seeds: {failed:?}");
        println!("{}: {ok}/{n}", env.spec().name);
    }
}
