//! `orca-bottle`: open a bottle cap with the fingers (DESIGN).
//!
//! A bottle stands fixed on the table (its position randomised within `BOTTLE_RANGE`); its
//! cap turns on a hinge about the bottle's axis with friction (`CAP_FRICTION`, the thread's
//! resistance). Per-step goal: `cap_turned`, the cap's hinge past [`CAP_OPEN_ANGLE`] in the
//! opening direction (counter-clockwise seen from above), AND `attempts_left`, no more than
//! [`MAX_REATTEMPTS`] re-attempts used: an attempt starts whenever the palm comes within
//! `ATTEMPT_RADIUS` of the cap after having been beyond `RELEASE_RADIUS`. Only the hand
//! can turn the cap, so a turned cap was turned with the fingers. Episode success: the goal
//! holds on one step.

use super::base::{MEMORY_LEN, Twin, twin_spec};
use super::control::ControlConfig;
use crate::EnvError;
use crate::rng::Rng;
use crate::task::{Condition, Data, StateKey, Target, TaskLogic, TaskSpec, id};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use dexforge_mjcf::{Body, Geom, Joint, Mjcf, Site};

/// Angle (rad) the cap must turn to count as opened: a quarter turn.
pub const CAP_OPEN_ANGLE: f64 = std::f64::consts::FRAC_PI_2;
/// Dry friction (N m) of the cap's thread.
pub(crate) const CAP_FRICTION: f64 = 0.01;
/// Viscous damping (N m s/rad) of the cap's thread.
pub(crate) const CAP_DAMPING: f64 = 0.002;
/// Re-attempts allowed after the first attempt (the paper: up to 6).
pub const MAX_REATTEMPTS: usize = 6;
/// Palm-to-cap distance (m) that starts an attempt.
pub(crate) const ATTEMPT_RADIUS: f64 = 0.08;
/// Palm-to-cap distance (m) the palm must leave to before a new attempt starts.
pub(crate) const RELEASE_RADIUS: f64 = 0.15;
/// Nominal bottle position (xy, m) and the half ranges of its randomisation.
pub(crate) const BOTTLE_XY: [f64; 2] = [0.05, 0.0];
/// Half ranges (m) of the bottle's xy randomisation.
pub(crate) const BOTTLE_RANGE: [f64; 2] = [0.08, 0.1];
/// Bottle radius and height (m).
pub const BOTTLE_SIZE: [f64; 2] = [0.035, 0.16];
/// Cap radius and height (m).
pub const CAP_SIZE: [f64; 2] = [0.022, 0.022];
/// Episode length in control steps (60 s at 10 Hz: room for re-attempts).
pub const HORIZON: usize = 600;

/// The task's numbers.
pub const SPEC: TaskSpec = twin_spec(
    "orca-bottle",
    "open the bottle cap with the fingers (up to 6 re-attempts)",
    HORIZON,
    crate::SuccessRule::Once,
);

const STATE_KEYS: [StateKey; 1] = [StateKey {
    key: "bottle_pos",
    target: Target::BodyPos("bottle"),
}];

/// The task's registry entry (default controller settings).
pub fn entry() -> crate::TaskEntry {
    entry_with(ControlConfig::default())
}

pub(super) fn entry_with(config: ControlConfig) -> crate::TaskEntry {
    crate::TaskEntry::new(SPEC, super::base::configured(scene, config), move |m| {
        Bottle::bind(m, config)
    })
}

/// The bottle scene.
pub fn scene() -> Result<Mjcf, EnvError> {
    let mut m = super::base::base_scene("dexforge-orca-bottle")?;
    let [r, h] = BOTTLE_SIZE;
    let [cr, ch] = CAP_SIZE;
    m.worldbody().add(
        Body::new("bottle")
            .pos([BOTTLE_XY[0], BOTTLE_XY[1], 0.0])
            .add(
                Geom::cylinder(r, h / 2.0)
                    .name("bottle_body")
                    .pos([0.0, 0.0, h / 2.0])
                    .rgba([0.2, 0.5, 0.3, 1.0]),
            )
            .add(
                Geom::cylinder(0.6 * r, 0.01)
                    .name("bottle_neck")
                    .pos([0.0, 0.0, h + 0.01])
                    .rgba([0.2, 0.5, 0.3, 1.0]),
            )
            .add(
                Body::new("cap")
                    .pos([0.0, 0.0, h + 0.02 + ch / 2.0])
                    .add(
                        Joint::hinge("cap_hinge")
                            .axis([0.0, 0.0, 1.0])
                            .damping(CAP_DAMPING)
                            .attr("frictionloss", CAP_FRICTION)?,
                    )
                    .add(
                        Geom::cylinder(cr, ch / 2.0)
                            .name("cap_geom")
                            .rgba([0.9, 0.9, 0.95, 1.0])
                            .attr("friction", [1.5, 0.02, 0.002])?
                            .attr("mass", 0.01)?,
                    )
                    .add(
                        Site::new("cap_top")
                            .pos([0.0, 0.0, ch / 2.0])
                            .size(&[0.004]),
                    ),
            ),
    );
    Ok(m)
}

/// Bottle logic bound to a compiled scene.
pub struct Bottle {
    twin: Twin,
    hinge: usize,
    cap: usize,
}

impl Bottle {
    /// Resolves the ids the task reads, with controller settings `config`.
    pub fn bind(model: &MjModel, config: ControlConfig) -> Result<Self, EnvError> {
        let j = id(model, MjtObjBase::mjOBJ_JOINT, "cap_hinge")?;
        Ok(Bottle {
            twin: Twin::bind(model, config, "cap")?,
            hinge: model.jnt_qposadr()[j] as usize,
            cap: id(model, MjtObjBase::mjOBJ_SITE, "cap_top")?,
        })
    }
}

// Task memory after the twin's: attempts so far, whether the palm is inside an attempt.
const ATTEMPTS: usize = MEMORY_LEN;
const INSIDE: usize = MEMORY_LEN + 1;

impl TaskLogic for Bottle {
    fn state_keys(&self) -> &'static [StateKey] {
        &STATE_KEYS
    }

    fn randomise(&self, rng: &mut Rng) -> Vec<Vec<f64>> {
        let d = super::base::uniform(
            rng,
            &[
                (-BOTTLE_RANGE[0], BOTTLE_RANGE[0]),
                (-BOTTLE_RANGE[1], BOTTLE_RANGE[1]),
            ],
        );
        vec![vec![BOTTLE_XY[0] + d[0], BOTTLE_XY[1] + d[1], 0.0]]
    }

    fn initial_qpos(&self, _rng: &mut Rng, _params: &[Vec<f64>], qpos: &mut [f64]) {
        self.twin.arm.home(qpos);
    }

    fn observation_names(&self, model: &MjModel) -> Option<Vec<String>> {
        Some(self.twin.observation_names(model, "cap_angle"))
    }

    fn observe(&self, d: &Data, out: &mut [f64]) {
        self.twin
            .observe(d, d.site_xpos()[self.cap], d.qpos()[self.hinge], out);
    }

    fn conditions(&self, d: &Data, memory: &mut Vec<f64>) -> Vec<Condition> {
        self.twin.track(d, memory);
        memory.resize(MEMORY_LEN + 2, 0.0);
        let palm =
            dexforge_mjcf::math::dist(d.site_xpos()[self.twin.palm], d.site_xpos()[self.cap]);
        if memory[INSIDE] == 0.0 && palm < ATTEMPT_RADIUS {
            memory[INSIDE] = 1.0;
            memory[ATTEMPTS] += 1.0;
        } else if memory[INSIDE] != 0.0 && palm > RELEASE_RADIUS {
            memory[INSIDE] = 0.0;
        }
        let angle = d.qpos()[self.hinge];
        let reattempts = (memory[ATTEMPTS] - 1.0).max(0.0);
        vec![
            Condition {
                name: "cap_turned",
                holds: angle >= CAP_OPEN_ANGLE,
                value: angle,
            },
            Condition {
                name: "attempts_left",
                holds: reattempts <= MAX_REATTEMPTS as f64,
                value: reattempts,
            },
        ]
    }

    robot_hooks!();
}
