//! The task-file format as it is read from TOML: plain records, every key spelt out
//! (`deny_unknown_fields`), the values that later checks can refuse carrying their place in
//! the file (`Spanned`). See `docs/task-files.md` for the reference of every key.

use serde::Deserialize;
use toml::Spanned;

/// A whole task file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskFile {
    /// `[task]`: name and episode numbers.
    pub task: TaskSection,
    /// `[robot]`: which hand on which base.
    #[serde(default)]
    pub robot: RobotSection,
    /// `[[camera]]`: named cameras, in order.
    #[serde(default)]
    pub camera: Vec<CameraDef>,
    /// `[[object]]`: the assets on the table, in order.
    #[serde(default)]
    pub object: Vec<ObjectDef>,
    /// `[[site]]`: extra named points.
    #[serde(default)]
    pub site: Vec<SiteDef>,
    /// `[[point]]`: derived points (the nearest of several sites).
    #[serde(default)]
    pub point: Vec<PointDef>,
    /// `[observation]`: the observation vector.
    pub observation: ObservationDef,
    /// `[reward]`: the dense reward (sparse when absent).
    pub reward: Option<RewardDef>,
    /// `[[condition]]`: the per-step goal's named sub-conditions (all must hold).
    pub condition: Vec<PredicateDef>,
    /// `[success]`: how goal steps become episode success.
    pub success: Spanned<SuccessDef>,
    /// `[check]`: what `dexforge task check` sets up to prove the rule can hold.
    pub check: Option<CheckDef>,
    /// `[cost]`: what a sampling planner (`dexforge demos --planner mpc`) minimises.
    pub cost: Option<CostDef>,
}

/// `[task]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSection {
    /// Registry name (letters, digits, `-`, `_`).
    pub name: Spanned<String>,
    /// One line on what the task is.
    #[serde(default)]
    pub summary: String,
    /// Episode length in control steps.
    pub horizon: Spanned<i64>,
    /// Physics steps per control step (2 ms each).
    pub frame_skip: Option<Spanned<i64>>,
    /// Default Gaussian action noise (normalised units).
    pub action_noise: Option<Spanned<f64>>,
    /// Proprioception length (default: the robot's joint positions).
    pub proprio_dim: Option<Spanned<i64>>,
}

/// `[robot]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// `adroit` (the only hand so far).
    pub hand: Option<Spanned<String>>,
    /// `free` (the 6-DoF servo base of the tool tasks, 30 actuators) or `fixed` (the forearm
    /// bolted in place, 24 actuators).
    pub base: Option<Spanned<String>>,
}

/// `[[camera]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraDef {
    /// Camera name.
    pub name: Spanned<String>,
    /// Position (m).
    pub pos: [f64; 3],
    /// The point it looks at.
    pub look_at: [f64; 3],
}

/// `[[object]]`: a built-in procedural asset or a user mesh.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectDef {
    /// Body name (default: the asset's name).
    pub name: Option<Spanned<String>>,
    /// A built-in asset (`dexforge asset --list`).
    pub asset: Option<Spanned<String>>,
    /// Parameters of the built-in asset.
    pub params: Option<Spanned<toml::Table>>,
    /// A user mesh (STL, binary or ASCII, or OBJ), relative to the task file.
    pub mesh: Option<Spanned<String>>,
    /// Scale of the mesh (its units to metres).
    pub scale: Option<Spanned<f64>>,
    /// Density of the mesh object (kg/m^3).
    pub density: Option<Spanned<f64>>,
    /// Convex decomposition of the mesh: `"auto"` (default), `"vhacd"`, `"coacd"`, `false`
    /// or a number of hulls.
    pub decompose: Option<Spanned<Decompose>>,
    /// Where the object's origin goes (m): a built-in asset's base centre, a mesh's own
    /// origin (the point (0, 0, 0) of its file).
    #[serde(default)]
    pub pos: [f64; 3],
    /// Turn about the vertical (rad).
    pub yaw: Option<f64>,
    /// Turn about the vertical (degrees).
    pub yaw_deg: Option<f64>,
    /// A fixture (true) or a free object (false); default: the asset's own.
    pub fixed: Option<bool>,
    /// Uniform randomisation at reset.
    pub randomise: Option<Spanned<RandomiseDef>>,
    /// Rest leaning in this cup object (a brush in its jar), wherever the cup is.
    pub rest_in: Option<Spanned<String>>,
}

/// Half ranges of the uniform randomisation of an object's pose.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomiseDef {
    /// Half range of the x and y offsets (m).
    pub xy: Option<Spanned<f64>>,
    /// Half range of the yaw offset (degrees).
    pub yaw_deg: Option<Spanned<f64>>,
}

/// `[[site]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SiteDef {
    /// Site name.
    pub name: Spanned<String>,
    /// Position in its body's frame (m).
    pub pos: [f64; 3],
    /// The body it is fixed to (default: the world).
    pub body: Option<Spanned<String>>,
    /// Its shape: `sphere` (default), `capsule`, `ellipsoid`, `cylinder` or `box`.
    #[serde(rename = "type")]
    pub shape: Option<Spanned<String>>,
    /// Its size (m), as MuJoCo gives it for the shape: a sphere's radius; a capsule's or
    /// cylinder's radius and half length; an ellipsoid's radii or a box's half sizes (one
    /// number: the same on every axis).
    pub size: Option<Spanned<Sizes>>,
    /// Colour of its marker.
    pub rgba: Option<[f64; 4]>,
}

/// `[[point]]`: the nearest of several sites to a point.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointDef {
    /// Name by which observations and conditions refer to it.
    pub name: Spanned<String>,
    /// The point it is nearest to.
    pub nearest_to: Spanned<String>,
    /// The candidate sites.
    pub of: Vec<Spanned<String>>,
}

/// `[observation]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObservationDef {
    /// The observation's parts, concatenated in order.
    pub terms: Vec<Spanned<ObsTermDef>>,
}

/// One part of the observation: exactly one key.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObsTermDef {
    /// Joint positions `[from, to)`.
    pub qpos: Option<[i64; 2]>,
    /// Joint velocities `[from, to)`.
    pub qvel: Option<[i64; 2]>,
    /// A point's world position.
    pub point: Option<Spanned<String>>,
    /// A body's world orientation (quaternion).
    pub quat: Option<Spanned<String>>,
    /// The difference of two points, first minus second.
    pub minus: Option<[Spanned<String>; 2]>,
}

/// `[reward]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardDef {
    /// Terms added in order.
    pub terms: Vec<Spanned<RewardTermDef>>,
}

/// One reward term: exactly one key.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardTermDef {
    /// Minus the distance between two points.
    pub minus_distance: Option<[Spanned<String>; 2]>,
    /// This much when the per-step goal holds.
    pub goal_bonus: Option<f64>,
    /// The measured value of a named condition.
    pub condition_value: Option<Spanned<String>>,
}

/// `[cost]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostDef {
    /// Terms added in order, instead of the ones derived from the conditions.
    pub terms: Option<Vec<Spanned<CostTermDef>>>,
    /// Weight of the action's mean square (normalised units).
    pub effort: Option<Spanned<f64>>,
    /// Weight of the mean square of the action's change from the step before.
    pub change: Option<Spanned<f64>>,
}

/// One cost term: exactly one of `condition` and `distance`, and its weight.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CostTermDef {
    /// How far a named condition is from holding (m; radians for an orientation).
    pub condition: Option<Spanned<String>>,
    /// The distance between two points.
    pub distance: Option<[Spanned<String>; 2]>,
    /// Its weight (default 1).
    pub weight: Option<Spanned<f64>>,
}

/// A predicate: exactly one of its keys (a top-level `[[condition]]` also has a `name`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PredicateDef {
    /// The sub-condition's name in the step info (top level only).
    pub name: Option<Spanned<String>>,
    /// Distance between two points below a threshold.
    pub distance: Option<Spanned<DistanceDef>>,
    /// A contact between two geoms or groups of geoms.
    pub contact: Option<Spanned<ContactDef>>,
    /// A point inside a box (in the world's or a site's axes).
    pub in_box: Option<Spanned<InBoxDef>>,
    /// A point above another by a height range.
    pub above: Option<Spanned<AboveDef>>,
    /// A body's axis within an angle of a direction.
    pub orientation: Option<Spanned<OrientationDef>>,
    /// Distinct markers passed by a point while another predicate holds.
    pub markers: Option<Spanned<MarkersDef>>,
    /// A predicate that held on the last N consecutive steps.
    pub held: Option<Spanned<HeldDef>>,
    /// A predicate that held on some step of the episode.
    pub once: Option<Box<Spanned<PredicateDef>>>,
    /// Every predicate of the list holds.
    pub all: Option<Vec<Spanned<PredicateDef>>>,
    /// Some predicate of the list holds.
    pub any: Option<Vec<Spanned<PredicateDef>>>,
    /// The predicate does not hold.
    pub not: Option<Box<Spanned<PredicateDef>>>,
    /// An earlier top-level condition, by name.
    pub condition: Option<Spanned<String>>,
}

/// `distance = { a, b, below, axes }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistanceDef {
    /// First point.
    pub a: Spanned<String>,
    /// Second point.
    pub b: Spanned<String>,
    /// Threshold (m).
    pub below: Spanned<f64>,
    /// Axes measured (`xyz` by default, `xy` for the horizontal distance).
    pub axes: Option<Spanned<String>>,
}

/// `contact = { a, b }`: geom names, lists of them, or `body:NAME` for every geom of a body.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactDef {
    /// First group.
    pub a: Spanned<Names>,
    /// Second group.
    pub b: Spanned<Names>,
}

/// `in_box = { point, origin | frame, min, max, value }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InBoxDef {
    /// The point tested.
    pub point: Spanned<String>,
    /// The box's origin, world axes.
    pub origin: Option<Spanned<String>>,
    /// A site whose position and axes are the box's frame.
    pub frame: Option<Spanned<String>>,
    /// Lower corner (m; `-inf` for unbounded).
    pub min: Spanned<[f64; 3]>,
    /// Upper corner (m; `inf` for unbounded).
    pub max: Spanned<[f64; 3]>,
    /// The coordinate reported as the condition's value: `x`, `y`, `z`, `-x`, `-y`, `-z`
    /// (default `z`).
    pub value: Option<Spanned<String>>,
}

/// `above = { point, over, min, max }`: the height of a point over another.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AboveDef {
    /// The point tested.
    pub point: Spanned<String>,
    /// The reference point.
    pub over: Spanned<String>,
    /// Least height (m; default 0).
    #[serde(default)]
    pub min: f64,
    /// Greatest height (m; default unbounded).
    pub max: Option<f64>,
}

/// `orientation = { body, axis, target, within_deg }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrientationDef {
    /// The body.
    pub body: Spanned<String>,
    /// An axis in the body's frame.
    pub axis: [f64; 3],
    /// The world direction it should point along.
    pub target: [f64; 3],
    /// Largest angle (degrees).
    pub within_deg: Spanned<f64>,
}

/// `markers = { point, sites, within, while, count }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkersDef {
    /// The point that passes over the markers.
    pub point: Spanned<String>,
    /// The marker sites.
    pub sites: Vec<Spanned<String>>,
    /// Distance (m) that counts as passing a marker.
    pub within: Spanned<f64>,
    /// Markers count only while this predicate holds.
    #[serde(rename = "while")]
    pub while_: Option<Box<Spanned<PredicateDef>>>,
    /// Distinct markers needed.
    pub count: Spanned<i64>,
}

/// `held = { steps, of }`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HeldDef {
    /// Consecutive steps.
    pub steps: Spanned<i64>,
    /// The predicate.
    pub of: Box<Spanned<PredicateDef>>,
}

/// `[success]`: exactly one key.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SuccessDef {
    /// The goal held on at least this many steps.
    pub at_least: Option<i64>,
    /// The goal held on more than this many steps.
    pub more_than: Option<i64>,
    /// The goal held on some step.
    pub once: Option<bool>,
}

/// `[check]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckDef {
    /// Seeds 0..seeds checked (default 3).
    pub seeds: Option<Spanned<i64>>,
    /// The configurations, evaluated in order, after which every condition holds.
    #[serde(default)]
    pub goal: Vec<Spanned<GoalDef>>,
    /// Configurations in which conditions are false (for those true at every reset).
    #[serde(default)]
    pub miss: Vec<Spanned<GoalDef>>,
}

/// One goal (or miss) configuration.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GoalDef {
    /// Free objects put in place.
    #[serde(default)]
    pub place: Vec<Spanned<PlaceDef>>,
    /// Hand sites moved (kinematically) to points.
    #[serde(default)]
    pub reach: Vec<Spanned<ReachDef>>,
    /// Times the conditions are evaluated in this configuration (for `held`).
    pub repeat: Option<i64>,
    /// Whether the configuration must also hold at rest, simulated with the hand holding its
    /// joints (default true); false where only a grasp keeps it (a tool pressed to a board).
    pub rest: Option<bool>,
}

/// Puts a free object so that one of its sites (or its origin) is at a point plus an offset.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlaceDef {
    /// The object.
    pub object: Spanned<String>,
    /// The object's site brought to the point (default: its origin).
    pub site: Option<Spanned<String>>,
    /// The point.
    pub at: Spanned<String>,
    /// Offset added to the point (m).
    #[serde(default)]
    pub offset: [f64; 3],
    /// The object's yaw (degrees).
    #[serde(default)]
    pub yaw_deg: f64,
    /// The object's axis-angle orientation (x, y, z, degrees), instead of a yaw.
    pub axis_angle_deg: Option<[f64; 4]>,
}

/// Moves a hand site to a point plus an offset.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachDef {
    /// The hand's site (`S_grasp`: the palm, `S_fftip`: the index fingertip, ...).
    pub site: Spanned<String>,
    /// The point.
    pub to: Spanned<String>,
    /// Offset added to the point (m).
    #[serde(default)]
    pub offset: [f64; 3],
}

/// How a user mesh becomes convex collision parts: `decompose = "auto" | "vhacd" | "coacd" |
/// false | N`.
#[derive(Clone, Debug, PartialEq)]
pub enum Decompose {
    /// `"auto"` (a convex mesh kept whole, another split by V-HACD), or `N`: the same with at
    /// most N hulls (`None`: V-HACD's own bound).
    Auto(Option<i64>),
    /// `"vhacd"`: V-HACD even on a convex mesh.
    Vhacd,
    /// `"coacd"`: CoACD.
    Coacd,
    /// `false`: the mesh as one part, as it is.
    Whole,
    /// A method name dexforge does not know, or `true` (refused with the known ones).
    Unknown(String),
}

impl<'de> Deserialize<'de> for Decompose {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Decompose;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("\"auto\", \"vhacd\", \"coacd\", false or a number of hulls")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<Decompose, E> {
                Ok(match s {
                    "auto" => Decompose::Auto(None),
                    "vhacd" => Decompose::Vhacd,
                    "coacd" => Decompose::Coacd,
                    other => Decompose::Unknown(other.to_string()),
                })
            }
            fn visit_bool<E: serde::de::Error>(self, b: bool) -> Result<Decompose, E> {
                Ok(if b {
                    Decompose::Unknown("true".into())
                } else {
                    Decompose::Whole
                })
            }
            fn visit_i64<E: serde::de::Error>(self, n: i64) -> Result<Decompose, E> {
                Ok(Decompose::Auto(Some(n)))
            }
        }
        d.deserialize_any(V)
    }
}

/// One number or a list of numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct Sizes(pub Vec<f64>);

impl<'de> Deserialize<'de> for Sizes {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum OneOrMany {
            One(f64),
            Many(Vec<f64>),
        }
        Ok(match OneOrMany::deserialize(d)? {
            OneOrMany::One(x) => Sizes(vec![x]),
            OneOrMany::Many(v) => Sizes(v),
        })
    }
}

/// One name or a list of names.
#[derive(Debug)]
pub struct Names(pub Vec<String>);

impl<'de> Deserialize<'de> for Names {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Names;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a name or a list of names")
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<Names, E> {
                Ok(Names(vec![s.to_string()]))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Names, A::Error> {
                let mut v = Vec::new();
                while let Some(s) = a.next_element::<String>()? {
                    v.push(s);
                }
                Ok(Names(v))
            }
        }
        d.deserialize_any(V)
    }
}
