//! Full-size parity: runs every case of a manifest written by
//! `scripts/gen_encoder_fixtures.py --full --out DIR` and prints the max abs difference per case.
//!
//!     cargo run --release -p dexforge-encoders --example parity -- DIR

#[path = "../tests/common/parity.rs"]
mod parity;

fn main() {
    let dir = std::env::args()
        .nth(1)
        .expect("usage: parity DIR (a folder written by gen_encoder_fixtures.py --full)");
    let mut worst = 0f32;
    for o in parity::run_cases(std::path::Path::new(&dir)) {
        println!(
            "{:<42} D={:<5} max|diff|={:.2e}  max|ref|={:.2e}  id={}",
            o.name, o.dim, o.max_abs, o.ref_max, o.id
        );
        worst = worst.max(o.max_abs);
    }
    println!(
        "worst max|diff| = {worst:.2e} ({})",
        if worst <= 1e-4 {
            "within 1e-4"
        } else {
            "OVER 1e-4"
        }
    );
    if worst > 1e-4 {
        std::process::exit(1);
    }
}
