//! What the DAPG experts share: joint-space servoing through the actuators and a
//! Cartesian step for the arm joints on the site Jacobian.
//!
//! Every DAPG actuator is affine: force = gain * ctrl + bias0 + bias1 * q. The hand's
//! actuators are position servos (bias1 = -gain), so ctrl = q_des holds a joint at q_des up
//! to load. The arm's are not (gain 500, bias1 -200, with gravity on the slides), so the
//! servo adds the joint's gravity and Coriolis force (read from the simulator) and an
//! integral term for contact loads.

use dexforge_envs::{Env, EnvError};
use dexforge_math::{DampedLeastSquares, MatX, VecX};
use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;

/// One actuator and the joint it drives.
#[derive(Clone, Debug)]
struct Actuator {
    qadr: usize,
    dof: usize,
    range: [f64; 2],
    gain: f64,
    bias0: f64,
    bias1: f64,
    /// The joint's range, if limited.
    limits: Option<[f64; 2]>,
    /// Effective inertia of the joint (1 / MuJoCo's dof_invweight0), so the servo's
    /// feedback scales from a slide to a light roll hinge.
    inertia: f64,
}

/// Turns desired joint positions into normalised actions.
pub(crate) struct Servo {
    acts: Vec<Actuator>,
    names: Vec<String>,
    integral: Vec<f64>,
    /// Integral gain per step (force units per unit of error), arm actuators only.
    ki: f64,
    /// Proportional gain per unit inertia (1/s^2) added to the actuator's own stiffness,
    /// arm actuators only.
    kp: f64,
    /// Velocity damping per unit inertia (1/s), arm actuators only.
    kd: f64,
}

impl Servo {
    /// The servo of `env`'s actuators (each must drive a joint).
    pub(crate) fn new(env: &Env) -> Result<Self, EnvError> {
        let m = env.model();
        let n = m.actuator_ctrlrange().len();
        let mut acts = Vec::with_capacity(n);
        let mut names = Vec::with_capacity(n);
        for a in 0..n {
            let j = m.actuator_trnid()[a][0];
            if j < 0 {
                return Err(EnvError::NoJoint { actuator: a });
            }
            let j = j as usize;
            let (g, b) = (m.actuator_gainprm()[a], m.actuator_biasprm()[a]);
            acts.push(Actuator {
                qadr: m.jnt_qposadr()[j] as usize,
                dof: m.jnt_dofadr()[j] as usize,
                range: m.actuator_ctrlrange()[a],
                gain: g[0],
                bias0: b[0],
                bias1: b[1],
                limits: m.jnt_limited()[j].then(|| m.jnt_range()[j]),
                inertia: 1.0 / m.dof_invweight0()[m.jnt_dofadr()[j] as usize].max(1e-9),
            });
            names.push(
                m.id_to_name(MjtObjBase::mjOBJ_JOINT, j)
                    .unwrap_or("")
                    .to_string(),
            );
        }
        Ok(Servo {
            integral: vec![0.0; n],
            acts,
            names,
            ki: 2.0,
            kp: 200.0,
            kd: 24.0,
        })
    }

    /// The actuator index of joint `name`.
    pub(crate) fn index(&self, name: &str) -> Result<usize, EnvError> {
        self.names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| EnvError::NotActuated {
                joint: name.to_string(),
            })
    }

    /// Sets the targets of the named joints (a name no actuator drives is skipped, so one
    /// posture table serves hands with and without LFJ4).
    pub(crate) fn set(&self, q_des: &mut [f64], targets: &[(&str, f64)]) {
        for &(name, v) in targets {
            if let Some(i) = self.names.iter().position(|n| n == name) {
                q_des[i] = v;
            }
        }
    }

    /// Moves the joint targets of actuators `idx` so that `site` goes by `err` (see
    /// [`cartesian_step`]): each target leads its joint by the step.
    pub(crate) fn reach(
        &self,
        env: &Env,
        q_des: &mut [f64],
        site: usize,
        err: [f64; 3],
        idx: &[usize],
        max_step: f64,
    ) {
        let q = env.data().qpos();
        let step = cartesian_step(env, self, site, err, idx, max_step);
        for (k, &i) in idx.iter().enumerate() {
            q_des[i] = q[self.acts[i].qadr] + step[k];
        }
    }

    /// Sets the targets of the four fingers' flexion joints (J2, J1, J0 of FF, MF, RF, LF)
    /// to `curl` scaled by `c` in [0, 1], and the thumb's named joints to `thumb`.
    pub(crate) fn curl(&self, q_des: &mut [f64], c: f64, curl: [f64; 3], thumb: &[(&str, f64)]) {
        let mut t = Vec::new();
        for f in ["FF", "MF", "RF", "LF"] {
            for (j, v) in ["J2", "J1", "J0"].iter().zip(curl) {
                t.push((format!("{f}{j}"), v * c));
            }
        }
        let mut t: Vec<(&str, f64)> = t.iter().map(|(j, v)| (j.as_str(), *v)).collect();
        t.extend_from_slice(thumb);
        self.set(q_des, &t);
    }

    /// Number of actuators.
    pub(crate) fn len(&self) -> usize {
        self.acts.len()
    }

    /// The current position of each actuated joint.
    pub(crate) fn positions(&self, env: &Env) -> Vec<f64> {
        let q = env.data().qpos();
        self.acts.iter().map(|a| q[a.qadr]).collect()
    }

    /// The qvel index of actuator `i`'s joint.
    pub(crate) fn dof(&self, i: usize) -> usize {
        self.acts[i].dof
    }

    /// Forgets the integral terms (call after every reset).
    pub(crate) fn reset(&mut self) {
        self.integral.iter_mut().for_each(|x| *x = 0.0);
    }

    /// The normalised action that drives every actuated joint towards `q_des` (one value per
    /// actuator).
    pub(crate) fn action(&mut self, env: &Env, q_des: &[f64]) -> Vec<f64> {
        let d = env.data();
        let (q, v, bias) = (d.qpos(), d.qvel(), d.qfrc_bias());
        let mut out = Vec::with_capacity(self.acts.len());
        for (i, a) in self.acts.iter().enumerate() {
            let servo = a.bias1 == -a.gain;
            let mut force = -a.bias1 * q_des[i] - a.bias0;
            if !servo {
                // Hold against gravity, and integrate what else loads the joint.
                let err = q_des[i] - q[a.qadr];
                self.integral[i] = (self.integral[i] + self.ki * err).clamp(-200.0, 200.0);
                force += bias[a.dof]
                    + self.integral[i]
                    + a.inertia * (self.kp * err - self.kd * v[a.dof]);
            }
            let ctrl = force / a.gain;
            let (mid, half) = (
                0.5 * (a.range[0] + a.range[1]),
                0.5 * (a.range[1] - a.range[0]),
            );
            out.push(((ctrl - mid) / half).clamp(-1.0, 1.0));
        }
        out
    }
}

/// A site's id in `env`'s model.
pub(crate) fn site(env: &Env, name: &str) -> Result<usize, EnvError> {
    dexforge_envs::task::id(env.model(), MjtObjBase::mjOBJ_SITE, name)
}

/// A body's id in `env`'s model.
pub(crate) fn body(env: &Env, name: &str) -> Result<usize, EnvError> {
    dexforge_envs::task::id(env.model(), MjtObjBase::mjOBJ_BODY, name)
}

/// One damped-least-squares step: the change of the joints of actuators `idx` that moves
/// site `site` by `err` (world frame, m), each change clamped to `max_step`. A joint that
/// the step would push past its range is left out and the rest solve again, so a joint at
/// its limit does not absorb the step.
pub(crate) fn cartesian_step(
    env: &Env,
    servo: &Servo,
    site: usize,
    err: [f64; 3],
    idx: &[usize],
    max_step: f64,
) -> Vec<f64> {
    let nv = env.data().qvel().len();
    let q = env.data().qpos();
    let (jacp, _) = env.data().jac_site(true, false, site);
    let col = |r: usize, i: usize| jacp[r * nv + servo.dof(i)];
    let mut free = vec![true; idx.len()];
    let dls = DampedLeastSquares {
        lambda: 0.01,
        max_step: Some(max_step),
    };
    loop {
        let cols: Vec<usize> = (0..idx.len()).filter(|&k| free[k]).collect();
        let j = MatX::from_fn(3, cols.len(), |r, c| col(r, idx[cols[c]]));
        let step = dls
            .step(&j, &VecX::from_row_slice(&err))
            .unwrap_or_else(|| VecX::zeros(cols.len()));
        let mut dq = vec![0.0; idx.len()];
        for (c, &k) in cols.iter().enumerate() {
            dq[k] = step[c];
        }
        let blocked = idx.iter().enumerate().position(|(k, &i)| {
            let lim = servo.acts[i].limits;
            let qi = q[servo.acts[i].qadr];
            free[k]
                && lim.is_some_and(|l| {
                    (dq[k] < 0.0 && qi + dq[k] < l[0] + 1e-3)
                        || (dq[k] > 0.0 && qi + dq[k] > l[1] - 1e-3)
                })
        });
        match blocked {
            Some(k) => free[k] = false,
            None => return dq,
        }
    }
}

pub(crate) use super::tool_common::{norm, sub};

/// `a + b` (exactly: `b` scaled by 1).
pub(crate) fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    super::tool_common::add(a, b, 1.0)
}
