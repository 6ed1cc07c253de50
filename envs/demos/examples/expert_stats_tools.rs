//! Success rate, mean episode length and episodes per second of a task's expert over seeds
//! 0..N: `cargo run --release -p dexforge-demos --example expert_stats_tools -- pan --seeds 100`.

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: expert_stats_tools TASK [--seeds N]";
    let Some(task) = args.first() else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let seeds: u64 = match args.iter().position(|a| a == "--seeds") {
        Some(i) => match args.get(i + 1).and_then(|s| s.parse().ok()) {
            Some(n) => n,
            None => {
                eprintln!("--seeds needs a whole number; {usage}");
                std::process::exit(2);
            }
        },
        None => 100,
    };
    match dexforge_demos::stats::success_stats(task, 0..seeds) {
        Ok(s) => {
            println!(
                "{}: {}/{} successes ({:.0} %), mean episode length {:.1} steps, {:.2} episodes/s on one core",
                s.task,
                s.successes,
                s.episodes,
                100.0 * s.success_rate,
                s.mean_steps,
                s.episodes_per_second
            );
            println!("failed seeds: {:?}", s.failed_seeds);
        }
        Err(e) => {
            eprintln!("{task}: {e}");
            std::process::exit(1);
        }
    }
}
