//! Brush: take the paint brush out of the cup and stroke it onto the board. Per-step goal: a
//! contact between the brush-tip geom and the board's front-face geom, with the palm site
//! within [`super::PALM_NEAR_HANDLE`] m of the brush-handle site. Episode success: the goal
//! holds on at least 10 steps. The cup is heavy and stays where it stands (a fixture, its
//! pose randomised at reset); the brush rests in it, leaning on the rim.

use super::GOAL_STEPS;
use super::{Common, PALM_NEAR_HANDLE, jitter};
use crate::EnvError;
use crate::rng::Rng;
use crate::task::{Condition, Data, StateKey, Target, TaskLogic, TaskSpec, id};
use crate::tool_scene::resting_pose;
use dexforge_assets::tools;
use dexforge_mjcf::Mjcf;
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};

const STATE_KEYS: &[StateKey] = &[
    StateKey {
        key: "cup_pos",
        target: Target::BodyPos("cup"),
    },
    StateKey {
        key: "cup_quat",
        target: Target::BodyQuat("cup"),
    },
];

/// Nominal cup position (xy); the brush rests in it.
pub const CUP_XY: [f64; 2] = [-0.12, -0.05];
/// Board position (xy); its front face looks towards -y.
pub const BOARD_XY: [f64; 2] = [0.12, 0.22];

/// The brush task's numbers.
pub const SPEC: TaskSpec = super::tool_spec(
    "brush",
    "take the brush out of the cup and stroke it onto the board",
    crate::task::SuccessRule::AtLeast(GOAL_STEPS),
);

/// The brush task's registry entry.
pub fn entry() -> crate::task::TaskEntry {
    crate::task::TaskEntry::new(SPEC, scene, Brush::bind)
}

/// The brush scene.
pub fn scene() -> Result<Mjcf, EnvError> {
    let mut m = super::base_scene("dexforge-brush")?;
    super::place(&mut m, "board", BOARD_XY, 0.0)?;
    let mut cup = tools::build("cup", &[])?;
    cup.free = false;
    let cup = super::place_at(&mut m, cup, [CUP_XY[0], CUP_XY[1], 0.0], 0.0)?;
    let brush = tools::build("brush", &[])?;
    let (lean, o) = resting_pose(&cup, &brush);
    super::place_at(
        &mut m,
        brush,
        [CUP_XY[0] + o[0], CUP_XY[1] + o[1], o[2]],
        0.0,
    )?;
    let b = m
        .find_mut(dexforge_mjcf::Kind::Body, "brush")
        .expect("just added");
    b.set_orientation(dexforge_mjcf::Orientation::AxisAngle([0.0, 1.0, 0.0, lean]));
    Ok(m)
}

/// Brush logic bound to a compiled scene.
pub struct Brush {
    common: Common,
    face: usize,
    tip_geom: usize,
    front_geom: usize,
    brush_free: usize,
    /// The brush's resting pose in the cup's frame: lean and origin.
    rest: (f64, [f64; 3]),
}

impl Brush {
    /// Resolves the ids the task reads.
    pub fn bind(model: &MjModel) -> Result<Self, EnvError> {
        let cup = tools::build("cup", &[])?;
        let brush = tools::build("brush", &[])?;
        Ok(Brush {
            common: Common::bind(model, "brush", "brush_handle", "brush_tip")?,
            face: id(model, MjtObjBase::mjOBJ_SITE, "board_face")?,
            tip_geom: id(model, MjtObjBase::mjOBJ_GEOM, "brush_tip")?,
            front_geom: id(model, MjtObjBase::mjOBJ_GEOM, "board_front")?,
            brush_free: crate::tool_scene::free_adr(model, "brush_free")?,
            rest: resting_pose(&cup, &brush),
        })
    }
}

/// Is there a contact between geoms `a` and `b`?
pub(crate) fn touching(d: &Data, a: usize, b: usize) -> bool {
    d.contact().iter().any(|c| {
        let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
        (g1 == a && g2 == b) || (g1 == b && g2 == a)
    })
}

impl TaskLogic for Brush {
    fn dense_reward(&self, r: &crate::task::RewardContext<'_>) -> f64 {
        super::shaped_reward(r)
    }

    fn state_keys(&self) -> &'static [StateKey] {
        STATE_KEYS
    }

    /// The cup's pose: position jittered in xy, yaw jittered.
    fn randomise(&self, rng: &mut Rng) -> Vec<Vec<f64>> {
        let (xy, yaw) = jitter(rng, CUP_XY, 0.0);
        vec![
            vec![xy[0], xy[1], 0.0],
            vec![(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()],
        ]
    }

    /// The brush rests in the cup wherever the cup stands.
    fn initial_qpos(&self, _rng: &mut Rng, params: &[Vec<f64>], qpos: &mut [f64]) {
        let xy = [params[0][0], params[0][1]];
        let yaw = 2.0 * params[1][3].atan2(params[1][0]);
        let (lean, o) = self.rest;
        let (s, c) = yaw.sin_cos();
        let pos = [
            xy[0] + c * o[0] - s * o[1],
            xy[1] + s * o[0] + c * o[1],
            o[2],
        ];
        // Orientation: yaw about z, then the lean about the cup's y axis.
        let (sz, cz) = (yaw / 2.0).sin_cos();
        let (sy, cy) = (lean / 2.0).sin_cos();
        let q = [cz * cy, -sz * sy, cz * sy, sz * cy];
        qpos[self.brush_free..self.brush_free + 7]
            .copy_from_slice(&[pos[0], pos[1], pos[2], q[0], q[1], q[2], q[3]]);
    }

    fn observation_names(&self, model: &MjModel) -> Option<Vec<String>> {
        Some(self.common.observation_names(model, "board_face"))
    }

    fn observe(&self, d: &Data, out: &mut [f64]) {
        self.common.observe(d, d.site_xpos()[self.face], out);
    }

    fn conditions(&self, d: &Data, _memory: &mut Vec<f64>) -> Vec<Condition> {
        let touch = touching(d, self.tip_geom, self.front_geom);
        let palm = self.common.palm_to_handle(d);
        vec![
            Condition {
                name: "tip_on_board",
                holds: touch,
                value: touch as u8 as f64,
            },
            Condition {
                name: "palm_near_handle",
                holds: palm < PALM_NEAR_HANDLE,
                value: palm,
            },
        ]
    }
}
