//! The success predicates of task files, resolved to ids of one compiled model, and their
//! evaluation on a simulation state. Each predicate gives whether it holds and the value it
//! is judged on (a distance, a height, an angle, a count), as the built-in tasks' conditions do.

use super::format::PredicateDef;
use super::objects::{exactly_one, non_negative};
use super::source::Source;
use crate::error::TaskFileError;
use crate::math::Vec3;
use crate::task::{Condition, Data};
use dexforge_mjcf::mujoco_rs::prelude::{MjModel, MjtObjBase};
use toml::Spanned;

/// A named point of the scene.
#[derive(Clone, Debug)]
pub(crate) enum Point {
    /// A site's position.
    Site(usize),
    /// A body's origin.
    Body(usize),
    /// A geom's centre.
    Geom(usize),
    /// The nearest of several sites to a point (the first of equally near ones).
    Nearest(Box<Point>, Vec<usize>),
}

impl Point {
    /// The point's world position.
    pub fn pos(&self, d: &Data) -> [f64; 3] {
        match self {
            Point::Site(i) => d.site_xpos()[*i],
            Point::Body(i) => d.xpos()[*i],
            Point::Geom(i) => d.geom_xpos()[*i],
            Point::Nearest(to, of) => {
                let p = to.pos(d);
                let k = of
                    .iter()
                    .map(|&s| crate::math::dist(p, d.site_xpos()[s]))
                    .enumerate()
                    .min_by(|a, b| a.1.total_cmp(&b.1))
                    .map_or(0, |(k, _)| k);
                d.site_xpos()[of[k]]
            }
        }
    }
}

/// A resolved predicate.
#[derive(Clone, Debug)]
pub(crate) enum Pred {
    /// Distance over `axes` below `below`.
    Distance {
        a: Point,
        b: Point,
        axes: Vec<usize>,
        below: f64,
    },
    /// Any contact between a geom of `a` and one of `b`.
    Contact { a: Vec<usize>, b: Vec<usize> },
    /// The point inside a box about an origin (world axes) or a site's frame.
    InBox {
        point: Point,
        origin: Point,
        frame: Option<usize>,
        min: [f64; 3],
        max: [f64; 3],
        value: (usize, f64),
    },
    /// Angle (degrees) between a body axis and a world direction below `within`.
    Orientation {
        body: usize,
        axis: [f64; 3],
        target: [f64; 3],
        within: f64,
    },
    /// Distinct markers passed within `within` while `guard` holds; memory flags at `mem`.
    Markers {
        point: Point,
        sites: Vec<usize>,
        within: f64,
        guard: Option<Box<Pred>>,
        count: usize,
        mem: usize,
    },
    /// `of` held on the last `steps` steps; the run length at `mem`.
    Held {
        of: Box<Pred>,
        steps: usize,
        mem: usize,
    },
    /// `of` held on some step; a flag at `mem`.
    Once { of: Box<Pred>, mem: usize },
    /// Every one holds (value: how many hold).
    All(Vec<Pred>),
    /// Some one holds (value: how many hold).
    Any(Vec<Pred>),
    /// The negation (value: the inner value).
    Not(Box<Pred>),
    /// An earlier top-level condition.
    Ref(usize),
}

impl Pred {
    /// Whether the predicate holds and its value; stateful predicates update `mem`.
    pub fn eval(&self, d: &Data, mem: &mut [f64], done: &[Condition]) -> (bool, f64) {
        match self {
            Pred::Distance { a, b, axes, below } => {
                let (p, q) = (a.pos(d), b.pos(d));
                let v = if axes.len() == 3 {
                    crate::math::dist(p, q)
                } else {
                    axes.iter()
                        .map(|&k| (p[k] - q[k]).powi(2))
                        .fold(0.0, |s, x| s + x)
                        .sqrt()
                };
                (v < *below, v)
            }
            Pred::Contact { a, b } => {
                let touch = d.contact().iter().any(|c| {
                    let (g1, g2) = (c.geom[0] as usize, c.geom[1] as usize);
                    (a.contains(&g1) && b.contains(&g2)) || (a.contains(&g2) && b.contains(&g1))
                });
                (touch, touch as u8 as f64)
            }
            Pred::InBox {
                point,
                origin,
                frame,
                min,
                max,
                value,
            } => {
                let local = box_local(d, point, origin, *frame);
                let inside = in_box(&local, min, max);
                let x = local[value.0];
                (inside, if value.1 < 0.0 { -x } else { x })
            }
            Pred::Orientation {
                body,
                axis,
                target,
                within,
            } => {
                let r = d.xmat()[*body];
                let w: [f64; 3] = std::array::from_fn(|i| {
                    r[3 * i] * axis[0] + r[3 * i + 1] * axis[1] + r[3 * i + 2] * axis[2]
                });
                let (w, t) = (Vec3::from(w), Vec3::from(*target));
                let cos = w.dot(&t) / (w.norm() * t.norm());
                let angle = cos.clamp(-1.0, 1.0).acos().to_degrees();
                (angle <= *within, angle)
            }
            Pred::Markers {
                point,
                sites,
                within,
                guard,
                count,
                mem: at,
            } => {
                let on = guard.as_ref().is_none_or(|g| g.eval(d, mem, done).0);
                let p = point.pos(d);
                let flags = &mut mem[*at..*at + sites.len()];
                for (k, &s) in sites.iter().enumerate() {
                    if on && crate::math::dist(p, d.site_xpos()[s]) < *within {
                        flags[k] = 1.0;
                    }
                }
                let visited = flags.iter().filter(|v| **v > 0.0).count();
                (visited >= *count, visited as f64)
            }
            Pred::Held { of, steps, mem: at } => {
                let run = if of.eval(d, mem, done).0 {
                    mem[*at] + 1.0
                } else {
                    0.0
                };
                mem[*at] = run;
                (run >= *steps as f64, run)
            }
            Pred::Once { of, mem: at } => {
                if of.eval(d, mem, done).0 {
                    mem[*at] = 1.0;
                }
                (mem[*at] > 0.0, mem[*at])
            }
            Pred::All(ps) | Pred::Any(ps) => {
                // Every member is evaluated, so the stateful ones count every step.
                let n = ps.iter().filter(|p| p.eval(d, mem, done).0).count();
                let holds = match self {
                    Pred::All(_) => n == ps.len(),
                    _ => n > 0,
                };
                (holds, n as f64)
            }
            Pred::Not(p) => {
                let (h, v) = p.eval(d, mem, done);
                (!h, v)
            }
            Pred::Ref(i) => (done[*i].holds, done[*i].value),
        }
    }

    /// How far the state is from the predicate having the truth value `want`, in the units
    /// it is judged in (metres; radians for `orientation`): 0 when it has it. A planner's cost
    /// ([`super::logic::FileTask`]'s `planning_cost`). Reads the memory of the stateful
    /// predicates (as the step left it) without changing it; what no action can change any
    /// more (a `once` that held, a count of markers reached) is 0. `done` holds each earlier
    /// top-level condition's distance from holding and from not holding.
    pub fn miss(&self, want: bool, d: &Data, mem: &[f64], done: &[[f64; 2]]) -> f64 {
        let beyond = |v: f64, limit: f64| if want { v - limit } else { limit - v }.max(0.0);
        match self {
            Pred::Distance { .. } | Pred::Orientation { .. } => {
                let (_, v) = self.eval(d, &mut [], &[]);
                match self {
                    Pred::Distance { below, .. } => beyond(v, *below),
                    Pred::Orientation { within, .. } => beyond(v, *within).to_radians(),
                    _ => unreachable!(),
                }
            }
            Pred::Contact { a, b } => {
                let (touch, _) = self.eval(d, &mut [], &[]);
                match (want, touch) {
                    (true, true) | (false, false) => 0.0,
                    // The nearest two centres of the groups' geoms.
                    (true, false) => {
                        let x = d.geom_xpos();
                        a.iter()
                            .flat_map(|&g| b.iter().map(move |&h| crate::math::dist(x[g], x[h])))
                            .fold(f64::INFINITY, f64::min)
                    }
                    // The deepest penetration of the touching pairs, and a millimetre.
                    (false, true) => {
                        let pair = |g1: usize, g2: usize| {
                            (a.contains(&g1) && b.contains(&g2))
                                || (a.contains(&g2) && b.contains(&g1))
                        };
                        let deepest = d
                            .contact()
                            .iter()
                            .filter(|c| pair(c.geom[0] as usize, c.geom[1] as usize))
                            .map(|c| -c.dist)
                            .fold(0.0, f64::max);
                        1e-3 + deepest
                    }
                }
            }
            Pred::InBox {
                point,
                origin,
                frame,
                min,
                max,
                ..
            } => {
                let l = box_local(d, point, origin, *frame);
                let inside = in_box(&l, min, max);
                match (want, inside) {
                    (true, true) | (false, false) => 0.0,
                    // The distance to the box.
                    (true, false) => (0..3)
                        .map(|k| (min[k] - l[k]).max(l[k] - max[k]).max(0.0).powi(2))
                        .sum::<f64>()
                        .sqrt(),
                    // The distance to its nearest bounded side (none: no way out).
                    (false, true) => {
                        let side = (0..3)
                            .flat_map(|k| [l[k] - min[k], max[k] - l[k]])
                            .fold(f64::INFINITY, f64::min);
                        if side.is_finite() { side } else { 0.0 }
                    }
                }
            }
            Pred::Markers {
                point,
                sites,
                within,
                guard,
                count,
                mem: at,
            } => {
                let flags = &mem[*at..*at + sites.len()];
                let visited = flags.iter().filter(|v| **v > 0.0).count();
                if !want || visited >= *count {
                    return 0.0;
                }
                // The way to the nearest marker not passed yet, and to the guard's holding.
                let p = point.pos(d);
                let next = sites
                    .iter()
                    .zip(flags)
                    .filter(|(_, f)| **f <= 0.0)
                    .map(|(&s, _)| crate::math::dist(p, d.site_xpos()[s]))
                    .fold(f64::INFINITY, f64::min);
                beyond(next, *within) + guard.as_ref().map_or(0.0, |g| g.miss(true, d, mem, done))
            }
            Pred::Held { of, .. } => of.miss(want, d, mem, done),
            Pred::Once { of, mem: at } => {
                if mem[*at] > 0.0 {
                    0.0
                } else {
                    of.miss(want, d, mem, done)
                }
            }
            Pred::All(ps) | Pred::Any(ps) => {
                let misses = ps.iter().map(|p| p.miss(want, d, mem, done));
                // All holding and any failing need every member; the others need one.
                if matches!(self, Pred::All(_)) == want {
                    misses.sum()
                } else {
                    misses.fold(f64::INFINITY, f64::min)
                }
            }
            Pred::Not(p) => p.miss(!want, d, mem, done),
            Pred::Ref(i) => done[*i][usize::from(!want)],
        }
    }

    /// Every point the predicate measures, for finding the objects it is about.
    pub fn points<'a>(&'a self, out: &mut Vec<&'a Point>) {
        match self {
            Pred::Distance { a, b, .. } => out.extend([a, b]),
            Pred::InBox { point, origin, .. } => out.extend([point, origin]),
            Pred::Markers { point, guard, .. } => {
                out.push(point);
                if let Some(g) = guard {
                    g.points(out);
                }
            }
            Pred::Held { of, .. } | Pred::Once { of, .. } | Pred::Not(of) => of.points(out),
            Pred::All(ps) | Pred::Any(ps) => ps.iter().for_each(|p| p.points(out)),
            _ => {}
        }
    }

    /// Every point the predicate measures a hand site against, with its threshold: the
    /// reachability check's targets.
    pub fn distances<'a>(&'a self, out: &mut Vec<(&'a Point, &'a Point, f64)>) {
        match self {
            Pred::Distance { a, b, below, .. } => out.push((a, b, *below)),
            Pred::Markers { guard: Some(g), .. } => g.distances(out),
            Pred::Held { of, .. } | Pred::Once { of, .. } | Pred::Not(of) => of.distances(out),
            Pred::All(ps) | Pred::Any(ps) => ps.iter().for_each(|p| p.distances(out)),
            _ => {}
        }
    }
}

/// Resolves names in one compiled model, with errors pointing into the file.
pub(crate) struct Resolver<'a> {
    pub src: &'a Source,
    pub model: &'a MjModel,
    /// `[[point]]`s resolved so far.
    pub points: Vec<(String, Point)>,
    /// Top-level conditions defined so far.
    pub conditions: Vec<String>,
    /// Memory slots handed out so far.
    pub mem: usize,
}

/// The word for one element of a kind, and for several.
fn kind_words(ty: MjtObjBase) -> (&'static str, &'static str) {
    match ty {
        MjtObjBase::mjOBJ_SITE => ("site", "sites"),
        MjtObjBase::mjOBJ_BODY => ("body", "bodies"),
        MjtObjBase::mjOBJ_GEOM => ("geom", "geoms"),
        MjtObjBase::mjOBJ_JOINT => ("joint", "joints"),
        _ => ("element", "elements"),
    }
}

impl Resolver<'_> {
    /// Every name of a kind in the model.
    pub fn names(&self, ty: MjtObjBase) -> Vec<String> {
        let m = self.model.ffi();
        let n = match ty {
            MjtObjBase::mjOBJ_SITE => m.nsite,
            MjtObjBase::mjOBJ_BODY => m.nbody,
            MjtObjBase::mjOBJ_GEOM => m.ngeom,
            _ => m.njnt,
        };
        (0..n as usize)
            .filter_map(|i| self.model.id_to_name(ty, i).map(str::to_string))
            .filter(|s| !s.is_empty())
            .collect()
    }

    /// The id of a named element, or an error listing the known names.
    pub fn id(
        &self,
        ty: MjtObjBase,
        name: &Spanned<String>,
        key: &str,
    ) -> Result<usize, TaskFileError> {
        self.model.name_to_id(ty, name.get_ref()).ok_or_else(|| {
            let (one, several) = kind_words(ty);
            let known = self.names(ty);
            let shown: Vec<&str> = known.iter().take(60).map(String::as_str).collect();
            let more = if known.len() > 60 { ", ..." } else { "" };
            self.src.err(
                name.span(),
                key,
                format!(
                    "the scene has no {one} '{}'; its {several}: {}{more}",
                    name.get_ref(),
                    shown.join(", ")
                ),
            )
        })
    }

    /// A point: a `[[point]]` name, `body:NAME`, `geom:NAME` or a site name.
    pub fn point(&self, name: &Spanned<String>, key: &str) -> Result<Point, TaskFileError> {
        let s = name.get_ref();
        if let Some((_, p)) = self.points.iter().find(|(n, _)| n == s) {
            return Ok(p.clone());
        }
        let sub = |rest: &str| Spanned::new(name.span(), rest.to_string());
        if let Some(rest) = s.strip_prefix("body:") {
            return Ok(Point::Body(self.id(
                MjtObjBase::mjOBJ_BODY,
                &sub(rest),
                key,
            )?));
        }
        if let Some(rest) = s.strip_prefix("geom:") {
            return Ok(Point::Geom(self.id(
                MjtObjBase::mjOBJ_GEOM,
                &sub(rest),
                key,
            )?));
        }
        Ok(Point::Site(self.id(MjtObjBase::mjOBJ_SITE, name, key)?))
    }

    /// A group of geoms: geom names, or `body:NAME` for every geom of a body.
    fn geoms(
        &self,
        names: &Spanned<super::format::Names>,
        key: &str,
    ) -> Result<Vec<usize>, TaskFileError> {
        let mut out = Vec::new();
        for n in &names.get_ref().0 {
            let s = Spanned::new(names.span(), n.clone());
            if let Some(rest) = n.strip_prefix("body:") {
                let b = self.id(
                    MjtObjBase::mjOBJ_BODY,
                    &Spanned::new(names.span(), rest.into()),
                    key,
                )?;
                let bodies = self.model.geom_bodyid();
                out.extend((0..bodies.len()).filter(|&g| bodies[g] as usize == b));
            } else {
                out.push(self.id(MjtObjBase::mjOBJ_GEOM, &s, key)?);
            }
        }
        if out.is_empty() {
            return Err(self.src.err(names.span(), key, "names no geom"));
        }
        Ok(out)
    }

    fn mem(&mut self, n: usize) -> usize {
        self.mem += n;
        self.mem - n
    }

    /// Resolves a predicate; `key` names it in errors (`condition 'x'`).
    pub fn pred(
        &mut self,
        d: &PredicateDef,
        span: std::ops::Range<usize>,
        key: &str,
        top: bool,
    ) -> Result<Pred, TaskFileError> {
        let given = [
            d.distance.is_some(),
            d.contact.is_some(),
            d.in_box.is_some(),
            d.above.is_some(),
            d.orientation.is_some(),
            d.markers.is_some(),
            d.held.is_some(),
            d.once.is_some(),
            d.all.is_some(),
            d.any.is_some(),
            d.not.is_some(),
            d.condition.is_some(),
        ];
        if !exactly_one(&given) {
            return Err(self.src.err(
                span.clone(),
                key,
                "needs exactly one predicate: distance, contact, in_box, above, orientation, markers, held, once, all, any, not or condition",
            ));
        }
        if let (false, Some(n)) = (top, &d.name) {
            return Err(self.src.err(
                n.span(),
                format!("{key}: name"),
                "only a top-level [[condition]] has a name",
            ));
        }
        let src = self.src;
        if let Some(x) = &d.distance {
            let k = format!("{key}: distance");
            let x_ = x.get_ref();
            let axes = match &x_.axes {
                None => vec![0, 1, 2],
                Some(a) => {
                    let s = a.get_ref();
                    let ax: Vec<usize> = s.chars().filter_map(|c| "xyz".find(c)).collect();
                    let ok =
                        !ax.is_empty() && ax.len() == s.len() && ax.windows(2).all(|w| w[0] < w[1]);
                    if !ok {
                        return Err(src.err(
                            a.span(),
                            format!("{k}.axes"),
                            format!(
                                "'{s}' is not a set of axes in order (x, y, z, xy, xz, yz, xyz)"
                            ),
                        ));
                    }
                    ax
                }
            };
            return Ok(Pred::Distance {
                a: self.point(&x_.a, &format!("{k}.a"))?,
                b: self.point(&x_.b, &format!("{k}.b"))?,
                axes,
                below: non_negative(src, &x_.below, &format!("{k}.below"))?,
            });
        }
        if let Some(x) = &d.contact {
            let k = format!("{key}: contact");
            return Ok(Pred::Contact {
                a: self.geoms(&x.get_ref().a, &format!("{k}.a"))?,
                b: self.geoms(&x.get_ref().b, &format!("{k}.b"))?,
            });
        }
        if let Some(x) = &d.in_box {
            let k = format!("{key}: in_box");
            let b = x.get_ref();
            let (origin, frame) = match (&b.origin, &b.frame) {
                (Some(o), None) => (self.point(o, &format!("{k}.origin"))?, None),
                (None, Some(f)) => {
                    let s = self.id(MjtObjBase::mjOBJ_SITE, f, &format!("{k}.frame"))?;
                    (Point::Site(s), Some(s))
                }
                _ => {
                    return Err(src.err(
                        x.span(),
                        k,
                        "needs exactly one of origin = POINT (world axes) or frame = SITE",
                    ));
                }
            };
            let (min, max) = (*b.min.get_ref(), *b.max.get_ref());
            if (0..3).any(|i| min[i].is_nan() || max[i].is_nan() || min[i] > max[i]) {
                return Err(src.err(
                    b.max.span(),
                    format!("{k}.max"),
                    format!("the box {min:?} .. {max:?} has a negative size"),
                ));
            }
            let value = match b.value.as_ref().map(|v| (v.get_ref().as_str(), v.span())) {
                None => (2, 1.0),
                Some((v, span)) => {
                    let (sign, axis) = match v.strip_prefix('-') {
                        Some(a) => (-1.0, a),
                        None => (1.0, v),
                    };
                    match axis {
                        "x" => (0, sign),
                        "y" => (1, sign),
                        "z" => (2, sign),
                        _ => {
                            return Err(src.err(
                                span,
                                format!("{k}.value"),
                                format!("'{v}' is not one of x, y, z, -x, -y, -z"),
                            ));
                        }
                    }
                }
            };
            return Ok(Pred::InBox {
                point: self.point(&b.point, &format!("{k}.point"))?,
                origin,
                frame,
                min,
                max,
                value,
            });
        }
        if let Some(x) = &d.above {
            let k = format!("{key}: above");
            let a = x.get_ref();
            let max = a.max.unwrap_or(f64::INFINITY);
            if a.min.is_nan() || max.is_nan() || a.min > max {
                return Err(src.err(x.span(), k, format!("min {} is above max {max}", a.min)));
            }
            return Ok(Pred::InBox {
                point: self.point(&a.point, &format!("{k}.point"))?,
                origin: self.point(&a.over, &format!("{k}.over"))?,
                frame: None,
                min: [f64::NEG_INFINITY, f64::NEG_INFINITY, a.min],
                max: [f64::INFINITY, f64::INFINITY, max],
                value: (2, 1.0),
            });
        }
        if let Some(x) = &d.orientation {
            let k = format!("{key}: orientation");
            let o = x.get_ref();
            let n = |v: [f64; 3]| Vec3::from(v).norm();
            if !(n(o.axis) > 0.0 && n(o.target) > 0.0) {
                return Err(src.err(x.span(), k, "axis and target must be non-zero directions"));
            }
            return Ok(Pred::Orientation {
                body: self.id(MjtObjBase::mjOBJ_BODY, &o.body, &format!("{k}.body"))?,
                axis: o.axis,
                target: o.target,
                within: non_negative(src, &o.within_deg, &format!("{k}.within_deg"))?,
            });
        }
        if let Some(x) = &d.markers {
            let k = format!("{key}: markers");
            let m = x.get_ref();
            let sites = m
                .sites
                .iter()
                .map(|s| self.id(MjtObjBase::mjOBJ_SITE, s, &format!("{k}.sites")))
                .collect::<Result<Vec<_>, _>>()?;
            let need = *m.count.get_ref();
            if need < 1 || need as usize > sites.len() {
                return Err(src.err(
                    m.count.span(),
                    format!("{k}.count"),
                    format!(
                        "must be between 1 and the {} sites, got {need}",
                        sites.len()
                    ),
                ));
            }
            let guard = match &m.while_ {
                Some(g) => Some(Box::new(self.pred(
                    g.get_ref(),
                    g.span(),
                    &format!("{k}.while"),
                    false,
                )?)),
                None => None,
            };
            return Ok(Pred::Markers {
                point: self.point(&m.point, &format!("{k}.point"))?,
                within: non_negative(src, &m.within, &format!("{k}.within"))?,
                guard,
                count: need as usize,
                mem: self.mem(sites.len()),
                sites,
            });
        }
        if let Some(x) = &d.held {
            let k = format!("{key}: held");
            let h = x.get_ref();
            let steps = *h.steps.get_ref();
            if steps < 1 {
                return Err(src.err(
                    h.steps.span(),
                    format!("{k}.steps"),
                    format!("must be at least 1, got {steps}"),
                ));
            }
            let of = Box::new(self.pred(h.of.get_ref(), h.of.span(), &format!("{k}.of"), false)?);
            return Ok(Pred::Held {
                of,
                steps: steps as usize,
                mem: self.mem(1),
            });
        }
        if let Some(x) = &d.once {
            let of = Box::new(self.pred(x.get_ref(), x.span(), &format!("{key}: once"), false)?);
            return Ok(Pred::Once {
                of,
                mem: self.mem(1),
            });
        }
        if let Some(list) = d.all.as_ref().or(d.any.as_ref()) {
            let word = if d.all.is_some() { "all" } else { "any" };
            if list.is_empty() {
                return Err(src.err(span.clone(), format!("{key}: {word}"), "lists no predicate"));
            }
            let ps = list
                .iter()
                .enumerate()
                .map(|(i, q)| {
                    self.pred(q.get_ref(), q.span(), &format!("{key}: {word}[{i}]"), false)
                })
                .collect::<Result<Vec<_>, _>>()?;
            return Ok(if d.all.is_some() {
                Pred::All(ps)
            } else {
                Pred::Any(ps)
            });
        }
        if let Some(x) = &d.not {
            return Ok(Pred::Not(Box::new(self.pred(
                x.get_ref(),
                x.span(),
                &format!("{key}: not"),
                false,
            )?)));
        }
        let c = d.condition.as_ref().expect("one predicate is given");
        match self.conditions.iter().position(|n| n == c.get_ref()) {
            Some(i) => Ok(Pred::Ref(i)),
            None => Err(src.err(
                c.span(),
                format!("{key}: condition"),
                format!(
                    "no condition '{}' is defined before this one; defined so far: {}",
                    c.get_ref(),
                    if self.conditions.is_empty() {
                        "none".to_string()
                    } else {
                        self.conditions.join(", ")
                    }
                ),
            )),
        }
    }
}

/// Whether box coordinates `local` lie in `[min, max]` on every axis, edges included: the one
/// test that `eval` and `miss` both take, so success and the cost agree on the box.
fn in_box(local: &[f64; 3], min: &[f64; 3], max: &[f64; 3]) -> bool {
    (0..3).all(|k| min[k] <= local[k] && local[k] <= max[k])
}

/// `point` in the box's frame: relative to the site `frame` and along its axes, or to `origin`
/// along the world's axes.
fn box_local(d: &Data, point: &Point, origin: &Point, frame: Option<usize>) -> [f64; 3] {
    let p = point.pos(d);
    let c = match frame {
        Some(s) => d.site_xpos()[s],
        None => origin.pos(d),
    };
    let v = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
    match frame {
        // Row-major: the columns are the site's axes in the world.
        Some(s) => {
            let r = d.site_xmat()[s];
            std::array::from_fn(|k| r[k] * v[0] + r[3 + k] * v[1] + r[6 + k] * v[2])
        }
        None => v,
    }
}
