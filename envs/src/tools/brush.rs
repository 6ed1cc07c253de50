//! Brush: take the paint brush out of the cup and stroke it onto the board. Per-step goal: a
//! contact between the brush-tip geom and the board's front-face geom, with the palm site
//! within [`super::PALM_NEAR_HANDLE`] m of the brush-handle site. Episode success: the goal
//! holds on at least 10 steps.

use super::pan::asset_err;
use super::{ACTION_NOISE, CAMERAS, Common, HORIZON, OBS_DIM, PALM_NEAR_HANDLE, jitter};
use crate::EnvError;
use crate::rng::Rng;
use crate::task::{Condition, Data, StateKey, TaskLogic, TaskSpec, id};
use dexforge_assets::tools;
use dexforge_mjcf::Mjcf;
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};

/// Nominal cup position (xy); the brush rests in it.
pub const CUP_XY: [f64; 2] = [-0.12, -0.05];
/// Board position (xy); its front face looks towards -y.
pub const BOARD_XY: [f64; 2] = [0.12, 0.22];

/// The brush task's numbers.
pub const SPEC: TaskSpec = TaskSpec {
    name: "brush",
    summary: "take the brush out of the cup and stroke it onto the board",
    action_dim: 30,
    obs_dim: OBS_DIM,
    proprio_dim: 30,
    horizon: HORIZON,
    success_steps: 9,
    frame_skip: 5,
    action_noise: ACTION_NOISE,
    cameras: CAMERAS,
};

/// How the brush rests in the cup: its base on the cup's floor against the wall, leaning
/// onto the opposite rim. Returns (lean angle about y, position of the brush origin) in the
/// cup's frame.
pub fn resting_pose(cup: &tools::Asset, brush: &tools::Asset) -> (f64, [f64; 3]) {
    let p = |a: &tools::Asset, n: &str| {
        a.params
            .iter()
            .find(|(k, _)| k == n)
            .map(|(_, v)| *v)
            .expect("param")
    };
    let (r_cup, wall, h) = (p(cup, "radius"), p(cup, "wall"), p(cup, "height"));
    let r = p(brush, "handle_radius");
    let r_in = r_cup - wall;
    let gap = 0.0005;
    // Origin (base centre) for a lean `t`: the base's lowest corner just above the floor and
    // its -x corner just off the wall.
    let origin = |t: f64| [-r_in + r * t.cos() + gap, 0.0, wall + r * t.sin() + gap];
    // Distance from the rim point to the handle's axis minus the handle radius.
    let clearance = |t: f64| {
        let o = origin(t);
        let a = [t.sin(), 0.0, t.cos()];
        let v = [r_in - o[0], 0.0, h - o[2]];
        (v[0] * a[2] - v[2] * a[0]).abs() - r
    };
    // The largest lean that still clears the rim (clearance falls as the lean grows): the
    // brush then rests on it.
    let (mut lo, mut hi) = (0.0, 1.2);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if clearance(mid) > gap {
            lo = mid
        } else {
            hi = mid
        }
    }
    (lo, origin(lo))
}

/// The brush scene.
pub fn scene() -> Result<Mjcf, EnvError> {
    let mut m = super::base_scene("dexforge-brush")?;
    let board = tools::build("board", &[]).map_err(asset_err)?;
    board
        .add_to(&mut m, [BOARD_XY[0], BOARD_XY[1], 0.0], 0.0)
        .map_err(asset_err)?;
    let cup = tools::build("cup", &[]).map_err(asset_err)?;
    cup.add_to(&mut m, [CUP_XY[0], CUP_XY[1], 0.0], 0.0)
        .map_err(asset_err)?;
    let brush = tools::build("brush", &[]).map_err(asset_err)?;
    let (lean, o) = resting_pose(&cup, &brush);
    brush
        .add_to(&mut m, [CUP_XY[0] + o[0], CUP_XY[1] + o[1], o[2]], 0.0)
        .map_err(asset_err)?;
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
    cup_free: usize,
    brush_free: usize,
    /// The brush's resting pose in the cup's frame: lean and origin.
    rest: (f64, [f64; 3]),
}

impl Brush {
    /// Resolves the ids the task reads.
    pub fn bind(model: &MjModel) -> Result<Self, EnvError> {
        let cup = tools::build("cup", &[]).map_err(asset_err)?;
        let brush = tools::build("brush", &[]).map_err(asset_err)?;
        Ok(Brush {
            common: Common::bind(model, "brush", "brush_handle", "brush_tip")?,
            face: id(model, MjtObjBase::mjOBJ_SITE, "board_face")?,
            tip_geom: id(model, MjtObjBase::mjOBJ_GEOM, "brush_tip")?,
            front_geom: id(model, MjtObjBase::mjOBJ_GEOM, "board_front")?,
            cup_free: super::free_adr(model, "cup_free")?,
            brush_free: super::free_adr(model, "brush_free")?,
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
    fn spec(&self) -> &'static TaskSpec {
        &SPEC
    }

    fn state_keys(&self) -> &'static [StateKey] {
        &[]
    }

    fn randomise(&self, _rng: &mut Rng) -> Vec<Vec<f64>> {
        Vec::new()
    }

    /// The cup (with the brush resting in it) moves and turns as one.
    fn initial_qpos(&self, rng: &mut Rng, qpos: &mut [f64]) {
        let (xy, yaw) = jitter(rng, CUP_XY, 0.0);
        super::set_free(qpos, self.cup_free, [xy[0], xy[1], 0.0], yaw);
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
