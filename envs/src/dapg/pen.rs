//! Pen: reorient a pen in hand to match a target orientation. Goal: the pen's centre is within
//! [`POSITION_TOLERANCE`] m of its home and its axis within [`ALIGNMENT`] (cosine) of the
//! target's. Episode success (R3M/DAPG): more than 20 of 100 steps.

use super::base::{base_scene, object_joints};
use crate::EnvError;
use crate::math::euler_to_quat;
use crate::names;
use crate::rng::{Draws, NumpyRng, Rng};
use crate::task::{Condition, Data, RewardContext, StateKey, Target, TaskLogic, TaskSpec, id};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use dexforge_mjcf::{Body, Geom, Mjcf, Orientation, Result, Site, SiteType};

/// Distance (m) from the pen to its home position within which it counts as in place.
pub const POSITION_TOLERANCE: f64 = 0.075;
/// Cosine between pen and target axes above which the pen counts as aligned.
pub const ALIGNMENT: f64 = 0.95;

/// The pen task's cameras: the DAPG ones plus its own views.
const CAMERAS: &[&str] = &[
    "fixed",
    "vil_camera",
    "view_1",
    "view_2",
    "view_3",
    "view_4",
    "view_5",
    "top",
];

/// The pen task's numbers.
pub const SPEC: TaskSpec = super::base::dapg_spec(
    "pen",
    "reorient the pen in hand to the target orientation",
    [24, 45, 24],
    100,
    20,
    CAMERAS,
    "AdroitHandPen-v1",
    "adroit_pen.xml",
);

/// The pen task's registry entry.
pub(crate) fn entry() -> crate::task::TaskEntry {
    crate::task::TaskEntry::new(SPEC, || Ok(scene()?), Pen::bind)
}

const STATE_KEYS: &[StateKey] = &[StateKey {
    key: "desired_orien",
    target: Target::BodyQuat("target"),
}];

/// The pen scene (the forearm has no arm joints: 24 actuated hand joints).
pub(crate) fn scene() -> Result<Mjcf> {
    let views = [
        (
            "view_1",
            [-0.8, -0.8, 0.8],
            Orientation::Euler([0.785, -0.785, -0.785]),
        ),
        (
            "view_2",
            [0.0, 0.5, 0.2],
            Orientation::Euler([-1.57, 0.0, 3.14]),
        ),
        (
            "view_3",
            [0.0, 0.2, -0.2],
            Orientation::Euler([-2.35, 0.0, 3.14]),
        ),
        (
            "view_4",
            [0.8, -0.8, 0.8],
            Orientation::Euler([0.785, 0.785, 0.785]),
        ),
        (
            "view_5",
            [0.0, -0.25, -0.4],
            Orientation::Euler([-3.2, 0.0, 3.14]),
        ),
    ];
    let mut m = base_scene("dexforge-pen", [-1.57, 0.0, 0.0], &[], &views)?;
    m.worldbody().add(
        Site::new("eps_ball")
            .shape(SiteType::Sphere)
            .pos([0.0, -0.2, 0.25])
            .size(&[0.075])
            .rgba([0.0; 4]),
    );
    let end_sites = |body: Body, top: &str, bottom: &str| {
        body.add(
            Site::new(top)
                .shape(SiteType::Sphere)
                .size(&[0.005])
                .rgba([0.8, 0.2, 0.2, 0.0])
                .pos([0.0, 0.0, 0.065]),
        )
        .add(
            Site::new(bottom)
                .shape(SiteType::Sphere)
                .size(&[0.005])
                .rgba([0.2, 0.8, 0.2, 0.0])
                .pos([0.0, 0.0, -0.065]),
        )
    };
    let trim = |rgba: [f64; 4]| {
        [
            Geom::cylinder(0.017, 0.020)
                .pos([0.0, 0.0, -0.0455])
                .condim(4)
                .rgba(rgba)
                .contype(0)
                .conaffinity(0),
            Geom::cylinder(0.013, 0.002)
                .pos([0.0, 0.0, 0.067])
                .rgba(rgba)
                .contype(0)
                .conaffinity(0),
            Geom::cuboid([0.004, 0.006, 0.03])
                .pos([-0.015, 0.0, -0.0255])
                .rgba(rgba)
                .contype(0)
                .conaffinity(0),
        ]
    };
    let [top, bot, cli] = trim([0.0, 0.5, 1.0, 1.0]);
    let pen = end_sites(
        object_joints(
            Body::new("Object")
                .pos([0.0, -0.2, 0.25])
                .euler([0.0, 1.57, 0.0]),
            0.0,
        )
        .add(
            Geom::cylinder(0.015, 0.065)
                .name("pen")
                .condim(4)
                .rgba([0.6, 0.6, 0.6, 0.6])
                .density(1500.0),
        )
        .add(top.name("top"))
        .add(bot.name("bot"))
        .add(cli.name("cli")),
        "object_top",
        "object_bottom",
    );
    m.worldbody().add(pen);
    let [t_top, t_bot, t_cli] = trim([0.0, 1.0, 0.5, 1.0]);
    let target = end_sites(
        Body::new("target").pos([0.2, -0.2, 0.25]),
        "target_top",
        "target_bottom",
    )
    .add(
        Geom::cylinder(0.015, 0.065)
            .name("target")
            .condim(4)
            .rgba([0.6, 0.6, 0.6, 0.3]),
    )
    .add(t_top.name("t_top"))
    .add(t_bot.name("t_bot"))
    .add(t_cli.name("t_cli"));
    m.worldbody().add(target);
    Ok(m)
}

/// Pen logic bound to a compiled scene.
pub(crate) struct Pen {
    object: usize,
    eps_ball: usize,
    obj_top: usize,
    obj_bottom: usize,
    tar_top: usize,
    tar_bottom: usize,
}

impl Pen {
    /// Resolves the ids the task reads.
    pub(crate) fn bind(model: &MjModel) -> Result<Self, EnvError> {
        let site = |n| id(model, MjtObjBase::mjOBJ_SITE, n);
        Ok(Pen {
            object: id(model, MjtObjBase::mjOBJ_BODY, "Object")?,
            eps_ball: site("eps_ball")?,
            obj_top: site("object_top")?,
            obj_bottom: site("object_bottom")?,
            tar_top: site("target_top")?,
            tar_bottom: site("target_bottom")?,
        })
    }

    fn axis(d: &Data, top: usize, bottom: usize) -> [f64; 3] {
        let (t, b) = (d.site_xpos()[top], d.site_xpos()[bottom]);
        let len = crate::math::dist(t, b);
        [
            (t[0] - b[0]) / len,
            (t[1] - b[1]) / len,
            (t[2] - b[2]) / len,
        ]
    }
}

/// The target's orientation: roll, then pitch drawn, no yaw (as `AdroitHandPen-v1`'s
/// `reset_model`; its `euler2quat` of (roll, pitch, 0) reduces to the same products).
fn draw(rng: &mut impl Draws) -> Vec<Vec<f64>> {
    let roll = rng.uniform(-1.0, 1.0);
    let pitch = rng.uniform(-1.0, 1.0);
    vec![euler_to_quat([roll, pitch, 0.0]).to_vec()]
}

impl TaskLogic for Pen {
    /// gymnasium-robotics' dense pen reward: the axis cosine minus the distance to the home
    /// position; +10 within 0.075 m at cosine > 0.9, +50 more at cosine > 0.95; -5 when the
    /// pen has dropped below 0.075 m.
    fn dense_reward(&self, r: &RewardContext<'_>) -> f64 {
        let (dist, cos) = (r.conditions[0].value, r.conditions[1].value);
        let mut reward = -dist + cos;
        if dist < POSITION_TOLERANCE && cos > 0.9 {
            reward += 10.0;
        }
        if dist < POSITION_TOLERANCE && cos > ALIGNMENT {
            reward += 50.0;
        }
        if r.data.xpos()[self.object][2] < 0.075 {
            reward -= 5.0;
        }
        reward
    }

    fn state_keys(&self) -> &'static [StateKey] {
        STATE_KEYS
    }

    /// Target orientation: roll and pitch uniform in [-1, 1] rad, no yaw.
    fn randomise(&self, rng: &mut Rng) -> Vec<Vec<f64>> {
        draw(rng)
    }

    fn randomise_gymnasium(&self, rng: &mut NumpyRng) -> Option<Vec<Vec<f64>>> {
        Some(draw(rng))
    }

    fn observation_names(&self, model: &MjModel) -> Option<Vec<String>> {
        let (q, v) = (names::qpos_names(model), names::qvel_names(model));
        let mut out = q[..q.len() - 6].to_vec();
        out.extend(names::xyz("pen"));
        out.extend_from_slice(&v[v.len() - 6..]);
        out.extend(names::xyz("pen_axis"));
        out.extend(names::xyz("target_axis"));
        out.extend(names::xyz("pen_minus_home"));
        out.extend(names::xyz("pen_axis_minus_target_axis"));
        Some(out)
    }

    /// qpos[:-6], pen xyz, pen qvel (6), pen axis, target axis, pen - home, pen axis -
    /// target axis.
    fn observe(&self, d: &Data, out: &mut [f64]) {
        let (q, v) = (d.qpos(), d.qvel());
        let pos = d.xpos()[self.object];
        let home = d.site_xpos()[self.eps_ball];
        let a = Self::axis(d, self.obj_top, self.obj_bottom);
        let t = Self::axis(d, self.tar_top, self.tar_bottom);
        let mut put = crate::task::writer(out);
        put(&q[..q.len() - 6]);
        put(&pos);
        put(&v[v.len() - 6..]);
        put(&a);
        put(&t);
        put(&[pos[0] - home[0], pos[1] - home[1], pos[2] - home[2]]);
        put(&[a[0] - t[0], a[1] - t[1], a[2] - t[2]]);
    }

    fn conditions(&self, d: &Data, _memory: &mut Vec<f64>) -> Vec<Condition> {
        let dist = crate::math::dist(d.xpos()[self.object], d.site_xpos()[self.eps_ball]);
        let a = Self::axis(d, self.obj_top, self.obj_bottom);
        let t = Self::axis(d, self.tar_top, self.tar_bottom);
        let cos = a[0] * t[0] + a[1] * t[1] + a[2] * t[2];
        vec![
            Condition {
                name: "pen_in_place",
                holds: dist < POSITION_TOLERANCE,
                value: dist,
            },
            Condition {
                name: "pen_aligned",
                holds: cos > ALIGNMENT,
                value: cos,
            },
        ]
    }
}
