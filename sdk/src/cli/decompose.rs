//! `dexforge decompose`: a mesh split into convex hulls.

use clap::{Args, ValueEnum};
use std::path::PathBuf;

use super::CliError;

/// Convex decomposition methods.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Method {
    /// V-HACD (parry3d; fast).
    Vhacd,
    /// CoACD (its library; `scripts/setup.sh --coacd`).
    Coacd,
}

/// Arguments of `dexforge decompose`.
#[derive(Args)]
pub struct DecomposeArgs {
    /// The mesh to decompose.
    pub mesh: PathBuf,
    /// Output folder (hull_000.stl, ...).
    #[arg(long)]
    pub out: PathBuf,
    /// The decomposition method.
    #[arg(long, value_enum, default_value_t = Method::Vhacd)]
    pub method: Method,
    /// V-HACD voxel resolution.
    #[arg(long, default_value_t = 64)]
    pub resolution: u32,
    /// CoACD concavity threshold.
    #[arg(long, default_value_t = 0.05)]
    pub threshold: f64,
}

/// Decomposes the mesh and writes the hulls.
pub fn run(args: DecomposeArgs) -> Result<(), CliError> {
    let DecomposeArgs {
        mesh,
        out,
        method,
        resolution,
        threshold,
    } = args;
    use dexforge::assets::{decompose, mesh::Mesh};
    let bytes = std::fs::read(&mesh).map_err(|e| CliError::at(mesh.display(), e))?;
    let m = Mesh::from_stl(&bytes).map_err(|e| CliError::at(mesh.display(), e))?;
    let hulls = match method {
        Method::Vhacd => decompose::vhacd(&m, resolution),
        Method::Coacd => decompose::coacd(&m, threshold, &decompose::coacd_library()),
    }
    .map_err(|e| CliError::at(mesh.display(), e))?;
    let method = method.to_possible_value().expect("no skipped variants");
    let method = method.get_name();
    std::fs::create_dir_all(&out).map_err(|e| CliError::at(out.display(), e))?;
    for (i, h) in hulls.iter().enumerate() {
        let p = out.join(format!("hull_{i:03}.stl"));
        std::fs::write(&p, h.to_stl()).map_err(|e| CliError::at(p.display(), e))?;
    }
    say!(
        "{}: {} convex hulls ({method}) -> {}",
        mesh.display(),
        hulls.len(),
        out.display()
    );
    Ok(())
}
