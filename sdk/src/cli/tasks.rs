//! `dexforge tasks`: every task with its sizes, horizon, success rule and cameras.

/// Prints the task table.
pub fn run() {
    println!(
        "{:<10} {:>6} {:>5} {:>7} {:>7} {:>8}  cameras",
        "task", "action", "obs", "proprio", "horizon", "success"
    );
    for name in dexforge::envs::task_names() {
        let t = dexforge::envs::spec(name).expect("listed");
        println!(
            "{:<10} {:>6} {:>5} {:>7} {:>7} {:>8}  {}",
            t.name,
            t.action_dim,
            t.obs_dim,
            t.proprio_dim,
            t.horizon,
            format!(">{}", t.success_steps),
            t.cameras.join(",")
        );
    }
}
