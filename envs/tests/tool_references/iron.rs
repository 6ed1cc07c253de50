//! Iron: grasp the clothes iron by the handle and slide it along the right leg of the pants.
//! A leg marker counts as visited when the iron's bottom site passes within
//! [`MARKER_DISTANCE`] m of it while the palm site is within [`super::PALM_NEAR_HANDLE`] m of
//! the handle site. Per-step goal: at least [`MARKERS_NEEDED`] of the 8 markers visited so far
//! in the episode. Episode success: the third distinct marker is reached while grasped (the
//! goal holds on at least one step).
//!
//! The iron starts nose (and handle) along x, across the fingers of the hand as it comes over
//! the table, and is slid along the leg (along y) sideways.

use super::{Common, PALM_NEAR_HANDLE, jitter};
use crate::EnvError;
use crate::rng::Rng;
use crate::task::{Condition, Data, TaskLogic, TaskSpec, id};
use crate::tool_scene::set_free;
use dexforge_assets::tools::LEG_MARKERS;
use dexforge_mjcf::Mjcf;
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};

/// Iron-bottom to marker distance (m) that counts as passing over the marker.
pub const MARKER_DISTANCE: f64 = 0.03;
/// Distinct markers to visit.
pub const MARKERS_NEEDED: usize = 3;
/// Nominal iron position (xy).
pub const IRON_XY: [f64; 2] = [-0.2, -0.1];
/// Nominal iron yaw: nose towards +x, so that the handle lies across the fingers of the
/// hand as it comes over the table. (Nose towards +y, the handle ran along the fingers; the
/// base cannot turn the hand a quarter turn about the vertical: ARRy stops at 1.2 rad, and
/// turning about the forearm's origin swings the palm 0.4 m sideways, past the x slide.)
pub const IRON_YAW: f64 = 0.0;
/// Pants position (xy).
pub const PANTS_XY: [f64; 2] = [0.08, 0.08];

/// The iron task's numbers.
pub const SPEC: TaskSpec = super::tool_spec(
    "iron",
    "grasp the iron by the handle and slide it along the right leg of the pants",
    crate::task::SuccessRule::Once,
);

/// The iron task's registry entry.
pub fn entry() -> crate::task::TaskEntry {
    crate::task::TaskEntry::new(SPEC, scene, Iron::bind)
}

/// The iron scene.
pub fn scene() -> Result<Mjcf, EnvError> {
    let mut m = super::base_scene("dexforge-iron")?;
    super::place(&mut m, "pants", PANTS_XY, 0.0)?;
    super::place(&mut m, "iron", IRON_XY, IRON_YAW)?;
    Ok(m)
}

/// Iron logic bound to a compiled scene.
pub struct Iron {
    common: Common,
    markers: Vec<usize>,
    free: usize,
}

impl Iron {
    /// Resolves the ids the task reads.
    pub fn bind(model: &MjModel) -> Result<Self, EnvError> {
        let markers = (0..LEG_MARKERS)
            .map(|k| id(model, MjtObjBase::mjOBJ_SITE, &format!("leg_marker_{k}")))
            .collect::<Result<_, _>>()?;
        Ok(Iron {
            common: Common::bind(model, "iron", "iron_handle", "iron_bottom")?,
            markers,
            free: crate::tool_scene::free_adr(model, "iron_free")?,
        })
    }

    fn nearest_marker(&self, d: &Data) -> (usize, f64) {
        let bottom = d.site_xpos()[self.common.tool_point];
        self.markers
            .iter()
            .enumerate()
            .map(|(k, &m)| (k, crate::math::dist(bottom, d.site_xpos()[m])))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .expect("8 markers")
    }
}

impl TaskLogic for Iron {
    /// The shared shaped reward plus one per marker visited so far.
    fn dense_reward(&self, r: &crate::task::RewardContext<'_>) -> f64 {
        super::shaped_reward(r) + r.conditions.get(1).map_or(0.0, |c| c.value)
    }

    fn initial_qpos(&self, rng: &mut Rng, _params: &[Vec<f64>], qpos: &mut [f64]) {
        let (xy, yaw) = jitter(rng, IRON_XY, IRON_YAW);
        set_free(qpos, self.free, [xy[0], xy[1], 0.0], yaw);
    }

    fn observation_names(&self, model: &MjModel) -> Option<Vec<String>> {
        Some(self.common.observation_names(model, "nearest_marker"))
    }

    fn observe(&self, d: &Data, out: &mut [f64]) {
        let (k, _) = self.nearest_marker(d);
        self.common.observe(d, d.site_xpos()[self.markers[k]], out);
    }

    /// `memory` holds one visited flag per marker.
    fn conditions(&self, d: &Data, memory: &mut Vec<f64>) -> Vec<Condition> {
        memory.resize(LEG_MARKERS, 0.0);
        let palm = self.common.palm_to_handle(d);
        let grasped = palm < PALM_NEAR_HANDLE;
        let bottom = d.site_xpos()[self.common.tool_point];
        for (k, &m) in self.markers.iter().enumerate() {
            if grasped && crate::math::dist(bottom, d.site_xpos()[m]) < MARKER_DISTANCE {
                memory[k] = 1.0;
            }
        }
        let visited = memory.iter().filter(|v| **v > 0.0).count();
        vec![
            Condition {
                name: "palm_near_handle",
                holds: grasped,
                value: palm,
            },
            Condition {
                name: "markers_visited",
                holds: visited >= MARKERS_NEEDED,
                value: visited as f64,
            },
        ]
    }
}
