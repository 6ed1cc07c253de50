//! The digital twin of the real-world setup: an ORCA v1 right hand on a Franka Emika Panda,
//! driven as the real robot is, with three tasks (`orca-bottle`, `orca-pan`, `orca-sponge`).
//!
//! - [`robot`]: the arm and hand joined with dexforge's MJCF attach; the mount transform,
//!   home pose and sites.
//! - [`control`]: the real robot's interface. An action is a 7-D end-effector target pose
//!   (x, y, z, quaternion w, x, y, z) plus 17 hand joint targets (rad), at 10 Hz; the arm follows
//!   the pose through differential IK on MuJoCo's Jacobians; safety aborts end an episode.
//! - [`failure`]: the failure classes of a failed episode, from the simulator state.
//! - [`bottle`], [`pan`], [`sponge`]: the tasks (DESIGN: no public scene files exist), on the
//!   shared scene, observation and controller binding of `base.rs`; `run.rs` makes
//!   environments with other controller settings and labels a failed episode.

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
pub mod bottle;
pub mod control;
pub mod failure;
pub mod pan;
pub mod robot;
mod run;
pub mod sponge;

pub use base::{
    CAMERAS, EVAL_SEEDS, FRONT_CAMERA, IMAGE_SIZE, IMPRATIO, OBS_DIM, PROPRIO_DIM, base_scene,
    subtree,
};
pub use control::{CONTROL_HZ, FRAME_SKIP, TIMESTEP};
pub use run::{bottle_env, failure_class, pan_env, sponge_env, track_circle};

#[cfg(test)]
#[path = "../../tests/unit/twin.rs"]
mod tests;
