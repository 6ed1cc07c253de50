//! The logic of a task file, bound to one compiled model: the reset randomisation of its
//! objects, its observation, its conditions and its reward ([`TaskLogic`]).

use super::format::TaskFile;
use super::objects::{
    exactly_one, find_holder, non_negative, object_key, object_name, radians, yaw,
};
use super::predicates::{Point, Pred, Resolver};
use super::source::{Plan, Source};
use crate::error::TaskFileError;
use crate::names;
use crate::rng::Rng;
use crate::task::{Condition, CostContext, Data, RewardContext, StateKey, Target, TaskLogic};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use toml::Spanned;

/// A uniformly randomised pose about a nominal one.
#[derive(Clone, Debug)]
struct Jitter {
    pos: [f64; 3],
    yaw: f64,
    xy: f64,
    yaw_range: f64,
}

impl Jitter {
    /// Draws x, y and yaw offsets, in that order (the tool tasks' order).
    fn draw(&self, rng: &mut Rng) -> ([f64; 3], f64) {
        let dx = rng.uniform(-self.xy, self.xy);
        let dy = rng.uniform(-self.xy, self.xy);
        let dyaw = rng.uniform(-self.yaw_range, self.yaw_range);
        (
            [self.pos[0] + dx, self.pos[1] + dy, self.pos[2]],
            self.yaw + dyaw,
        )
    }
}

/// Where a resting object's holder is.
#[derive(Clone, Debug)]
enum Holder {
    /// A randomised fixture: its pose is the state values at this index (pos, then quat).
    Params(usize),
    /// A fixture at its nominal pose.
    Nominal([f64; 3], f64),
}

/// How a free object's joint is set at reset.
#[derive(Clone, Debug)]
enum Init {
    /// Nominal pose plus a uniform offset.
    Jitter { adr: usize, jitter: Jitter },
    /// Leaning in a cup, wherever the cup stands.
    Rest {
        adr: usize,
        holder: Holder,
        lean: f64,
        off: [f64; 3],
    },
}

/// One part of the observation.
#[derive(Clone, Debug)]
enum Obs {
    Qpos(usize, usize),
    Qvel(usize, usize),
    Point(Point),
    Quat(usize),
    Minus(Point, Point),
}

/// One reward term.
#[derive(Clone, Debug)]
enum RewardTerm {
    MinusDistance(Point, Point),
    Bonus(f64),
    Value(usize),
}

/// One term of the planning cost, before its weight.
#[derive(Clone, Debug)]
enum CostTerm {
    /// How far a top-level condition is from holding ([`Pred::miss`]).
    Condition(usize),
    /// The distance between two points.
    Distance(Point, Point),
}

/// What a sampling planner minimises on a task file's task: weighted terms, and the
/// action's magnitude and change (mean squares, normalised units).
#[derive(Clone, Debug)]
struct PlanCost {
    terms: Vec<(CostTerm, f64)>,
    effort: f64,
    change: f64,
}

/// The hand site the derived cost brings to each object the conditions name: the palm.
pub(crate) const REACH_SITE: &str = "S_grasp";
/// Weight (per m) of the derived terms bringing the palm to each object.
pub(crate) const REACH_WEIGHT: f64 = 0.5;
/// Default weight of the action's mean square (`[cost] effort`).
pub(crate) const EFFORT_WEIGHT: f64 = 0.0;
/// Default weight of the mean square of the action's change from the step before
/// (`[cost] change`).
pub(crate) const CHANGE_WEIGHT: f64 = 0.05;

/// A task file's logic.
#[derive(Clone, Debug)]
pub(crate) struct FileTask {
    state_keys: &'static [StateKey],
    fixtures: Vec<Jitter>,
    inits: Vec<Init>,
    obs: Vec<Obs>,
    /// One name per observation value (see [`obs_names`]).
    obs_names: Vec<String>,
    pub(crate) conditions: Vec<(&'static str, Pred)>,
    reward: Option<Vec<RewardTerm>>,
    cost: PlanCost,
    mem: usize,
}

fn leak(s: String) -> &'static str {
    Box::leak(s.into_boxed_str())
}

/// The observation's length, with every term checked.
pub(crate) fn obs_len(src: &Source, f: &TaskFile) -> Result<usize, TaskFileError> {
    let mut n = 0;
    for t in &f.observation.terms {
        let d = t.get_ref();
        let given = [
            d.qpos.is_some(),
            d.qvel.is_some(),
            d.point.is_some(),
            d.quat.is_some(),
            d.minus.is_some(),
        ];
        if !exactly_one(&given) {
            return Err(src.err(
                t.span(),
                "observation.terms",
                "each term needs exactly one of qpos = [FROM, TO], qvel = [FROM, TO], point = NAME, quat = BODY, minus = [A, B]",
            ));
        }
        n += match (d.qpos.or(d.qvel), &d.quat) {
            (Some([a, b]), _) => {
                if !(0 <= a && a < b) {
                    return Err(src.err(
                        t.span(),
                        "observation.terms",
                        format!("[{a}, {b}] is not a range FROM < TO of joint coordinates"),
                    ));
                }
                (b - a) as usize
            }
            (None, Some(_)) => 4,
            _ => 3,
        };
    }
    if n == 0 {
        return Err(src.err(0..0, "observation.terms", "the observation is empty"));
    }
    Ok(n)
}

impl FileTask {
    /// Resolves a task file's names in a compiled model of its scene.
    pub fn bind(plan: &Plan, model: &MjModel) -> Result<FileTask, TaskFileError> {
        let (src, f) = &**plan;
        let mut r = Resolver {
            src,
            model,
            points: Vec::new(),
            conditions: Vec::new(),
            mem: 0,
        };
        let (state_keys, fixtures, inits) = objects(&r, f)?;
        for p in &f.point {
            let key = format!("point '{}'", p.name.get_ref());
            let to = r.point(&p.nearest_to, &format!("{key}: nearest_to"))?;
            let of =
                p.of.iter()
                    .map(|s| r.id(MjtObjBase::mjOBJ_SITE, s, &format!("{key}: of")))
                    .collect::<Result<Vec<_>, _>>()?;
            if of.is_empty() {
                return Err(src.err(p.name.span(), format!("{key}: of"), "lists no site"));
            }
            r.points
                .push((p.name.get_ref().clone(), Point::Nearest(Box::new(to), of)));
        }
        let (nq, nv) = (model.ffi().nq as usize, model.ffi().nv as usize);
        let mut obs = Vec::new();
        let mut obs_names = Vec::new();
        let (qpos_names, qvel_names) = (names::qpos_names(model), names::qvel_names(model));
        for t in &f.observation.terms {
            let d = t.get_ref();
            let key = "observation.terms";
            let range = |[a, b]: [i64; 2], n: usize, what: &str| {
                if b as usize > n {
                    Err(src.err(
                        t.span(),
                        key,
                        format!("{what} [{a}, {b}] goes past the scene's {n} {what} values"),
                    ))
                } else {
                    Ok((a as usize, b as usize))
                }
            };
            obs.push(if let Some(q) = d.qpos {
                let (a, b) = range(q, nq, "qpos")?;
                Obs::Qpos(a, b)
            } else if let Some(q) = d.qvel {
                let (a, b) = range(q, nv, "qvel")?;
                Obs::Qvel(a, b)
            } else if let Some(p) = &d.point {
                Obs::Point(r.point(p, &format!("{key}.point"))?)
            } else if let Some(b) = &d.quat {
                Obs::Quat(r.id(MjtObjBase::mjOBJ_BODY, b, &format!("{key}.quat"))?)
            } else {
                let [a, b] = d.minus.as_ref().expect("one term is given");
                Obs::Minus(
                    r.point(a, &format!("{key}.minus"))?,
                    r.point(b, &format!("{key}.minus"))?,
                )
            });
            let term = obs.last().expect("just pushed");
            obs_names.extend(term_names(term, d, &qpos_names, &qvel_names));
        }
        let mut conditions = Vec::new();
        for c in &f.condition {
            let name = c.name.as_ref().ok_or_else(|| {
                src.err(
                    first_key_span(c),
                    "condition",
                    "a [[condition]] needs a name = \"...\" (it appears in the step info)",
                )
            })?;
            let key = format!("condition '{}'", name.get_ref());
            if r.conditions.contains(name.get_ref()) {
                return Err(src.err(name.span(), key, "a condition of this name already exists"));
            }
            let pred = r.pred(c, name.span(), &key, true)?;
            conditions.push((leak(name.get_ref().clone()), pred));
            r.conditions.push(name.get_ref().clone());
        }
        let reward = match &f.reward {
            None => None,
            Some(rw) => {
                let mut terms = Vec::new();
                for t in &rw.terms {
                    let d = t.get_ref();
                    let key = "reward.terms";
                    let given = [
                        d.minus_distance.is_some(),
                        d.goal_bonus.is_some(),
                        d.condition_value.is_some(),
                    ];
                    if !exactly_one(&given) {
                        return Err(src.err(
                            t.span(),
                            key,
                            "each term needs exactly one of minus_distance = [A, B], goal_bonus = X, condition_value = NAME",
                        ));
                    }
                    terms.push(if let Some([a, b]) = &d.minus_distance {
                        RewardTerm::MinusDistance(
                            r.point(a, &format!("{key}.minus_distance"))?,
                            r.point(b, &format!("{key}.minus_distance"))?,
                        )
                    } else if let Some(x) = d.goal_bonus {
                        RewardTerm::Bonus(x)
                    } else {
                        let n = d.condition_value.as_ref().expect("one term is given");
                        let i = r
                            .conditions
                            .iter()
                            .position(|c| c == n.get_ref())
                            .ok_or_else(|| {
                                src.err(
                                    n.span(),
                                    format!("{key}.condition_value"),
                                    format!(
                                        "no condition '{}'; the conditions: {}",
                                        n.get_ref(),
                                        r.conditions.join(", ")
                                    ),
                                )
                            })?;
                        RewardTerm::Value(i)
                    });
                }
                Some(terms)
            }
        };
        let cost = plan_cost(&r, f, &conditions)?;
        Ok(FileTask {
            state_keys,
            fixtures,
            inits,
            obs,
            obs_names,
            conditions,
            reward,
            cost,
            mem: r.mem,
        })
    }
}

/// The planning cost: the `[cost]` table's terms, or the derived ones (every condition's
/// distance from holding, weight 1, then the palm's distance to each free object the
/// conditions measure, at the first point on it they name, weight [`REACH_WEIGHT`]), and
/// the effort weights.
fn plan_cost(
    r: &Resolver<'_>,
    f: &TaskFile,
    conditions: &[(&'static str, Pred)],
) -> Result<PlanCost, TaskFileError> {
    let src = r.src;
    let def = f.cost.as_ref();
    let weight = |v: &Option<Spanned<f64>>, key: &str, default: f64| match v {
        Some(v) => non_negative(src, v, key),
        None => Ok(default),
    };
    let (effort, change) = match def {
        Some(c) => (
            weight(&c.effort, "cost.effort", EFFORT_WEIGHT)?,
            weight(&c.change, "cost.change", CHANGE_WEIGHT)?,
        ),
        None => (EFFORT_WEIGHT, CHANGE_WEIGHT),
    };
    let mut terms = Vec::new();
    if let Some(given) = def.and_then(|c| c.terms.as_ref()) {
        for t in given {
            let d = t.get_ref();
            let key = "cost.terms";
            if !exactly_one(&[d.condition.is_some(), d.distance.is_some()]) {
                return Err(src.err(
                    t.span(),
                    key,
                    "each term needs exactly one of condition = NAME, distance = [A, B] (and an optional weight = W)",
                ));
            }
            let term = if let Some(n) = &d.condition {
                let i = conditions
                    .iter()
                    .position(|(c, _)| c == n.get_ref())
                    .ok_or_else(|| {
                        let names: Vec<&str> = conditions.iter().map(|(c, _)| *c).collect();
                        src.err(
                            n.span(),
                            format!("{key}.condition"),
                            format!(
                                "no condition '{}'; the conditions: {}",
                                n.get_ref(),
                                names.join(", ")
                            ),
                        )
                    })?;
                CostTerm::Condition(i)
            } else {
                let [a, b] = d.distance.as_ref().expect("one term is given");
                CostTerm::Distance(
                    r.point(a, &format!("{key}.distance"))?,
                    r.point(b, &format!("{key}.distance"))?,
                )
            };
            terms.push((term, weight(&d.weight, &format!("{key}.weight"), 1.0)?));
        }
        return Ok(PlanCost {
            terms,
            effort,
            change,
        });
    }
    terms.extend((0..conditions.len()).map(|i| (CostTerm::Condition(i), 1.0)));
    let palm = r.model.name_to_id(MjtObjBase::mjOBJ_SITE, REACH_SITE);
    let mut points = Vec::new();
    for (_, p) in conditions {
        p.points(&mut points);
    }
    let mut objects = Vec::new();
    for p in points {
        if let (Some(palm), Some(body)) = (palm, free_object(r.model, p))
            && !objects.contains(&body)
        {
            objects.push(body);
            terms.push((
                CostTerm::Distance(Point::Site(palm), p.clone()),
                REACH_WEIGHT,
            ));
        }
    }
    Ok(PlanCost {
        terms,
        effort,
        change,
    })
}

/// The free object (the top body, moving on a free joint) a point lies on, if any.
fn free_object(model: &MjModel, p: &Point) -> Option<usize> {
    use dexforge_mjcf::mujoco_rs::prelude::MjtJoint;
    let body = match p {
        Point::Site(s) => model.site_bodyid()[*s] as usize,
        Point::Body(b) => *b,
        Point::Geom(g) => model.geom_bodyid()[*g] as usize,
        Point::Nearest(..) => return None,
    };
    let root = model.body_rootid()[body] as usize;
    let j = model.body_jntadr()[root];
    (root != 0 && j >= 0 && model.jnt_type()[j as usize] == MjtJoint::mjJNT_FREE).then_some(root)
}

/// The names of an observation term's values: the joints' names for `qpos` and `qvel`,
/// `<point>_x/y/z` for a point (its name as the file writes it, less a `body:`-style
/// prefix), `<body>_qw/qx/qy/qz` for a quaternion, `<a>_minus_<b>_x/y/z` for a difference.
fn term_names(
    term: &Obs,
    def: &super::format::ObsTermDef,
    qpos: &[String],
    qvel: &[String],
) -> Vec<String> {
    let bare = |s: &Spanned<String>| {
        let s = s.get_ref();
        s.split_once(':').map_or(s.as_str(), |(_, n)| n).to_string()
    };
    match term {
        Obs::Qpos(a, b) => qpos[*a..*b].to_vec(),
        Obs::Qvel(a, b) => qvel[*a..*b].to_vec(),
        Obs::Point(_) => names::xyz(&bare(def.point.as_ref().expect("a point term"))),
        Obs::Quat(_) => names::quat(&bare(def.quat.as_ref().expect("a quat term"))),
        Obs::Minus(..) => {
            let [a, b] = def.minus.as_ref().expect("a minus term");
            names::xyz(&format!("{}_minus_{}", bare(a), bare(b)))
        }
    }
}

/// The span of a condition's first given key, for errors about the whole condition.
fn first_key_span(c: &super::format::PredicateDef) -> std::ops::Range<usize> {
    c.distance
        .as_ref()
        .map(|x| x.span())
        .or(c.contact.as_ref().map(|x| x.span()))
        .or(c.in_box.as_ref().map(|x| x.span()))
        .or(c.above.as_ref().map(|x| x.span()))
        .or(c.markers.as_ref().map(|x| x.span()))
        .or(c.held.as_ref().map(|x| x.span()))
        .unwrap_or(0..0)
}

type Objects = (&'static [StateKey], Vec<Jitter>, Vec<Init>);

/// The randomisation of the objects: state keys and draws of the randomised fixtures, and
/// the initial joint positions of the free objects.
fn objects(r: &Resolver<'_>, f: &TaskFile) -> Result<Objects, TaskFileError> {
    let src = r.src;
    let mut keys = Vec::new();
    let mut fixtures = Vec::new();
    let mut inits = Vec::new();
    // For each object: where its pose sits in the state values, if it is a randomised fixture.
    let mut key_of: Vec<Option<usize>> = Vec::new();
    for (i, o) in f.object.iter().enumerate() {
        let name = object_name(o);
        let key = object_key(o);
        let free = r
            .model
            .name_to_id(MjtObjBase::mjOBJ_JOINT, &format!("{name}_free"))
            .map(|j| r.model.jnt_qposadr()[j] as usize);
        let nominal_yaw = yaw(src, o, &key)?;
        let jitter = match &o.randomise {
            None => None,
            Some(rz) => {
                let d = rz.get_ref();
                let xy = match &d.xy {
                    Some(v) => non_negative(src, v, &format!("{key}: randomise.xy"))?,
                    None => 0.0,
                };
                let yaw_deg = match &d.yaw_deg {
                    Some(v) => non_negative(src, v, &format!("{key}: randomise.yaw_deg"))?,
                    None => 0.0,
                };
                if o.rest_in.is_some() {
                    return Err(src.err(
                        rz.span(),
                        format!("{key}: randomise"),
                        "an object resting in another follows it; randomise the holder",
                    ));
                }
                Some(Jitter {
                    pos: o.pos,
                    yaw: nominal_yaw,
                    xy,
                    yaw_range: radians(yaw_deg),
                })
            }
        };
        key_of.push(None);
        match (free, jitter, &o.rest_in) {
            (Some(adr), Some(jitter), _) => inits.push(Init::Jitter { adr, jitter }),
            (None, Some(jitter), _) => {
                key_of[i] = Some(keys.len());
                let body = leak(name.clone());
                keys.push(StateKey {
                    key: leak(format!("{name}_pos")),
                    target: Target::BodyPos(body),
                });
                keys.push(StateKey {
                    key: leak(format!("{name}_quat")),
                    target: Target::BodyQuat(body),
                });
                fixtures.push(jitter);
            }
            (Some(adr), None, Some(holder)) => {
                let h = find_holder(src, f, holder, i, &key)?;
                let ho = &f.object[h];
                let cup = super::objects::build_asset(src, ho)?;
                let this = super::objects::build_asset(src, o)?;
                let (lean, off) = super::objects::rest_pose(src, o, &cup, &this)?;
                let holder = match key_of[h] {
                    Some(k) => Holder::Params(k),
                    None => Holder::Nominal(ho.pos, yaw(src, ho, &key)?),
                };
                inits.push(Init::Rest {
                    adr,
                    holder,
                    lean,
                    off,
                });
            }
            (None, None, Some(holder)) => {
                return Err(src.err(
                    holder.span(),
                    format!("{key}: rest_in"),
                    "only a free object rests in another",
                ));
            }
            _ => {}
        }
    }
    Ok((Box::leak(keys.into_boxed_slice()), fixtures, inits))
}

impl TaskLogic for FileTask {
    fn state_keys(&self) -> &'static [StateKey] {
        self.state_keys
    }

    /// The randomised fixtures' poses: for each, its position and its yaw as a quaternion.
    fn randomise(&self, rng: &mut Rng) -> Vec<Vec<f64>> {
        let mut out = Vec::with_capacity(2 * self.fixtures.len());
        for j in &self.fixtures {
            let (pos, yaw) = j.draw(rng);
            out.push(pos.to_vec());
            out.push(vec![(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()]);
        }
        out
    }

    fn initial_qpos(&self, rng: &mut Rng, params: &[Vec<f64>], qpos: &mut [f64]) {
        for init in &self.inits {
            match init {
                Init::Jitter { adr, jitter } => {
                    let (pos, yaw) = jitter.draw(rng);
                    crate::tool_scene::set_free(qpos, *adr, pos, yaw);
                }
                Init::Rest {
                    adr,
                    holder,
                    lean,
                    off: o,
                } => {
                    let (c, yaw) = match holder {
                        Holder::Params(k) => (
                            [params[*k][0], params[*k][1], params[*k][2]],
                            2.0 * params[k + 1][3].atan2(params[k + 1][0]),
                        ),
                        Holder::Nominal(p, y) => (*p, *y),
                    };
                    let (s, cs) = yaw.sin_cos();
                    let pos = [
                        c[0] + cs * o[0] - s * o[1],
                        c[1] + s * o[0] + cs * o[1],
                        c[2] + o[2],
                    ];
                    let q = super::objects::yaw_then_lean(yaw, *lean);
                    qpos[*adr..*adr + 7]
                        .copy_from_slice(&[pos[0], pos[1], pos[2], q[0], q[1], q[2], q[3]]);
                }
            }
        }
    }

    fn observation_names(&self, _model: &MjModel) -> Option<Vec<String>> {
        Some(self.obs_names.clone())
    }

    fn observe(&self, d: &Data, out: &mut [f64]) {
        let mut put = crate::task::writer(out);
        for t in &self.obs {
            match t {
                Obs::Qpos(a, b) => put(&d.qpos()[*a..*b]),
                Obs::Qvel(a, b) => put(&d.qvel()[*a..*b]),
                Obs::Point(p) => put(&p.pos(d)),
                Obs::Quat(b) => put(&d.xquat()[*b]),
                Obs::Minus(a, b) => {
                    let (p, q) = (a.pos(d), b.pos(d));
                    put(&[p[0] - q[0], p[1] - q[1], p[2] - q[2]]);
                }
            }
        }
    }

    fn conditions(&self, d: &Data, memory: &mut Vec<f64>) -> Vec<Condition> {
        memory.resize(self.mem, 0.0);
        let mut out: Vec<Condition> = Vec::with_capacity(self.conditions.len());
        for (name, p) in &self.conditions {
            let (holds, value) = p.eval(d, memory, &out);
            out.push(Condition { name, holds, value });
        }
        out
    }

    /// The `[cost]` terms (or the derived ones) and the effort terms.
    fn planning_cost(&self, c: &CostContext<'_>) -> Option<f64> {
        let d = c.data;
        // Right after a reset the memory is not sized yet: every count is 0.
        let zeros;
        let mem = if c.memory.len() >= self.mem {
            c.memory
        } else {
            zeros = vec![0.0; self.mem];
            &zeros
        };
        let mut done: Vec<[f64; 2]> = Vec::with_capacity(self.conditions.len());
        for (_, p) in &self.conditions {
            let m = [p.miss(true, d, mem, &done), p.miss(false, d, mem, &done)];
            done.push(m);
        }
        let mut total = 0.0;
        for (t, w) in &self.cost.terms {
            total += w * match t {
                CostTerm::Condition(i) => done[*i][0],
                CostTerm::Distance(a, b) => crate::math::dist(a.pos(d), b.pos(d)),
            };
        }
        let n = c.action.len().max(1) as f64;
        let (mut size, mut change) = (0.0, 0.0);
        for (a, p) in c.action.iter().zip(c.previous) {
            size += a * a;
            change += (a - p) * (a - p);
        }
        Some(total + (self.cost.effort * size + self.cost.change * change) / n)
    }

    /// The file's reward terms, added in order; the sparse reward when it has none.
    fn dense_reward(&self, r: &RewardContext<'_>) -> f64 {
        let Some(terms) = &self.reward else {
            return r.sparse();
        };
        let mut total: Option<f64> = None;
        for t in terms {
            let x = match t {
                RewardTerm::MinusDistance(a, b) => {
                    let (p, q) = (a.pos(r.data), b.pos(r.data));
                    -crate::math::dist(p, q)
                }
                RewardTerm::Bonus(x) if r.goal => *x,
                RewardTerm::Bonus(_) => continue,
                RewardTerm::Value(i) => r.conditions.get(*i).map_or(0.0, |c| c.value),
            };
            total = Some(total.map_or(x, |s| s + x));
        }
        total.unwrap_or(0.0)
    }
}
