//! Pen expert: in-hand reorientation by predictive sampling ([`crate::planner`]) on a
//! scratch copy of the task. The cost rewards the pen's axis turning onto the target's and
//! keeps the pen near its home position in the palm.

use super::dapg_common::site;
use crate::Expert;
use crate::planner::{Planner, PlannerConfig};
use dexforge_envs::{Env, EnvError};

/// Weight of the pen's misalignment (1 - cos). Weights 3 (and the angle itself in place of
/// 1 - cos) did worse over seeds 0..20: 7 successes against 13.
const ALIGN_WEIGHT: f64 = 1.0;
/// Weight of the pen's distance from home (per m).
const POSITION_WEIGHT: f64 = 4.0;
/// Height (m) below which the pen counts as dropped out of the hand.
const DROP_Z: f64 = 0.15;

/// Sites the cost reads.
#[derive(Clone, Copy)]
struct Sites {
    top: usize,
    bottom: usize,
    target_top: usize,
    target_bottom: usize,
    home: usize,
}

/// The pen's misalignment (1 - cos of the angle between pen and target axes) and its
/// distance from home.
fn errors(env: &Env, s: Sites) -> (f64, f64, f64) {
    let x = env.data().site_xpos();
    let axis = |a: [f64; 3], b: [f64; 3]| {
        let d = [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt().max(1e-9);
        d.map(|v| v / n)
    };
    let (p, t) = (
        axis(x[s.top], x[s.bottom]),
        axis(x[s.target_top], x[s.target_bottom]),
    );
    let cos = p[0] * t[0] + p[1] * t[1] + p[2] * t[2];
    let centre = [0, 1, 2].map(|k| 0.5 * (x[s.top][k] + x[s.bottom][k]));
    let h = x[s.home];
    let dist =
        ((centre[0] - h[0]).powi(2) + (centre[1] - h[1]).powi(2) + (centre[2] - h[2]).powi(2))
            .sqrt();
    (1.0 - cos, dist, centre[2])
}

/// The pen expert.
pub struct Pen {
    planner: Planner,
    sites: Sites,
}

/// Planner settings of the pen expert.
pub fn config() -> PlannerConfig {
    PlannerConfig {
        samples: 10,
        knots: 3,
        knot_steps: 4,
        sigma: 0.3,
        seed: 7,
    }
}

/// Makes the pen expert for `env`.
pub fn make(env: &Env) -> Result<Box<dyn Expert>, EnvError> {
    Ok(Box::new(Pen {
        planner: Planner::new(env, config())?,
        sites: Sites {
            top: site(env, "object_top")?,
            bottom: site(env, "object_bottom")?,
            target_top: site(env, "target_top")?,
            target_bottom: site(env, "target_bottom")?,
            home: site(env, "eps_ball")?,
        },
    }))
}

impl Expert for Pen {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        // Start from the hand's current posture, held.
        let m = env.model();
        let q = env.data().qpos();
        let hold: Vec<f64> = (0..m.actuator_ctrlrange().len())
            .map(|a| {
                let j = m.actuator_trnid()[a][0] as usize;
                let r = m.actuator_ctrlrange()[a];
                let v = q[m.jnt_qposadr()[j] as usize];
                ((v - 0.5 * (r[0] + r[1])) / (0.5 * (r[1] - r[0]))).clamp(-1.0, 1.0)
            })
            .collect();
        // The seed of the episode only varies the target; the planner's stream follows
        // the target so that every episode explores differently yet reproducibly.
        let t = env.data().site_xpos()[self.sites.target_top];
        let seed = (t[0].to_bits() ^ t[1].to_bits().rotate_left(21)) ^ t[2].to_bits();
        self.planner.reset(&hold, seed);
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        let s = self.sites;
        let cost = move |e: &Env| {
            let (mis, dist, z) = errors(e, s);
            ALIGN_WEIGHT * mis + POSITION_WEIGHT * dist + if z < DROP_Z { 10.0 } else { 0.0 }
        };
        self.planner.act(env, &cost, None)
    }
}
