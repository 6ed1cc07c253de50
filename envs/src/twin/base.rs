//! What the three twin tasks share: the control rate and timing, the scene around the robot,
//! the observation, the spec, and the bound controller with the failure tracker ([`Twin`]).

use super::control::{ACTION_DIM, Arm, CONTROL_HZ, ControlConfig, FRAME_SKIP, TIMESTEP};
use super::failure::{self, Observation, Tracker};
use super::robot;
use crate::EnvError;
use crate::scene;
use crate::task::{Data, id};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use dexforge_mjcf::{Kind, Material, Mjcf, Result, Texture};

/// Image size of both cameras (width, height), as the real images are cropped and resized.
pub const IMAGE_SIZE: (usize, usize) = (480, 270);
/// The twin's cameras: the external `front` camera and the `wrist` camera below the hand.
pub const CAMERAS: &[&str] = &["front", "wrist"];
/// Ratio of frictional to normal contact impedance (MuJoCo `impratio`), against slip in grasps.
pub const IMPRATIO: f64 = 10.0;
/// DESIGN: the front camera's position (world) and the point it looks at.
pub const FRONT_CAMERA: ([f64; 3], [f64; 3]) = ([0.7, 0.0, 0.5], [-0.1, 0.0, 0.12]);

/// The shared part of every twin scene: light, ground, the table with its top at z = 0, the
/// front camera, the robot at its base position.
pub fn base_scene(model: &str) -> Result<Mjcf> {
    let mut m = Mjcf::new(model);
    // The materials the shared ground and table name (the Adroit scenes get them from the
    // Adroit assets, which the twin does not load).
    m.asset().add(
        Texture::builtin("groundplane", "2d", "checker")?
            .mark("edge")?
            .rgb1([0.2, 0.3, 0.4])
            .rgb2([0.1, 0.2, 0.3])
            .markrgb([0.8, 0.8, 0.8])
            .width(300)
            .height(300),
    );
    m.asset().add(
        Material::new("groundplane")
            .texture("groundplane")
            .reflectance(0.2),
    );
    m.asset()
        .add(Material::new("tablecube").rgba([0.55, 0.45, 0.35, 1.0]));
    scene::add_light_and_ground(&mut m);
    // Sites mark frames for rules and control; cameras should not see them (group 4 is
    // hidden by MuJoCo's default visualisation).
    let mut site = dexforge_mjcf::Element::new(Kind::Site);
    site.set("group", 4)?;
    m.section(Kind::Default).push(site)?;
    m.worldbody()
        .add(crate::tool_scene::look_at("front", FRONT_CAMERA.0, FRONT_CAMERA.1).fovy(robot::FOVY));
    m.worldbody().add(scene::table());
    robot::add_robot(&mut m)?;
    let option = m.section(Kind::Option);
    option.set("timestep", TIMESTEP)?;
    option.set("cone", "elliptic")?;
    option.set("impratio", IMPRATIO)?;
    Ok(m)
}

/// Observation length of every twin task: arm joints (7), hand joints (17), end-effector
/// position (3) and quaternion (4), palm centre (3), object position (3) and quaternion (4),
/// goal point (3), object minus goal (3), the task's progress value (1: cap angle, 0, circling
/// angle).
pub const OBS_DIM: usize = 48;
/// Proprioception: the first 31 observation values (joints and end-effector pose).
pub const PROPRIO_DIM: usize = 31;
/// Length of the twin's part of the episode memory: the failure tracker, then the previous
/// end-effector position.
pub(crate) const MEMORY_LEN: usize = failure::TRACKER_LEN + 3;

/// The twin's numbers for one task: what differs is the name, the summary, the horizon and
/// the success count.
pub(crate) const fn twin_spec(
    name: &'static str,
    summary: &'static str,
    horizon: usize,
    success: crate::SuccessRule,
) -> crate::task::TaskSpec {
    crate::task::TaskSpec {
        name,
        summary,
        family: crate::Family::Twin,
        action_dim: ACTION_DIM,
        obs_dim: OBS_DIM,
        proprio_dim: PROPRIO_DIM,
        horizon,
        success,
        frame_skip: FRAME_SKIP,
        cameras: CAMERAS,
        // The real robot's commands are not noised (DESIGN); Env::set_action_noise adds noise.
        action_noise: 0.0,
        reference: None,
    }
}

/// What every twin task binds: the controller, the hand's bodies, the palm site, the object.
pub(crate) struct Twin {
    pub arm: Arm,
    /// Per body: part of the hand.
    pub hand: Vec<bool>,
    pub palm: usize,
    pub object: usize,
    /// Finger mcp and pip actuators' indices in the hand's joint order (closing measure).
    pub flexors: Vec<usize>,
}

impl Twin {
    pub fn bind(
        model: &MjModel,
        config: ControlConfig,
        object: &str,
    ) -> std::result::Result<Self, EnvError> {
        let tower = id(
            model,
            MjtObjBase::mjOBJ_BODY,
            &robot::hand_joint("right_tower"),
        )?;
        let hand = subtree(model, tower);
        let flexors = dexforge_assets::orca::JOINTS
            .iter()
            .enumerate()
            .filter(|(_, j)| !j.contains("thumb") && (j.ends_with("_mcp") || j.ends_with("_pip")))
            .map(|(i, _)| i)
            .collect();
        Ok(Twin {
            arm: Arm::bind(model, config)?,
            hand,
            palm: id(model, MjtObjBase::mjOBJ_SITE, "S_grasp")?,
            object: id(model, MjtObjBase::mjOBJ_BODY, object)?,
            flexors,
        })
    }

    /// Writes the observation; `goal` and `progress` are the task's.
    pub fn observe(&self, d: &Data, goal: [f64; 3], progress: f64, out: &mut [f64]) {
        let mut put = crate::task::writer(out);
        put(&self.arm.arm_qpos(d));
        put(&self.arm.hand_qpos(d));
        let (p, q) = self.arm.ee_pose(d);
        put(p.as_slice());
        put(&dexforge_mjcf::math::quat_to_wxyz(&q));
        put(&d.site_xpos()[self.palm]);
        let o = d.xpos()[self.object];
        put(&o);
        put(&d.xquat()[self.object]);
        put(&goal);
        put(&[o[0] - goal[0], o[1] - goal[1], o[2] - goal[2]]);
        put(&[progress]);
    }

    /// The names of [`Twin::observe`]'s values; `progress` names the task's progress value.
    pub fn observation_names(&self, model: &MjModel, progress: &str) -> Vec<String> {
        let mut out = crate::names::qpos_names_at(model, &self.arm.joint_qpos_adr());
        out.extend(crate::names::xyz("ee"));
        out.extend(crate::names::quat("ee"));
        out.extend(crate::names::xyz("palm"));
        out.extend(crate::names::xyz("object"));
        out.extend(crate::names::quat("object"));
        out.extend(crate::names::xyz("goal"));
        out.extend(crate::names::xyz("object_minus_goal"));
        out.push(progress.to_string());
        out
    }

    /// Palm-centre to object distance.
    pub fn palm_distance(&self, d: &Data) -> f64 {
        dexforge_mjcf::math::dist(d.site_xpos()[self.palm], d.xpos()[self.object])
    }

    /// Whether the hand touches the object.
    pub fn touching(&self, d: &Data) -> bool {
        failure::hand_touches(d, &self.hand, self.object)
    }

    /// Updates the failure tracker (call once per control step, from `conditions`).
    pub fn track(&self, d: &Data, memory: &mut Vec<f64>) {
        if memory.len() < MEMORY_LEN {
            memory.resize(MEMORY_LEN, 0.0);
        }
        let p: [f64; 3] = self.arm.ee_pose(d).0.into();
        let prev = failure::TRACKER_LEN;
        let speed = if memory[failure::TRACKER_LEN..MEMORY_LEN]
            .iter()
            .all(|x| *x == 0.0)
        {
            0.0
        } else {
            dexforge_mjcf::math::dist(p, [memory[prev], memory[prev + 1], memory[prev + 2]])
                * CONTROL_HZ
        };
        memory[prev..MEMORY_LEN].copy_from_slice(&p);
        let ctrl = self.arm.hand_ctrl(d);
        let flexion =
            self.flexors.iter().map(|i| ctrl[*i]).sum::<f64>() / self.flexors.len() as f64;
        Tracker::update(
            memory,
            Observation {
                object_z: d.xpos()[self.object][2],
                touching: self.touching(d),
                palm_distance: self.palm_distance(d),
                flexion,
                ee_speed: speed,
            },
        );
    }
}

/// Per body of `model`: whether it is `root` or below it.
pub fn subtree(model: &MjModel, root: usize) -> Vec<bool> {
    let parents = model.body_parentid();
    (0..model.ffi().nbody as usize)
        .map(|mut b| {
            loop {
                if b == root {
                    break true;
                }
                if b == 0 {
                    break false;
                }
                b = parents[b] as usize;
            }
        })
        .collect()
}

/// A twin scene as `config` sets it up: the hand's gravity compensation
/// ([`ControlConfig::hand_gravcomp`]); the rest of `config` is the bound controller's.
pub(crate) fn configured(
    scene: fn() -> std::result::Result<Mjcf, EnvError>,
    config: ControlConfig,
) -> impl Fn() -> std::result::Result<Mjcf, EnvError> + Send + Sync + 'static {
    move || {
        let mut m = scene()?;
        robot::set_hand_gravcomp(&mut m, config.hand_gravcomp)?;
        Ok(m)
    }
}

/// The seeds of the 16 fixed evaluation initial conditions of every twin task: resetting with
/// `EVAL_SEEDS[i]` gives condition `i` (the task's randomisation, drawn from that seed).
pub const EVAL_SEEDS: [u64; 16] = [
    7001, 7002, 7003, 7004, 7005, 7006, 7007, 7008, 7009, 7010, 7011, 7012, 7013, 7014, 7015, 7016,
];

/// Draws `seed`'s value in `[lo, hi]` for every (lo, hi) pair.
pub(crate) fn uniform(rng: &mut crate::rng::Rng, ranges: &[(f64, f64)]) -> Vec<f64> {
    ranges
        .iter()
        .map(|(lo, hi)| rng.uniform(*lo, *hi))
        .collect()
}
