//! From a parsed task file to a registry entry: the task's numbers, its scene builder (the
//! robot, the objects, the extra sites) and its binder (the logic of [`super::logic`]).

use super::format::TaskFile;
use super::objects::{
    FIXED_BASE_QPOS, FREE_BASE_QPOS, build_asset, exactly_one, find_holder, free_base,
    non_negative, object_key, object_name, object_span, rest_pose, yaw,
};
use super::source::{Plan, Source};
use crate::EnvError;
use crate::error::TaskFileError;
use crate::task::TaskEntry;
use crate::task::{Family, SuccessRule, TaskSpec};
use dexforge_assets::tools::Asset;
use dexforge_mjcf::{Kind, Mjcf, Orientation, Site, SiteType};
use std::path::Path;
use std::sync::Arc;
use toml::Spanned;

fn leak(s: &str) -> &'static str {
    Box::leak(s.to_string().into_boxed_str())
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
    let parsed = super::source::parse(text, file)?;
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
                    Orientation::Quat(super::objects::yaw_then_lean(hy, lean))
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
