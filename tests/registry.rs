//! The task registry: one record per task, every lookup through it, user tasks refused when
//! their numbers cannot describe an episode.

use dexforge_envs::registry::{self, TaskEntry};
use dexforge_envs::{Env, EnvError, Family, SuccessRule};

#[test]
fn every_task_is_found_by_name_and_builds_from_its_entry() {
    let entries = registry::entries();
    assert_eq!(
        entries
            .iter()
            .filter(|e| e.spec.family == Family::Dapg)
            .count(),
        4
    );
    assert_eq!(
        entries
            .iter()
            .filter(|e| e.spec.family == Family::Tool)
            .count(),
        4
    );
    for e in entries {
        let env = Env::new(e.spec.name).unwrap();
        assert_eq!(env.spec(), &e.spec);
        assert_eq!(env.model().ffi().nu as usize, e.spec.action_dim);
        assert_eq!(env.observation().len(), e.spec.obs_dim);
        assert_eq!(
            e.spec.reference.is_some(),
            e.spec.family == Family::Dapg,
            "{}",
            e.spec.name
        );
    }
    // The episode rules, as the tasks' documentation states them.
    let rule = |t| dexforge_envs::spec(t).unwrap().success;
    assert_eq!(rule("door"), SuccessRule::MoreThan(25));
    assert_eq!(rule("pen"), SuccessRule::MoreThan(20));
    assert_eq!(rule("pan"), SuccessRule::AtLeast(10));
    assert_eq!(rule("iron"), SuccessRule::Once);
    assert!(!SuccessRule::MoreThan(25).judge(25) && SuccessRule::MoreThan(25).judge(26));
    assert!(!SuccessRule::AtLeast(10).judge(9) && SuccessRule::AtLeast(10).judge(10));
    assert!(!SuccessRule::Once.judge(0) && SuccessRule::Once.judge(1));
}

/// Every built-in task names each observation value once, and a value named after a joint
/// is that joint's position (or velocity) after a few steps: the names datasets record as
/// the proprioception's and state's components say what the numbers are.
#[test]
fn every_task_names_its_observation_values_by_what_they_are() {
    use dexforge_envs::names::{qpos_names, qvel_names};
    for e in registry::entries() {
        let name = e.spec.name;
        let mut env = Env::new(name).unwrap();
        env.reset(3);
        let (lo, hi) = env.action_bounds();
        for t in 0..5 {
            let a: Vec<f64> = lo
                .iter()
                .zip(&hi)
                .enumerate()
                .map(|(i, (l, h))| l + (h - l) * (((i + t) % 7) as f64 / 6.0))
                .collect();
            env.step(&a).unwrap();
        }
        let names = env
            .observation_names()
            .unwrap_or_else(|| panic!("{name}: no names"));
        assert_eq!(names.len(), e.spec.obs_dim, "{name}: one name per value");
        let distinct: std::collections::BTreeSet<&String> = names.iter().collect();
        assert_eq!(
            distinct.len(),
            names.len(),
            "{name}: names repeat: {names:?}"
        );
        let (q, v) = (qpos_names(env.model()), qvel_names(env.model()));
        let obs = env.observation();
        let mut joints = 0;
        for (i, n) in names.iter().enumerate() {
            if let Some(j) = q.iter().position(|x| x == n) {
                assert_eq!(obs[i], env.data().qpos()[j], "{name}: value {i} '{n}'");
                joints += 1;
            } else if let Some(j) = v.iter().position(|x| x == n) {
                // hammer observes its object's velocities clipped to [-1, 1]
                let x = env.data().qvel()[j];
                assert!(
                    obs[i] == x || obs[i] == x.clamp(-1.0, 1.0),
                    "{name}: value {i} '{n}' is {} not {x}",
                    obs[i]
                );
            }
        }
        assert!(joints > 0, "{name}: no value named after a joint");
        let proprio = env.proprio_names().unwrap();
        assert_eq!(proprio[..], names[..e.spec.proprio_dim], "{name}");
    }
}

#[test]
fn unknown_names_are_errors_that_suggest_the_spelling() {
    let e = Env::new("Door").err().unwrap().to_string();
    assert!(
        e.contains("unknown task 'Door' (did you mean 'door'?)"),
        "{e}"
    );
    let e = dexforge_envs::scene("ninth").unwrap_err().to_string();
    assert!(
        e.contains("unknown task 'ninth'") && e.contains("iron"),
        "{e}"
    );
}

#[test]
fn registration_refuses_taken_names_and_impossible_numbers() {
    let door = registry::get("door").unwrap().clone();
    let e = registry::register(door.clone()).unwrap_err();
    assert!(
        matches!(e, EnvError::NameTaken { .. }) && e.to_string().contains("already registered")
    );
    for (what, change) in [
        (
            "horizon",
            Box::new(|s: &mut dexforge_envs::TaskSpec| s.horizon = 0) as Box<dyn Fn(&mut _)>,
        ),
        (
            "proprio_dim",
            Box::new(|s: &mut dexforge_envs::TaskSpec| s.proprio_dim = 99),
        ),
        (
            "action_noise",
            Box::new(|s: &mut dexforge_envs::TaskSpec| s.action_noise = f64::NAN),
        ),
        (
            "name",
            Box::new(|s: &mut dexforge_envs::TaskSpec| s.name = "two words"),
        ),
    ] {
        let mut entry: TaskEntry = door.clone();
        entry.spec.name = "door-copy";
        change(&mut entry.spec);
        let e = registry::register(entry).unwrap_err().to_string();
        assert!(e.contains(what), "{what}: {e}");
    }
    assert!(registry::get("door-copy").is_err());
    // A valid copy under a new name is a task like any other.
    let mut entry = door;
    entry.spec.name = "door-again";
    entry.spec.family = Family::User;
    entry.spec.reference = None;
    registry::register(entry).unwrap();
    let mut env = Env::new("door-again").unwrap();
    assert_eq!(env.reset(3), Env::new("door").unwrap().reset(3));
}
