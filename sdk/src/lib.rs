//! dexforge: scenes, environments and tools for dexterous manipulation on MuJoCo.
//!
//! This facade re-exports the workspace crates under short names:
//! [`mjcf`] (typed MJCF), [`assets`] (asset locations), [`envs`] (tasks),
//! [`retarget`] (hand-keypoint conventions and retargeting), [`datasets`] (demonstration
//! datasets and their LeRobot export), [`demos`] (expert demonstrations), [`encoders`] (frozen
//! visual encoders and the dataset feature cache), [`eval`] (the scoring protocol),
//! [`viewer`] (an interactive window on a task), [`io`] (bounded reads, whole-or-absent
//! writes).
//!
//! ```
//! let door = dexforge::envs::reference::scene_path("door").unwrap();
//! let model = dexforge::mjcf::Mjcf::from_file(door).unwrap().compile().unwrap();
//! assert_eq!(dexforge::mjcf::ModelSummary::of(&model).nu, 28);
//! ```

#![warn(missing_docs)]

pub use dexforge_assets as assets;
pub use dexforge_datasets as datasets;
pub use dexforge_demos as demos;
pub use dexforge_encoders as encoders;
pub use dexforge_envs as envs;
pub use dexforge_eval as eval;
pub use dexforge_io as io;
pub use dexforge_mjcf as mjcf;
pub use dexforge_retarget as retarget;
pub use dexforge_viewer as viewer;
