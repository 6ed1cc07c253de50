//! `dexforge task check`: proves that a task file describes a workable task, over a set of
//! seeds. Checked: every object settles where it is put (displacement, turn and penetration
//! while the hand is held away); the per-step goal is false at every reset; each
//! sub-condition becomes true in the goal configurations the file names (`[[check.goal]]`,
//! all of them at once after the last) and is false somewhere; every point a hand site is
//! measured against is within the hand's reach. Reported besides: the step cost against
//! relocate, and a contact sheet of the cameras.

use super::format::{CheckDef, TaskFile};
use super::logic::FileTask;
use super::predicates::Point;
use super::source::{Plan, Source};
use crate::math::{Vec3, axis_angle, mat_to_quat, quat_to_mat};
use crate::{Env, EnvError, RenderOptions};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Largest displacement (m) of an object while the scene settles.
pub(crate) const SETTLE_MOVE: f64 = 0.005;
/// Largest turn (degrees) of an object while the scene settles.
pub(crate) const SETTLE_TURN: f64 = 2.0;
/// Deepest contact penetration (m) accepted while settling.
pub(crate) const PENETRATION: f64 = 0.002;
/// Control steps the scene settles for.
pub(crate) const SETTLE_STEPS: usize = 200;
/// Control steps a goal configuration is simulated for, on top of the steps the success rule
/// needs, before its goal must hold.
pub(crate) const GOAL_SETTLE_STEPS: usize = 50;
/// Remaining distance (m) within which a reached site counts as at its target, when the
/// predicate's own threshold is looser.
pub(crate) const REACH: f64 = 0.02;
/// Drop (m) past which an object that left its goal place is said to fall rather than sink.
pub(crate) const FALL: f64 = 0.02;

/// What `task check` does besides the checks.
#[derive(Clone, Debug, Default)]
pub struct CheckOptions {
    /// Seeds `0..seeds` (default: the file's `[check] seeds`, else 3).
    pub seeds: Option<u64>,
    /// Where the contact sheet goes (none: not rendered).
    pub sheet: Option<PathBuf>,
    /// Control steps timed against relocate (0: not timed).
    pub cost_steps: usize,
}

/// What `task check` found.
#[derive(Clone, Debug, Default)]
pub struct CheckReport {
    /// The task's registry name.
    pub task: String,
    /// One line per check, passed or not.
    pub lines: Vec<String>,
    /// Why the task fails, one reason each (empty: it passes).
    pub failures: Vec<String>,
}

impl CheckReport {
    fn pass(&mut self, line: String) {
        self.lines.push(format!("ok    {line}"));
    }
    fn fail(&mut self, why: String) {
        self.lines.push(format!("FAIL  {why}"));
        self.failures.push(why);
    }
}

/// Loads, registers and checks a task file, or the shipped file of a task named `task`
/// (pan, brush, drill, iron). An error: the file cannot be used at all (its line and key); a
/// report with failures: it loads, but the task does not work.
pub fn check_task(task: &str, options: &CheckOptions) -> Result<CheckReport, EnvError> {
    let (name, src) = match super::shipped::SHIPPED
        .iter()
        .find(|(f, _)| Path::new(f).file_stem().and_then(|s| s.to_str()) == Some(task))
    {
        Some((file, text)) if !super::shipped::is_path(task) => (
            task.to_string(),
            Source {
                file: file.to_string(),
                text: text.to_string(),
                dir: PathBuf::from("."),
            },
        ),
        _ => {
            let path = Path::new(task);
            let entry = crate::registry::load_file(path)?;
            let text = dexforge_io::read_to_string(path, dexforge_io::TASK_FILE)
                .map_err(|e| EnvError::io(path, e))?;
            let src = Source {
                file: path.display().to_string(),
                text,
                dir: path.parent().unwrap_or(Path::new(".")).to_path_buf(),
            };
            (entry.spec.name.to_string(), src)
        }
    };
    let file = super::source::parse(&src.text, &src.file)?;
    let plan: Plan = Arc::new((src, file));
    check_entry(&name, &plan, options)
}

/// The bodies of the objects: (name, free, line of its definition).
fn objects(f: &TaskFile, model: &MjModel) -> Vec<(String, Option<usize>, usize)> {
    f.object
        .iter()
        .filter_map(|o| {
            let name = super::objects::object_name(o);
            let body = model.name_to_id(MjtObjBase::mjOBJ_BODY, &name)?;
            let free = model
                .name_to_id(MjtObjBase::mjOBJ_JOINT, &format!("{name}_free"))
                .map(|j| model.jnt_qposadr()[j] as usize);
            Some((name, free, body))
        })
        .collect()
}

/// How an object left the place a goal configuration put it, from its horizontal move and
/// its change of height (m): "falls", "slides away", "sinks", or none while it stays within
/// the settling limit.
fn how_it_left(horizontal: f64, dz: f64) -> Option<&'static str> {
    if dz < -FALL {
        Some("falls")
    } else if horizontal > SETTLE_MOVE {
        Some("slides away")
    } else if dz < -SETTLE_MOVE {
        Some("sinks")
    } else {
        None
    }
}

/// The normalised action whose servo targets are the actuated joints' positions now: the hand
/// holds where it is. Actuators not on a joint get their range's middle.
fn hold_action(env: &Env) -> Vec<f64> {
    let model = env.model();
    let q = env.data().qpos();
    (0..model.ffi().nu as usize)
        .map(|a| {
            let [lo, hi] = model.actuator_ctrlrange()[a];
            let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
            let on_joint = model.actuator_trntype()[a]
                == dexforge_mjcf::mujoco_rs::prelude::MjtTrn::mjTRN_JOINT;
            if !on_joint || half <= 0.0 {
                return 0.0;
            }
            let j = model.actuator_trnid()[a][0] as usize;
            ((q[model.jnt_qposadr()[j] as usize] - mid) / half).clamp(-1.0, 1.0)
        })
        .collect()
}

/// An action that holds the hand up and back, fingers relaxed (the free base: ARTy up,
/// ARTz back).
fn hand_away(free_base: bool, dim: usize) -> Vec<f64> {
    let mut a = vec![0.0; dim];
    if free_base {
        a[1] = 1.0;
        a[2] = -1.0;
    }
    a
}

/// The joints moved to reach a site: the base joints, or the hand's on a fixed forearm.
fn reach_joints(model: &MjModel, free_base: bool) -> Vec<String> {
    let n = model.ffi().njnt as usize;
    let names = (0..n).filter_map(|j| model.id_to_name(MjtObjBase::mjOBJ_JOINT, j));
    if free_base {
        names
            .filter(|s| s.starts_with("AR"))
            .map(str::to_string)
            .collect()
    } else {
        names
            .filter(|s| !s.ends_with("_free"))
            .map(str::to_string)
            .collect()
    }
}

/// Whether a body is the forearm or carried by it (the hand).
fn on_hand(model: &MjModel, mut body: usize) -> bool {
    let forearm = model.name_to_id(MjtObjBase::mjOBJ_BODY, "forearm");
    while body != 0 {
        if Some(body) == forearm {
            return true;
        }
        body = model.body_parentid()[body] as usize;
    }
    false
}

fn quat_angle_deg(a: [f64; 4], b: [f64; 4]) -> f64 {
    let d = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3])
        .abs()
        .min(1.0);
    (2.0 * d.acos()).to_degrees()
}

/// Checks a registered task file's task.
fn check_entry(task: &str, plan: &Plan, options: &CheckOptions) -> Result<CheckReport, EnvError> {
    let (src, f) = &**plan;
    let mut report = CheckReport {
        task: task.to_string(),
        ..Default::default()
    };
    let none = CheckDef {
        seeds: None,
        goal: Vec::new(),
        miss: Vec::new(),
    };
    let c = f.check.as_ref().unwrap_or(&none);
    // The last goal configuration after it failed to hold at rest, and the reason: the
    // contact sheet's last row.
    let mut settled: Option<(crate::EnvState, String)> = None;
    let seeds = match (options.seeds, &c.seeds) {
        (Some(n), _) => n,
        (None, Some(n)) if *n.get_ref() >= 1 => *n.get_ref() as u64,
        (None, Some(n)) => {
            return Err(src
                .err(n.span(), "check.seeds", "must be at least 1")
                .into());
        }
        (None, None) => 3,
    };
    let free_base = super::objects::free_base(src, f)?;
    let mut env = Env::new(task)?;
    env.set_action_noise(0.0)?;
    let logic = FileTask::bind(plan, env.model())?;
    let bodies = objects(f, env.model());
    let object_err = |i: usize, what: String| -> String {
        let o = &f.object[i];
        let span = o
            .name
            .as_ref()
            .or(o.asset.as_ref())
            .or(o.mesh.as_ref())
            .map_or(0..0, |s| s.span());
        src.err(span, super::objects::object_key(o), what)
            .to_string()
    };
    let cond_err = |k: usize, what: String| -> String {
        let c = &f.condition[k];
        let span = c.name.as_ref().map_or(0..0, |s| s.span());
        src.err(span, format!("condition '{}'", logic.conditions[k].0), what)
            .to_string()
    };

    // Settling: the objects stay where they are put, without sinking into each other.
    let away = hand_away(free_base, env.spec().action_dim);
    let mut settle_ok = true;
    for seed in 0..seeds {
        env.reset(seed);
        let start: Vec<([f64; 3], [f64; 4])> = bodies
            .iter()
            .map(|(_, _, b)| (env.data().xpos()[*b], env.data().xquat()[*b]))
            .collect();
        let mut deepest = vec![0.0f64; bodies.len()];
        let measure = |env: &Env, deepest: &mut [f64]| {
            for con in env.data().contact() {
                let touched = con
                    .geom
                    .map(|g| env.model().geom_bodyid()[g as usize] as usize);
                for (i, (_, _, b)) in bodies.iter().enumerate() {
                    if touched.contains(b) {
                        deepest[i] = deepest[i].max(-con.dist);
                    }
                }
            }
        };
        // Measured from the first step on: a slight overlap at reset (an object jittered onto
        // the edge of another) that the first step resolves is part of settling.
        for _ in 0..SETTLE_STEPS {
            let step = env.step(&away)?;
            measure(&env, &mut deepest);
            if let Some(why) = step.info.divergence {
                report.fail(format!(
                    "seed {seed}: the scene is unstable while settling: {why}"
                ));
                settle_ok = false;
                break;
            }
        }
        for (i, (name, free, b)) in bodies.iter().enumerate() {
            let (p0, q0) = start[i];
            let (p1, q1) = (env.data().xpos()[*b], env.data().xquat()[*b]);
            let moved = crate::math::dist(p0, p1);
            let turned = quat_angle_deg(q0, q1);
            let obj = f
                .object
                .iter()
                .position(|o| &super::objects::object_name(o) == name)
                .expect("listed from the file");
            if free.is_some() && (moved > SETTLE_MOVE || turned > SETTLE_TURN) {
                settle_ok = false;
                report.fail(object_err(
                    obj,
                    format!(
                        "does not stay where it is put (seed {seed}): it moved {:.1} mm and turned {turned:.1} degrees in {SETTLE_STEPS} steps with the hand held away (limits {:.0} mm, {SETTLE_TURN} degrees); is it floating or inside another object?",
                        moved * 1e3,
                        SETTLE_MOVE * 1e3
                    ),
                ));
            }
            if deepest[i] > PENETRATION {
                settle_ok = false;
                report.fail(object_err(
                    obj,
                    format!(
                        "penetrates what it touches by {:.1} mm (seed {seed}; limit {:.0} mm)",
                        deepest[i] * 1e3,
                        PENETRATION * 1e3
                    ),
                ));
            }
        }
    }
    if settle_ok {
        report.pass(format!(
            "{} objects settle on seeds 0..{seeds} (moved < {:.0} mm, turned < {SETTLE_TURN} degrees, penetration < {:.0} mm)",
            bodies.len(),
            SETTLE_MOVE * 1e3,
            PENETRATION * 1e3
        ));
    }

    // The rule is false at reset; note which sub-conditions are false somewhere.
    let n = logic.conditions.len();
    let mut was_false = vec![false; n];
    let mut was_true = vec![false; n];
    let mut reset_ok = true;
    for seed in 0..seeds {
        env.reset(seed);
        let conds = env.evaluate();
        for (k, c) in conds.iter().enumerate() {
            was_false[k] |= !c.holds;
            was_true[k] |= c.holds;
        }
        if conds.iter().all(|c| c.holds) {
            reset_ok = false;
            let why: Vec<String> = conds
                .iter()
                .map(|c| format!("{} = {:.4}", c.name, c.value))
                .collect();
            let span = f.success.span();
            report.fail(
                src.err(
                    span,
                    "success",
                    format!(
                        "the per-step goal already holds at reset (seed {seed}: {}); the task is solved before it starts",
                        why.join(", ")
                    ),
                )
                .to_string(),
            );
        }
    }
    if reset_ok {
        report.pass(format!("the goal is false at reset on seeds 0..{seeds}"));
    }

    // Goal configurations: every sub-condition can be made true; miss configurations
    // (optional): where the file says conditions are false.
    if c.goal.is_empty() {
        report.fail(format!(
            "{}: check.goal: no goal configuration ([[check.goal]]): nothing shows that the conditions can hold",
            src.file
        ));
    }
    for (configs, is_goal) in [(&c.goal, true), (&c.miss, false)] {
        if configs.is_empty() {
            continue;
        }
        env.reset(0);
        let joints = reach_joints(env.model(), free_base);
        let joint_refs: Vec<&str> = joints.iter().map(String::as_str).collect();
        let mut last = Vec::new();
        // The names are resolved on a copy: the environment is moved meanwhile.
        let model = env.model().clone();
        for g in configs {
            let goal = g.get_ref();
            let r = super::predicates::Resolver {
                src,
                model: &model,
                points: Vec::new(),
                conditions: Vec::new(),
                mem: 0,
            };
            let mut state = env.get_state();
            let mut placements = Vec::new();
            for p in &goal.place {
                let p_ = p.get_ref();
                let key = "check.goal.place";
                let body = r.id(MjtObjBase::mjOBJ_BODY, &p_.object, &format!("{key}.object"))?;
                let adr = env
                    .model()
                    .name_to_id(
                        MjtObjBase::mjOBJ_JOINT,
                        &format!("{}_free", p_.object.get_ref()),
                    )
                    .map(|j| env.model().jnt_qposadr()[j] as usize)
                    .ok_or_else(|| {
                        src.err(
                            p_.object.span(),
                            format!("{key}.object"),
                            "is not a free object",
                        )
                    })?;
                let rot = match p_.axis_angle_deg {
                    Some([x, y, z, a]) => {
                        axis_angle(&Vec3::new(x, y, z).normalize(), a.to_radians())
                    }
                    None => quat_to_mat([
                        (p_.yaw_deg.to_radians() / 2.0).cos(),
                        0.0,
                        0.0,
                        (p_.yaw_deg.to_radians() / 2.0).sin(),
                    ]),
                };
                let local = match &p_.site {
                    None => Vec3::zeros(),
                    Some(s) => {
                        let id = r.id(MjtObjBase::mjOBJ_SITE, s, &format!("{key}.site"))?;
                        if env.model().site_bodyid()[id] as usize != body {
                            return Err(src
                                .err(
                                    s.span(),
                                    format!("{key}.site"),
                                    "is not a site of this object",
                                )
                                .into());
                        }
                        Vec3::from(env.model().site_pos()[id])
                    }
                };
                let at = r.point(&p_.at, &format!("{key}.at"))?;
                placements.push((adr, rot, local, at, p_.offset));
            }
            // Targets are read on the state as it is, then every object is put in place.
            for (adr, rot, local, at, off) in &placements {
                let target = Vec3::from(at.pos(env.data())) + Vec3::from(*off);
                let pos = target - rot * local;
                let q = mat_to_quat(rot);
                state.qpos[*adr..*adr + 3].copy_from_slice(pos.as_slice());
                state.qpos[*adr + 3..*adr + 7].copy_from_slice(&q);
            }
            state.qvel.iter_mut().for_each(|v| *v = 0.0);
            env.set_state(&state)?;
            for a in &goal.reach {
                let a_ = a.get_ref();
                let key = "check.goal.reach";
                r.id(MjtObjBase::mjOBJ_SITE, &a_.site, &format!("{key}.site"))?;
                let to = r.point(&a_.to, &format!("{key}.to"))?;
                let target = Vec3::from(to.pos(env.data())) + Vec3::from(a_.offset);
                let left = env.reach(a_.site.get_ref(), target.into(), &joint_refs)?;
                if left > REACH {
                    report.fail(
                        src.err(
                            a.span(),
                            key,
                            format!(
                                "the hand cannot bring {} to {} in the goal configuration: {:.1} mm remain",
                                a_.site.get_ref(),
                                a_.to.get_ref(),
                                left * 1e3
                            ),
                        )
                        .to_string(),
                    );
                }
            }
            for _ in 0..goal.repeat.unwrap_or(1).max(1) {
                last = env.evaluate();
                for (k, c) in last.iter().enumerate() {
                    was_false[k] |= !c.holds;
                    was_true[k] |= c.holds;
                }
            }
        }
        if !is_goal {
            continue;
        }
        for (k, c) in last.iter().enumerate() {
            if !c.holds {
                report.fail(cond_err(
                    k,
                    format!(
                        "does not hold after the goal configurations (value {:.4})",
                        c.value
                    ),
                ));
            }
        }
        let rest = c
            .goal
            .last()
            .is_none_or(|g| g.get_ref().rest.unwrap_or(true));
        if last.iter().all(|c| c.holds) {
            report.pass(format!(
                "every condition holds after the {} goal configuration(s)",
                c.goal.len()
            ));
        }
        if last.iter().all(|c| c.holds) && !rest {
            report.pass(
                "the last goal configuration is not simulated at rest (rest = false: a grasp holds it)"
                    .into(),
            );
        } else if last.iter().all(|c| c.holds) {
            // Set is not at rest: the configuration must also hold under physics, the hand
            // holding its joints where they are, for as many steps as the success rule needs.
            let need = match env.spec().success {
                crate::task::SuccessRule::MoreThan(n) => n + 1,
                crate::task::SuccessRule::AtLeast(n) => n.max(1),
                crate::task::SuccessRule::Once => 1,
            };
            let hold = hold_action(&env);
            let placed: Vec<[f64; 3]> = bodies.iter().map(|b| env.data().xpos()[b.2]).collect();
            let steps = GOAL_SETTLE_STEPS + need;
            let mut run = 0;
            let mut broke: Option<crate::Condition> = None;
            for _ in 0..steps {
                let info = env.step(&hold)?.info;
                if info.goal_achieved {
                    run += 1;
                } else {
                    run = 0;
                    broke = info.conditions.iter().find(|c| !c.holds).cloned();
                }
            }
            if run >= need {
                report.pass(format!(
                    "the goal configuration holds at rest: the goal holds on the last {run} of {steps} steps simulated from it (the rule needs {need})"
                ));
            } else {
                // The object that moved farthest names the reason; none past the settling
                // limit: the condition that stopped holding does.
                let mut farthest: Option<(f64, String)> = None;
                let moved: Vec<String> = bodies
                    .iter()
                    .zip(&placed)
                    .map(|((name, _, b), p0)| {
                        let p = env.data().xpos()[*b];
                        let d = (Vec3::from(p) - Vec3::from(*p0)).norm();
                        let dz = p[2] - p0[2];
                        let how = how_it_left((p[0] - p0[0]).hypot(p[1] - p0[1]), dz);
                        if let Some(how) = how
                            && farthest.as_ref().is_none_or(|(far, _)| d > *far)
                        {
                            farthest = Some((d, format!("{name} {how}")));
                        }
                        format!(
                            "{name} moved {:.0} mm (height {:+.0} mm{})",
                            d * 1e3,
                            dz * 1e3,
                            how.map_or(String::new(), |h| format!(": {h}"))
                        )
                    })
                    .collect();
                let stopped = broke
                    .as_ref()
                    .map(|b| format!("condition '{}' stops holding", b.name));
                let why = match &broke {
                    Some(b) => format!(
                        "condition '{}' stops holding (value {:.4})",
                        b.name, b.value
                    ),
                    None => "the goal does not hold on enough steps".into(),
                };
                let label = farthest
                    .map(|(_, l)| l)
                    .or(stopped)
                    .unwrap_or_else(|| "the goal does not hold on enough steps".into());
                settled = Some((env.get_state(), label));
                report.fail(format!(
                    "{}: check.goal: the goal configuration does not hold at rest: simulated {steps} steps from it with the hand held, {why}; {}: an object placed where it cannot rest (off the table, in the air, inside another) falls, slides or sinks",
                    src.file,
                    moved.join(", ")
                ));
            }
        }
    }
    for k in 0..n {
        if was_true[k] && !was_false[k] {
            report.fail(cond_err(
                k,
                format!("holds in every configuration checked (resets on seeds 0..{seeds}, goal and miss configurations): it cannot tell success from failure; add a [[check.miss]] configuration where it is false"),
            ));
        }
    }

    // Reachability of every point a hand site is measured against.
    let joints = reach_joints(env.model(), free_base);
    let joint_refs: Vec<&str> = joints.iter().map(String::as_str).collect();
    let mut reach_ok = true;
    for (k, (_, p)) in logic.conditions.iter().enumerate() {
        let mut pairs = Vec::new();
        p.distances(&mut pairs);
        for (a, b, below) in pairs {
            let hand = |p: &Point| match p {
                Point::Site(s) if on_hand(env.model(), env.model().site_bodyid()[*s] as usize) => {
                    Some(*s)
                }
                _ => None,
            };
            let (site, other) = match (hand(a), hand(b)) {
                (Some(s), None) => (s, b),
                (None, Some(s)) => (s, a),
                _ => continue,
            };
            let name = env
                .model()
                .id_to_name(MjtObjBase::mjOBJ_SITE, site)
                .unwrap_or("")
                .to_string();
            let mut worst = (0.0f64, 0);
            for seed in 0..seeds {
                env.reset(seed);
                let target = other.pos(env.data());
                let left = env.reach(&name, target, &joint_refs)?;
                if left > worst.0 {
                    worst = (left, seed);
                }
            }
            if worst.0 > below.max(REACH) {
                reach_ok = false;
                report.fail(cond_err(
                    k,
                    format!(
                        "the hand cannot reach it: {name} stays {:.3} m from its target (seed {}; the condition needs < {below} m)",
                        worst.0, worst.1
                    ),
                ));
            }
        }
    }
    if reach_ok {
        report.pass(format!(
            "the hand reaches every point its conditions name, on seeds 0..{seeds}"
        ));
    }

    // Step cost against relocate, on this machine.
    if options.cost_steps > 0 {
        let cost = |task: &str| -> Result<f64, EnvError> {
            let mut e = Env::new(task)?;
            e.reset(0);
            let mut rng = crate::rng::Rng::new(0);
            let dim = e.spec().action_dim;
            let t = std::time::Instant::now();
            for _ in 0..options.cost_steps {
                let a: Vec<f64> = (0..dim).map(|_| rng.uniform(-1.0, 1.0)).collect();
                e.step(&a)?;
            }
            Ok(t.elapsed().as_secs_f64() * 1e3 / options.cost_steps as f64)
        };
        let (mine, relocate) = (cost(task)?, cost("relocate")?);
        report.lines.push(format!(
            "cost  {mine:.3} ms per control step, relocate {relocate:.3} ms ({:.2}x), {} random steps each",
            mine / relocate,
            options.cost_steps
        ));
    }

    // A contact sheet: one row per seed, one column per camera; a last row shows the goal
    // configuration that failed to hold at rest, after its steps, labelled with the reason.
    if let Some(out) = &options.sheet {
        let cams = env.spec().cameras;
        if cams.is_empty() {
            report
                .lines
                .push("note  the task has no camera: no contact sheet".into());
        } else {
            let size = 160;
            let rows = seeds.min(3) as usize;
            let total = rows + usize::from(settled.is_some());
            let (w, h) = (size * cams.len(), size * total);
            let mut rgb = vec![0u8; w * h * 3];
            for r in 0..total {
                match &settled {
                    Some((state, _)) if r == rows => env.set_state(state)?,
                    _ => {
                        env.reset(r as u64);
                    }
                }
                for (col, cam) in cams.iter().enumerate() {
                    let tile = env.render(cam, size, size, RenderOptions::default())?;
                    for y in 0..size {
                        let at = ((r * size + y) * w + col * size) * 3;
                        rgb[at..at + size * 3]
                            .copy_from_slice(&tile.rgb[y * size * 3..(y + 1) * size * 3]);
                    }
                }
            }
            let mut last = String::new();
            if let Some((_, why)) = &settled {
                let text = format!("goal at rest fails: {why}");
                let drawn = label::draw(&mut rgb, w, rows * size, &text);
                last = format!(
                    "; row {}: the last goal configuration after its steps at rest, {why}{}",
                    rows + 1,
                    if drawn {
                        ""
                    } else {
                        " (no font to label it with: install fonts-dejavu-core)"
                    }
                );
            }
            crate::Image {
                width: w,
                height: h,
                rgb,
                depth: None,
            }
            .save_png(out)?;
            report.lines.push(format!(
                "sheet {} (rows: seeds 0..{rows}{last}; columns: {})",
                out.display(),
                cams.join(", ")
            ));
        }
    }
    Ok(report)
}

/// The label over a contact sheet row, drawn with a TrueType font through ab_glyph.
mod label {
    use ab_glyph::{Font, FontVec, PxScale, ScaleFont, point};
    use std::sync::OnceLock;

    /// Where a sans-serif font is looked for (Debian's `fonts-dejavu-core`, which
    /// `scripts/setup.sh` installs, first).
    const FONTS: [&str; 3] = [
        "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/TTF/DejaVuSans.ttf",
    ];
    /// Text height, pixels.
    const PX: f32 = 13.0;

    fn font() -> Option<&'static FontVec> {
        static FONT: OnceLock<Option<FontVec>> = OnceLock::new();
        FONT.get_or_init(|| {
            FONTS.iter().find_map(|p| {
                // A fixed system path, as the viewer's and the eval plots' fonts.
                FontVec::try_from_vec(std::fs::read(p).ok()?).ok()
            })
        })
        .as_ref()
    }

    /// Draws `text` in white on a dark strip across the top of the row starting at pixel row
    /// `top` of `rgb` (`width` pixels wide, 3 bytes each); text past the width is cut. False
    /// when no font is installed (nothing drawn).
    pub fn draw(rgb: &mut [u8], width: usize, top: usize, text: &str) -> bool {
        let Some(font) = font() else {
            return false;
        };
        let height = rgb.len() / (3 * width);
        let strip = ((PX + 5.0).ceil() as usize).min(height - top);
        // Darkened to a quarter, so the scene under the strip still shows.
        for v in &mut rgb[top * width * 3..(top + strip) * width * 3] {
            *v /= 4;
        }
        let scaled = font.as_scaled(PxScale::from(PX));
        let baseline = top as f32 + 2.0 + scaled.ascent();
        let mut x = 4.0f32;
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            let glyph = id.with_scale_and_position(PX, point(x, baseline));
            x += scaled.h_advance(id);
            let Some(outline) = font.outline_glyph(glyph) else {
                continue;
            };
            let bounds = outline.px_bounds();
            outline.draw(|gx, gy, cov| {
                let px = bounds.min.x as i64 + i64::from(gx);
                let py = bounds.min.y as i64 + i64::from(gy);
                if px < 0 || py < top as i64 || px as usize >= width || py as usize >= top + strip {
                    return;
                }
                let at = (py as usize * width + px as usize) * 3;
                for v in &mut rgb[at..at + 3] {
                    *v = (f32::from(*v) * (1.0 - cov) + 255.0 * cov).round() as u8;
                }
            });
        }
        true
    }
}
