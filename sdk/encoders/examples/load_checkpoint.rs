//! Loads a public checkpoint with one of the named encoders and encodes a synthetic frame: the
//! one-command check that a downloaded file fits (missing, extra or misshapen tensors are named).
//!
//!     cargo run --release -p dexforge-encoders --example load_checkpoint -- ENCODER WEIGHTS [PREFIX]
//!
//! ENCODER is one of `dexforge_encoders::ENCODER_NAMES`; PREFIX overrides the key-prefix search.

use dexforge_encoders::{Encoder, EncoderSpec, Frames};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 {
        eprintln!(
            "usage: load_checkpoint ENCODER WEIGHTS [PREFIX]; encoders: {}",
            dexforge_encoders::ENCODER_NAMES.join(", ")
        );
        std::process::exit(2);
    }
    let run = || -> Result<(), dexforge_encoders::Error> {
        let mut spec = EncoderSpec::named(&args[0])?;
        spec.prefix = args.get(2).cloned();
        let enc = spec.load(&args[1], &candle_core::Device::Cpu)?;
        let px: Vec<u8> = (0..240 * 320 * 3).map(|i| (i % 251) as u8).collect();
        let f = enc.encode(Frames::new(&px, 1, 240, 320)?)?;
        println!(
            "id  {}\ndim {}\nfeatures[..4] {:?}",
            enc.id(),
            enc.dim(),
            &f[..4.min(f.len())]
        );
        Ok(())
    };
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
