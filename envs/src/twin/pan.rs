//! `orca-pan`: grasp a pan by its handle, lift it and place it stably on an induction stove
//! (DESIGN).
//!
//! The pan lies free on the table; the stove's position and yaw and the pan's position and yaw
//! are randomised (`STOVE_RANGE`, `PAN_RANGE`, `YAW_RANGE`). Per-step goal: `lifted`, the
//! pan rose `crate::twin::failure::LIFT_HEIGHT` above its start at some step of the episode;
//! `pan_over_plate`, its bottom centre within [`PLATE_XY`] (horizontally) of the plate
//! centre; `pan_on_plate`, within [`BELOW_TOLERANCE`] below to [`PLATE_ABOVE`] above the
//! plate surface; `pan_level`, tilted less than `MAX_TILT`; `pan_still`, slower than
//! `MAX_SPEED`. Episode success: the goal holds on at least 10 steps (1 s).
//! The `orca-pan-distractor` variant adds a second pan ([`distractor_scene`]), the zero-shot
//! "distractor object".

use super::base::{Twin, twin_spec};
use super::control::ControlConfig;
use super::failure::Tracker;
use crate::EnvError;
use crate::rng::Rng;
use crate::task::{Condition, Data, StateKey, Target, TaskLogic, TaskSpec, id};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use dexforge_mjcf::{Body, Freejoint, Geom, Mjcf, Site};

/// Horizontal distance (m) from pan bottom to plate centre within which the pan is on target
/// (the same as the tool task `pan`'s).
pub const PLATE_XY: f64 = 0.05;
/// Height (m) above the plate surface within which the pan counts as placed.
pub const PLATE_ABOVE: f64 = 0.02;
/// Depth (m) below the plate surface still accepted (contact penetration).
pub const BELOW_TOLERANCE: f64 = 0.005;
/// Largest tilt (rad) of a pan placed stably: 10 degrees.
pub(crate) const MAX_TILT: f64 = 10.0 * std::f64::consts::PI / 180.0;
/// Largest speed (m/s) of a pan placed stably.
pub(crate) const MAX_SPEED: f64 = 0.05;
/// Nominal pan position (xy, m); the handle points towards -y (the robot's right).
pub const PAN_XY: [f64; 2] = [0.1, 0.15];
/// Half ranges (m) of the pan's xy randomisation.
pub(crate) const PAN_RANGE: [f64; 2] = [0.05, 0.05];
/// Nominal stove position (xy, m).
pub const STOVE_XY: [f64; 2] = [0.1, -0.2];
/// Half ranges (m) of the stove's xy randomisation.
pub(crate) const STOVE_RANGE: [f64; 2] = [0.05, 0.04];
/// Half range (rad) of the pan's and the stove's yaw randomisation: 20 degrees.
pub(crate) const YAW_RANGE: f64 = 20.0 * std::f64::consts::PI / 180.0;
/// Pan radius, wall height and handle length (m).
pub(crate) const PAN_SIZE: [f64; 3] = [0.09, 0.03, 0.14];
/// Pan mass (kg): a light aluminium pan the ORCA hand can lift.
pub(crate) const PAN_MASS: f64 = 0.35;
/// Stove body half sizes (m); the plate sits on top.
pub(crate) const STOVE_HALF: [f64; 3] = [0.14, 0.14, 0.015];
/// Episode length in control steps (45 s at 10 Hz).
pub const HORIZON: usize = 450;

/// The task's numbers.
pub const SPEC: TaskSpec = twin_spec(
    "orca-pan",
    "grasp the pan, lift it and place it stably on the induction stove",
    HORIZON,
    crate::SuccessRule::AtLeast(10),
);
/// The distractor variant's numbers.
pub const DISTRACTOR_SPEC: TaskSpec = twin_spec(
    "orca-pan-distractor",
    "orca-pan with a second pan in the scene",
    HORIZON,
    crate::SuccessRule::AtLeast(10),
);

const STATE_KEYS: [StateKey; 2] = [
    StateKey {
        key: "stove_pos",
        target: Target::BodyPos("stove"),
    },
    StateKey {
        key: "stove_quat",
        target: Target::BodyQuat("stove"),
    },
];

/// The task's registry entry (default controller settings).
pub fn entry() -> crate::TaskEntry {
    entry_with(ControlConfig::default(), false)
}

/// The distractor variant's registry entry.
pub fn distractor_entry() -> crate::TaskEntry {
    entry_with(ControlConfig::default(), true)
}

pub(super) fn entry_with(config: ControlConfig, distractor: bool) -> crate::TaskEntry {
    let bind = move |m: &MjModel| Pan::bind(m, config);
    if distractor {
        crate::TaskEntry::new(
            DISTRACTOR_SPEC,
            super::base::configured(distractor_scene, config),
            bind,
        )
    } else {
        crate::TaskEntry::new(SPEC, super::base::configured(scene, config), bind)
    }
}

/// A pan named `name` at `xy`, with sites `<name>_bottom` and `<name>_handle`.
fn pan_body(name: &str, xy: [f64; 2], rgba: [f64; 4]) -> Result<Body, EnvError> {
    let [r, wall, handle] = PAN_SIZE;
    let mut b = Body::new(name)
        .pos([xy[0], xy[1], 0.006])
        .add(Freejoint::new(&format!("{name}_free")))
        .add(
            Geom::cylinder(r, 0.005)
                .name(&format!("{name}_base"))
                .rgba(rgba)
                .attr("mass", PAN_MASS * 0.6)?,
        );
    // The wall: twelve boxes round the rim.
    for k in 0..12 {
        let a = k as f64 * std::f64::consts::PI / 6.0;
        b = b.add(
            Geom::cuboid([0.004, r * 0.27, wall / 2.0])
                .pos([r * a.cos(), r * a.sin(), wall / 2.0])
                .euler([0.0, 0.0, a])
                .rgba(rgba)
                .attr("mass", PAN_MASS * 0.2 / 12.0)?,
        );
    }
    Ok(b.add(
        Geom::cuboid([0.012, handle / 2.0, 0.008])
            .name(&format!("{name}_handle_geom"))
            .pos([0.0, -(r + handle / 2.0), 0.025])
            .rgba([0.15, 0.1, 0.08, 1.0])
            .attr("mass", PAN_MASS * 0.2)?,
    )
    .add(
        Site::new(&format!("{name}_bottom"))
            .pos([0.0, 0.0, -0.005])
            .size(&[0.005]),
    )
    .add(
        Site::new(&format!("{name}_handle"))
            .pos([0.0, -(r + handle / 2.0), 0.025])
            .size(&[0.005]),
    ))
}

/// The pan scene.
pub fn scene() -> Result<Mjcf, EnvError> {
    let mut m = super::base::base_scene("dexforge-orca-pan")?;
    let [hx, hy, hz] = STOVE_HALF;
    m.worldbody().add(
        Body::new("stove")
            .pos([STOVE_XY[0], STOVE_XY[1], 0.0])
            .add(
                Geom::cuboid([hx, hy, hz])
                    .name("stove_body")
                    .pos([0.0, 0.0, hz])
                    .rgba([0.1, 0.1, 0.1, 1.0]),
            )
            .add(
                Geom::cylinder(0.1, 0.001)
                    .name("stove_plate")
                    .pos([0.0, 0.0, 2.0 * hz + 0.001])
                    .rgba([0.6, 0.1, 0.1, 1.0]),
            )
            .add(
                Site::new("plate_center")
                    .pos([0.0, 0.0, 2.0 * hz + 0.002])
                    .size(&[0.005]),
            ),
    );
    m.worldbody()
        .add(pan_body("pan", PAN_XY, [0.3, 0.3, 0.32, 1.0])?);
    Ok(m)
}

/// Where the distractor pan starts (xy, m): beyond the stove from the robot.
pub(crate) const DISTRACTOR_XY: [f64; 2] = [0.3, 0.0];

/// The distractor variant's scene: a second, copper-coloured pan.
pub fn distractor_scene() -> Result<Mjcf, EnvError> {
    let mut m = scene()?;
    m.worldbody().add(pan_body(
        "pan_distractor",
        DISTRACTOR_XY,
        [0.7, 0.4, 0.2, 1.0],
    )?);
    Ok(m)
}

/// Pan logic bound to a compiled scene.
pub struct Pan {
    twin: Twin,
    bottom: usize,
    plate: usize,
    free: usize,
    pan: usize,
}

impl Pan {
    /// Resolves the ids the task reads (either scene), with controller settings `config`.
    pub fn bind(model: &MjModel, config: ControlConfig) -> Result<Self, EnvError> {
        Ok(Pan {
            twin: Twin::bind(model, config, "pan")?,
            bottom: id(model, MjtObjBase::mjOBJ_SITE, "pan_bottom")?,
            plate: id(model, MjtObjBase::mjOBJ_SITE, "plate_center")?,
            free: crate::tool_scene::free_adr(model, "pan_free")?,
            pan: id(model, MjtObjBase::mjOBJ_BODY, "pan")?,
        })
    }
}

impl TaskLogic for Pan {
    fn state_keys(&self) -> &'static [StateKey] {
        &STATE_KEYS
    }

    fn randomise(&self, rng: &mut Rng) -> Vec<Vec<f64>> {
        let d = super::base::uniform(
            rng,
            &[
                (-STOVE_RANGE[0], STOVE_RANGE[0]),
                (-STOVE_RANGE[1], STOVE_RANGE[1]),
                (-YAW_RANGE, YAW_RANGE),
            ],
        );
        let (s, c) = (d[2] / 2.0).sin_cos();
        vec![
            vec![STOVE_XY[0] + d[0], STOVE_XY[1] + d[1], 0.0],
            vec![c, 0.0, 0.0, s],
        ]
    }

    fn initial_qpos(&self, rng: &mut Rng, _params: &[Vec<f64>], qpos: &mut [f64]) {
        self.twin.arm.home(qpos);
        let d = super::base::uniform(
            rng,
            &[
                (-PAN_RANGE[0], PAN_RANGE[0]),
                (-PAN_RANGE[1], PAN_RANGE[1]),
                (-YAW_RANGE, YAW_RANGE),
            ],
        );
        crate::tool_scene::set_free(
            qpos,
            self.free,
            [PAN_XY[0] + d[0], PAN_XY[1] + d[1], 0.006],
            d[2],
        );
    }

    fn observation_names(&self, model: &MjModel) -> Option<Vec<String>> {
        Some(self.twin.observation_names(model, "progress"))
    }

    fn observe(&self, d: &Data, out: &mut [f64]) {
        self.twin.observe(d, d.site_xpos()[self.plate], 0.0, out);
    }

    fn conditions(&self, d: &Data, memory: &mut Vec<f64>) -> Vec<Condition> {
        self.twin.track(d, memory);
        let [over, on] = plate_conditions(d.site_xpos()[self.bottom], d.site_xpos()[self.plate]);
        // Tilt: the angle between the pan's z axis and the world's.
        let zz = d.xmat()[self.pan][8].clamp(-1.0, 1.0);
        let tilt = zz.acos();
        let v = self.free_speed(d);
        let lifted = Tracker::lifted(memory);
        vec![
            Condition {
                name: "lifted",
                holds: lifted,
                value: f64::from(lifted),
            },
            over,
            on,
            Condition {
                name: "pan_level",
                holds: tilt < MAX_TILT,
                value: tilt,
            },
            Condition {
                name: "pan_still",
                holds: v < MAX_SPEED,
                value: v,
            },
        ]
    }

    robot_hooks!();
}

impl Pan {
    /// The pan's linear speed (its free joint's translational velocity).
    fn free_speed(&self, d: &Data) -> f64 {
        let m = d.model();
        let j = m.body_jntadr()[self.pan] as usize;
        let v = m.jnt_dofadr()[j] as usize;
        let q = d.qvel();
        (q[v] * q[v] + q[v + 1] * q[v + 1] + q[v + 2] * q[v + 2]).sqrt()
    }
}

/// `pan_over_plate` and `pan_on_plate` for a pan bottom and a plate centre (the tool task's
/// Rust reference uses it too).
pub(crate) fn plate_conditions(bottom: [f64; 3], plate: [f64; 3]) -> [Condition; 2] {
    let xy = ((bottom[0] - plate[0]).powi(2) + (bottom[1] - plate[1]).powi(2)).sqrt();
    let dz = bottom[2] - plate[2];
    [
        Condition {
            name: "pan_over_plate",
            holds: xy < PLATE_XY,
            value: xy,
        },
        Condition {
            name: "pan_on_plate",
            holds: (-BELOW_TOLERANCE..=PLATE_ABOVE).contains(&dz),
            value: dz,
        },
    ]
}
