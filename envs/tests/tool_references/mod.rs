//! The Rust references of the four tool tasks (pan, brush, drill, iron). The live tasks are
//! the shipped task files `envs/tasks/*.toml`; these modules are the tasks as first written in
//! Rust, kept only so that the files are tested against them bit for bit (the test at the end).
//! Compiled into the envs crate's own tests, as they build on its crate-private scene helpers.
//!
//! Shared design: the scene of [`crate::tool_scene`]; cameras `left`, `right`, `top`; horizon
//! 750 control steps; Gaussian action noise of sigma 0.05 by default; tool pose randomised at
//! reset (xy within +/-0.08 m of nominal, yaw within +/-30 degrees).

pub mod brush;
pub mod drill;
pub mod iron;
pub mod pan;

use crate::math::Vec3;
use crate::rng::Rng;
use crate::tool_scene::{look_at, robot_scene};
use dexforge_mjcf::{Mjcf, Result};

/// Half range of the tool's initial xy offset from its nominal position (m).
pub const POSITION_JITTER: f64 = 0.08;
/// Half range of the tool's initial yaw offset (rad): 30 degrees.
pub const YAW_JITTER: f64 = 30.0 * std::f64::consts::PI / 180.0;
/// Episode length in control steps.
pub const HORIZON: usize = 750;
/// Default action noise (normalised units).
pub const ACTION_NOISE: f64 = 0.05;
/// Cameras of every tool task.
pub const CAMERAS: &[&str] = &["left", "right", "top"];

/// The shared part of every tool-task scene.
pub(crate) fn base_scene(model: &str) -> Result<Mjcf> {
    let focus = [0.0, 0.05, 0.05];
    let cameras = [
        look_at("left", [-0.75, -0.6, 0.65], focus),
        look_at("right", [0.75, -0.6, 0.65], focus),
        look_at("top", [0.0, 0.05, 1.2], focus),
    ];
    robot_scene(model, cameras, true)
}

/// Builds procedural asset `name` with its default parameters and places it on the table at
/// `xy` (its base on the table top) turned by `yaw`; returns the built asset.
pub(crate) fn place(
    m: &mut Mjcf,
    name: &str,
    xy: [f64; 2],
    yaw: f64,
) -> std::result::Result<dexforge_assets::tools::Asset, crate::EnvError> {
    place_at(
        m,
        dexforge_assets::tools::build(name, &[])?,
        [xy[0], xy[1], 0.0],
        yaw,
    )
}

/// Places a built asset at `pos` turned by `yaw`; returns it.
pub(crate) fn place_at(
    m: &mut Mjcf,
    asset: dexforge_assets::tools::Asset,
    pos: [f64; 3],
    yaw: f64,
) -> std::result::Result<dexforge_assets::tools::Asset, crate::EnvError> {
    asset.add_to(m, pos, yaw)?;
    Ok(asset)
}

/// Draws a tool pose: nominal xy plus uniform jitter, nominal yaw plus uniform jitter.
pub(crate) fn jitter(rng: &mut Rng, xy: [f64; 2], yaw: f64) -> ([f64; 2], f64) {
    let dx = rng.uniform(-POSITION_JITTER, POSITION_JITTER);
    let dy = rng.uniform(-POSITION_JITTER, POSITION_JITTER);
    let dyaw = rng.uniform(-YAW_JITTER, YAW_JITTER);
    ([xy[0] + dx, xy[1] + dy], yaw + dyaw)
}

/// Ids every tool task reads, for the shared observation.
pub(crate) struct Common {
    pub grasp: usize,
    pub tool: usize,
    pub handle: usize,
    pub tool_point: usize,
}

impl Common {
    pub fn bind(
        model: &dexforge_mjcf::mujoco_rs::prelude::MjModel,
        tool: &str,
        handle: &str,
        point: &str,
    ) -> std::result::Result<Self, crate::EnvError> {
        use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase as O;
        Ok(Common {
            grasp: crate::task::id(model, O::mjOBJ_SITE, "S_grasp")?,
            tool: crate::task::id(model, O::mjOBJ_BODY, tool)?,
            handle: crate::task::id(model, O::mjOBJ_SITE, handle)?,
            tool_point: crate::task::id(model, O::mjOBJ_SITE, point)?,
        })
    }

    /// The tool tasks' observation (52 values): qpos of the base and hand (30), palm xyz,
    /// tool xyz, tool quaternion, handle xyz, palm - handle, goal point xyz, tool point -
    /// goal point. The tool point and goal point are task-specific (pan bottom and plate
    /// centre, brush tip and board face, bit tip and board face, iron bottom and nearest
    /// leg marker).
    pub fn observe(&self, d: &crate::task::Data, goal: [f64; 3], out: &mut [f64]) {
        let mut put = crate::task::writer(out);
        put(&d.qpos()[..30]);
        let palm = d.site_xpos()[self.grasp];
        let handle = d.site_xpos()[self.handle];
        let point = d.site_xpos()[self.tool_point];
        put(&palm);
        put(&d.xpos()[self.tool]);
        put(&d.xquat()[self.tool]);
        put(&handle);
        put((Vec3::from(palm) - Vec3::from(handle)).as_slice());
        put(&goal);
        put((Vec3::from(point) - Vec3::from(goal)).as_slice());
    }

    /// The names of [`Common::observe`]'s values, as the task files name them; `goal` names
    /// the goal point.
    pub fn observation_names(
        &self,
        model: &dexforge_mjcf::mujoco_rs::prelude::MjModel,
        goal: &str,
    ) -> Vec<String> {
        use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase as O;
        let name = |ty: O, i: usize| model.id_to_name(ty, i).unwrap_or("").to_string();
        let (tool, handle) = (
            name(O::mjOBJ_BODY, self.tool),
            name(O::mjOBJ_SITE, self.handle),
        );
        let mut out = crate::names::qpos_names(model);
        out.truncate(30);
        out.extend(crate::names::xyz(&name(O::mjOBJ_SITE, self.grasp)));
        out.extend(crate::names::xyz(&tool));
        out.extend(crate::names::quat(&tool));
        out.extend(crate::names::xyz(&handle));
        out.extend(crate::names::xyz(&format!("S_grasp_minus_{handle}")));
        out.extend(crate::names::xyz(goal));
        let point = name(O::mjOBJ_SITE, self.tool_point);
        out.extend(crate::names::xyz(&format!("{point}_minus_{goal}")));
        out
    }

    /// Distance from the palm site to the handle site.
    pub fn palm_to_handle(&self, d: &crate::task::Data) -> f64 {
        crate::math::dist(d.site_xpos()[self.grasp], d.site_xpos()[self.handle])
    }
}

/// The tool tasks' shaped reward, from the observation: minus the palm-to-handle distance,
/// minus the tool point's distance to its goal point (pan bottom to plate centre, brush tip
/// and bit tip to the board face, iron bottom to the nearest leg marker), plus 10 when the
/// per-step goal holds. Both distances are in metres, so reaching and placing weigh alike.
pub fn shaped_reward(r: &crate::task::RewardContext<'_>) -> f64 {
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    // Observation layout (see `Common::observe`): palm - handle at 43..46, point - goal at 49..52.
    let reward = -norm(&r.obs[43..46]) - norm(&r.obs[49..52]);
    if r.goal { reward + 10.0 } else { reward }
}

/// Observation length of every tool task.
pub const OBS_DIM: usize = 52;

/// A tool task's numbers: what differs between the four is the name, the summary and the
/// episode success rule.
pub(crate) const fn tool_spec(
    name: &'static str,
    summary: &'static str,
    success: crate::task::SuccessRule,
) -> crate::task::TaskSpec {
    crate::task::TaskSpec {
        name,
        summary,
        family: crate::task::Family::Tool,
        action_dim: 30,
        obs_dim: OBS_DIM,
        proprio_dim: 30,
        horizon: HORIZON,
        success,
        frame_skip: 5,
        action_noise: ACTION_NOISE,
        cameras: CAMERAS,
        reference: None,
    }
}

/// Steps on which the goal must hold for episode success (pan, brush, drill).
pub const GOAL_STEPS: usize = 10;

/// Palm-to-handle distance (m) within which the hand counts as holding the tool.
pub const PALM_NEAR_HANDLE: f64 = 0.08;
