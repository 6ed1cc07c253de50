//! Hammer: pick up the hammer and drive the nail into the board. Goal: the nail head is
//! within [`NAIL_TOLERANCE`] m of its goal site. Episode success: more than 25 of 200 steps.

use super::base::{base_scene, object_joints, prepend};
use crate::EnvError;
use crate::math::quat_to_euler;
use crate::names;
use crate::rng::{Draws, NumpyRng, Rng};
use crate::scene::ArmJoint;
use crate::task::{Condition, Data, RewardContext, StateKey, Target, TaskLogic, TaskSpec, id};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use dexforge_mjcf::{
    Body, DefaultClass, Exclude, Geom, Inertial, Joint, Kind, Mjcf, Result, Sensor, Site, SiteType,
};

/// Distance (m) between the nail head and its goal below which the nail counts as driven.
pub const NAIL_TOLERANCE: f64 = 0.01;

/// The hammer task's numbers.
pub const SPEC: TaskSpec = super::base::dapg_spec(
    "hammer",
    "pick up the hammer and drive the nail into the board",
    [26, 46, 30],
    200,
    25,
    super::base::TASK_CAMERAS,
    "AdroitHandHammer-v1",
    "adroit_hammer.xml",
);

/// The hammer task's registry entry.
pub(crate) fn entry() -> crate::task::TaskEntry {
    crate::task::TaskEntry::new(SPEC, || Ok(scene()?), Hammer::bind)
}

const STATE_KEYS: &[StateKey] = &[StateKey {
    key: "board_pos",
    target: Target::BodyPos("nail_board"),
}];

const ARM: [ArmJoint; 2] = [
    ArmJoint::hinge("ARRx", [1.0, 0.0, 0.0], [-0.4, 0.25]),
    ArmJoint::hinge("ARRy", [0.0, 1.0, 0.0], [-0.3, 0.3]),
];

/// MuJoCo's built-in geom friction (sliding, torsional, rolling), which the reference board
/// keeps (see [`scene`]).
const BUILTIN_FRICTION: [f64; 3] = [1.0, 0.005, 0.0001];

/// Nominal board position; resets draw its height.
const BOARD_POS: [f64; 3] = [0.05, 0.0, 0.185245];

/// The hammer scene.
pub(crate) fn scene() -> Result<Mjcf> {
    let mut m = base_scene("dexforge-hammer", [-1.57, 0.0, 3.14], &ARM, &[])?;
    // The reference XML declares class `board` before it includes the hand's defaults, and
    // MuJoCo copies a class's parent when it reads the class: the board keeps MuJoCo's
    // built-in contact values, not the hand's friction (1, 0.5, 0.01) and margin 0.0005.
    // Here the class sits among the hand's defaults, so it states the built-ins itself.
    m.default().add(
        DefaultClass::new("board").add(
            Geom::cuboid([0.08, 0.08, 0.01])
                .material("MatWood")
                .friction(&BUILTIN_FRICTION)
                .margin(0.0),
        ),
    );
    prepend(&mut m, Kind::Contact, Exclude::new("nail_board", "nail"));
    prepend(&mut m, Kind::Sensor, Sensor::touch("S_nail", "S_target"));
    let nail = Body::new("nail")
        .pos([0.0; 3])
        .add(
            Inertial::new([0.0, 0.0, 0.0775281], 0.0699004).diaginertia([
                8.23129e-05,
                8.23129e-05,
                2.51426e-05,
            ]),
        )
        .add(
            Joint::slide("nail_dir")
                .pos([0.0; 3])
                .axis([0.0, 0.0, -1.0])
                .range([-0.01, 0.09])
                .frictionloss(2.5),
        )
        .add(
            Geom::cylinder(0.035, 0.005)
                .pos([0.0, 0.0, 0.1])
                .material("MatFoil"),
        )
        .add(
            Geom::cylinder(0.01, 0.05)
                .pos([0.0, 0.0, 0.05])
                .material("MatFoil"),
        )
        .add(
            Site::new("S_target")
                .pos([0.0, 0.0, 0.101])
                .size(&[0.034, 0.005])
                .shape(SiteType::Cylinder)
                .rgba([0.0, 1.0, 0.0, 0.2]),
        );
    m.worldbody().add(
        Body::new("nail_board")
            .pos(BOARD_POS)
            .quat([0.583833, 0.583368, -0.399421, -0.399104])
            .add(Inertial::new([0.0; 3], 0.512).diaginertia([0.00110933, 0.00110933, 0.00218453]))
            .add(
                Geom::cuboid([0.08, 0.08, 0.01])
                    .name("board")
                    .class("board"),
            )
            .add(
                Site::new("nail_goal")
                    .pos([0.0, 0.0, 0.01])
                    .size(&[0.034, 0.005])
                    .shape(SiteType::Cylinder)
                    .rgba([1.0, 0.8, 0.8, 1.0])
                    .attr("material", "MatWood")?,
            )
            .add(nail),
    );
    let capsule_x = [0.707388, 0.0, 0.706825, 0.0];
    let hammer = object_joints(
        Body::new("Object")
            .pos([0.0, -0.2, 0.035])
            .quat([0.707388, 0.706825, 0.0, 0.0]),
        0.1,
    )
    .add(
        Inertial::new([-0.11025, 0.0, 0.0], 0.253442)
            .quat([0.50001, 0.49999, 0.49999, 0.50001])
            .diaginertia([0.00349644, 0.00345287, 8.947e-05]),
    )
    .add(
        Geom::capsule(0.025, 0.05)
            .name("handle")
            .quat(capsule_x)
            .condim(4)
            .material("MatWood"),
    )
    .add(
        Geom::capsule(0.007, 0.085)
            .name("neck")
            .pos([-0.14, 0.0, 0.0])
            .quat(capsule_x)
            .condim(4)
            .rgba([1.0; 4]),
    )
    .add(
        Geom::cylinder(0.02, 0.04)
            .name("head")
            .pos([-0.24, 0.0, 0.0])
            .condim(4)
            .rgba([0.4, 0.4, 0.4, 1.0]),
    )
    .add(
        Site::new("tool")
            .pos([-0.2, 0.0, -0.04])
            .size(&[0.01])
            .group(4)
            .rgba([0.4, 0.8, 0.4, 1.0]),
    );
    m.worldbody().add(hammer);
    Ok(m)
}

/// Hammer logic bound to a compiled scene.
pub(crate) struct Hammer {
    object: usize,
    grasp: usize,
    nail: usize,
    goal: usize,
    head: usize,
    touch: usize,
}

impl Hammer {
    /// Resolves the ids the task reads.
    pub(crate) fn bind(model: &MjModel) -> Result<Self, EnvError> {
        let sensor = id(model, MjtObjBase::mjOBJ_SENSOR, "S_nail")?;
        Ok(Hammer {
            object: id(model, MjtObjBase::mjOBJ_BODY, "Object")?,
            grasp: id(model, MjtObjBase::mjOBJ_SITE, "S_grasp")?,
            nail: id(model, MjtObjBase::mjOBJ_SITE, "S_target")?,
            goal: id(model, MjtObjBase::mjOBJ_SITE, "nail_goal")?,
            head: id(model, MjtObjBase::mjOBJ_SITE, "tool")?,
            touch: model.sensor_adr()[sensor] as usize,
        })
    }
}

/// The board's position: its height drawn, x and y nominal (as `AdroitHandHammer-v1`'s
/// `reset_model`).
fn draw(rng: &mut impl Draws) -> Vec<Vec<f64>> {
    vec![vec![BOARD_POS[0], BOARD_POS[1], rng.uniform(0.1, 0.25)]]
}

impl TaskLogic for Hammer {
    /// gymnasium-robotics' dense hammer reward: 0.1 x palm-to-hammer distance, minus the
    /// head-to-nail distance, minus 10 x the nail-to-goal distance, minus 0.01 |qvel|; +2 with
    /// hammer and head lifted above 0.04 m, +25 and +75 as the nail comes within 0.02 and
    /// 0.01 m of its goal.
    fn dense_reward(&self, r: &RewardContext<'_>) -> f64 {
        let d = r.data;
        let (hammer, palm) = (d.xpos()[self.object], d.site_xpos()[self.grasp]);
        let (head, nail, goal) = (
            d.site_xpos()[self.head],
            d.site_xpos()[self.nail],
            d.site_xpos()[self.goal],
        );
        let goal_distance = crate::math::dist(nail, goal);
        let mut reward = 0.1 * crate::math::dist(palm, hammer);
        reward -= crate::math::dist(head, nail);
        reward -= 10.0 * goal_distance;
        reward -= 1e-2 * d.qvel().iter().map(|v| v * v).sum::<f64>().sqrt();
        if hammer[2] > 0.04 && head[2] > 0.04 {
            reward += 2.0;
        }
        if goal_distance < 0.020 {
            reward += 25.0;
        }
        if goal_distance < NAIL_TOLERANCE {
            reward += 75.0;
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
        let (q, v) = (names::qpos_names(model), names::qvel_names(model));
        let mut out = q[..q.len() - 6].to_vec();
        out.extend_from_slice(&v[v.len() - 6..]);
        out.extend(names::xyz("palm"));
        out.extend(names::xyz("hammer"));
        out.extend(["hammer_roll", "hammer_pitch", "hammer_yaw"].map(String::from));
        out.extend(names::xyz("nail"));
        out.push("nail_touch".into());
        Some(out)
    }

    /// qpos[:-6], clip(qvel[-6:], -1, 1), palm xyz, hammer xyz, hammer Euler angles, nail
    /// xyz, clip(nail touch, -1, 1).
    fn observe(&self, d: &Data, out: &mut [f64]) {
        let (q, v) = (d.qpos(), d.qvel());
        let mut put = crate::task::writer(out);
        put(&q[..q.len() - 6]);
        let vel: Vec<f64> = v[v.len() - 6..]
            .iter()
            .map(|x| x.clamp(-1.0, 1.0))
            .collect();
        put(&vel);
        put(&d.site_xpos()[self.grasp]);
        put(&d.xpos()[self.object]);
        put(&quat_to_euler(d.xquat()[self.object]));
        put(&d.site_xpos()[self.nail]);
        put(&[d.sensordata()[self.touch].clamp(-1.0, 1.0)]);
    }

    fn conditions(&self, d: &Data, _memory: &mut Vec<f64>) -> Vec<Condition> {
        let dist = crate::math::dist(d.site_xpos()[self.nail], d.site_xpos()[self.goal]);
        vec![Condition {
            name: "nail_driven",
            holds: dist < NAIL_TOLERANCE,
            value: dist,
        }]
    }
}
