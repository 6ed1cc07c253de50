//! `dexforge asset`: the procedural assets listed, or one written.

use clap::Args;
use std::path::PathBuf;

use super::{CliError, s};

/// Arguments of `dexforge asset`.
#[derive(Args)]
pub struct AssetArgs {
    /// Asset name (see `--list`).
    pub name: Option<String>,
    /// List every asset with its parameters and defaults.
    #[arg(long)]
    pub list: bool,
    /// Output folder (NAME.xml and assets/*.stl).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a parameter, key=value (metres, repeatable).
    #[arg(long = "param", value_parser = parse_param)]
    pub params: Vec<(String, f64)>,
}

/// Lists the assets or writes one.
pub fn run(args: AssetArgs) -> Result<(), CliError> {
    let AssetArgs {
        name,
        list,
        out,
        params,
    } = args;
    use dexforge::assets::tools;
    if list || name.is_none() {
        for k in tools::list() {
            say!("{:<8} {}", k.name, k.summary);
            for (p, d, what) in k.params {
                say!("    {p}={d}  {what}");
            }
        }
        return Ok(());
    }
    let name = name.expect("checked above");
    let out = out.ok_or("give --out DIR to write the asset")?;
    let params: Vec<(&str, f64)> = params.iter().map(|(k, v)| (k.as_str(), *v)).collect();
    let a = tools::build(&name, &params).map_err(s)?;
    let path = out.join(format!("{name}.xml"));
    a.to_mjcf().map_err(s)?.save_with_assets(&path).map_err(s)?;
    let (mass, _, inertia, _) = a.mass_properties();
    say!(
        "wrote {} ({} convex parts, {:.3} kg, principal inertia {:.2e} {:.2e} {:.2e} kg m^2, sites {})",
        path.display(),
        a.parts.len(),
        mass,
        inertia[0],
        inertia[1],
        inertia[2],
        a.sites
            .iter()
            .map(|s| s.0.as_str())
            .collect::<Vec<_>>()
            .join(",")
    );
    Ok(())
}

fn parse_param(s: &str) -> Result<(String, f64), String> {
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| format!("'{s}' is not key=value"))?;
    let v: f64 = v
        .parse()
        .map_err(|_| format!("'{v}' (parameter {k}) is not a number"))?;
    Ok((k.to_string(), v))
}
