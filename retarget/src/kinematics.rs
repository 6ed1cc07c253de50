//! Kinematics of a robot hand: a tree of links and 1-DoF joints, with forward kinematics and
//! analytic Jacobians of link and site frames.
//!
//! Two front ends build the same [`Kinematics`]: a compiled MuJoCo model (so an MJCF hand gets
//! exactly MuJoCo's conventions and defaults) and a URDF file (via `urdf-rs`).

use dexforge_mjcf::mujoco_rs::prelude as mj;
use std::collections::HashMap;

pub use dexforge_mjcf::math::Pose;
use dexforge_mjcf::math::Vec3;

/// A joint's motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis.
    Hinge,
    /// Translation along the axis.
    Slide,
}

/// A 1-DoF joint, expressed in the frame of the link it moves.
#[derive(Clone, Debug, PartialEq)]
pub struct Joint {
    /// Name.
    pub name: String,
    /// Hinge or slide.
    pub kind: JointKind,
    /// Unit axis in the link frame.
    pub axis: Vec3,
    /// Anchor point in the link frame (hinges rotate about it).
    pub anchor: Vec3,
    /// Lower and upper limit.
    pub range: [f64; 2],
}

impl Joint {
    /// The link's motion for joint value `v`.
    pub fn motion(&self, v: f64) -> Pose {
        match self.kind {
            JointKind::Hinge => Pose::about(self.axis, v, self.anchor),
            JointKind::Slide => Pose::translation(self.axis * v),
        }
    }
}

/// A link of the tree.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Name.
    pub name: String,
    /// Parent link (None for the root).
    pub parent: Option<usize>,
    /// Pose in the parent's frame at zero joint values.
    pub offset: Pose,
    /// Joints moving this link relative to its parent, applied in order.
    pub joints: Vec<usize>,
}

/// A hand's kinematic tree, with named frames (sites) on links.
#[derive(Clone, Debug, PartialEq)]
pub struct Kinematics {
    /// Links; parents come before children.
    pub links: Vec<Link>,
    /// Joints; the joint vector q is in this order.
    pub joints: Vec<Joint>,
    /// Named frames: link and pose in it (links are frames too, at identity).
    pub frames: HashMap<String, (usize, Pose)>,
}

/// Why a kinematic model could not be built.
#[derive(Debug, thiserror::Error)]
pub enum KinematicsError {
    /// A joint type that has no single degree of freedom.
    #[error(
        "joint '{0}': only hinge/revolute and slide/prismatic joints are supported (found {1})"
    )]
    Unsupported(String, String),
    /// A URDF problem.
    #[error("{0}")]
    Urdf(String),
    /// A name the model lacks.
    #[error("no link or site named '{0}'")]
    UnknownFrame(String),
}

impl Kinematics {
    /// Number of joints.
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The index of joint `name`.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Fixes every joint not named in `names` at its value closest to zero (within its
    /// limits), so only the named joints move.
    pub fn freeze_except(&mut self, names: &[String]) -> Result<(), KinematicsError> {
        if let Some(missing) = names.iter().find(|n| self.joint_index(n).is_none()) {
            return Err(KinematicsError::UnknownFrame(format!("joint {missing}")));
        }
        for j in &mut self.joints {
            if !names.contains(&j.name) {
                let v = 0.0f64.clamp(j.range[0], j.range[1]);
                j.range = [v, v];
            }
        }
        Ok(())
    }

    /// The frame `name` (a link or site): link index and offset.
    pub fn frame(&self, name: &str) -> Result<(usize, Pose), KinematicsError> {
        self.frames
            .get(name)
            .copied()
            .ok_or_else(|| KinematicsError::UnknownFrame(name.into()))
    }

    /// World poses of every link for joint values `q`.
    pub fn forward(&self, q: &[f64]) -> Vec<Pose> {
        let mut out: Vec<Pose> = Vec::with_capacity(self.links.len());
        for l in &self.links {
            let mut x = match l.parent {
                Some(p) => out[p].then(&l.offset),
                None => l.offset,
            };
            for &j in &l.joints {
                let jt = &self.joints[j];
                x = x.then(&jt.motion(q[j]));
            }
            out.push(x);
        }
        out
    }

    /// World position of frame `(link, offset)` given link poses from [`Kinematics::forward`].
    pub fn position(&self, poses: &[Pose], frame: (usize, Pose)) -> Vec3 {
        poses[frame.0].apply(frame.1.pos)
    }

    /// The position Jacobian of a point fixed to `link` at world position `point`, one
    /// column per joint, given link poses from [`Kinematics::forward`] at `q`.
    pub fn jacobian(&self, poses: &[Pose], q: &[f64], link: usize, point: &Vec3) -> Vec<Vec3> {
        let mut jac = vec![Vec3::zeros(); self.dof()];
        let mut l = Some(link);
        while let Some(i) = l {
            let link = &self.links[i];
            // Frame of the link before each of its joints: rebuild them in order.
            let mut x = match link.parent {
                Some(p) => poses[p].then(&link.offset),
                None => link.offset,
            };
            for &j in &link.joints {
                let jt = &self.joints[j];
                let axis = x.rot * jt.axis;
                jac[j] = match jt.kind {
                    JointKind::Hinge => axis.cross(&(point - x.apply(jt.anchor))),
                    JointKind::Slide => axis,
                };
                x = x.then(&jt.motion(q[j]));
            }
            l = link.parent;
        }
        jac
    }

    /// The tree of a compiled MuJoCo model below body `root` (the root's own pose is the
    /// origin), with every body and site as a frame.
    pub fn from_mujoco(model: &mj::MjModel, root: &str) -> Result<Kinematics, KinematicsError> {
        use mj::MjtObjBase as O;
        let f = model.ffi();
        let nbody = f.nbody as usize;
        let root_id = model
            .name_to_id(O::mjOBJ_BODY, root)
            .ok_or_else(|| KinematicsError::UnknownFrame(root.into()))?;
        let parent = model.body_parentid();
        // Bodies of the subtree, in MuJoCo's order (parents first).
        let mut inside = vec![false; nbody];
        let mut index = vec![usize::MAX; nbody];
        let mut k = Kinematics {
            links: Vec::new(),
            joints: Vec::new(),
            frames: HashMap::new(),
        };
        for b in root_id..nbody {
            let p = parent[b] as usize;
            if b != root_id && !inside[p] {
                continue;
            }
            inside[b] = true;
            index[b] = k.links.len();
            let name = model.id_to_name(O::mjOBJ_BODY, b).unwrap_or("").to_string();
            let offset = if b == root_id {
                Pose::IDENTITY
            } else {
                Pose::from_quat(model.body_pos()[b], model.body_quat()[b])
            };
            let mut joints = Vec::new();
            let (start, num) = (model.body_jntadr()[b], model.body_jntnum()[b]);
            for j in start.max(0) as usize..(start.max(0) + num) as usize {
                let jname = model
                    .id_to_name(O::mjOBJ_JOINT, j)
                    .unwrap_or("")
                    .to_string();
                let kind = match model.jnt_type()[j] {
                    mj::MjtJoint::mjJNT_HINGE => JointKind::Hinge,
                    mj::MjtJoint::mjJNT_SLIDE => JointKind::Slide,
                    other => return Err(KinematicsError::Unsupported(jname, format!("{other:?}"))),
                };
                let range = if model.jnt_limited()[j] {
                    model.jnt_range()[j]
                } else {
                    [f64::MIN, f64::MAX]
                };
                joints.push(k.joints.len());
                k.joints.push(Joint {
                    name: jname,
                    kind,
                    axis: model.jnt_axis()[j].into(),
                    anchor: model.jnt_pos()[j].into(),
                    range,
                });
            }
            let link = k.links.len();
            k.links.push(Link {
                name: name.clone(),
                parent: (b != root_id).then(|| index[p]),
                offset,
                joints,
            });
            k.frames.insert(name, (link, Pose::IDENTITY));
        }
        for s in 0..f.nsite as usize {
            let b = model.site_bodyid()[s] as usize;
            if inside[b] {
                let name = model.id_to_name(O::mjOBJ_SITE, s).unwrap_or("").to_string();
                k.frames.insert(
                    name,
                    (
                        index[b],
                        Pose::from_quat(model.site_pos()[s], model.site_quat()[s]),
                    ),
                );
            }
        }
        Ok(k)
    }

    /// The tree of a URDF robot (revolute, continuous and prismatic joints move; fixed joints
    /// join links rigidly).
    pub fn from_urdf(robot: &urdf_rs::Robot) -> Result<Kinematics, KinematicsError> {
        let mut k = Kinematics {
            links: Vec::new(),
            joints: Vec::new(),
            frames: HashMap::new(),
        };
        let mut child_of: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
        for j in &robot.joints {
            check_urdf_joint(j)?;
            if let Some(first) = child_of.insert(j.child.link.as_str(), j) {
                return Err(KinematicsError::Urdf(format!(
                    "link '{}' is the child of two joints, '{}' and '{}' (a kinematic cycle?)",
                    j.child.link, first.name, j.name
                )));
            }
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !child_of.contains_key(n))
            .collect();
        if roots.len() != 1 {
            return Err(KinematicsError::Urdf(format!(
                "expected one root link, found {}: {roots:?}",
                roots.len()
            )));
        }
        // Breadth-first from the root so parents come first.
        let mut queue = std::collections::VecDeque::from([(roots[0].to_string(), None::<usize>)]);
        while let Some((name, parent)) = queue.pop_front() {
            let link = k.links.len();
            let (offset, joints) = match child_of.get(name.as_str()) {
                None => (Pose::IDENTITY, Vec::new()),
                Some(j) => {
                    let o = &j.origin;
                    let offset = Pose::from_rpy(
                        [o.xyz[0], o.xyz[1], o.xyz[2]],
                        [o.rpy[0], o.rpy[1], o.rpy[2]],
                    );
                    let axis = Vec3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
                    let axis = axis / axis.norm();
                    let range = [j.limit.lower, j.limit.upper];
                    let kind = match j.joint_type {
                        urdf_rs::JointType::Revolute => Some((JointKind::Hinge, range)),
                        urdf_rs::JointType::Continuous => {
                            Some((JointKind::Hinge, [f64::MIN, f64::MAX]))
                        }
                        urdf_rs::JointType::Prismatic => Some((JointKind::Slide, range)),
                        urdf_rs::JointType::Fixed => None,
                        ref other => {
                            return Err(KinematicsError::Unsupported(
                                j.name.clone(),
                                format!("{other:?}"),
                            ));
                        }
                    };
                    let joints = match kind {
                        Some((kind, range)) => {
                            k.joints.push(Joint {
                                name: j.name.clone(),
                                kind,
                                axis,
                                anchor: Vec3::zeros(),
                                range,
                            });
                            vec![k.joints.len() - 1]
                        }
                        None => Vec::new(),
                    };
                    (offset, joints)
                }
            };
            k.links.push(Link {
                name: name.clone(),
                parent,
                offset,
                joints,
            });
            k.frames.insert(name.clone(), (link, Pose::IDENTITY));
            for j in robot.joints.iter().filter(|j| j.parent.link == name) {
                queue.push_back((j.child.link.clone(), Some(link)));
            }
        }
        // Links that every parent chain leads away from the root are on a cycle.
        let unreached: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !k.frames.contains_key(*n))
            .collect();
        if !unreached.is_empty() {
            return Err(KinematicsError::Urdf(format!(
                "links {unreached:?} are not reached from the root link '{}' (a kinematic cycle?)",
                roots[0]
            )));
        }
        Ok(k)
    }
}

/// Refuses a URDF joint whose numbers cannot describe a motion: a non-finite origin, a zero
/// or non-finite axis, non-finite limits or a lower limit above the upper one.
fn check_urdf_joint(j: &urdf_rs::Joint) -> Result<(), KinematicsError> {
    let bad = |what: String| Err(KinematicsError::Urdf(format!("joint '{}': {what}", j.name)));
    let o = &j.origin;
    if o.xyz.iter().chain(o.rpy.iter()).any(|v| !v.is_finite()) {
        return bad(format!(
            "origin xyz {:?} rpy {:?} is not finite",
            o.xyz.0, o.rpy.0
        ));
    }
    let moves = matches!(
        j.joint_type,
        urdf_rs::JointType::Revolute
            | urdf_rs::JointType::Continuous
            | urdf_rs::JointType::Prismatic
    );
    if !moves {
        return Ok(());
    }
    let axis = j.axis.xyz.0;
    let norm = axis.iter().map(|v| v * v).sum::<f64>().sqrt();
    if !norm.is_finite() || norm < 1e-9 {
        return bad(format!("axis {axis:?} is zero or not finite"));
    }
    if j.joint_type != urdf_rs::JointType::Continuous {
        let (lo, hi) = (j.limit.lower, j.limit.upper);
        if !lo.is_finite() || !hi.is_finite() || lo > hi {
            return bad(format!("limits lower {lo} upper {hi} are not an interval"));
        }
    }
    Ok(())
}
