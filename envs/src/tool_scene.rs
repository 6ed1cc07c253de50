//! The scene the tool tasks share (the shipped task files `envs/tasks/*.toml` and the twin
//! build on it): the Adroit hand on a free-moving 6-DoF base (slides ARTx, ARTy, ARTz and
//! hinges ARRx, ARRy, ARRz, position servos), gravity-compensated like a hand carried by an
//! arm, on the DAPG table with its top at z = 0; and the helpers placing tools in it.

use crate::EnvError;
use crate::scene::{self, ArmJoint};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use dexforge_mjcf::{Actuator, Camera, Kind, Mjcf, Result, Value};

/// Ratio of frictional to normal contact impedance (MuJoCo `impratio`).
pub(crate) const IMPRATIO: f64 = 10.0;
/// The base joints, in the forearm's frame: forearm x is world -x, forearm y is world +z
/// (up), forearm z is world +y (towards the far side of the table).
pub(crate) const ARM: [ArmJoint; 6] = [
    ArmJoint::slide("ARTx", [1.0, 0.0, 0.0], [-0.4, 0.4]),
    ArmJoint::slide("ARTy", [0.0, 1.0, 0.0], [-0.25, 0.15]),
    ArmJoint::slide("ARTz", [0.0, 0.0, 1.0], [-0.1, 0.6]),
    ArmJoint::hinge("ARRx", [1.0, 0.0, 0.0], [-1.2, 1.2]),
    ArmJoint::hinge("ARRy", [0.0, 1.0, 0.0], [-1.2, 1.2]),
    ArmJoint::hinge("ARRz", [0.0, 0.0, 1.0], [-1.6, 1.6]),
];

/// Position-servo stiffness of the base slides (N/m).
pub(crate) const SLIDE_KP: f64 = 800.0;
/// Velocity gain of the base slides (N s/m): near critical damping of the ~5 kg hand.
pub(crate) const SLIDE_KV: f64 = 120.0;
/// Force limit of the base slides (N), the push of a person's arm.
pub(crate) const SLIDE_FORCE: f64 = 150.0;
/// Position-servo stiffness of the base hinges (N m/rad).
pub(crate) const HINGE_KP: f64 = 150.0;
/// Velocity gain of the base hinges (N m s/rad).
pub(crate) const HINGE_KV: f64 = 10.0;
/// Torque limit of the base hinges (N m).
pub(crate) const HINGE_FORCE: f64 = 30.0;

/// Where the forearm's base sits (world), as in the DAPG relocate scene but higher.
const FOREARM_POS: [f64; 3] = [0.0, -0.7, 0.3];

/// A camera at `pos` looking at `target`, image up towards world +z.
pub(crate) fn look_at(name: &str, pos: [f64; 3], target: [f64; 3]) -> Camera {
    Camera::new(name)
        .pos(pos)
        .xyaxes(crate::math::look_at(pos, target))
}

/// The table, the cameras and the Adroit hand, on the free 6-DoF base (`free_base`: 30
/// actuators) or on a forearm fixed in place (24 actuators).
pub(crate) fn robot_scene(
    model: &str,
    cameras: impl IntoIterator<Item = Camera>,
    free_base: bool,
) -> Result<Mjcf> {
    let mut m = Mjcf::new(model);
    scene::add_light_and_ground(&mut m);
    for c in cameras {
        m.worldbody().add(c);
    }
    m.worldbody().add(scene::table());
    let arm: &[ArmJoint] = if free_base { &ARM } else { &[] };
    // The DAPG scenes' forearm orientation, literals as the reference XML writes them.
    #[allow(clippy::approx_constant)]
    let forearm = scene::forearm(FOREARM_POS, [-1.57, 0.0, 3.14], arm);
    m.worldbody().add(forearm);
    for j in arm {
        let (kp, kv, f) = if j.slide {
            (SLIDE_KP, SLIDE_KV, SLIDE_FORCE)
        } else {
            (HINGE_KP, HINGE_KV, HINGE_FORCE)
        };
        m.actuator().add(
            Actuator::position(&format!("A_{}", j.name), j.name, kp)
                .ctrlrange(j.range)
                .forcerange([-f, f])
                .attr("kv", kv)?,
        );
    }
    scene::attach_hand(&mut m)?;
    scene::bake_hand_gains(&mut m)?;
    // Friction for grasping tools: elliptic cones with impratio 10 (MuJoCo's recommended
    // setting against slip in grasps) instead of the DAPG scenes' 20 no-slip iterations, which
    // cost a quarter of every step once tools rest on the table with 3-4 contacts each.
    // (MuJoCo's island sleeping would also save that cost, but its state is not all in
    // mjData's saved state, so restored episodes would not replay exactly; it stays off.)
    let option = m.section(Kind::Option);
    option.set("cone", "elliptic")?;
    option.set("impratio", IMPRATIO)?;
    option.set("noslip_iterations", 0)?;
    // The hand and forearm are carried as by an arm: gravity-compensated.
    let hand_bodies: Vec<String> = m
        .find(Kind::Body, "forearm")
        .map(|f| {
            f.find_all(Kind::Body)
                .iter()
                .filter_map(|b| b.name().map(str::to_string))
                .collect()
        })
        .unwrap_or_default();
    for b in hand_bodies {
        m.find_mut(Kind::Body, &b)
            .expect("listed")
            .set("gravcomp", Value::Real(1.0))?;
    }
    Ok(m)
}

/// Writes a free joint's qpos: position and a yaw rotation.
pub(crate) fn set_free(qpos: &mut [f64], adr: usize, pos: [f64; 3], yaw: f64) {
    let (s, c) = (yaw / 2.0).sin_cos();
    qpos[adr..adr + 7].copy_from_slice(&[pos[0], pos[1], pos[2], c, 0.0, 0.0, s]);
}

/// The qpos address of a body's free joint.
pub(crate) fn free_adr(model: &MjModel, joint: &str) -> std::result::Result<usize, EnvError> {
    let j = crate::task::id(model, MjtObjBase::mjOBJ_JOINT, joint)?;
    Ok(model.jnt_qposadr()[j] as usize)
}

/// How the brush rests in the cup: its base on the cup's floor against the wall, leaning
/// onto the opposite rim. Returns (lean angle about y, position of the brush origin) in the
/// cup's frame.
pub(crate) fn resting_pose(
    cup: &dexforge_assets::tools::Asset,
    brush: &dexforge_assets::tools::Asset,
) -> (f64, [f64; 3]) {
    // Built assets carry every parameter of their kind.
    let p = |a: &dexforge_assets::tools::Asset, n: &str| {
        a.param(n).expect("a built asset has all its parameters")
    };
    let (r_cup, wall, h) = (p(cup, "radius"), p(cup, "wall"), p(cup, "height"));
    let r = p(brush, "handle_radius");
    let r_in = r_cup - wall;
    let gap = 0.0005;
    // The handle is a capsule: its bottom sphere (centre r above the brush origin) sits in
    // the corner of floor and wall at -x, whatever the lean.
    let c0 = [-r_in + r + gap, 0.0, wall + r + gap];
    let origin = |t: f64| [c0[0] - r * t.sin(), 0.0, c0[2] - r * t.cos()];
    // Signed distance from the rim point at +x to the handle's axis (positive while the rim
    // is still beside the handle), minus the handle radius.
    let clearance = |t: f64| {
        let a = [t.sin(), 0.0, t.cos()];
        let v = [r_in - c0[0], 0.0, h - c0[2]];
        v[0] * a[2] - v[2] * a[0] - r
    };
    // The largest lean that still clears the rim (clearance falls as the lean grows): the
    // brush then rests on it.
    let (mut lo, mut hi) = (0.0, 1.2);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if clearance(mid) > gap {
            lo = mid
        } else {
            hi = mid
        }
    }
    (lo, origin(lo))
}
