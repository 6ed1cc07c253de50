//! The digital twin of the real-world setup: an ORCA v1 right hand on a Franka Emika Panda,
//! driven as the real robot is, with three tasks (`orca-bottle`, `orca-pan`, `orca-sponge`).
//!
//! What a user reaches: the environments with their own controller settings
//! ([`bottle_env`], [`pan_env`], [`sponge_env`], [`ControlConfig`]); the real robot's
//! interface ([`Arm`]: an action is a 7-D end-effector target pose (x, y, z, quaternion w, x,
//! y, z) plus 17 hand joint targets (rad), at [`CONTROL_HZ`]; the arm follows the pose through
//! differential IK on MuJoCo's Jacobians; safety aborts end an episode); the failure class of
//! a failed episode ([`failure_class`]); the cameras, image size and evaluation seeds.
//!
//! Inside: `robot.rs` joins the arm and hand with dexforge's MJCF attach; `control.rs` is the
//! controller; `failure.rs` labels failures from the simulator state; `bottle.rs`, `pan.rs`,
//! `sponge.rs` are the tasks (DESIGN: no public scene files exist), each with its success rule
//! and tuning numbers, on the shared scene, observation and controller binding of `base.rs`;
//! `run.rs` makes environments with other controller settings.

/// The three [`crate::task::TaskLogic`] hooks every twin task shares: the pose + hand action
/// interface and the safety aborts of its `twin: Twin` field's controller.
macro_rules! robot_hooks {
    () => {
        fn custom_actions(&self) -> bool {
            true
        }

        fn action_bounds(&self, _action_dim: usize) -> (Vec<f64>, Vec<f64>) {
            self.twin.arm.action_bounds()
        }

        fn write_ctrl(&self, action: &[f64], d: &mut Data) {
            self.twin.arm.write_ctrl(action, d);
        }

        fn abort(&self, d: &Data, _memory: &mut Vec<f64>) -> Option<String> {
            self.twin.arm.abort(d)
        }
    };
}

mod base;
pub(crate) mod bottle;
mod control;
mod failure;
pub(crate) mod pan;
mod robot;
mod run;
pub(crate) mod sponge;

pub use base::{CAMERAS, EVAL_SEEDS, IMAGE_SIZE};
pub use control::{
    Arm, CONTROL_HZ, ControlConfig, FRAME_SKIP, HAND_JOINTS, TIMESTEP, circle_action, quat_angle,
};
pub use failure::FailureClass;
pub use robot::mount;
pub use run::{bottle_env, failure_class, pan_env, sponge_env, track_circle};

#[cfg(test)]
#[path = "../../tests/unit/twin.rs"]
mod tests;
