//! dexforge environments.
//!
//! [`reference`] loads the published DAPG Adroit scenes (door, hammer, pen, relocate) as
//! shipped by gymnasium-robotics and steps them with MuJoCo, the baseline every dexforge task
//! is compared against.

pub mod reference;
