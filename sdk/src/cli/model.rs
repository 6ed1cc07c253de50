//! `dexforge validate` and `dexforge fmt`: an MJCF file checked, or rewritten.

use clap::Args;
use dexforge::mjcf::{Mjcf, ModelSummary};
use std::path::PathBuf;

use super::{CliError, s};

/// Arguments of `dexforge validate`.
#[derive(Args)]
pub struct ValidateArgs {
    /// The MJCF file to check.
    pub file: PathBuf,
}

/// Arguments of `dexforge fmt`.
#[derive(Args)]
pub struct FmtArgs {
    /// The MJCF file to read.
    pub file: PathBuf,
    /// Where to write the formatted model.
    #[arg(long)]
    pub out: PathBuf,
}

/// Compiles the file and prints its sizes.
pub fn validate(args: ValidateArgs) -> Result<(), CliError> {
    let ValidateArgs { file } = args;
    let model = Mjcf::from_file(&file)
        .and_then(|m| m.compile())
        .map_err(s)?;
    say!("{}: {}", file.display(), ModelSummary::of(&model));
    Ok(())
}

/// Writes the file back through the deterministic writer.
pub fn fmt(args: FmtArgs) -> Result<(), CliError> {
    let FmtArgs { file, out } = args;
    Mjcf::from_file(&file).map_err(s)?.save(&out).map_err(s)?;
    say!("wrote {}", out.display());
    Ok(())
}
