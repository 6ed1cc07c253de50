//! A typed model of MuJoCo's MJCF.
//!
//! - [`Mjcf`] holds a whole model; [`Element`] is one element, with attributes typed by the
//!   [`schema`] and kept in a stable order.
//! - The builders ([`Body`], [`Geom`], [`Joint`], [`Actuator`], ...) author scenes in code;
//!   [`Mjcf::attach`] puts one model inside another with name prefixes.
//! - [`Mjcf::from_file`] parses existing MJCF (includes spliced, every element remembering
//!   its file and line); [`Mjcf::to_xml`] writes it back deterministically.
//! - [`Mjcf::compile`] builds a MuJoCo model in memory; errors name file, line and element.
//!
//! ```
//! use dexforge_mjcf::{Mjcf, Body, Geom, Freejoint};
//! let mut m = Mjcf::new("drop");
//! m.worldbody().add(Geom::plane([1.0, 1.0, 0.1]));
//! m.worldbody().add(
//!     Body::new("ball").pos([0.0, 0.0, 0.5]).add(Freejoint::new("free")).add(Geom::sphere(0.05)),
//! );
//! assert_eq!(m.to_xml(), m.clone().to_xml()); // deterministic
//! let model = m.compile().unwrap();
//! assert_eq!((model.ffi().nq, model.ffi().nbody), (7, 2));
//! ```
#![warn(missing_docs)]

pub mod builder;
mod compile;
mod element;
mod error;
pub mod messages;
mod model;
mod parse;
pub mod schema;
mod value;
mod write;

pub use builder::*;
pub use element::{Element, Orientation};
pub use error::{Error, Location, Origin, Result};
pub use model::Mjcf;
pub use schema::{AttrType, Kind, Namespace};
pub use value::{Value, fmt_real};

/// The MuJoCo library version this crate is linked against (for example `3.17.0`).
pub fn mujoco_version() -> &'static str {
    mujoco_rs::mujoco_version()
}

/// The sizes of a compiled model that `dexforge validate` reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ModelSummary {
    /// Position coordinates.
    pub nq: i64,
    /// Degrees of freedom.
    pub nv: i64,
    /// Actuators.
    pub nu: i64,
    /// Bodies, the world included.
    pub nbody: i64,
    /// Geoms.
    pub ngeom: i64,
    /// Sites.
    pub nsite: i64,
    /// Cameras.
    pub ncam: i64,
}

impl ModelSummary {
    /// Reads the sizes of `model`.
    pub fn of(model: &mujoco_rs::prelude::MjModel) -> Self {
        let f = model.ffi();
        ModelSummary {
            nq: f.nq as i64,
            nv: f.nv as i64,
            nu: f.nu as i64,
            nbody: f.nbody as i64,
            ngeom: f.ngeom as i64,
            nsite: f.nsite as i64,
            ncam: f.ncam as i64,
        }
    }
}

impl std::fmt::Display for ModelSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "nq={} nv={} nu={} nbody={} ngeom={} nsite={} ncam={}",
            self.nq, self.nv, self.nu, self.nbody, self.ngeom, self.nsite, self.ncam
        )
    }
}

/// Re-export of the MuJoCo bindings, so users reach the same types.
pub use mujoco_rs;

/// Re-export of dexforge's math vocabulary (vectors, rotations, poses, solves), the types
/// orientations and MuJoCo's arrays convert to.
pub use dexforge_math as math;
