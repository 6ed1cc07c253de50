//! The four DAPG Adroit tasks (door, hammer, pen, relocate), rebuilt with dexforge's builder
//! API around the Adroit hand parsed from the gymnasium-robotics assets. Each task module holds
//! its scene, its randomisation, its observation and its success rule; its public items are
//! the task's numbers (`SPEC`) and its success thresholds, the rest is reached through the
//! registry (`Env::new("door")`). `base` holds what they share: the table, lights, cameras,
//! the forearm with its arm joints, and the hand.
// The reference XML and reward write 3.14 and 1.57, not pi and pi / 2; the scenes and rewards
// keep those literals to stay bit-exact with gymnasium-robotics.
#![allow(clippy::approx_constant)]

mod base;
pub mod door;
pub mod hammer;
pub mod pen;
pub mod relocate;
