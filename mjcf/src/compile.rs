//! Compiling with MuJoCo from memory, and turning MuJoCo's messages into located errors.

use crate::error::{Error, Result};
use crate::write::Written;
use mujoco_rs::prelude::MjModel;
use mujoco_rs::wrappers::mj_auxiliary::MjVfs;

/// The name the model XML has inside the virtual file system.
const MODEL_FILE: &str = "__dexforge_model__.xml";

/// Loads written XML plus asset files (VFS name, bytes) into a MuJoCo model.
pub(crate) fn load(written: &Written, files: &[(String, Vec<u8>)]) -> Result<MjModel> {
    let vfs_err = |name: &str, e: &dyn std::fmt::Display| Error::Compile {
        at: None,
        message: format!("cannot put '{name}' into MuJoCo's virtual file system: {e}"),
    };
    let mut vfs = MjVfs::new();
    vfs.add_from_buffer(MODEL_FILE, written.xml.as_bytes())
        .map_err(|e| vfs_err(MODEL_FILE, &e))?;
    for (name, bytes) in files {
        vfs.add_from_buffer(name, bytes)
            .map_err(|e| vfs_err(name, &e))?;
    }
    crate::messages::install();
    crate::messages::take_warnings();
    let loaded = crate::messages::while_doing("compiling a model", || {
        MjModel::from_xml_vfs(MODEL_FILE, &vfs)
    });
    // A model MuJoCo warned about while compiling is one it had to guess at.
    let warnings = crate::messages::take_warnings();
    if loaded.is_ok() && !warnings.is_empty() {
        return Err(Error::Compile {
            at: written.element_at(1).cloned(),
            message: warnings.join("; "),
        });
    }
    loaded
        .map_err(|e| {
            let raw = match e {
                mujoco_rs::error::MjModelError::LoadFailed(m) => m,
                other => other.to_string(),
            };
            located(written, &raw)
        })
        .and_then(|m| check_options(m, written))
}

/// What MuJoCo compiles with a warning at most but cannot simulate: a timestep that is not
/// positive, a gravity that is not finite, bodies and geoms whose compiled numbers are not
/// (numbers written in the file are checked when read).
fn check_options(model: MjModel, written: &Written) -> Result<MjModel> {
    let opt = model.opt();
    let refuse = |message: String| {
        Err(Error::Compile {
            at: written.element_at(1).cloned(),
            message: format!("<option> {message}"),
        })
    };
    if !(opt.timestep.is_finite() && opt.timestep > 0.0) {
        return refuse(format!("timestep {} must be above 0", opt.timestep));
    }
    if opt.gravity.iter().any(|g| !g.is_finite()) {
        return refuse(format!("gravity {:?} is not finite", opt.gravity));
    }
    // Finite numbers can still compile to infinite ones (a geom of size 1e308 weighs inf).
    use mujoco_rs::prelude::MjtObjBase as O;
    let name = |kind, i: usize, what: &str| {
        let n = model.id_to_name(kind, i).unwrap_or("");
        format!("{what} {i} '{n}'")
    };
    let body = (0..model.ffi().nbody as usize).find(|&b| {
        let v = [
            &model.body_pos()[b][..],
            &model.body_ipos()[b][..],
            &model.body_inertia()[b][..],
            &[model.body_mass()[b]][..],
        ];
        v.iter().any(|s| s.iter().any(|x| !x.is_finite()))
    });
    if let Some(b) = body {
        return Err(Error::Compile {
            at: written.element_at(1).cloned(),
            message: format!(
                "{}: compiled mass {}, inertia {:?}: not finite",
                name(O::mjOBJ_BODY, b, "body"),
                model.body_mass()[b],
                model.body_inertia()[b]
            ),
        });
    }
    let geom = (0..model.ffi().ngeom as usize).find(|&g| {
        model.geom_size()[g].iter().any(|x| !x.is_finite()) || !model.geom_rbound()[g].is_finite()
    });
    if let Some(g) = geom {
        return Err(Error::Compile {
            at: written.element_at(1).cloned(),
            message: format!(
                "{}: compiled size {:?}, bounding radius {}: not finite",
                name(O::mjOBJ_GEOM, g, "geom"),
                model.geom_size()[g],
                model.geom_rbound()[g]
            ),
        });
    }
    Ok(model)
}

/// MuJoCo ends most compile errors with "line N" (of the XML it was given); that line is
/// one element of ours, which knows where it came from.
fn located(written: &Written, raw: &str) -> Error {
    let line = raw.rfind("line ").and_then(|i| {
        raw[i + 5..]
            .trim_start_matches(['=', ' '])
            .split(|c: char| !c.is_ascii_digit())
            .next()
            .and_then(|d| d.parse::<usize>().ok())
    });
    // Without a line, MuJoCo's element and object names are all there is to go by, and the
    // model's own file is named (its root element, written first).
    let names_kept = line.is_none();
    let message = raw
        .lines()
        .map(str::trim)
        .filter(|l| {
            !l.is_empty()
                && (names_kept || !l.starts_with("Element") && !l.starts_with("Object name"))
        })
        .map(|l| {
            l.trim_start_matches("XML Error: ")
                .trim_start_matches("Error: ")
        })
        .collect::<Vec<_>>()
        .join("; ");
    Error::Compile {
        at: written.element_at(line.unwrap_or(1)).cloned(),
        message: if message.is_empty() {
            raw.trim().to_string()
        } else {
            message
        },
    }
}
