//! `orca-sponge` ("wash the dish"): grasp a sponge, lift it, place it on a plate and move it
//! round the plate's interior at least three times while holding it (DESIGN).
//!
//! Sponge and plate are randomised together: one offset (`PLATE_RANGE`) moves both, and the
//! sponge's yaw is drawn within `YAW_RANGE`. Per-step goal: `lifted`, the sponge rose
//! `crate::twin::failure::LIFT_HEIGHT` above its start at some step; `circles`, the angle the
//! sponge swept round the plate centre, counted only on steps where it is on the plate (within
//! `PLATE_INNER` of the centre horizontally and less than `ON_PLATE_HEIGHT` above the
//! plate's top) and held (touched by the hand), reached [`CIRCLES`] full turns. Episode
//! success: the goal holds on one step. The `orca-sponge-unseen` variant swaps the yellow box
//! sponge for a blue round one ([`unseen_scene`]), the zero-shot "unseen object".

use super::base::{MEMORY_LEN, Twin, twin_spec};
use super::control::ControlConfig;
use super::failure::Tracker;
use crate::EnvError;
use crate::rng::Rng;
use crate::task::{Condition, Data, StateKey, Target, TaskLogic, TaskSpec, id};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use dexforge_mjcf::{Body, Freejoint, Geom, Mjcf};
use std::f64::consts::PI;

/// Full turns round the plate that complete the task (the paper: at least three).
pub const CIRCLES: f64 = 3.0;
/// Radius (m) of the plate's interior the sponge must stay within to count.
pub(crate) const PLATE_INNER: f64 = 0.1;
/// Height (m) of the sponge's centre above the plate's top below which it counts as on the
/// plate (its half height, 0.02, plus a held sponge's tilt and lift).
pub(crate) const ON_PLATE_HEIGHT: f64 = 0.05;
/// Plate radius (m).
pub(crate) const PLATE_RADIUS: f64 = 0.13;
/// Nominal plate position (xy, m).
pub const PLATE_XY: [f64; 2] = [0.12, -0.05];
/// Half ranges (m) of the plate's (and sponge's) xy randomisation.
pub(crate) const PLATE_RANGE: [f64; 2] = [0.05, 0.05];
/// Where the sponge starts relative to the plate (xy, m): beside it, towards +y.
pub(crate) const SPONGE_OFFSET: [f64; 2] = [0.0, 0.22];
/// Half range (rad) of the sponge's yaw randomisation: 30 degrees.
pub(crate) const YAW_RANGE: f64 = 30.0 * PI / 180.0;
/// Sponge half sizes (m).
pub(crate) const SPONGE_HALF: [f64; 3] = [0.045, 0.03, 0.02];
/// Sponge mass (kg).
pub(crate) const SPONGE_MASS: f64 = 0.03;
/// Episode length in control steps (60 s at 10 Hz).
pub const HORIZON: usize = 600;

/// The task's numbers.
pub const SPEC: TaskSpec = twin_spec(
    "orca-sponge",
    "grasp the sponge, place it on the plate and circle the plate's interior three times",
    HORIZON,
    crate::SuccessRule::Once,
);
/// The unseen-object variant's numbers.
pub const UNSEEN_SPEC: TaskSpec = twin_spec(
    "orca-sponge-unseen",
    "orca-sponge with a sponge of another colour and shape",
    HORIZON,
    crate::SuccessRule::Once,
);

const STATE_KEYS: [StateKey; 1] = [StateKey {
    key: "plate_pos",
    target: Target::BodyPos("plate"),
}];

/// The task's registry entry (default controller settings).
pub fn entry() -> crate::TaskEntry {
    entry_with(ControlConfig::default(), false)
}

/// The unseen-object variant's registry entry.
pub fn unseen_entry() -> crate::TaskEntry {
    entry_with(ControlConfig::default(), true)
}

pub(super) fn entry_with(config: ControlConfig, unseen: bool) -> crate::TaskEntry {
    let bind = move |m: &MjModel| Sponge::bind(m, config);
    if unseen {
        crate::TaskEntry::new(
            UNSEEN_SPEC,
            super::base::configured(unseen_scene, config),
            bind,
        )
    } else {
        crate::TaskEntry::new(SPEC, super::base::configured(scene, config), bind)
    }
}

fn plate() -> Body {
    Body::new("plate")
        .pos([PLATE_XY[0], PLATE_XY[1], 0.0])
        .add(
            Geom::cylinder(PLATE_RADIUS, 0.005)
                .name("plate_geom")
                .pos([0.0, 0.0, 0.005])
                .rgba([0.95, 0.95, 0.92, 1.0]),
        )
        .add(
            dexforge_mjcf::Site::new("plate_center")
                .pos([0.0, 0.0, 0.01])
                .size(&[0.005]),
        )
}

fn sponge_xy() -> [f64; 3] {
    [
        PLATE_XY[0] + SPONGE_OFFSET[0],
        PLATE_XY[1] + SPONGE_OFFSET[1],
        SPONGE_HALF[2],
    ]
}

fn with_sponge(name: &str, sponge: Geom) -> Result<Mjcf, EnvError> {
    let mut m = super::base::base_scene(name)?;
    m.worldbody().add(plate());
    m.worldbody().add(
        Body::new("sponge")
            .pos(sponge_xy())
            .add(Freejoint::new("sponge_free"))
            .add(
                sponge
                    .name("sponge_geom")
                    .attr("mass", SPONGE_MASS)?
                    .attr("friction", [1.2, 0.02, 0.002])?,
            ),
    );
    Ok(m)
}

/// The sponge scene: a yellow box sponge.
pub fn scene() -> Result<Mjcf, EnvError> {
    with_sponge(
        "dexforge-orca-sponge",
        Geom::cuboid(SPONGE_HALF).rgba([0.95, 0.85, 0.2, 1.0]),
    )
}

/// The unseen-object variant: a blue round sponge of the same height.
pub fn unseen_scene() -> Result<Mjcf, EnvError> {
    with_sponge(
        "dexforge-orca-sponge-unseen",
        Geom::cylinder(0.035, SPONGE_HALF[2]).rgba([0.15, 0.35, 0.85, 1.0]),
    )
}

/// Sponge logic bound to a compiled scene.
pub struct Sponge {
    twin: Twin,
    plate: usize,
    free: usize,
}

impl Sponge {
    /// Resolves the ids the task reads (either scene).
    pub fn bind(model: &MjModel, config: ControlConfig) -> Result<Self, EnvError> {
        Ok(Sponge {
            twin: Twin::bind(model, config, "sponge")?,
            plate: id(model, MjtObjBase::mjOBJ_SITE, "plate_center")?,
            free: crate::tool_scene::free_adr(model, "sponge_free")?,
        })
    }
}

// Task memory after the twin's: the swept angle, the last angle round the plate, whether
// the last step counted.
const SWEPT: usize = MEMORY_LEN;
const LAST: usize = MEMORY_LEN + 1;
const COUNTING: usize = MEMORY_LEN + 2;

impl TaskLogic for Sponge {
    fn state_keys(&self) -> &'static [StateKey] {
        &STATE_KEYS
    }

    fn randomise(&self, rng: &mut Rng) -> Vec<Vec<f64>> {
        let d = super::base::uniform(
            rng,
            &[
                (-PLATE_RANGE[0], PLATE_RANGE[0]),
                (-PLATE_RANGE[1], PLATE_RANGE[1]),
            ],
        );
        vec![vec![PLATE_XY[0] + d[0], PLATE_XY[1] + d[1], 0.0]]
    }

    fn initial_qpos(&self, rng: &mut Rng, params: &[Vec<f64>], qpos: &mut [f64]) {
        self.twin.arm.home(qpos);
        let yaw = rng.uniform(-YAW_RANGE, YAW_RANGE);
        let p = &params[0];
        crate::tool_scene::set_free(
            qpos,
            self.free,
            [
                p[0] + SPONGE_OFFSET[0],
                p[1] + SPONGE_OFFSET[1],
                SPONGE_HALF[2],
            ],
            yaw,
        );
    }

    fn observation_names(&self, model: &MjModel) -> Option<Vec<String>> {
        Some(self.twin.observation_names(model, "progress"))
    }

    fn observe(&self, d: &Data, out: &mut [f64]) {
        // The progress value is not in the state: the observation shows 0 (the episode
        // memory holds the swept angle).
        self.twin.observe(d, d.site_xpos()[self.plate], 0.0, out);
    }

    fn conditions(&self, d: &Data, memory: &mut Vec<f64>) -> Vec<Condition> {
        self.twin.track(d, memory);
        memory.resize(MEMORY_LEN + 3, 0.0);
        let s = d.xpos()[self.twin.object];
        let c = d.site_xpos()[self.plate];
        let (dx, dy) = (s[0] - c[0], s[1] - c[1]);
        let on_plate = (dx * dx + dy * dy).sqrt() < PLATE_INNER && s[2] - c[2] < ON_PLATE_HEIGHT;
        let counting = on_plate && self.twin.touching(d) && Tracker::lifted(memory);
        let angle = dy.atan2(dx);
        if counting && memory[COUNTING] != 0.0 {
            // The step's change of angle, unwrapped into (-pi, pi].
            let mut da = angle - memory[LAST];
            while da > PI {
                da -= 2.0 * PI;
            }
            while da <= -PI {
                da += 2.0 * PI;
            }
            memory[SWEPT] += da;
        }
        memory[LAST] = angle;
        memory[COUNTING] = f64::from(counting);
        let turns = memory[SWEPT].abs() / (2.0 * PI);
        let lifted = Tracker::lifted(memory);
        vec![
            Condition {
                name: "lifted",
                holds: lifted,
                value: f64::from(lifted),
            },
            Condition {
                name: "circles",
                holds: turns >= CIRCLES,
                value: turns,
            },
        ]
    }

    robot_hooks!();
}
