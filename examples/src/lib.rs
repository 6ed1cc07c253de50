//! Runnable examples: `cargo run --release -p dexforge-examples --example build_scene`.
