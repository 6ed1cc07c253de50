//! Pan: lift the frying pan and place it on the stove's induction plate. Per-step goal: the
//! pan-bottom site within [`PLATE_XY`] m (horizontally) of the plate centre and between
//! [`BELOW_TOLERANCE`] below and [`PLATE_ABOVE`] m above the plate surface; the hand need not
//! touch the handle (a slight drop counts). Episode success: the goal holds on at least 10 steps.
//!
//! The pan is aluminium (0.74 kg). A 2 kg steel pan, held by the end of its handle, hangs
//! out of the Adroit hand's grip (its finger servos give at most about 1.6 N m) and rolls over
//! in transit: the scripted expert (dexforge-demos) places it from 14 of the seeds 0-29, the
//! aluminium pan from 26.

use super::GOAL_STEPS;
use super::{Common, jitter};
use crate::EnvError;
use crate::rng::Rng;
use crate::task::{Condition, Data, TaskLogic, TaskSpec, id};
use crate::tool_scene::set_free;
use dexforge_mjcf::Mjcf;
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};

/// Horizontal distance (m) from pan bottom to plate centre within which the pan is on target.
pub const PLATE_XY: f64 = 0.05;
/// Height (m) above the plate surface within which the pan counts as placed.
pub const PLATE_ABOVE: f64 = 0.02;
/// Depth (m) below the plate surface still accepted (contact penetration).
pub const BELOW_TOLERANCE: f64 = 0.005;
/// Nominal pan position (xy) and yaw (handle towards -x).
pub const PAN_XY: [f64; 2] = [-0.08, -0.1];
/// Nominal pan yaw (rad).
pub const PAN_YAW: f64 = std::f64::consts::PI;
/// Stove position (xy).
pub const STOVE_XY: [f64; 2] = [0.22, 0.25];

/// The pan task's numbers.
pub const SPEC: TaskSpec = super::tool_spec(
    "pan",
    "lift the pan and place it on the stove's induction plate",
    crate::task::SuccessRule::AtLeast(GOAL_STEPS),
);

/// The pan task's registry entry.
pub fn entry() -> crate::task::TaskEntry {
    crate::task::TaskEntry::new(SPEC, scene, Pan::bind)
}

/// The pan scene.
pub fn scene() -> Result<Mjcf, EnvError> {
    let mut m = super::base_scene("dexforge-pan")?;
    super::place(&mut m, "stove", STOVE_XY, 0.0)?;
    super::place(&mut m, "pan", PAN_XY, PAN_YAW)?;
    Ok(m)
}

/// Pan logic bound to a compiled scene.
pub struct Pan {
    common: Common,
    plate: usize,
    free: usize,
}

impl Pan {
    /// Resolves the ids the task reads.
    pub fn bind(model: &MjModel) -> Result<Self, EnvError> {
        Ok(Pan {
            common: Common::bind(model, "pan", "pan_handle", "pan_bottom")?,
            plate: id(model, MjtObjBase::mjOBJ_SITE, "plate_center")?,
            free: crate::tool_scene::free_adr(model, "pan_free")?,
        })
    }
}

impl TaskLogic for Pan {
    fn dense_reward(&self, r: &crate::task::RewardContext<'_>) -> f64 {
        super::shaped_reward(r)
    }

    fn initial_qpos(&self, rng: &mut Rng, _params: &[Vec<f64>], qpos: &mut [f64]) {
        let (xy, yaw) = jitter(rng, PAN_XY, PAN_YAW);
        set_free(qpos, self.free, [xy[0], xy[1], 0.0], yaw);
    }

    fn observation_names(&self, model: &MjModel) -> Option<Vec<String>> {
        Some(self.common.observation_names(model, "plate_center"))
    }

    fn observe(&self, d: &Data, out: &mut [f64]) {
        self.common.observe(d, d.site_xpos()[self.plate], out);
    }

    fn conditions(&self, d: &Data, _memory: &mut Vec<f64>) -> Vec<Condition> {
        // One rule for "a pan on a plate", the twin's.
        crate::twin::pan::plate_conditions(
            d.site_xpos()[self.common.tool_point],
            d.site_xpos()[self.plate],
        )
        .to_vec()
    }
}
