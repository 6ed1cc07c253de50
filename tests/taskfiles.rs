//! Task files: the shipped tool-task files reproduce the Rust tool tasks bit for bit, and
//! broken files are refused with the file, line and key of what is wrong.

use dexforge_envs::registry::{self, TaskEntry};
use dexforge_envs::rng::Rng;
use dexforge_envs::{Env, tools};

/// The Rust definitions of the tool tasks, registered under `<name>-rust`.
fn rust_entry(name: &str) -> &'static TaskEntry {
    let rust = format!("{name}-rust");
    if let Ok(e) = registry::get(&rust) {
        return e;
    }
    let mut e = match name {
        "pan" => tools::pan::entry(),
        "brush" => tools::brush::entry(),
        "drill" => tools::drill::entry(),
        "iron" => tools::iron::entry(),
        _ => unreachable!(),
    };
    e.spec.name = Box::leak(rust.into_boxed_str());
    // Another test thread may have registered it meanwhile.
    registry::register(e)
        .or_else(|_| registry::get(&format!("{name}-rust")))
        .unwrap()
}

/// Steps both environments with the same actions and asserts every step agrees exactly:
/// observation, qpos, qvel, reward, each sub-condition, goal, success and the episode state.
fn lockstep(
    file: &mut Env,
    rust: &mut Env,
    actions: impl Fn(&Env, usize) -> Vec<f64>,
    steps: usize,
    what: &str,
) -> usize {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut goals = 0;
    let mut success_at = None;
    for t in 0..steps {
        let a = actions(rust, t);
        let (sf, sr) = (file.step(&a).unwrap(), rust.step(&a).unwrap());
        assert_eq!(
            bits(&sf.obs),
            bits(&sr.obs),
            "{what}: observation at step {t}"
        );
        assert_eq!(
            bits(file.data().qpos()),
            bits(rust.data().qpos()),
            "{what}: qpos at step {t}"
        );
        assert_eq!(
            bits(file.data().qvel()),
            bits(rust.data().qvel()),
            "{what}: qvel at step {t}"
        );
        assert_eq!(
            sf.reward.to_bits(),
            sr.reward.to_bits(),
            "{what}: reward at step {t}"
        );
        let conds = |s: &dexforge_envs::Step| {
            s.info
                .conditions
                .iter()
                .map(|c| (c.name, c.holds, c.value.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(conds(&sf), conds(&sr), "{what}: conditions at step {t}");
        assert_eq!(
            (
                sf.info.goal_achieved,
                sf.info.goal_steps,
                sf.info.success,
                sf.info.terminated,
                sf.info.truncated
            ),
            (
                sr.info.goal_achieved,
                sr.info.goal_steps,
                sr.info.success,
                sr.info.terminated,
                sr.info.truncated
            ),
            "{what}: episode flags at step {t}"
        );
        assert_eq!(
            file.get_state(),
            rust.get_state(),
            "{what}: episode state at step {t}"
        );
        goals += sr.info.goal_achieved as usize;
        // Ten steps past success are enough to see the rule stay consistent.
        if sr.info.terminated
            || sr.info.truncated
            || sr.info.goal_steps >= first_success(sr.info.success, &mut success_at, t)
        {
            break;
        }
    }
    goals
}

/// A goal count that ends the run ten steps after the first successful step.
fn first_success(success: bool, at: &mut Option<usize>, t: usize) -> usize {
    if success && at.is_none() {
        *at = Some(t);
    }
    match at {
        Some(s) if t >= *s + 10 => 0,
        _ => usize::MAX,
    }
}

#[test]
fn shipped_tool_task_files_match_the_rust_tasks_bit_for_bit() {
    for name in ["pan", "brush", "drill", "iron"] {
        let rust = rust_entry(name);
        let file = registry::get(name).unwrap();
        let mut spec = rust.spec.clone();
        spec.name = name;
        assert_eq!(file.spec, spec, "{name}: the task's numbers");
        assert_eq!(
            (file.scene)().unwrap().to_xml(),
            (rust.scene)().unwrap().to_xml(),
            "{name}: the scene"
        );
        // Random actions with the default action noise, then the scripted expert's actions
        // (which reach the goal), each from a few seeds.
        for seed in [0, 1] {
            let (mut f, mut r) = (Env::new(name).unwrap(), Env::new(rust.spec.name).unwrap());
            let (of, or) = (f.reset(seed).to_vec(), r.reset(seed).to_vec());
            assert_eq!(of, or, "{name} seed {seed}: reset");
            let noise = std::cell::RefCell::new(Rng::new(100 + seed));
            lockstep(
                &mut f,
                &mut r,
                |_, _| {
                    (0..30)
                        .map(|_| noise.borrow_mut().uniform(-1.0, 1.0))
                        .collect()
                },
                150,
                &format!("{name} seed {seed} random"),
            );
        }
        let mut reached = 0;
        for seed in 0..4 {
            if reached > 0 {
                break;
            }
            let (mut f, mut r) = (Env::new(name).unwrap(), Env::new(rust.spec.name).unwrap());
            f.reset(seed);
            r.reset(seed);
            let expert =
                std::cell::RefCell::new(dexforge_demos::expert_for(name, &r).unwrap().unwrap());
            expert.borrow_mut().reset(&r).unwrap();
            reached += lockstep(
                &mut f,
                &mut r,
                |env, _| expert.borrow_mut().act(env).unwrap(),
                750,
                &format!("{name} seed {seed} expert"),
            );
        }
        eprintln!("{name}: identical on every step; goal reached on {reached} expert steps");
        assert!(
            reached > 0,
            "{name}: the expert episodes never reach the goal, so the rule was not exercised"
        );
    }
}
