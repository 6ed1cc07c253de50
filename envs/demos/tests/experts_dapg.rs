//! The DAPG experts (door, hammer, pen, relocate) solve their tasks through the action
//! interface alone, and their recorded episodes replay to the same outcome.
//!
//! A handful of fixed seeds per task (the 100-seed rates are in BENCHMARKS.md, section
//! "Experts").

use dexforge_demos::{expert_for, run_episode};
use dexforge_envs::Env;
use dexforge_envs::replay::{Demo, replay};

/// Runs the task's expert from each seed, asserts episode success, and replays the applied
/// actions from the episode's initial state with the noise off.
fn solves_and_replays(task: &str, seeds: &[u64]) {
    let mut env = Env::new(task).unwrap();
    let mut expert = expert_for(task, &env).expect("task has an expert").unwrap();
    for &seed in seeds {
        env.reset(seed);
        let init_state = env.get_state();
        let ep = run_episode(&mut env, expert.as_mut(), seed).unwrap();
        assert!(
            ep.success,
            "{task} seed {seed}: expert failed ({} goal steps in {} steps)",
            ep.goal_steps, ep.steps
        );
        assert!(ep.steps <= env.spec().horizon);
        assert!(
            ep.actions
                .iter()
                .flatten()
                .all(|a| (-1.0..=1.0).contains(a)),
            "{task} seed {seed}: an applied action left [-1, 1]"
        );
        let demo = Demo {
            init_state,
            actions: ep.actions.clone(),
        };
        let r = replay(&mut env, &demo).unwrap();
        assert_eq!(r.success, ep.success, "{task} seed {seed}: replay success");
        assert_eq!(
            r.goal_achieved_steps, ep.goal_steps,
            "{task} seed {seed}: replay goal steps"
        );
        assert_eq!(r.steps, ep.steps, "{task} seed {seed}: replay length");
    }
}

#[test]
fn relocate_expert_solves_and_replays() {
    solves_and_replays("relocate", &[0, 1, 2, 3]);
}

#[test]
fn hammer_expert_solves_and_replays() {
    // Each seed draws another board height (0.1-0.25 m).
    solves_and_replays("hammer", &[0, 1, 2]);
}

#[test]
fn door_expert_solves_and_replays() {
    solves_and_replays("door", &[0, 1, 2]);
}

#[test]
fn pen_expert_solves_and_replays() {
    // The planner is the expensive expert (about 9,000 simulated steps per rehearsed
    // episode): three seeds. 45 is a large turn that eight rehearsals costing the target
    // itself all miss and the first rehearsal costing the subgoal solves.
    solves_and_replays("pen", &[1, 2, 45]);
}

#[test]
fn planner_leaves_the_real_environment_alone() {
    // Rehearsing (at reset) and planning (per step) read the real environment's state and
    // simulate on the expert's own copies: the real state is the same before and after.
    let mut env = Env::new("pen").unwrap();
    let mut expert = expert_for("pen", &env).unwrap().unwrap();
    env.reset(3);
    let before = env.get_state();
    expert.reset(&env).unwrap();
    assert_eq!(env.get_state(), before, "rehearsing changed the real state");
    let action = expert.act(&env).unwrap();
    assert_eq!(env.get_state(), before, "acting changed the real state");
    assert_eq!(action.len(), env.spec().action_dim);
}

#[test]
fn pen_expert_plans_step_by_step_when_the_real_episode_leaves_the_rehearsal() {
    // Two pen episodes from the same reset, both rehearsed without noise; then one gets
    // action noise, so it cannot follow its rehearsal. Its expert notices at the first step
    // whose state differs and plans from there: its actions leave the rehearsed ones, while
    // the quiet episode's expert keeps playing its rehearsal.
    let mut quiet = Env::new("pen").unwrap();
    let mut noisy = Env::new("pen").unwrap();
    let mut a = expert_for("pen", &quiet).unwrap().unwrap();
    let mut b = expert_for("pen", &noisy).unwrap().unwrap();
    quiet.reset(4);
    noisy.reset(4);
    a.reset(&quiet).unwrap();
    b.reset(&noisy).unwrap();
    noisy.set_action_noise(0.05).unwrap();
    let mut differed = false;
    for step in 0..6 {
        let (x, y) = (a.act(&quiet).unwrap(), b.act(&noisy).unwrap());
        if step == 0 {
            assert_eq!(
                x, y,
                "the first action differs although the states are equal"
            );
        } else {
            differed |= x != y;
        }
        assert!(y.iter().all(|v| (-1.0..=1.0).contains(v)));
        quiet.step(&x).unwrap();
        noisy.step(&y).unwrap();
    }
    assert!(
        differed,
        "the noisy episode kept playing a rehearsal it had left"
    );
}
