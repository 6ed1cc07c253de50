//! A task file's objects: their names and keys, their assets (procedural or meshes, with
//! their decomposition), poses and resting places; and the small value checks the other
//! task-file modules share.

use super::format::{ObjectDef, TaskFile};
use super::source::Source;
use crate::error::TaskFileError;
use dexforge_assets::tools::{self, Asset};
use std::f64::consts::PI;
use toml::Spanned;

/// Joint positions of the hand on the free base (6 base joints + 24 hand joints).
pub(crate) const FREE_BASE_QPOS: usize = 30;

/// Joint positions of the hand on a fixed forearm.
pub(crate) const FIXED_BASE_QPOS: usize = 24;

/// Degrees to radians, in the order the tool tasks' constants are written (`30.0 * PI / 180.0`).
pub(crate) fn radians(deg: f64) -> f64 {
    deg * PI / 180.0
}

/// Whether the robot stands on the free base (true) or a fixed forearm.
pub(crate) fn free_base(src: &Source, f: &TaskFile) -> Result<bool, TaskFileError> {
    if let Some(h) = &f.robot.hand
        && h.get_ref() != "adroit"
    {
        return Err(src.err(
            h.span(),
            "robot.hand",
            format!("unknown hand '{}'; known hands: adroit", h.get_ref()),
        ));
    }
    match f
        .robot
        .base
        .as_ref()
        .map(|b| (b.get_ref().as_str(), b.span()))
    {
        None | Some(("free", _)) => Ok(true),
        Some(("fixed", _)) => Ok(false),
        Some((other, span)) => Err(src.err(
            span,
            "robot.base",
            format!("unknown base '{other}'; known bases: free (6-DoF servo base), fixed"),
        )),
    }
}

/// A length or threshold that must be finite and >= 0.
pub(crate) fn non_negative(
    src: &Source,
    v: &Spanned<f64>,
    key: &str,
) -> Result<f64, TaskFileError> {
    let x = *v.get_ref();
    if !(x.is_finite() && x >= 0.0) {
        return Err(src.err(
            v.span(),
            key,
            format!("must be a finite number >= 0, got {x}"),
        ));
    }
    Ok(x)
}

/// Whether exactly one of the alternatives of a key is given.
pub(crate) fn exactly_one(given: &[bool]) -> bool {
    given.iter().filter(|g| **g).count() == 1
}

/// The object's yaw (rad).
pub(crate) fn yaw(src: &Source, o: &ObjectDef, key: &str) -> Result<f64, TaskFileError> {
    match (o.yaw, o.yaw_deg) {
        (Some(_), Some(_)) => Err(src.err(
            object_span(o),
            key,
            "give yaw (radians) or yaw_deg, not both",
        )),
        (Some(y), None) => Ok(y),
        (None, Some(d)) => Ok(radians(d)),
        (None, None) => Ok(0.0),
    }
}

pub(crate) fn object_span(o: &ObjectDef) -> std::ops::Range<usize> {
    o.name
        .as_ref()
        .or(o.asset.as_ref())
        .or(o.mesh.as_ref())
        .map_or(0..0, |s| s.span())
}

/// The object's body name.
pub(crate) fn object_name(o: &ObjectDef) -> String {
    o.name
        .as_ref()
        .or(o.asset.as_ref())
        .map(|s| s.get_ref().clone())
        .unwrap_or_else(|| "mesh".into())
}

/// How an object is named in errors: `object 'pan'`.
pub(crate) fn object_key(o: &ObjectDef) -> String {
    format!("object '{}'", object_name(o))
}

/// Builds an object's asset (a built-in one with its parameters, or a user mesh decomposed
/// into convex parts), named and fixed as the file says.
pub(crate) fn build_asset(src: &Source, o: &ObjectDef) -> Result<Asset, TaskFileError> {
    let key = object_key(o);
    let mut asset = match (&o.asset, &o.mesh) {
        (Some(kind), None) => {
            let mut params = Vec::new();
            if let Some(p) = &o.params {
                for (k, v) in p.get_ref() {
                    let x = match v {
                        toml::Value::Float(x) => *x,
                        toml::Value::Integer(i) => *i as f64,
                        _ => {
                            return Err(src.err(
                                p.span(),
                                format!("{key}: params.{k}"),
                                format!("must be a number, got {v}"),
                            ));
                        }
                    };
                    params.push((k.as_str(), x));
                }
            }
            tools::build(kind.get_ref(), &params).map_err(|e| {
                let span = match (&e, &o.params) {
                    (tools::AssetError::Unknown(_), _) | (_, None) => kind.span(),
                    (_, Some(p)) => p.span(),
                };
                src.err(span, format!("{key}: asset"), e.to_string())
            })?
        }
        (None, Some(mesh)) => mesh_asset(src, o, mesh)?,
        _ => {
            return Err(src.err(
                object_span(o),
                key,
                "needs exactly one of asset = \"NAME\" (see `dexforge asset --list`) or mesh = \"FILE.stl\" (or .obj)",
            ));
        }
    };
    if let Some(n) = &o.name {
        rename(&mut asset, n.get_ref());
    }
    if let Some(fixed) = o.fixed {
        asset.free = !fixed;
    }
    Ok(asset)
}

/// Renames an asset's body, geoms, free joint and sites (`cup_mouth` of a cup named `mug`
/// becomes `mug_mouth`), so that two objects of one kind do not share names.
fn rename(asset: &mut Asset, name: &str) {
    let old = std::mem::replace(&mut asset.name, name.to_string());
    if old == name {
        return;
    }
    for (site, _) in &mut asset.sites {
        *site = match site.strip_prefix(&format!("{old}_")) {
            Some(rest) => format!("{name}_{rest}"),
            None => format!("{name}_{site}"),
        };
    }
}

/// A user's mesh (STL, binary or ASCII, or OBJ), scaled, decomposed into convex parts of one density.
fn mesh_asset(src: &Source, o: &ObjectDef, mesh: &Spanned<String>) -> Result<Asset, TaskFileError> {
    use dexforge_assets::mesh::Mesh;
    let key = object_key(o);
    let path = src.asset_path(mesh, &format!("{key}: mesh"))?;
    let bytes = dexforge_io::read(&path, dexforge_io::MESH).map_err(|e| {
        src.err(
            mesh.span(),
            format!("{key}: mesh"),
            format!("{}: {e}", path.display()),
        )
    })?;
    let mut m = Mesh::from_file_bytes(&bytes, &path).map_err(|e| {
        src.err(
            mesh.span(),
            format!("{key}: mesh"),
            format!("{}: {e}", mesh.get_ref()),
        )
    })?;
    let scale = match &o.scale {
        Some(s) => non_negative(src, s, &format!("{key}: scale"))?,
        None => 1.0,
    };
    if scale == 0.0 {
        return Err(src.err(
            o.scale.as_ref().map_or(0..0, |s| s.span()),
            format!("{key}: scale"),
            "must be > 0",
        ));
    }
    for v in &mut m.vertices {
        for x in v.iter_mut() {
            *x *= scale;
        }
    }
    let density = match &o.density {
        Some(d) => non_negative(src, d, &format!("{key}: density"))?,
        None => 1000.0,
    };
    let hulls = decomposed(src, o, mesh, &m)?;
    if hulls.is_empty() {
        return Err(src.err(
            mesh.span(),
            format!("{key}: mesh"),
            "the decomposition found no solid part (is the mesh closed?)",
        ));
    }
    let material = tools::Material {
        name: "user",
        density,
        rgba: [0.7, 0.7, 0.72, 1.0],
    };
    let name = object_name(o);
    Ok(Asset {
        name: name.clone(),
        parts: hulls
            .into_iter()
            .enumerate()
            .map(|(i, mesh)| tools::Part {
                name: format!("hull{i}"),
                mesh,
                material,
                shape: tools::Shape::Mesh,
                pos: [0.0; 3],
                rot: dexforge_mjcf::math::Mat3::identity(),
            })
            .collect(),
        sites: Vec::new(),
        free: true,
        params: Vec::new(),
        solref: None,
    })
}

/// A user mesh's convex parts, as its `decompose` key says (default `"auto"`).
fn decomposed(
    src: &Source,
    o: &ObjectDef,
    mesh: &Spanned<String>,
    m: &dexforge_assets::mesh::Mesh,
) -> Result<Vec<dexforge_assets::mesh::Mesh>, TaskFileError> {
    use super::format::Decompose;
    use dexforge_assets::decompose as d;
    let key = object_key(o);
    let (how, span) = match &o.decompose {
        Some(v) => (v.get_ref().clone(), v.span()),
        None => (Decompose::Auto(None), mesh.span()),
    };
    let at =
        |e: d::DecomposeError| src.err(span.clone(), format!("{key}: decompose"), e.to_string());
    match how {
        Decompose::Auto(None) => d::auto(m, d::MAX_HULLS).map_err(at),
        Decompose::Auto(Some(n)) if n >= 1 => d::auto(m, n.min(d::MAX_HULLS as i64) as u32).map_err(at),
        Decompose::Auto(Some(n)) => Err(src.err(
            span.clone(),
            format!("{key}: decompose"),
            format!("at most {n} hulls: give at least 1"),
        )),
        Decompose::Vhacd => d::vhacd(m, 64).map_err(at),
        Decompose::Coacd => d::coacd(m, 0.05, &d::coacd_library()).map_err(at),
        Decompose::Whole => {
            d::check_input(m).map_err(at)?;
            Ok(vec![m.clone()])
        }
        Decompose::Unknown(other) => Err(src.err(
            span.clone(),
            format!("{key}: decompose"),
            format!(
                "unknown method '{other}'; known: \"auto\" (a convex mesh kept whole, another split by V-HACD), \"vhacd\", \"coacd\", false (the mesh as one part), or N (auto with at most N hulls)"
            ),
        )),
    }
}

/// Where an object resting in a cup goes: its lean about the cup's y axis and its origin in
/// the cup's frame; errors unless `holder` is a cup and `asset` has a handle radius.
pub(crate) fn rest_pose(
    src: &Source,
    o: &ObjectDef,
    holder: &Asset,
    asset: &Asset,
) -> Result<(f64, [f64; 3]), TaskFileError> {
    let ok = ["radius", "wall", "height"]
        .iter()
        .all(|p| holder.param(p).is_some())
        && asset.param("handle_radius").is_some();
    if !ok {
        let span = o.rest_in.as_ref().map_or(0..0, |r| r.span());
        return Err(src.err(
            span,
            format!("{}: rest_in", object_key(o)),
            "rest_in needs a cup (an object with radius, wall and height) and an object with a handle_radius (a brush)",
        ));
    }
    Ok(crate::tool_scene::resting_pose(holder, asset))
}

/// The index of the object `holder` names, which must come before object `before`
/// (`key` names the object in errors).
pub(crate) fn find_holder(
    src: &Source,
    f: &TaskFile,
    holder: &Spanned<String>,
    before: usize,
    key: &str,
) -> Result<usize, TaskFileError> {
    f.object[..before]
        .iter()
        .position(|o| &object_name(o) == holder.get_ref())
        .ok_or_else(|| {
            src.err(
                holder.span(),
                format!("{key}: rest_in"),
                format!("no object named '{}' before this one", holder.get_ref()),
            )
        })
}

/// The quaternion of a yaw about z followed by a lean about the turned y axis.
pub(crate) fn yaw_then_lean(yaw: f64, lean: f64) -> [f64; 4] {
    let (sz, cz) = (yaw / 2.0).sin_cos();
    let (sy, cy) = (lean / 2.0).sin_cos();
    [cz * cy, -sz * sy, cz * sy, sz * cy]
}
