//! Relocate: pick up the ball and carry it to the target. Goal: the ball is within
//! [`TARGET_TOLERANCE`] m of the target site. Episode success: more than 25 of 200 steps.

use super::base::{base_scene, object_joints};
use crate::EnvError;
use crate::names;
use crate::rng::{Draws, NumpyRng, Rng};
use crate::scene::ArmJoint;
use crate::task::{Condition, Data, RewardContext, StateKey, Target, TaskLogic, TaskSpec, id};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use dexforge_mjcf::{Body, Geom, Inertial, Mjcf, Result, Site};

/// Ball-to-target distance (m) below which the ball counts as delivered.
pub const TARGET_TOLERANCE: f64 = 0.1;
/// Ball radius (m).
pub(crate) const BALL_RADIUS: f64 = 0.035;

/// The relocate task's numbers.
pub const SPEC: TaskSpec = super::base::dapg_spec(
    "relocate",
    "pick up the ball and carry it to the green target",
    [30, 39, 30],
    200,
    25,
    super::base::TASK_CAMERAS,
    "AdroitHandRelocate-v1",
    "adroit_relocate.xml",
);

/// The relocate task's registry entry.
pub(crate) fn entry() -> crate::task::TaskEntry {
    crate::task::TaskEntry::new(SPEC, || Ok(scene()?), Relocate::bind)
}

const STATE_KEYS: &[StateKey] = &[
    StateKey {
        key: "obj_pos",
        target: Target::BodyPos("Object"),
    },
    StateKey {
        key: "target_pos",
        target: Target::SitePos("target"),
    },
];

const ARM: [ArmJoint; 6] = [
    ArmJoint::slide("ARTx", [1.0, 0.0, 0.0], [-0.25, 0.25]),
    ArmJoint::slide("ARTy", [0.0, 1.0, 0.0], [0.0, 0.2]),
    ArmJoint::slide("ARTz", [0.0, 0.0, 1.0], [-0.3, 0.5]),
    ArmJoint::hinge("ARRx", [1.0, 0.0, 0.0], [-0.75, 0.75]),
    ArmJoint::hinge("ARRy", [0.0, 1.0, 0.0], [-0.75, 0.75]),
    ArmJoint::hinge("ARRz", [0.0, 0.0, 1.0], [-0.75, 0.75]),
];

/// The relocate scene.
pub(crate) fn scene() -> Result<Mjcf> {
    let mut m = base_scene("dexforge-relocate", [-1.57, 0.0, 3.14], &ARM, &[])?;
    m.worldbody().add(
        Site::new("target")
            .pos([-0.007, 0.0, 0.2])
            .size(&[0.07])
            .rgba([0.0, 1.0, 0.0, 0.125]),
    );
    m.worldbody().add(
        object_joints(Body::new("Object").pos([0.0, 0.0, 0.035]), 0.0)
            .add(Inertial::new([0.0; 3], 0.179594).diaginertia([8.80012e-05; 3]))
            .add(
                Geom::sphere(BALL_RADIUS)
                    .name("sphere")
                    .condim(4)
                    .material("MatWoodB"),
            ),
    );
    Ok(m)
}

/// Relocate logic bound to a compiled scene.
pub(crate) struct Relocate {
    object: usize,
    grasp: usize,
    target: usize,
}

impl Relocate {
    /// Resolves the ids the task reads.
    pub(crate) fn bind(model: &MjModel) -> Result<Self, EnvError> {
        Ok(Relocate {
            object: id(model, MjtObjBase::mjOBJ_BODY, "Object")?,
            grasp: id(model, MjtObjBase::mjOBJ_SITE, "S_grasp")?,
            target: id(model, MjtObjBase::mjOBJ_SITE, "target")?,
        })
    }
}

/// The ball's x, y (its height nominal), then the target's x, y, z, drawn in that order (as
/// `AdroitHandRelocate-v1`'s `reset_model`).
fn draw(rng: &mut impl Draws) -> Vec<Vec<f64>> {
    let ball = vec![
        rng.uniform(-0.15, 0.15),
        rng.uniform(-0.15, 0.3),
        BALL_RADIUS,
    ];
    let target = vec![
        rng.uniform(-0.2, 0.2),
        rng.uniform(-0.2, 0.2),
        rng.uniform(0.15, 0.35),
    ];
    vec![ball, target]
}

impl TaskLogic for Relocate {
    /// gymnasium-robotics' dense relocate reward: 0.1 x palm-to-ball distance; with the ball
    /// above 0.04 m, +1 and -0.5 x the palm-to-target and ball-to-target distances; +10 and
    /// +20 as the ball comes within 0.1 and 0.05 m of the target.
    fn dense_reward(&self, r: &RewardContext<'_>) -> f64 {
        let d = r.data;
        let (ball, palm, target) = (
            d.xpos()[self.object],
            d.site_xpos()[self.grasp],
            d.site_xpos()[self.target],
        );
        let goal_distance = crate::math::dist(ball, target);
        let mut reward = 0.1 * crate::math::dist(palm, ball);
        if ball[2] > 0.04 {
            reward += 1.0;
            reward += -0.5 * crate::math::dist(palm, target);
            reward += -0.5 * crate::math::dist(ball, target);
        }
        if goal_distance < TARGET_TOLERANCE {
            reward += 10.0;
        }
        if goal_distance < 0.05 {
            reward += 20.0;
        }
        reward
    }

    fn state_keys(&self) -> &'static [StateKey] {
        STATE_KEYS
    }

    /// Ball x in [-0.15, 0.15], y in [-0.15, 0.3] (on the table); target x, y in
    /// [-0.2, 0.2], z in [0.15, 0.35].
    fn randomise(&self, rng: &mut Rng) -> Vec<Vec<f64>> {
        draw(rng)
    }

    fn randomise_gymnasium(&self, rng: &mut NumpyRng) -> Option<Vec<Vec<f64>>> {
        Some(draw(rng))
    }

    fn observation_names(&self, model: &MjModel) -> Option<Vec<String>> {
        let q = names::qpos_names(model);
        let mut out = q[..q.len() - 6].to_vec();
        out.extend(names::xyz("palm_minus_ball"));
        out.extend(names::xyz("palm_minus_target"));
        out.extend(names::xyz("ball_minus_target"));
        Some(out)
    }

    /// qpos[:-6], palm - ball, palm - target, ball - target.
    fn observe(&self, d: &Data, out: &mut [f64]) {
        let q = d.qpos();
        let n = q.len() - 6;
        out[..n].copy_from_slice(&q[..n]);
        let ball = d.xpos()[self.object];
        let palm = d.site_xpos()[self.grasp];
        let target = d.site_xpos()[self.target];
        for k in 0..3 {
            out[n + k] = palm[k] - ball[k];
            out[n + 3 + k] = palm[k] - target[k];
            out[n + 6 + k] = ball[k] - target[k];
        }
    }

    fn conditions(&self, d: &Data, _memory: &mut Vec<f64>) -> Vec<Condition> {
        let dist = crate::math::dist(d.xpos()[self.object], d.site_xpos()[self.target]);
        vec![Condition {
            name: "ball_at_target",
            holds: dist < TARGET_TOLERANCE,
            value: dist,
        }]
    }
}
