//! `dexforge decompose`: a mesh split into convex hulls.

use clap::{Args, ValueEnum};
use std::path::PathBuf;

use super::CliError;

/// Convex decomposition methods.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Method {
    /// A convex mesh kept whole (one hull), any other through V-HACD.
    Auto,
    /// V-HACD (parry3d; fast), even on a convex mesh.
    Vhacd,
    /// CoACD (its library; `scripts/setup.sh --coacd`).
    Coacd,
}

/// Arguments of `dexforge decompose`.
#[derive(Args)]
pub struct DecomposeArgs {
    /// The mesh to decompose: STL (binary or ASCII) or Wavefront OBJ.
    pub mesh: PathBuf,
    /// Output folder (hull_000.stl, ..., and NAME.xml: an MJCF model of the hulls as one
    /// body's geoms, NAME the mesh file's stem).
    #[arg(long)]
    pub out: PathBuf,
    /// The decomposition method.
    #[arg(long, value_enum, default_value_t = Method::Auto)]
    pub method: Method,
    /// V-HACD voxel resolution.
    #[arg(long, default_value_t = 64)]
    pub resolution: u32,
    /// At most this many hulls (auto and V-HACD; more are merged pairwise down to it).
    #[arg(long, default_value_t = dexforge::assets::decompose::MAX_HULLS)]
    pub max_hulls: u32,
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
        max_hulls,
        threshold,
    } = args;
    use dexforge::assets::{decompose, mesh::Mesh};
    let m = Mesh::read(&mesh).map_err(super::s)?;
    let hulls = match method {
        Method::Auto if decompose::is_convex(&m) => Ok(vec![m.clone()]),
        Method::Auto | Method::Vhacd => decompose::vhacd_at_most(&m, resolution, max_hulls),
        Method::Coacd => {
            // CoACD reports no progress of its own: a spinner with the elapsed time.
            let spin = super::progress::spinner(&format!("CoACD on {}", mesh.display()));
            let r = decompose::coacd(&m, threshold, &decompose::coacd_library());
            spin.finish_and_clear();
            r
        }
    }
    .map_err(|e| CliError::at(mesh.display(), e))?;
    let method = method.to_possible_value().expect("no skipped variants");
    let method = method.get_name();
    std::fs::create_dir_all(&out).map_err(|e| CliError::at(out.display(), e))?;
    let stem = mesh
        .file_stem()
        .map(|s| s.to_string_lossy().to_string())
        .unwrap_or_else(|| "mesh".into());
    // An MJCF model holding the hulls as one body's collision geoms, to load, attach or
    // include; its mesh paths are relative to the output folder.
    let mut model = dexforge::mjcf::Mjcf::new(&stem);
    model.set_dir(&out);
    let mut body = dexforge::mjcf::Body::new(&stem);
    for (i, h) in hulls.iter().enumerate() {
        let file = format!("hull_{i:03}.stl");
        let p = out.join(&file);
        std::fs::write(&p, h.to_stl()).map_err(|e| CliError::at(p.display(), e))?;
        let name = format!("{stem}_hull_{i:03}");
        model.asset().add(dexforge::mjcf::Mesh::file(&name, &file));
        body = body.add(dexforge::mjcf::Geom::mesh(&name).name(&name));
    }
    model.worldbody().add(body);
    let xml = out.join(format!("{stem}.xml"));
    model
        .save(&xml)
        .map_err(|e| CliError::at(xml.display(), e))?;
    say!(
        "{}: {} convex hull{} ({method}) -> {}, MJCF {}",
        mesh.display(),
        hulls.len(),
        if hulls.len() == 1 { "" } else { "s" },
        out.display(),
        xml.display()
    );
    Ok(())
}
