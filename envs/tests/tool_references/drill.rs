//! Drill: lift the electric drill and bring the bit against the board, a finger on the
//! trigger. Per-step goal: the index fingertip site within [`TRIGGER_DISTANCE`] m of the
//! trigger site, and the bit-tip site within [`BIT_DISTANCE`] m in front of the board's
//! front face (and inside its outline). Episode success: the goal holds on at least 10 steps.

use super::GOAL_STEPS;
use super::{Common, jitter};
use crate::EnvError;
use crate::rng::Rng;
use crate::task::{Condition, Data, TaskLogic, TaskSpec, id};
use crate::tool_scene::set_free;
use dexforge_assets::tools;
use dexforge_mjcf::Mjcf;
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};

/// Index-fingertip to trigger distance (m) within which the finger is on the trigger.
pub const TRIGGER_DISTANCE: f64 = 0.03;
/// Bit-tip distance (m) in front of the board's face within which the bit is against it.
pub const BIT_DISTANCE: f64 = 0.02;
/// How far (m) behind the face plane the bit tip may be (contact penetration).
pub const BEHIND_TOLERANCE: f64 = 0.005;
/// Nominal drill position (xy).
pub const DRILL_XY: [f64; 2] = [-0.05, -0.14];
/// Nominal drill yaw: the bit points towards +y, at the board.
pub const DRILL_YAW: f64 = std::f64::consts::FRAC_PI_2;
/// Board position (xy).
pub const BOARD_XY: [f64; 2] = [0.0, 0.25];

/// The drill task's numbers.
pub const SPEC: TaskSpec = super::tool_spec(
    "drill",
    "lift the drill and bring the bit against the board, finger on the trigger",
    crate::task::SuccessRule::AtLeast(GOAL_STEPS),
);

/// The drill task's registry entry.
pub fn entry() -> crate::task::TaskEntry {
    crate::task::TaskEntry::new(SPEC, scene, Drill::bind)
}

/// The drill scene.
pub fn scene() -> Result<Mjcf, EnvError> {
    let mut m = super::base_scene("dexforge-drill")?;
    super::place(&mut m, "board", BOARD_XY, 0.0)?;
    super::place(&mut m, "drill", DRILL_XY, DRILL_YAW)?;
    Ok(m)
}

/// Where a point is relative to a board's front face: distance in front of it (along the
/// face normal, -y of the board) and whether it lies within the face's outline.
pub(crate) fn in_front_of_face(
    d: &Data,
    face_site: usize,
    half: [f64; 2],
    p: [f64; 3],
) -> (f64, bool) {
    let c = d.site_xpos()[face_site];
    let r = d.site_xmat()[face_site]; // row-major, columns are the site's axes in world
    let v = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
    let local = |k: usize| r[k] * v[0] + r[3 + k] * v[1] + r[6 + k] * v[2];
    (
        -local(1),
        local(0).abs() <= half[0] && local(2).abs() <= half[1],
    )
}

/// Half width and half height of the board's front face.
pub(crate) fn face_half(board: &tools::Asset) -> [f64; 2] {
    // Built assets carry every parameter of their kind.
    let p = |n: &str| {
        board
            .param(n)
            .expect("a built asset has all its parameters")
    };
    [p("width") / 2.0, p("height") / 2.0]
}

/// Drill logic bound to a compiled scene.
pub struct Drill {
    common: Common,
    face: usize,
    fftip: usize,
    trigger: usize,
    free: usize,
    face_half: [f64; 2],
}

impl Drill {
    /// Resolves the ids the task reads.
    pub fn bind(model: &MjModel) -> Result<Self, EnvError> {
        let board = tools::build("board", &[])?;
        Ok(Drill {
            common: Common::bind(model, "drill", "drill_handle", "drill_bit_tip")?,
            face: id(model, MjtObjBase::mjOBJ_SITE, "board_face")?,
            fftip: id(model, MjtObjBase::mjOBJ_SITE, "S_fftip")?,
            trigger: id(model, MjtObjBase::mjOBJ_SITE, "drill_trigger")?,
            free: crate::tool_scene::free_adr(model, "drill_free")?,
            face_half: face_half(&board),
        })
    }
}

impl TaskLogic for Drill {
    fn dense_reward(&self, r: &crate::task::RewardContext<'_>) -> f64 {
        super::shaped_reward(r)
    }

    fn initial_qpos(&self, rng: &mut Rng, _params: &[Vec<f64>], qpos: &mut [f64]) {
        let (xy, yaw) = jitter(rng, DRILL_XY, DRILL_YAW);
        set_free(qpos, self.free, [xy[0], xy[1], 0.0], yaw);
    }

    fn observation_names(&self, model: &MjModel) -> Option<Vec<String>> {
        Some(self.common.observation_names(model, "board_face"))
    }

    fn observe(&self, d: &Data, out: &mut [f64]) {
        self.common.observe(d, d.site_xpos()[self.face], out);
    }

    fn conditions(&self, d: &Data, _memory: &mut Vec<f64>) -> Vec<Condition> {
        let finger = crate::math::dist(d.site_xpos()[self.fftip], d.site_xpos()[self.trigger]);
        let tip = d.site_xpos()[self.common.tool_point];
        let (ahead, inside) = in_front_of_face(d, self.face, self.face_half, tip);
        vec![
            Condition {
                name: "finger_on_trigger",
                holds: finger < TRIGGER_DISTANCE,
                value: finger,
            },
            Condition {
                name: "bit_on_board",
                holds: inside && (-BEHIND_TOLERANCE..=BIT_DISTANCE).contains(&ahead),
                value: ahead,
            },
        ]
    }
}
