//! From a parsed task file to a registry entry: the task's numbers, its scene builder (the
//! robot, the objects, the extra sites) and its binder (the logic of [`super::logic`]).

use super::format::{ObjectDef, TaskFile};
use super::{Plan, Source, TaskFileError};
use crate::EnvError;
use crate::task::TaskEntry;
use crate::task::{Family, SuccessRule, TaskSpec};
use dexforge_assets::tools::{self, Asset};
use dexforge_mjcf::{Kind, Mjcf, Orientation, Site, SiteType};
use std::f64::consts::PI;
use std::path::Path;
use std::sync::Arc;
use toml::Spanned;

/// Joint positions of the hand on the free base (6 base joints + 24 hand joints).
pub(crate) const FREE_BASE_QPOS: usize = 30;
/// Joint positions of the hand on a fixed forearm.
pub(crate) const FIXED_BASE_QPOS: usize = 24;

fn leak(s: &str) -> &'static str {
    Box::leak(s.to_string().into_boxed_str())
}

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

fn count(src: &Source, v: &Spanned<i64>, key: &str, least: i64) -> Result<usize, TaskFileError> {
    if *v.get_ref() < least {
        return Err(src.err(
            v.span(),
            key,
            format!("must be at least {least}, got {}", v.get_ref()),
        ));
    }
    Ok(*v.get_ref() as usize)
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

/// The task's numbers, checked.
fn spec(src: &Source, f: &TaskFile, family: Family) -> Result<TaskSpec, TaskFileError> {
    let t = &f.task;
    let name = t.name.get_ref();
    let ident = |c: char| c.is_ascii_alphanumeric() || c == '-' || c == '_';
    if name.is_empty() || !name.chars().all(ident) {
        return Err(src.err(
            t.name.span(),
            "task.name",
            "must be non-empty ASCII letters, digits, '-' or '_'",
        ));
    }
    let horizon = count(src, &t.horizon, "task.horizon", 1)?;
    let frame_skip = match &t.frame_skip {
        Some(v) => count(src, v, "task.frame_skip", 1)?,
        None => 5,
    };
    let action_noise = match &t.action_noise {
        Some(v) => non_negative(src, v, "task.action_noise")?,
        None => 0.0,
    };
    let free = free_base(src, f)?;
    let robot_qpos = if free {
        FREE_BASE_QPOS
    } else {
        FIXED_BASE_QPOS
    };
    let obs_dim = super::logic::obs_len(src, f)?;
    let proprio_dim = match &t.proprio_dim {
        Some(v) => {
            let n = count(src, v, "task.proprio_dim", 0)?;
            if n > obs_dim {
                return Err(src.err(
                    v.span(),
                    "task.proprio_dim",
                    format!("{n} is longer than the observation ({obs_dim} values)"),
                ));
            }
            n
        }
        None => robot_qpos.min(obs_dim),
    };
    let s = f.success.get_ref();
    let rules = [
        s.at_least.is_some(),
        s.more_than.is_some(),
        s.once.is_some(),
    ];
    let success = match (s.at_least, s.more_than, s.once) {
        _ if !exactly_one(&rules) => {
            return Err(src.err(
                f.success.span(),
                "success",
                "needs exactly one of at_least = N, more_than = N, once = true",
            ));
        }
        (Some(n), _, _) if n >= 1 => SuccessRule::AtLeast(n as usize),
        (_, Some(n), _) if n >= 0 => SuccessRule::MoreThan(n as usize),
        (_, _, Some(true)) => SuccessRule::Once,
        _ => {
            return Err(src.err(
                f.success.span(),
                "success",
                "at_least must be >= 1, more_than >= 0, once true",
            ));
        }
    };
    let mut cameras: Vec<&'static str> = Vec::new();
    for c in &f.camera {
        if cameras.contains(&c.name.get_ref().as_str()) {
            return Err(src.err(
                c.name.span(),
                "camera.name",
                format!("a camera named '{}' already exists", c.name.get_ref()),
            ));
        }
        cameras.push(leak(c.name.get_ref()));
    }
    if f.condition.is_empty() {
        return Err(src.err(
            0..0,
            "condition",
            "the task needs at least one [[condition]]",
        ));
    }
    Ok(TaskSpec {
        name: leak(name),
        summary: leak(&t.summary),
        family,
        action_dim: robot_qpos,
        obs_dim,
        proprio_dim,
        horizon,
        success,
        frame_skip,
        cameras: Box::leak(cameras.into_boxed_slice()),
        action_noise,
        reference: None,
    })
}

/// The registry entry of a task file: its numbers checked now, its scene and names checked
/// when the scene is built and bound.
pub fn compile(text: &str, file: &str, dir: &Path, family: Family) -> Result<TaskEntry, EnvError> {
    let parsed = super::parse(text, file)?;
    let src = Source {
        file: file.into(),
        text: text.into(),
        dir: dir.to_path_buf(),
    };
    let spec = spec(&src, &parsed, family)?;
    let plan: Plan = Arc::new((src, parsed));
    let for_bind = plan.clone();
    Ok(TaskEntry::new(
        spec,
        move || Ok(scene(&plan)?),
        move |model| Ok(super::logic::FileTask::bind(&for_bind, model)?),
    ))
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

fn object_span(o: &ObjectDef) -> std::ops::Range<usize> {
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

/// Whether exactly one of the alternatives of a key is given.
pub(crate) fn exactly_one(given: &[bool]) -> bool {
    given.iter().filter(|g| **g).count() == 1
}

/// A site's MuJoCo shape and size, checked: as many sizes as the shape takes (one number is
/// every radius or half size of an ellipsoid or a box), each finite and >= 0; 1 cm when
/// none is given.
fn site_shape(
    src: &Source,
    s: &super::format::SiteDef,
    key: &str,
) -> Result<(SiteType, Vec<f64>), TaskFileError> {
    let (shape, wants, what) = match s.shape.as_ref().map(|t| t.get_ref().as_str()) {
        None | Some("sphere") => (SiteType::Sphere, 1, "a radius"),
        Some("capsule") => (SiteType::Capsule, 2, "[radius, half length]"),
        Some("cylinder") => (SiteType::Cylinder, 2, "[radius, half length]"),
        Some("ellipsoid") => (SiteType::Ellipsoid, 3, "[x, y, z] radii"),
        Some("box") => (SiteType::Box, 3, "[x, y, z] half sizes"),
        Some(other) => {
            let span = s.shape.as_ref().map_or(0..0, |t| t.span());
            return Err(src.err(
                span,
                format!("{key}: type"),
                format!(
                    "unknown site type '{other}'; known: sphere, capsule, ellipsoid, cylinder, box"
                ),
            ));
        }
    };
    let Some(size) = &s.size else {
        return Ok((shape, vec![0.01; wants]));
    };
    let mut v = size.get_ref().0.clone();
    if v.len() == 1 && wants == 3 {
        v = vec![v[0]; 3];
    }
    if v.len() != wants {
        return Err(src.err(
            size.span(),
            format!("{key}: size"),
            format!(
                "a {} site's size is {what} ({wants} number{}), got {} numbers",
                s.shape.as_ref().map_or("sphere", |t| t.get_ref().as_str()),
                if wants == 1 { "" } else { "s" },
                v.len()
            ),
        ));
    }
    for x in &v {
        non_negative(src, &Spanned::new(size.span(), *x), &format!("{key}: size"))?;
    }
    Ok((shape, v))
}

/// Builds the scene a task file describes.
pub(crate) fn scene(plan: &Plan) -> Result<Mjcf, TaskFileError> {
    let (src, f) = &**plan;
    let free = free_base(src, f)?;
    let cameras = f
        .camera
        .iter()
        .map(|c| crate::tool_scene::look_at(c.name.get_ref(), c.pos, c.look_at));
    let mut m = crate::tool_scene::robot_scene(
        &format!("dexforge-{}", f.task.name.get_ref()),
        cameras,
        free,
    )
    .map_err(|e| src.err(0..0, "robot", e.to_string()))?;
    let mut built: Vec<Asset> = Vec::new();
    for (i, o) in f.object.iter().enumerate() {
        let key = object_key(o);
        let asset = build_asset(src, o)?;
        if f.object[..i].iter().any(|p| object_name(p) == asset.name) {
            return Err(src.err(
                object_span(o),
                key,
                "an object of this name already exists; give it its own name = \"...\"",
            ));
        }
        let mjcf_err = |e: dexforge_assets::tools::AssetError| {
            src.err(object_span(o), key.clone(), e.to_string())
        };
        match &o.rest_in {
            None => {
                let y = yaw(src, o, &key)?;
                asset.add_to(&mut m, o.pos, y).map_err(mjcf_err)?;
            }
            Some(holder) => {
                let h = find_holder(src, f, holder, i, &key)?;
                let (lean, off) = rest_pose(src, o, &built[h], &asset)?;
                let hp = f.object[h].pos;
                let hy = yaw(src, &f.object[h], &key)?;
                let (s, c) = hy.sin_cos();
                let pos = [
                    hp[0] + c * off[0] - s * off[1],
                    hp[1] + s * off[0] + c * off[1],
                    hp[2] + off[2],
                ];
                asset.add_to(&mut m, pos, 0.0).map_err(mjcf_err)?;
                let b = m.find_mut(Kind::Body, &asset.name).expect("just added");
                b.set_orientation(if hy == 0.0 {
                    Orientation::AxisAngle([0.0, 1.0, 0.0, lean])
                } else {
                    Orientation::Quat(super::logic::yaw_then_lean(hy, lean))
                });
            }
        }
        built.push(asset);
    }
    for s in &f.site {
        let key = format!("site '{}'", s.name.get_ref());
        let (shape, size) = site_shape(src, s, &key)?;
        let mut site = Site::new(s.name.get_ref())
            .pos(s.pos)
            .rgba(s.rgba.unwrap_or([0.2, 0.8, 0.2, 0.5]))
            .size(&size);
        if s.shape.is_some() {
            site = site.shape(shape);
        }
        match &s.body {
            None => {
                m.worldbody().add(site);
            }
            Some(b) => {
                let body = m.find_mut(Kind::Body, b.get_ref()).ok_or_else(|| {
                    src.err(
                        b.span(),
                        format!("{key}: body"),
                        format!("the scene has no body '{}'", b.get_ref()),
                    )
                })?;
                body.push(site)
                    .map_err(|e| src.err(s.name.span(), key.clone(), e.to_string()))?;
            }
        }
    }
    Ok(m)
}
