//! dexforge's DAPG tasks against the reference gymnasium-robotics environments: from the same
//! initial state and the same 100 random actions, qpos at every step, the observation and the
//! per-step goal agree to 1e-9, and the dense reward (gymnasium-robotics' default) to 1e-12.
//!
//! The reference runs in the test-only virtualenv that `scripts/test.sh` creates.

use dexforge_envs::{Env, rng::Rng};
use serde_json::{Value, json};
use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

const STEPS: usize = 100;
const TOL: f64 = 1e-9;
const REWARD_TOL: f64 = 1e-12;

fn python() -> PathBuf {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let py = root.join(".dexforge/venv/bin/python");
    assert!(
        py.is_file(),
        "{} missing: run scripts/test.sh (it creates the reference virtualenv)",
        py.display()
    );
    py
}

fn max_diff(a: &[f64], b: &Value) -> f64 {
    let b: Vec<f64> = b
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert_eq!(a.len(), b.len(), "lengths differ");
    a.iter()
        .zip(&b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn dapg_tasks_match_the_reference_environments() {
    let mut cases = Vec::new();
    let mut ours = Vec::new();
    // Each task twice: from a random reset, and from a state where the goal holds at first
    // (door open, nail driven, ball at the target), so both values of the goal flag are
    // compared.
    let tasks = dexforge_envs::reference::tasks();
    for (k, (task, at_goal)) in tasks
        .iter()
        .flat_map(|t| [(*t, false), (*t, true)])
        .enumerate()
    {
        let task = &task;
        let mut env = Env::new(task).unwrap();
        env.reset(100 + k as u64);
        if at_goal {
            let mut s = env.get_state();
            let nq = s.qpos.len();
            match *task {
                "door" => s.qpos[nq - 2] = 1.45,
                "hammer" => s.qpos[nq - 7] = 0.09,
                "relocate" => {
                    let ball = s.scene["obj_pos"].clone();
                    s.scene.insert("target_pos".into(), ball);
                }
                _ => {}
            }
            env.set_state(&s).unwrap();
        }
        let mut init = env.get_state();
        // The reference state has no solver warm start; after a reset both are zero.
        assert!(
            init.qacc_warmstart
                .take()
                .unwrap()
                .iter()
                .all(|w| *w == 0.0)
        );
        let obs0 = env.observation().to_vec();
        let mut rng = Rng::new(7 + k as u64);
        // Slightly beyond [-1, 1], so clipping is exercised too.
        let actions: Vec<Vec<f64>> = (0..STEPS)
            .map(|_| {
                (0..env.spec().action_dim)
                    .map(|_| rng.uniform(-1.2, 1.2))
                    .collect()
            })
            .collect();
        let mut rollout = Vec::new();
        for a in &actions {
            let s = env.step(a).unwrap();
            assert!(!s.info.terminated, "{task}: diverged");
            rollout.push((
                env.data().qpos().to_vec(),
                s.obs,
                s.info.goal_achieved,
                s.reward,
            ));
        }
        cases.push(json!({"task": task, "init_state": init, "actions": actions}));
        ours.push((
            format!("{task}{}", if at_goal { " (from goal)" } else { "" }),
            obs0,
            rollout,
        ));
    }
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python/reference_rollout.py");
    let mut child = Command::new(python())
        .arg(script)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(serde_json::to_string(&cases).unwrap().as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "reference rollout failed");
    let reference: Vec<Value> = serde_json::from_slice(&out.stdout).unwrap();

    for ((task, obs0, rollout), r) in ours.iter().zip(&reference) {
        let d0 = max_diff(obs0, &r["obs0"]);
        assert!(d0 <= TOL, "{task}: initial observation differs by {d0:e}");
        let (mut dq, mut dobs) = (0.0f64, 0.0f64);
        let mut goals = 0;
        let mut dr = 0.0f64;
        for (i, (q, obs, goal, reward)) in rollout.iter().enumerate() {
            dr = dr.max((reward - r["reward"][i].as_f64().unwrap()).abs());
            assert!(
                dr <= REWARD_TOL,
                "{task} step {i}: reward differs by {dr:e}"
            );
            dq = dq.max(max_diff(q, &r["qpos"][i]));
            dobs = dobs.max(max_diff(obs, &r["obs"][i]));
            assert_eq!(
                *goal,
                r["goal"][i].as_bool().unwrap(),
                "{task}: goal flag differs at step {i}"
            );
            goals += *goal as usize;
            assert!(
                dq <= TOL && dobs <= TOL,
                "{task} step {i}: qpos differs by {dq:e}, obs by {dobs:e}"
            );
        }
        eprintln!(
            "{task}: {STEPS} steps, max |qpos diff| {dq:e}, max |obs diff| {dobs:e}, max |reward diff| {dr:e}, goal on {goals}"
        );
    }
}
