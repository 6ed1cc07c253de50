//! What the twin's scripted experts share: the hand's open and closed joint targets, the
//! orientations they command, and the one action that puts the palm centre (site `S_grasp`)
//! at a target with the flange at a given orientation.

use dexforge_envs::twin::{Arm, ControlConfig, HAND_JOINTS};
use dexforge_envs::{Env, EnvError};
use dexforge_math::{Mat3, Vec3, mat_to_quat, mat3_from_row_major, quat_to_mat, rot_x, rot_z};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;

/// Palm-down rotation (rad) about world x from the home orientation (palm facing -y).
pub const PALM_DOWN: f64 = std::f64::consts::FRAC_PI_2;

/// The robot as an expert drives it: the controller's view of it, the palm site, and the
/// hand's targets from its reset pose.
pub struct OrcaHand {
    /// The controller's ids (read-only use: the pose and the joints).
    pub arm: Arm,
    palm: usize,
    flange: usize,
    /// The flange's orientation at reset.
    pub home: Mat3,
    /// Hand joint targets of the open hand (the reset pose).
    pub open: Vec<f64>,
    /// Hand joint targets of the closed hand.
    pub closed: Vec<f64>,
}

/// Finds a named element of `env`'s model for expert `who`.
pub fn find(env: &Env, who: &str, ty: MjtObjBase, name: &str) -> Result<usize, EnvError> {
    env.model()
        .name_to_id(ty, name)
        .ok_or_else(|| EnvError::Expert {
            expert: who.to_string(),
            source: Box::new(EnvError::MissingElement {
                kind: dexforge_envs::task::kind_name(ty),
                name: name.to_string(),
            }),
        })
}

impl OrcaHand {
    /// Binds the robot of a twin environment.
    pub fn new(env: &Env, who: &str) -> Result<Self, EnvError> {
        Ok(OrcaHand {
            arm: Arm::bind(env.model(), ControlConfig::default())?,
            palm: find(env, who, MjtObjBase::mjOBJ_SITE, "S_grasp")?,
            flange: find(env, who, MjtObjBase::mjOBJ_SITE, "S_flange")?,
            home: Mat3::identity(),
            open: Vec::new(),
            closed: Vec::new(),
        })
    }

    /// Reads the reset pose: the home orientation and the open hand. The closed hand moves
    /// each flexion joint (mcp, pip, dip) `close` of its range from the open pose towards its
    /// upper limit; the other joints keep their open targets.
    pub fn reset(&mut self, env: &Env, close: f64) {
        let d = env.data();
        let hold = self.arm.hold_action(d);
        self.home = quat_to_mat([hold[3], hold[4], hold[5], hold[6]]);
        self.open = hold[7..].to_vec();
        let ranges = self.arm.hand_range();
        self.closed = HAND_JOINTS
            .iter()
            .enumerate()
            .map(|(i, j)| {
                if j.ends_with("_mcp") || j.ends_with("_pip") || j.ends_with("_dip") {
                    self.open[i] + close * (ranges[i][1] - self.open[i])
                } else {
                    self.open[i]
                }
            })
            .collect();
    }

    /// The palm centre (world).
    pub fn palm(&self, env: &Env) -> Vec3 {
        env.data().site_xpos()[self.palm].into()
    }

    /// The home orientation turned by `tilt` about world x, then by `yaw` about world z.
    pub fn orientation(&self, tilt: f64, yaw: f64) -> Mat3 {
        rot_z(yaw) * rot_x(tilt) * self.home
    }

    /// The action that puts the palm centre at `target` with the flange at orientation `r`,
    /// the hand `grip` of the way (0 open, 1 closed) from open to closed: the palm's offset
    /// from the flange, measured in the flange's frame now, turned into `r`.
    pub fn action(&self, env: &Env, target: Vec3, r: &Mat3, grip: f64) -> Vec<f64> {
        let d = env.data();
        let now = mat3_from_row_major(&d.site_xmat()[self.flange]);
        let ee = Vec3::from(d.site_xpos()[self.flange]);
        let local = now.transpose() * (self.palm(env) - ee);
        let flange = target - r * local;
        let mut a: Vec<f64> = flange.iter().copied().collect();
        a.extend_from_slice(&mat_to_quat(r));
        a.extend(
            self.open
                .iter()
                .zip(&self.closed)
                .map(|(o, k)| o + grip.clamp(0.0, 1.0) * (k - o)),
        );
        a
    }
}
