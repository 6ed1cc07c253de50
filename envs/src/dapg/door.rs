//! Door: unlatch and swing open a door. Goal: the door hinge is open by at least
//! [`OPEN_ANGLE`] rad. Episode success: the goal holds on more than 25 of 200 steps.

use super::base::base_scene;
use crate::EnvError;
use crate::names;
use crate::rng::{Draws, NumpyRng, Rng};
use crate::scene::ArmJoint;
use crate::task::{Condition, Data, RewardContext, StateKey, Target, TaskLogic, TaskSpec, id};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use dexforge_mjcf::{Body, Geom, Inertial, Joint, Mjcf, Result, Site};

/// Hinge angle (rad) at or above which the door counts as open.
pub const OPEN_ANGLE: f64 = 1.35;

/// The door task's numbers.
pub const SPEC: TaskSpec = super::base::dapg_spec(
    "door",
    "unlatch the handle and swing the door open",
    [28, 39, 30],
    200,
    25,
    super::base::TASK_CAMERAS,
    "AdroitHandDoor-v1",
    "adroit_door.xml",
);

/// The door task's registry entry.
pub(crate) fn entry() -> crate::task::TaskEntry {
    crate::task::TaskEntry::new(SPEC, || Ok(scene()?), Door::bind)
}

const STATE_KEYS: &[StateKey] = &[StateKey {
    key: "door_body_pos",
    target: Target::BodyPos("frame"),
}];

const ARM: [ArmJoint; 4] = [
    ArmJoint::slide("ARTz", [0.0, 0.0, 1.0], [-0.3, 0.5]),
    ArmJoint::hinge("ARRx", [1.0, 0.0, 0.0], [-0.75, 0.75]),
    ArmJoint::hinge("ARRy", [0.0, 1.0, 0.0], [-0.75, 0.75]),
    ArmJoint::hinge("ARRz", [0.0, 0.0, 1.0], [-1.0, 2.0]),
];

/// The door scene.
pub(crate) fn scene() -> Result<Mjcf> {
    let mut m = base_scene("dexforge-door", [-1.57, 0.0, 3.14], &ARM, &[])?;
    let post = |x: f64| {
        Geom::cylinder(0.05, 0.25)
            .pos([x, 0.0, 0.0])
            .material("MatWood")
            .rgba([1.0, 0.0, 0.0, 1.0])
    };
    let latch = Body::new("latch")
        .pos([-0.15, 0.0, -0.025])
        .add(
            Inertial::new([-0.017762, 0.0138544, 0.0], 3.53743)
                .quat([0.365653, 0.605347, -0.36522, 0.605365])
                .diaginertia([0.0483771, 0.0410001, 0.0111013]),
        )
        .add(
            Joint::hinge("latch")
                .pos([0.0; 3])
                .axis([0.0, 1.0, 0.0])
                .range([0.0, 1.8])
                .frictionloss(5.0),
        )
        .add(
            Geom::cylinder(0.05, 0.15)
                .quat([0.707388, 0.706825, 0.0, 0.0])
                .material("MatFoil"),
        )
        .add(
            Geom::capsule(0.02, 0.1)
                .pos([0.1, -0.15, 0.0])
                .quat([0.707388, 0.0, 0.706825, 0.0])
                .material("MatFoil"),
        )
        .add(
            Geom::capsule(0.04, 0.07)
                .pos([-0.1, 0.1, 0.0])
                .quat([0.707388, 0.0, 0.706825, 0.0])
                .material("MatFoil"),
        )
        .add(
            Site::new("S_handle")
                .pos([0.15, -0.15, 0.0])
                .size(&[0.025])
                .group(3),
        );
    let door = Body::new("door")
        .pos([0.29, 0.0, 0.0])
        .add(
            Inertial::new([0.0296816, -0.00152345, 0.0], 2.43455)
                .quat([0.701072, 0.0, 0.0, 0.713091])
                .diaginertia([0.0913751, 0.0521615, 0.043714]),
        )
        .add(
            Joint::hinge("door_hinge")
                .pos([0.31, 0.0, 0.0])
                .axis([0.0, 0.0, 1.0])
                .range([0.0, 1.57])
                .damping(1.0)
                .frictionloss(2.0),
        )
        .add(
            Geom::cuboid([0.2, 0.05, 0.25])
                .friction(&[1.0, 1.0, 1.0])
                .material("MatWood"),
        )
        .add(
            Geom::cylinder(0.05, 0.25)
                .pos([0.2, 0.0, 0.0])
                .material("MatWood"),
        )
        .add(
            Geom::cylinder(0.05, 0.25)
                .pos([-0.2, 0.0, 0.0])
                .material("MatWood"),
        )
        .add(latch);
    m.worldbody().add(
        Body::new("frame")
            .pos([-0.107339, 0.0435293, 0.447376])
            .add(
                Inertial::new([0.29, 0.0, 0.0], 7.85398)
                    .quat([0.5, 0.5, 0.5, 0.5])
                    .diaginertia([0.923301, 0.764585, 0.168533]),
            )
            .add(post(0.6))
            .add(post(-0.02))
            .add(
                Site::new("S_handle_target")
                    .pos([0.75, -0.5, -0.18])
                    .size(&[0.025])
                    .group(3),
            )
            .add(door),
    );
    Ok(m)
}

/// Door logic bound to a compiled scene.
pub(crate) struct Door {
    hinge: usize,
    latch: usize,
    grasp: usize,
    handle: usize,
}

impl Door {
    /// Resolves the ids the task reads.
    pub(crate) fn bind(model: &MjModel) -> Result<Self, EnvError> {
        let jnt =
            |n| id(model, MjtObjBase::mjOBJ_JOINT, n).map(|j| model.jnt_qposadr()[j] as usize);
        Ok(Door {
            hinge: jnt("door_hinge")?,
            latch: jnt("latch")?,
            grasp: id(model, MjtObjBase::mjOBJ_SITE, "S_grasp")?,
            handle: id(model, MjtObjBase::mjOBJ_SITE, "S_handle")?,
        })
    }
}

/// The door frame's position, drawn x, y, z in turn (the order of `AdroitHandDoor-v1`'s
/// `reset_model`, so numpy's stream gives its values).
fn draw(rng: &mut impl Draws) -> Vec<Vec<f64>> {
    vec![vec![
        rng.uniform(-0.3, -0.2),
        rng.uniform(0.25, 0.35),
        rng.uniform(0.252, 0.35),
    ]]
}

impl TaskLogic for Door {
    /// gymnasium-robotics' dense door reward, term by term: 0.1 x the palm-to-handle
    /// distance (positive, as the reference writes it), -0.1 (hinge - 1.57)^2, -1e-5 |qvel|^2,
    /// and bonuses of 2, 8 and 10 past 0.2, 1.0 and 1.35 rad.
    fn dense_reward(&self, r: &RewardContext<'_>) -> f64 {
        let d = r.data;
        let angle = d.qpos()[self.hinge];
        let mut reward =
            0.1 * crate::math::dist(d.site_xpos()[self.grasp], d.site_xpos()[self.handle]);
        reward += -0.1 * (angle - 1.57) * (angle - 1.57);
        reward += -1e-5 * d.qvel().iter().map(|v| v * v).sum::<f64>();
        for (past, bonus) in [(0.2, 2.0), (1.0, 8.0), (OPEN_ANGLE, 10.0)] {
            if angle > past {
                reward += bonus;
            }
        }
        reward
    }

    fn state_keys(&self) -> &'static [StateKey] {
        STATE_KEYS
    }

    fn randomise(&self, rng: &mut Rng) -> Vec<Vec<f64>> {
        draw(rng)
    }

    fn randomise_gymnasium(&self, rng: &mut NumpyRng) -> Option<Vec<Vec<f64>>> {
        Some(draw(rng))
    }

    fn observation_names(&self, model: &MjModel) -> Option<Vec<String>> {
        let q = names::qpos_names(model);
        let mut out = q[1..q.len() - 2].to_vec();
        out.extend([q[self.latch].clone(), q[self.hinge].clone()]);
        out.extend(names::xyz("palm"));
        out.extend(names::xyz("handle"));
        out.extend(names::xyz("palm_minus_handle"));
        out.push("door_open".into());
        Some(out)
    }

    /// qpos[1:-2], latch, hinge, palm xyz, handle xyz, palm - handle, open flag (+1 if the
    /// hinge is past 1.0 rad, else -1).
    fn observe(&self, d: &Data, out: &mut [f64]) {
        let q = d.qpos();
        let n = q.len();
        let palm = d.site_xpos()[self.grasp];
        let handle = d.site_xpos()[self.handle];
        let mut put = crate::task::writer(out);
        put(&q[1..n - 2]);
        put(&[q[self.latch], q[self.hinge]]);
        put(&palm);
        put(&handle);
        put(&[
            palm[0] - handle[0],
            palm[1] - handle[1],
            palm[2] - handle[2],
        ]);
        put(&[if q[self.hinge] > 1.0 { 1.0 } else { -1.0 }]);
    }

    fn conditions(&self, d: &Data, _memory: &mut Vec<f64>) -> Vec<Condition> {
        let angle = d.qpos()[self.hinge];
        vec![Condition {
            name: "door_open",
            holds: angle >= OPEN_ANGLE,
            value: angle,
        }]
    }
}
