//! The one progress bar style of the long commands: position, total, rate and ETA on stderr.
//! On a terminal it is a live bar; when stderr is a file or a pipe (a SLURM or Ray job's log)
//! a plain line is printed at a fixed interval instead, so a long run's log shows where it is
//! (`DEXFORGE_PROGRESS_INTERVAL`, seconds, default 30; 0 turns the lines off).

use std::io::IsTerminal;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressState, ProgressStyle};

/// How long a bar runs before its rate and ETA are shown: the first item's rate (a burst of
/// set-up work in a few microseconds) means nothing.
const SETTLE: Duration = Duration::from_secs(2);

/// Default seconds between two plain progress lines.
const DEFAULT_INTERVAL: f64 = 30.0;

/// A bar over `len` units named `unit` (e.g. "frames"), prefixed with `prefix`.
pub fn bar(len: u64, prefix: &str, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    let template = format!("{{prefix}} [{{bar:30}}] {{pos}}/{{len}} {unit}{{rate}} {{msg}}");
    // The template is fixed text; should it ever not parse, the default style still counts.
    if let Ok(style) = ProgressStyle::with_template(&template) {
        let style = style
            .with_key("rate", |s: &ProgressState, w: &mut dyn std::fmt::Write| {
                let _ = w.write_str(&rate_eta(s.pos(), s.len(), s.elapsed()));
            })
            .progress_chars("=> ");
        bar.set_style(style);
    }
    bar.set_prefix(prefix.to_string());
    if !std::io::stderr().is_terminal() {
        log_lines(&bar, unit, interval());
    }
    bar
}

/// ", 3.2/s, ETA 41s" once the bar has run [`SETTLE`] and counted something; empty before.
/// The ETA is the rest at the mean rate so far: indicatif's own estimate follows the latest
/// steps and, with a few slow ones (planned demonstrations of a minute each), read years.
fn rate_eta(pos: u64, len: Option<u64>, elapsed: Duration) -> String {
    if elapsed < SETTLE || pos == 0 {
        return String::new();
    }
    let rate = pos as f64 / elapsed.as_secs_f64();
    let eta = |len: u64| Duration::from_secs_f64((len - pos) as f64 / rate);
    let rate_s = if rate >= 10.0 {
        format!("{rate:.0}")
    } else {
        format!("{rate:.2}")
    };
    match len {
        Some(len) if len > pos => {
            format!(", {rate_s}/s, ETA {}", indicatif::HumanDuration(eta(len)))
        }
        _ => format!(", {rate_s}/s"),
    }
}

/// The interval of the plain lines from `DEXFORGE_PROGRESS_INTERVAL` (seconds; `None`: off).
fn interval() -> Option<Duration> {
    let secs = std::env::var("DEXFORGE_PROGRESS_INTERVAL")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|s| s.is_finite() && *s >= 0.0)
        .unwrap_or(DEFAULT_INTERVAL);
    (secs > 0.0).then(|| Duration::from_secs_f64(secs))
}

/// Prints `bar`'s state as one line on stderr every `every` while it lives and is unfinished:
/// "prefix: 120/750 unit, 3.2/s, ETA 3m 16s msg". A thread holds only a weak handle, so a
/// dropped bar ends it.
fn log_lines(bar: &ProgressBar, unit: &str, every: Option<Duration>) {
    let Some(every) = every else { return };
    let weak = bar.downgrade();
    let unit = unit.to_string();
    std::thread::spawn(move || {
        loop {
            std::thread::sleep(every);
            let Some(bar) = weak.upgrade() else { return };
            if bar.is_finished() {
                return;
            }
            let (pos, len) = (bar.position(), bar.length());
            let total = len.map_or(String::new(), |l| format!("/{l}"));
            let msg = bar.message();
            eprintln!(
                "{}: {pos}{total} {unit}{}{}{msg}",
                bar.prefix(),
                rate_eta(pos, len, bar.elapsed()),
                if msg.is_empty() { "" } else { " " }
            );
        }
    });
}

/// A spinner with the elapsed time, for work that reports no progress.
pub fn spinner(what: &str) -> ProgressBar {
    let bar = ProgressBar::new_spinner();
    if let Ok(style) = ProgressStyle::with_template("{spinner} {msg} ({elapsed})") {
        bar.set_style(style);
    }
    bar.set_message(what.to_string());
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}

#[cfg(test)]
mod tests {
    use super::rate_eta;
    use std::time::Duration;

    #[test]
    fn no_rate_until_it_means_something() {
        let s = Duration::from_secs;
        assert_eq!(rate_eta(1, Some(10), Duration::from_millis(3)), "");
        assert_eq!(rate_eta(0, Some(10), s(60)), "");
        assert_eq!(rate_eta(30, Some(100), s(10)), ", 3.00/s, ETA 23 seconds");
        assert_eq!(rate_eta(100, Some(100), s(4)), ", 25/s");
        // Two slow items of a minute each, 18 to go: 18 minutes at the mean rate.
        assert_eq!(rate_eta(2, Some(20), s(120)), ", 0.02/s, ETA 18 minutes");
    }
}
