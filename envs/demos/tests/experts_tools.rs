//! The tool-task experts solve fixed seeds through the action interface with the task's own
//! action noise on, and their recorded episodes replay: the applied actions, replayed from the
//! initial state with the noise off, give the same success and goal-step count.

use dexforge_demos::{expert_for, run_episode, run_to_success};
use dexforge_envs::Env;
use dexforge_envs::replay::{Demo, replay};

/// Seeds each task's expert is checked on (a handful; the 100-seed rate is in BENCHMARKS.md).
const SEEDS: &[(&str, &[u64])] = &[
    ("pan", &[0, 1]),
    ("drill", &[0, 1]),
    ("brush", &[1, 2]),
    ("iron", &[0, 1]),
];

#[test]
fn tool_experts_succeed_and_their_episodes_replay() {
    for (task, seeds) in SEEDS {
        let mut env = Env::new(task).unwrap();
        assert!(
            env.action_noise() > 0.0,
            "{task}: the task's own noise is on"
        );
        let mut expert = expert_for(task, &env).unwrap().unwrap();
        for &seed in *seeds {
            env.reset(seed);
            let init_state = env.get_state();
            let ep = run_episode(&mut env, expert.as_mut(), seed).unwrap();
            assert!(
                ep.success,
                "{task} seed {seed}: no success in {} steps ({} goal steps)",
                ep.steps, ep.goal_steps
            );
            assert!(ep.steps <= env.spec().horizon);
            assert!(
                ep.actions
                    .iter()
                    .flatten()
                    .all(|a| (-1.0..=1.0).contains(a))
            );
            let demo = Demo {
                init_state,
                actions: ep.actions.clone(),
            };
            let r = replay(&mut env, &demo).unwrap();
            assert_eq!(
                (r.success, r.goal_achieved_steps, r.steps),
                (ep.success, ep.goal_steps, ep.steps),
                "{task} seed {seed}: the replay differs"
            );
        }
    }
}

#[test]
fn run_to_success_leaves_the_environment_where_the_goal_holds() {
    // The contact sheet renders this state as the task's success moment.
    let mut env = Env::new("drill").unwrap();
    let ep = run_to_success(&mut env, 0..3)
        .unwrap()
        .expect("the drill expert succeeds from one of seeds 0..2");
    assert!(ep.success && ep.steps <= env.spec().horizon);
    let conditions = env.evaluate();
    assert!(
        !conditions.is_empty() && conditions.iter().all(|c| c.holds),
        "drill seed {}: {conditions:?}",
        ep.seed
    );
}

#[test]
fn every_built_in_task_has_an_expert_and_every_tool_task_is_checked_here() {
    // The registry is the list of tasks: a built-in task added without an expert, or a tool
    // task left out of SEEDS above, fails here.
    use dexforge_envs::{Family, registry};
    for entry in registry::entries() {
        let spec = &entry.spec;
        if spec.family == Family::User {
            continue;
        }
        let env = Env::new(spec.name).unwrap();
        assert!(
            expert_for(spec.name, &env).is_some(),
            "{}: no expert",
            spec.name
        );
        if spec.family == Family::Tool {
            assert!(
                SEEDS.iter().any(|(t, _)| *t == spec.name),
                "{}: tool task without checked seeds",
                spec.name
            );
        }
    }
}
