//! What the four DAPG tasks share: the table, lights, cameras, the forearm with its arm
//! joints, the hand, and the numbers common to their specs.

use crate::scene::{self, ArmJoint};
use crate::task::{Family, Reference, SuccessRule, TaskSpec};
use dexforge_mjcf::{
    Actuator, Body, Camera, Geom, Inertial, Joint, Kind, Mjcf, Orientation, Result,
};

/// Cameras every DAPG task has (tasks.md): name, position, orientation.
pub(crate) const CAMERAS: [(&str, [f64; 3], Orientation); 5] = [
    (
        "fixed",
        [0.0, -0.7, 0.7],
        Orientation::Quat([0.92388, 0.382683, 0.0, 0.0]),
    ),
    (
        "vil_camera",
        [0.0, -1.2, 1.2],
        Orientation::Quat([0.92388, 0.382683, 0.0, 0.0]),
    ),
    (
        "view_1",
        [-0.8, -0.8, 0.8],
        Orientation::Euler([0.785, -0.785, -0.785]),
    ),
    (
        "view_4",
        [0.8, -0.8, 0.8],
        Orientation::Euler([0.785, 0.785, 0.785]),
    ),
    ("top", [0.0, 0.0, 1.5], Orientation::Euler([0.0, 0.0, 3.14])),
];

/// The cameras of door, hammer and relocate (pen adds its own views).
pub(crate) const TASK_CAMERAS: &[&str] = &["fixed", "vil_camera", "view_1", "view_4", "top"];

/// A DAPG task's numbers: what differs between the four is the name, summary, dimensions,
/// horizon, success count, cameras and the reference environment (tasks.md); every DAPG task
/// steps 5 physics steps per control step, has no action noise and judges success by the
/// R3M/DAPG rule (the goal held on more than `success_more_than` steps).
#[allow(clippy::too_many_arguments)]
pub(crate) const fn dapg_spec(
    name: &'static str,
    summary: &'static str,
    [action_dim, obs_dim, proprio_dim]: [usize; 3],
    horizon: usize,
    success_more_than: usize,
    cameras: &'static [&'static str],
    gym_id: &'static str,
    scene: &'static str,
) -> TaskSpec {
    TaskSpec {
        name,
        summary,
        family: Family::Dapg,
        action_dim,
        obs_dim,
        proprio_dim,
        horizon,
        success: SuccessRule::MoreThan(success_more_than),
        frame_skip: 5,
        cameras,
        action_noise: 0.0,
        reference: Some(Reference { gym_id, scene }),
    }
}

/// The shared part of a DAPG scene, in the order of the reference XMLs (which fixes the
/// order of bodies, joints and actuators, and so the layout of qpos and ctrl).
pub(crate) fn base_scene(
    model: &str,
    forearm_euler: [f64; 3],
    arm: &[ArmJoint],
    extra_cameras: &[(&str, [f64; 3], Orientation)],
) -> Result<Mjcf> {
    let mut m = Mjcf::new(model);
    scene::add_light_and_ground(&mut m);
    let mut cameras: Vec<(&str, [f64; 3], Orientation)> = CAMERAS[..2].to_vec();
    cameras.extend_from_slice(extra_cameras);
    for c in &CAMERAS[2..] {
        if !cameras.iter().any(|e| e.0 == c.0) {
            cameras.push(*c);
        }
    }
    for (name, pos, o) in cameras {
        m.worldbody().add(Camera::new(name).pos(pos).orientation(o));
    }
    m.worldbody().add(scene::table());
    m.worldbody().add(
        Body::new("vive_tracker")
            .pos([0.0, -0.35, 0.25])
            .mocap(true)
            .add(Inertial::new([0.0; 3], 0.064).diaginertia([1.70667e-05; 3]))
            .add(
                Geom::cylinder(0.03, 0.01)
                    .contype(0)
                    .conaffinity(0)
                    .group(3)
                    .rgba([0.3, 0.3, 0.3, 0.3]),
            ),
    );
    m.worldbody()
        .add(scene::forearm([0.0, -0.7, 0.2], forearm_euler, arm));
    for j in arm {
        m.actuator().add(
            Actuator::general(&format!("A_{}", j.name), j.name)
                .ctrlrange(j.range)
                .biastype("affine")?
                .gainprm(&[500.0, 0.0, 0.0])
                .biasprm(&[0.0, -200.0, 0.0]),
        );
    }
    scene::attach_hand(&mut m)?;
    scene::bake_hand_gains(&mut m)?;
    Ok(m)
}

/// Inserts `el` as the first child of top-level section `kind` (the reference XMLs list
/// their own sensors and contacts before the hand's).
pub(crate) fn prepend(m: &mut Mjcf, kind: Kind, el: impl Into<dexforge_mjcf::Element>) {
    m.section(kind).children_mut().insert(0, el.into());
}

/// A slide joint with no limit and no damping (the free-floating objects of the tasks).
pub(crate) fn free_slide(name: &str, axis: [f64; 3]) -> Joint {
    Joint::slide(name)
        .pos([0.0; 3])
        .axis(axis)
        .limited(false)
        .damping(0.0)
}

/// A hinge joint with no limit (the free-floating objects of the tasks).
pub(crate) fn free_hinge(name: &str, axis: [f64; 3], damping: f64) -> Joint {
    Joint::hinge(name)
        .pos([0.0; 3])
        .axis(axis)
        .limited(false)
        .damping(damping)
}

/// The six object joints OBJTx..OBJRz of hammer, pen and relocate.
pub(crate) fn object_joints(body: Body, rot_damping: f64) -> Body {
    body.add(free_slide("OBJTx", [1.0, 0.0, 0.0]))
        .add(free_slide("OBJTy", [0.0, 1.0, 0.0]))
        .add(free_slide("OBJTz", [0.0, 0.0, 1.0]))
        .add(free_hinge("OBJRx", [1.0, 0.0, 0.0], rot_damping))
        .add(free_hinge("OBJRy", [0.0, 1.0, 0.0], rot_damping))
        .add(free_hinge("OBJRz", [0.0, 0.0, 1.0], rot_damping))
}
