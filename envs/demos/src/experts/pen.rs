//! Pen expert: in-hand reorientation by predictive sampling ([`crate::planner`]) on a
//! scratch copy of the task. The cost rewards the pen's axis turning onto the target's and
//! keeps the pen near its home position in the palm.
//!
//! One planned episode meets the goal on about half the seeds: the pen often reaches the
//! target's alignment and then rolls out of the palm or drifts back. So the expert plans the
//! whole episode before acting: at reset it rehearses the episode on a second scratch copy,
//! restored to the real episode's exact start, with the step-by-step planner, and if that
//! rehearsal misses the episode rule it rehearses again with the planner's next sample stream,
//! up to [`MAX_REHEARSALS`] times. Rehearsals after the first cost the alignment with a
//! subgoal instead of the target: the pen's axis turned toward the target's by at most
//! [`SUBGOAL_ANGLE`]. The seeds the first rehearsal misses are mostly the large turns (a
//! target more than 90 degrees from the pen's start); the subgoal solves more of them than
//! further rehearsals with the target's own cost do (figures at the constant). The real episode then plays the first
//! rehearsal that met the rule (or the one with the most goal steps), checking at every step
//! that the real state is the rehearsed one; if it ever is not (action noise, which the DAPG
//! tasks do not have, makes the future unknowable), the expert plans step by step from there
//! instead, with the kept rehearsal's cost.

use super::dapg_common::site;
use crate::Expert;
use crate::planner::{Planner, PlannerConfig};
use dexforge_envs::math::Vec3;
use dexforge_envs::rng::Rng;
use dexforge_envs::{Env, EnvError};

/// Weight of the pen's misalignment (1 - cos). Weights 3 (and the angle itself in place of
/// 1 - cos) did worse over seeds 0..20: 7 successes against 13.
const ALIGN_WEIGHT: f64 = 1.0;
/// Weight of the pen's distance from home (per m).
const POSITION_WEIGHT: f64 = 4.0;
/// Height (m) below which the pen counts as dropped out of the hand.
const DROP_Z: f64 = 0.15;
/// Rehearsed episodes at most before the real one; each costs one planned episode (only the
/// episodes that fail pay for all of them). With 16, of the hard seeds below only 41 gained
/// (on rehearsal 8); 40 failed all 16.
pub const MAX_REHEARSALS: u64 = 12;
/// The most (degrees) that the subgoal of rehearsals after the first leads the pen's axis by.
/// Over the hard seeds 37..45, where 8 rehearsals with the target's own cost solve 2 of 9,
/// rehearsals 1-7 with a subgoal of 60 degrees solved 4, of 30 solved 7, of 20 solved 4.
pub const SUBGOAL_ANGLE: f64 = 30.0;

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
fn errors(env: &Env, s: Sites, goal: Option<Vec3>) -> (f64, f64, f64) {
    let x = env.data().site_xpos();
    let p = axis(x[s.top], x[s.bottom]);
    let t = goal.unwrap_or_else(|| axis(x[s.target_top], x[s.target_bottom]));
    let centre = (Vec3::from(x[s.top]) + Vec3::from(x[s.bottom])) * 0.5;
    let dist = (centre - Vec3::from(x[s.home])).norm();
    (1.0 - p.dot(&t), dist, centre[2])
}

/// The planner's running cost: misalignment (with the target's axis, or with `goal` if
/// given), distance from home, and a penalty once the pen is dropped.
fn cost(s: Sites, goal: Option<Vec3>) -> impl Fn(&Env, &[f64]) -> f64 {
    move |e: &Env, _: &[f64]| {
        let (mis, dist, z) = errors(e, s, goal);
        ALIGN_WEIGHT * mis + POSITION_WEIGHT * dist + if z < DROP_Z { 10.0 } else { 0.0 }
    }
}

/// Unit axis from `b` to `a`.
fn axis(a: [f64; 3], b: [f64; 3]) -> Vec3 {
    let d = Vec3::from(a) - Vec3::from(b);
    d / d.norm().max(1e-9)
}

/// An intermediate goal axis: the pen's current axis turned toward the target's by at most
/// `max_angle` (rad), about their common normal.
fn subgoal(env: &Env, s: Sites, max_angle: f64) -> Vec3 {
    let x = env.data().site_xpos();
    let p = axis(x[s.top], x[s.bottom]);
    let t = axis(x[s.target_top], x[s.target_bottom]);
    let cos = p.dot(&t).clamp(-1.0, 1.0);
    let angle = cos.acos();
    if angle <= max_angle {
        return t;
    }
    // Orthonormal direction of t within the plane of p and t.
    let o = t - p * cos;
    let n = o.norm();
    if n < 1e-9 {
        return t;
    }
    let (c, sn) = (max_angle.cos(), max_angle.sin());
    p * c + o * sn / n
}

/// One step of a rehearsed episode: the state it was chosen in, and the action.
struct Rehearsed {
    qpos: Vec<f64>,
    qvel: Vec<f64>,
    action: Vec<f64>,
}

/// The pen expert.
pub struct Pen {
    planner: Planner,
    sites: Sites,
    /// Where whole episodes are rehearsed (the planner has its own copy for its futures).
    rehearsal: Env,
    /// The rehearsed episode being played, and how far.
    script: Vec<Rehearsed>,
    cursor: usize,
    /// The action the plan starts from, and the episode's planner stream.
    hold: Vec<f64>,
    seed: u64,
    /// Whether the episode's planner costs the subgoal (as the kept rehearsal did).
    guided: bool,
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
    let mut rehearsal = Env::new(env.spec().name)?;
    rehearsal.set_action_noise(0.0)?;
    Ok(Box::new(Pen {
        planner: Planner::new(env, config())?,
        sites: Sites {
            top: site(env, "object_top")?,
            bottom: site(env, "object_bottom")?,
            target_top: site(env, "target_top")?,
            target_bottom: site(env, "target_bottom")?,
            home: site(env, "eps_ball")?,
        },
        rehearsal,
        script: Vec::new(),
        cursor: 0,
        hold: Vec::new(),
        seed: 0,
        guided: false,
    }))
}

impl Pen {
    /// The planner's sample stream of rehearsal `k` (rehearsal 0 uses the episode's own
    /// stream, so it is the episode a step-by-step plan from the start would give).
    fn stream(&self, k: u64) -> u64 {
        if k == 0 {
            self.seed
        } else {
            Rng::derive(self.seed, k)
        }
    }

    /// The cost of rehearsal `k`'s next step from `env`'s state: rehearsal 0 costs the
    /// alignment with the target itself, later ones with the subgoal.
    fn cost_at(&self, env: &Env, guided: bool) -> impl Fn(&Env, &[f64]) -> f64 + use<> {
        let goal = guided.then(|| subgoal(env, self.sites, SUBGOAL_ANGLE.to_radians()));
        cost(self.sites, goal)
    }

    /// Rehearses episodes from `env`'s current (reset) state and keeps the first that meets
    /// the episode rule, or else the one with the most goal steps.
    fn rehearse(&mut self, env: &Env) -> Result<(), EnvError> {
        let start = env.get_state();
        self.rehearsal.set_horizon(env.horizon())?;
        let mut best: Option<(usize, Vec<Rehearsed>, bool)> = None;
        for k in 0..MAX_REHEARSALS {
            let guided = k > 0;
            self.rehearsal.set_state(&start)?;
            self.planner.reset(&self.hold, self.stream(k));
            let mut steps = Vec::new();
            loop {
                let d = self.rehearsal.data();
                let (qpos, qvel) = (d.qpos().to_vec(), d.qvel().to_vec());
                let cost = self.cost_at(&self.rehearsal, guided);
                let action = self.planner.act(&self.rehearsal, &cost, None)?;
                let info = self.rehearsal.step(&action)?.info;
                steps.push(Rehearsed { qpos, qvel, action });
                if info.success {
                    self.script = steps;
                    self.guided = guided;
                    return Ok(());
                }
                if info.terminated || info.truncated {
                    if best.as_ref().is_none_or(|(g, _, _)| info.goal_steps > *g) {
                        best = Some((info.goal_steps, steps, guided));
                    }
                    break;
                }
            }
        }
        if let Some((_, steps, guided)) = best {
            self.script = steps;
            self.guided = guided;
        }
        Ok(())
    }
}

impl Expert for Pen {
    fn reset(&mut self, env: &Env) -> Result<(), EnvError> {
        // Start from the hand's current posture, held.
        self.hold = crate::planner::holding(env);
        // The seed of the episode only varies the target; the planner's stream follows
        // the target so that every episode explores differently yet reproducibly.
        let t = env.data().site_xpos()[self.sites.target_top];
        self.seed = (t[0].to_bits() ^ t[1].to_bits().rotate_left(21)) ^ t[2].to_bits();
        self.script.clear();
        self.cursor = 0;
        self.guided = false;
        if env.action_noise() == 0.0 {
            self.rehearse(env)?;
        }
        self.planner.reset(&self.hold, self.seed);
        Ok(())
    }

    fn act(&mut self, env: &Env) -> Result<Vec<f64>, EnvError> {
        if let Some(r) = self.script.get(self.cursor) {
            let d = env.data();
            if d.qpos() == r.qpos.as_slice() && d.qvel() == r.qvel.as_slice() {
                self.cursor += 1;
                return Ok(r.action.clone());
            }
            // The real episode left the rehearsed one: plan from here, starting from the
            // last action played.
            let last = self
                .cursor
                .checked_sub(1)
                .map(|i| self.script[i].action.clone());
            self.planner
                .reset(last.as_deref().unwrap_or(&self.hold), self.seed);
            self.script.clear();
        }
        let cost = self.cost_at(env, self.guided);
        self.planner.act(env, &cost, None)
    }
}
