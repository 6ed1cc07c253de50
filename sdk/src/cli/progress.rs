//! The one progress bar style of the long commands: position, total, rate and ETA on stderr
//! (hidden when stderr is not a terminal, so logs and pipes get only the final line).

use indicatif::{ProgressBar, ProgressStyle};

/// A bar over `len` units named `unit` (e.g. "frames"), prefixed with `prefix`.
pub fn bar(len: u64, prefix: &str, unit: &str) -> ProgressBar {
    let bar = ProgressBar::new(len);
    let template =
        format!("{{prefix}} [{{bar:30}}] {{pos}}/{{len}} {unit}, {{per_sec}}, ETA {{eta}} {{msg}}");
    // The template is fixed text; should it ever not parse, the default style still counts.
    if let Ok(style) = ProgressStyle::with_template(&template) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_prefix(prefix.to_string());
    bar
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
