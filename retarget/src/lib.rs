//! Retargeting human hand motion onto robot hands.
//!
//! - [`glove`]: Rokoko Studio JSON (v3/v2) and BVH glove recordings as keypoints.
//! - [`live`]: Rokoko Studio's UDP live stream, received into bounded state.
//! - [`hand`]: loading a robot hand (Adroit, URDF, MJCF) with its retargeting config.
//! - [`keypoints`]: 21-keypoint sequences (MediaPipe/OpenPose order) from `.npy`, `.csv`, `.json`.
//! - [`kinematics`]: a robot hand's joint tree from a compiled MuJoCo model (MJCF) or a URDF,
//!   with forward kinematics and analytic Jacobians of link and site frames.
//! - [`config`]: retargeting configs in dex-retargeting's YAML schema (an Adroit config ships).
//! - [`vector`]: vector retargeting (Huber loss on robot-vs-human vectors, joint limits as
//!   bounds, warm start, smoothness term, low-pass filter).
//! - [`wrist`]: the wrist frame, the one transform from a reader's frame into the robot hand's,
//!   and the wrist pose that drives the hand's base joints.
//!
//! Hand-pose estimators emit 21 keypoints in the MediaPipe/OpenPose order (wrist, then four
//! joints per finger from thumb to little finger). MANO-based pipelines use another order;
//! [`mano_to_openpose`] converts.
//!
//! ```
//! use dexforge_retarget::{Finger, keypoint_index};
//! assert_eq!(keypoint_index(Finger::Index, 3), 8); // index fingertip
//! ```
#![warn(missing_docs)]

pub mod config;
pub mod glove;
pub mod hand;
pub mod keypoints;
pub mod kinematics;
mod layout;
pub mod live;
pub mod vector;
pub mod wrist;
pub use layout::{
    Finger, MANO_TO_OPENPOSE, NUM_KEYPOINTS, WRIST, keypoint_index, mano_to_openpose,
};
