//! Joint-space servo control of a task: virtual PID controllers on the actuated joints whose
//! outputs are inverted through the actuators' position servos into normalised actions.
//! Recording a demonstration from a joint trajectory (as MAPLE drives its hands) uses it.
//!
//! The PID output is the servo's position target, `target + KP * e + KI * integral(e) -
//! KD * qdot`; a position servo holds position `u` when `gain * ctrl + bias * u = 0`, so the
//! control is `-bias * u / gain`, mapped from the control range onto [-1, 1].

use dexforge_mjcf::mujoco_rs::prelude::MjtObjBase;

use crate::Env;

/// Proportional gain of the controllers on every driven joint.
pub(crate) const KP: f64 = 0.5;
/// Integral gain (1/s).
pub(crate) const KI: f64 = 2.0;
/// Derivative gain (s).
pub(crate) const KD: f64 = 0.01;

/// One actuator: the joint it drives, its servo gains and what sets its target.
#[derive(Clone, Debug)]
struct Servo {
    qadr: usize,
    dadr: usize,
    gain: f64,
    bias: f64,
    mid: f64,
    half: f64,
    /// Index into the per-step targets, or `None`: the joint holds its value at construction.
    target: Option<usize>,
    hold: f64,
}

/// PID servo controllers on every actuator of a task, turning joint targets into actions.
#[derive(Clone, Debug)]
pub struct ServoController {
    servos: Vec<Servo>,
    integral: Vec<f64>,
    dt: f64,
}

impl ServoController {
    /// Controllers for `env`'s actuators. `targets` names the joints whose targets each step
    /// supplies, in that order (the first occurrence of a name wins); every other actuated joint
    /// holds the value it has now.
    pub fn new(env: &Env, targets: &[String]) -> ServoController {
        let model = env.model();
        let nu = model.ffi().nu as usize;
        let qpos = env.data().qpos();
        let servos = (0..nu)
            .map(|a| {
                let j = model.actuator_trnid()[a][0] as usize;
                let name = model.id_to_name(MjtObjBase::mjOBJ_JOINT, j).unwrap_or("");
                let r = model.actuator_ctrlrange()[a];
                let qadr = model.jnt_qposadr()[j] as usize;
                Servo {
                    qadr,
                    dadr: model.jnt_dofadr()[j] as usize,
                    gain: model.actuator_gainprm()[a][0],
                    bias: model.actuator_biasprm()[a][1],
                    mid: 0.5 * (r[0] + r[1]),
                    half: 0.5 * (r[1] - r[0]),
                    target: targets.iter().position(|n| n == name),
                    hold: qpos[qadr],
                }
            })
            .collect();
        ServoController {
            servos,
            integral: vec![0.0; nu],
            dt: model.opt().timestep * env.spec().frame_skip as f64,
        }
    }

    /// The control period (s): the task's timestep times its frame skip.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The normalised action (one per actuator, in [-1, 1]) that drives the joints towards
    /// `targets` (in the order given to [`ServoController::new`]) from `env`'s current state;
    /// advances the integral terms by one control period.
    ///
    /// # Panics
    /// If `targets` is shorter than the list of names given to [`ServoController::new`].
    pub fn action(&mut self, env: &Env, targets: &[f64]) -> Vec<f64> {
        let (q, qd) = (env.data().qpos(), env.data().qvel());
        self.servos
            .iter()
            .zip(&mut self.integral)
            .map(|(sv, integral)| {
                let target = sv.target.map_or(sv.hold, |i| targets[i]);
                let e = target - q[sv.qadr];
                *integral += e * self.dt;
                let u = target + KP * e + KI * *integral - KD * qd[sv.dadr];
                let ctrl = if sv.gain != 0.0 {
                    -sv.bias * u / sv.gain
                } else {
                    u
                };
                ((ctrl - sv.mid) / sv.half).clamp(-1.0, 1.0)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn servos_bring_a_joint_to_its_target_and_hold_the_others() {
        let mut env = Env::new("door").unwrap();
        env.set_action_noise(0.0).unwrap();
        env.reset(0);
        let model = env.model();
        let joint = |n: &str| {
            let j = model.name_to_id(MjtObjBase::mjOBJ_JOINT, n).unwrap();
            model.jnt_qposadr()[j] as usize
        };
        let (ffj2, mfj1) = (joint("FFJ2"), joint("MFJ1"));
        let held = env.data().qpos()[mfj1];
        let mut c = ServoController::new(&env, &["FFJ2".to_string()]);
        for _ in 0..200 {
            let a = c.action(&env, &[0.8]);
            assert!(a.iter().all(|x| (-1.0..=1.0).contains(x)));
            env.step(&a).unwrap();
        }
        let q = env.data().qpos();
        assert!((q[ffj2] - 0.8).abs() < 0.02, "FFJ2 at {}", q[ffj2]);
        assert!((q[mfj1] - held).abs() < 0.02, "MFJ1 moved to {}", q[mfj1]);
    }
}
