//! dexforge's math vocabulary, on [nalgebra]: vectors, rotations, poses, the conversions to and
//! from the arrays MuJoCo's model and data hand out, and the two linear solves the project uses
//! (an SPD solve and one damped least-squares step, with or without a null-space motion).
//!
//! # Conventions
//! - Vectors are [`Vec3`]; MuJoCo hands them out as `[f64; 3]`, and `Vec3::from(a)` /
//!   `<[f64; 3]>::from(v)` convert both ways.
//! - Rotations are [`Mat3`]. MuJoCo stores matrices row-major (`xmat`, `[f64; 9]`); nalgebra
//!   stores them column-major, so go through [`mat3_from_row_major`] / [`mat3_to_row_major`]
//!   (or [`mat3_from_rows`] / [`mat3_to_rows`] for `[[f64; 3]; 3]`).
//! - Quaternions are `[f64; 4]` in MuJoCo's order (w, x, y, z); [`quat_from_wxyz`] gives
//!   nalgebra's [`Quat`], and [`UnitQuat`] (nalgebra's `UnitQuaternion`) composes
//!   orientations.
//! - Euler angles (a, b, c) are intrinsic x-y-z rotations, R = Rx(a) Ry(b) Rz(c): MuJoCo's
//!   `euler="a b c"` with the default `eulerseq="xyz"`, and the convention of the DAPG reference
//!   environments' observations and pen targets.
//!
//! The rotation conversions spell out their arithmetic instead of calling nalgebra's
//! (`UnitQuaternion::to_rotation_matrix` and friends order their products differently): the
//! observations built from them must stay equal, bit for bit, to the reference environments'.
//!
//! ```
//! use dexforge_math::{Mat3, Vec3, quat_to_mat, mat_to_quat};
//! let q = [0.5f64.sqrt(), 0.0, 0.0, 0.5f64.sqrt()]; // 90° about z
//! let m = quat_to_mat(q);
//! assert!((m * Vec3::x() - Vec3::y()).norm() < 1e-12);
//! let back = mat_to_quat(&m);
//! assert!((0..4).all(|i| (back[i] - q[i]).abs() < 1e-12));
//! ```
#![warn(missing_docs)]

pub use nalgebra;

mod pose;
mod rotation;
mod solve;
mod types;

pub use pose::Pose;
pub use rotation::*;
pub use solve::{DampedLeastSquares, solve_spd};
pub use types::{
    Mat3, MatX, Quat, UnitQuat, Vec3, VecX, dist, look_at, mat3_from_row_major, mat3_from_rows,
    mat3_to_row_major, mat3_to_rows, quat_from_wxyz, quat_to_wxyz,
};
