//! Names of a model's position and velocity values, by joint, and of the other values an
//! observation holds (points, quaternions): what datasets record as the component names of
//! states and proprioception (LeRobot's feature `names`).
//!
//! A one-value joint's position is `<joint>` and its velocity `<joint>_vel`; a free or ball
//! joint's values are `<joint>_<i>` and `<joint>_vel_<i>`; an unnamed joint is `joint<j>`.

use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};

fn joint_name(model: &MjModel, j: usize) -> String {
    match model.id_to_name(MjtObjBase::mjOBJ_JOINT, j) {
        Some(n) if !n.is_empty() => n.to_string(),
        _ => format!("joint{j}"),
    }
}

/// Names of `total` values laid out per joint from addresses `adr`, with `suffix` after the
/// joint's name.
fn per_joint(model: &MjModel, adr: &[i32], total: usize, suffix: &str) -> Vec<String> {
    let njnt = adr.len();
    let mut names = Vec::with_capacity(total);
    for j in 0..njnt {
        let a = adr[j] as usize;
        let b = adr.get(j + 1).map_or(total, |&n| n as usize);
        for i in 0..b - a {
            names.push(if b - a == 1 {
                format!("{}{suffix}", joint_name(model, j))
            } else {
                format!("{}{suffix}_{i}", joint_name(model, j))
            });
        }
    }
    names
}

/// One name per value of `qpos`.
pub fn qpos_names(model: &MjModel) -> Vec<String> {
    per_joint(model, model.jnt_qposadr(), model.ffi().nq as usize, "")
}

/// One name per value of `qvel`.
pub fn qvel_names(model: &MjModel) -> Vec<String> {
    per_joint(model, model.jnt_dofadr(), model.ffi().nv as usize, "_vel")
}

/// The names of the values at qpos addresses `adr`.
pub fn qpos_names_at(model: &MjModel, adr: &[usize]) -> Vec<String> {
    let all = qpos_names(model);
    adr.iter().map(|&a| all[a].clone()).collect()
}

/// `<what>_x`, `<what>_y`, `<what>_z`: a point or a difference of points.
pub fn xyz(what: &str) -> Vec<String> {
    ["x", "y", "z"].map(|c| format!("{what}_{c}")).to_vec()
}

/// `<what>_qw`, `<what>_qx`, `<what>_qy`, `<what>_qz`: a quaternion (w, x, y, z).
pub fn quat(what: &str) -> Vec<String> {
    ["qw", "qx", "qy", "qz"]
        .map(|c| format!("{what}_{c}"))
        .to_vec()
}
