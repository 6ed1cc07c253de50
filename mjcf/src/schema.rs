//! The part of MuJoCo's MJCF schema that dexforge knows: element kinds, where each may appear,
//! and the type of each attribute. Attributes not listed here are still accepted and written
//! back verbatim; elements not listed here are rejected (MuJoCo would reject them too, or they
//! belong to features dexforge does not model yet).

macro_rules! namespaces {
    ($($variant:ident => $word:literal,)*) => {
        /// A namespace of MJCF names: names must be unique within one namespace, and a
        /// reference attribute (an actuator's `joint`) points into one.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum Namespace {
            $(#[doc = concat!("The names of ", $word, " elements.")] $variant,)*
        }

        impl Namespace {
            /// The lower-case word used in messages.
            pub fn as_str(self) -> &'static str {
                match self { $(Namespace::$variant => $word,)* }
            }
        }
    };
}

namespaces! {
    Mesh => "mesh",
    Texture => "texture",
    Material => "material",
    Hfield => "hfield",
    Body => "body",
    Joint => "joint",
    Geom => "geom",
    Site => "site",
    Camera => "camera",
    Light => "light",
    Frame => "frame",
    Tendon => "tendon",
    Actuator => "actuator",
    Sensor => "sensor",
    Class => "default class",
    Key => "keyframe",
    Equality => "equality",
    Pair => "contact pair",
    Exclude => "contact exclude",
    Numeric => "numeric",
    Text => "text",
}

/// The type of an attribute value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AttrType {
    /// Free text.
    Str,
    /// A file path, resolved against the model's asset directories.
    File,
    /// The element's own name in a namespace.
    Name(Namespace),
    /// A reference to a named element of a namespace.
    Ref(Namespace),
    /// One real number.
    Real,
    /// Between `min` and `max` real numbers.
    Reals(usize, usize),
    /// Any number of real numbers (including none).
    RealList,
    /// One integer.
    Int,
    /// Exactly this many integers.
    Ints(usize),
    /// Any number of integers.
    IntList,
    /// `true` or `false`.
    Bool,
    /// One of a fixed set of keywords.
    Keyword(&'static [&'static str]),
}

use AttrType::*;
use Namespace as N;

const LIMITED: AttrType = Keyword(&["false", "true", "auto"]);
const ENABLE: AttrType = Keyword(&["enable", "disable"]);

/// Position and the five orientation forms shared by every spatial element.
const POSE: &[(&str, AttrType)] = &[
    ("pos", Reals(3, 3)),
    ("quat", Reals(4, 4)),
    ("axisangle", Reals(4, 4)),
    ("euler", Reals(3, 3)),
    ("xyaxes", Reals(6, 6)),
    ("zaxis", Reals(3, 3)),
];

/// The orientation attributes: setting one removes the others.
pub const ORIENTATION_ATTRS: &[&str] = &["quat", "axisangle", "euler", "xyaxes", "zaxis"];

/// Attributes whose value is a file to be loaded by MuJoCo.
pub const FILE_ATTRS: &[&str] = &[
    "file",
    "fileright",
    "fileleft",
    "fileup",
    "filedown",
    "filefront",
    "fileback",
];

macro_rules! kinds {
    ($($variant:ident => $tag:literal,)*) => {
        /// An MJCF element kind. Tags that mean different things in different places
        /// (`joint` in a body, in a fixed tendon, in `<equality>`) are distinct kinds.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub enum Kind { $(#[doc = concat!("`<", $tag, ">`")] $variant,)* }

        impl Kind {
            /// The XML tag of this kind.
            pub fn tag(self) -> &'static str {
                match self { $(Kind::$variant => $tag,)* }
            }
        }
    };
}

kinds! {
    Mujoco => "mujoco",
    Compiler => "compiler",
    Option => "option",
    Flag => "flag",
    Size => "size",
    Visual => "visual",
    VisGlobal => "global",
    VisQuality => "quality",
    VisHeadlight => "headlight",
    VisMap => "map",
    VisScale => "scale",
    VisRgba => "rgba",
    Statistic => "statistic",
    Default => "default",
    DefaultEquality => "equality",
    DefaultTendon => "tendon",
    Custom => "custom",
    Numeric => "numeric",
    Text => "text",
    Asset => "asset",
    Mesh => "mesh",
    Texture => "texture",
    Material => "material",
    Hfield => "hfield",
    Worldbody => "worldbody",
    Body => "body",
    Inertial => "inertial",
    Joint => "joint",
    Freejoint => "freejoint",
    Geom => "geom",
    Site => "site",
    Camera => "camera",
    Light => "light",
    Frame => "frame",
    Contact => "contact",
    Pair => "pair",
    Exclude => "exclude",
    Equality => "equality",
    Connect => "connect",
    Weld => "weld",
    EqJoint => "joint",
    EqTendon => "tendon",
    Tendon => "tendon",
    Fixed => "fixed",
    Spatial => "spatial",
    TendonJoint => "joint",
    TendonSite => "site",
    TendonGeom => "geom",
    Pulley => "pulley",
    Actuator => "actuator",
    General => "general",
    Motor => "motor",
    Position => "position",
    Velocity => "velocity",
    IntVelocity => "intvelocity",
    Damper => "damper",
    Cylinder => "cylinder",
    Muscle => "muscle",
    Adhesion => "adhesion",
    Sensor => "sensor",
    Touch => "touch",
    Accelerometer => "accelerometer",
    Velocimeter => "velocimeter",
    Gyro => "gyro",
    Force => "force",
    Torque => "torque",
    Magnetometer => "magnetometer",
    Rangefinder => "rangefinder",
    JointPos => "jointpos",
    JointVel => "jointvel",
    TendonPos => "tendonpos",
    TendonVel => "tendonvel",
    ActuatorPos => "actuatorpos",
    ActuatorVel => "actuatorvel",
    ActuatorFrc => "actuatorfrc",
    JointActuatorFrc => "jointactuatorfrc",
    TendonActuatorFrc => "tendonactuatorfrc",
    BallQuat => "ballquat",
    BallAngVel => "ballangvel",
    JointLimitPos => "jointlimitpos",
    JointLimitVel => "jointlimitvel",
    JointLimitFrc => "jointlimitfrc",
    TendonLimitPos => "tendonlimitpos",
    TendonLimitVel => "tendonlimitvel",
    TendonLimitFrc => "tendonlimitfrc",
    FramePos => "framepos",
    FrameQuat => "framequat",
    FrameXAxis => "framexaxis",
    FrameYAxis => "frameyaxis",
    FrameZAxis => "framezaxis",
    FrameLinVel => "framelinvel",
    FrameAngVel => "frameangvel",
    FrameLinAcc => "framelinacc",
    FrameAngAcc => "frameangacc",
    SubtreeCom => "subtreecom",
    SubtreeLinVel => "subtreelinvel",
    SubtreeAngMom => "subtreeangmom",
    GeomDist => "distance",
    GeomNormal => "normal",
    GeomFromTo => "fromto",
    Clock => "clock",
    UserSensor => "user",
    Keyframe => "keyframe",
    Key => "key",
    Include => "include",
}

const ACTUATORS: &[Kind] = &[
    Kind::General,
    Kind::Motor,
    Kind::Position,
    Kind::Velocity,
    Kind::IntVelocity,
    Kind::Damper,
    Kind::Cylinder,
    Kind::Muscle,
    Kind::Adhesion,
];

const SENSORS: &[Kind] = &[
    Kind::Touch,
    Kind::Accelerometer,
    Kind::Velocimeter,
    Kind::Gyro,
    Kind::Force,
    Kind::Torque,
    Kind::Magnetometer,
    Kind::Rangefinder,
    Kind::JointPos,
    Kind::JointVel,
    Kind::TendonPos,
    Kind::TendonVel,
    Kind::ActuatorPos,
    Kind::ActuatorVel,
    Kind::ActuatorFrc,
    Kind::JointActuatorFrc,
    Kind::TendonActuatorFrc,
    Kind::BallQuat,
    Kind::BallAngVel,
    Kind::JointLimitPos,
    Kind::JointLimitVel,
    Kind::JointLimitFrc,
    Kind::TendonLimitPos,
    Kind::TendonLimitVel,
    Kind::TendonLimitFrc,
    Kind::FramePos,
    Kind::FrameQuat,
    Kind::FrameXAxis,
    Kind::FrameYAxis,
    Kind::FrameZAxis,
    Kind::FrameLinVel,
    Kind::FrameAngVel,
    Kind::FrameLinAcc,
    Kind::FrameAngAcc,
    Kind::SubtreeCom,
    Kind::SubtreeLinVel,
    Kind::SubtreeAngMom,
    Kind::GeomDist,
    Kind::GeomNormal,
    Kind::GeomFromTo,
    Kind::Clock,
    Kind::UserSensor,
];

impl Kind {
    /// Is this one of the actuator kinds (`general`, `position`, ...)?
    pub fn is_actuator(self) -> bool {
        ACTUATORS.contains(&self)
    }

    /// Is this one of the sensor kinds (`touch`, `framepos`, ...)?
    pub fn is_sensor(self) -> bool {
        SENSORS.contains(&self)
    }

    /// The kind of a child element with tag `tag` inside an element of this kind, if allowed.
    pub fn child(self, tag: &str) -> Option<Kind> {
        use Kind as K;
        if tag == "include" {
            return Some(K::Include);
        }
        let allowed: &[Kind] = match self {
            K::Mujoco => &[
                K::Compiler,
                K::Option,
                K::Size,
                K::Visual,
                K::Statistic,
                K::Default,
                K::Custom,
                K::Asset,
                K::Worldbody,
                K::Contact,
                K::Equality,
                K::Tendon,
                K::Actuator,
                K::Sensor,
                K::Keyframe,
            ],
            K::Option => &[K::Flag],
            K::Visual => &[
                K::VisGlobal,
                K::VisQuality,
                K::VisHeadlight,
                K::VisMap,
                K::VisScale,
                K::VisRgba,
            ],
            K::Default => {
                return match tag {
                    "equality" => Some(K::DefaultEquality),
                    "tendon" => Some(K::DefaultTendon),
                    _ => [
                        K::Default,
                        K::Mesh,
                        K::Material,
                        K::Joint,
                        K::Geom,
                        K::Site,
                        K::Camera,
                        K::Light,
                        K::Pair,
                    ]
                    .into_iter()
                    .chain(ACTUATORS.iter().copied())
                    .find(|k| k.tag() == tag),
                };
            }
            K::Custom => &[K::Numeric, K::Text],
            K::Asset => &[K::Mesh, K::Texture, K::Material, K::Hfield],
            K::Worldbody | K::Frame => &[K::Body, K::Geom, K::Site, K::Camera, K::Light, K::Frame],
            K::Body => &[
                K::Inertial,
                K::Joint,
                K::Freejoint,
                K::Geom,
                K::Site,
                K::Camera,
                K::Light,
                K::Frame,
                K::Body,
            ],
            K::Contact => &[K::Pair, K::Exclude],
            K::Equality => &[K::Connect, K::Weld, K::EqJoint, K::EqTendon],
            K::Tendon => &[K::Fixed, K::Spatial],
            K::Fixed => &[K::TendonJoint],
            K::Spatial => &[K::TendonSite, K::TendonGeom, K::Pulley],
            K::Actuator => ACTUATORS,
            K::Sensor => SENSORS,
            K::Keyframe => &[K::Key],
            _ => &[],
        };
        allowed.iter().copied().find(|k| k.tag() == tag)
    }

    /// Is `child` allowed directly inside an element of this kind?
    pub fn allows(self, child: Kind) -> bool {
        self.child(child.tag()) == Some(child)
    }

    /// The type of attribute `name` on this kind, or `None` when dexforge does not know it
    /// (the attribute is then kept as text).
    pub fn attr_type(self, name: &str) -> Option<AttrType> {
        attrs(self)
            .iter()
            .chain(if self.has_pose() { POSE } else { &[] })
            .find(|(n, _)| *n == name)
            .map(|(_, t)| *t)
    }

    /// Does this kind carry `pos` and an orientation?
    pub fn has_pose(self) -> bool {
        use Kind as K;
        matches!(
            self,
            K::Body | K::Inertial | K::Geom | K::Site | K::Camera | K::Frame
        )
    }

    /// The namespace of this kind's `name` attribute, if it has one.
    pub fn namespace(self) -> Option<Namespace> {
        attrs(self).iter().find_map(|(n, t)| match (n, t) {
            (&"name", Name(ns)) => Some(*ns),
            _ => None,
        })
    }

    /// Does an element of this kind take a `class` attribute (and so default values)?
    pub fn takes_class(self) -> bool {
        attrs(self).iter().any(|(n, _)| *n == "class")
    }
}

const ACTUATOR_ATTRS: &[(&str, AttrType)] = &[
    ("name", Name(N::Actuator)),
    ("class", Ref(N::Class)),
    ("group", Int),
    ("ctrllimited", LIMITED),
    ("forcelimited", LIMITED),
    ("actlimited", LIMITED),
    ("ctrlrange", Reals(2, 2)),
    ("forcerange", Reals(2, 2)),
    ("actrange", Reals(2, 2)),
    ("lengthrange", Reals(2, 2)),
    ("gear", Reals(1, 6)),
    ("cranklength", Real),
    ("joint", Ref(N::Joint)),
    ("jointinparent", Ref(N::Joint)),
    ("tendon", Ref(N::Tendon)),
    ("cranksite", Ref(N::Site)),
    ("slidersite", Ref(N::Site)),
    ("site", Ref(N::Site)),
    ("refsite", Ref(N::Site)),
    ("body", Ref(N::Body)),
    ("user", RealList),
    ("actdim", Int),
    ("actearly", Bool),
    (
        "dyntype",
        Keyword(&[
            "none",
            "integrator",
            "filter",
            "filterexact",
            "muscle",
            "user",
        ]),
    ),
    ("gaintype", Keyword(&["fixed", "affine", "muscle", "user"])),
    ("biastype", Keyword(&["none", "affine", "muscle", "user"])),
    ("dynprm", RealList),
    ("gainprm", RealList),
    ("biasprm", RealList),
    ("kp", Real),
    ("kv", Real),
    ("dampratio", Real),
    ("timeconst", Real),
    ("inheritrange", Real),
];

const SENSOR_ATTRS: &[(&str, AttrType)] = &[
    ("name", Name(N::Sensor)),
    ("noise", Real),
    ("cutoff", Real),
    ("user", RealList),
    ("site", Ref(N::Site)),
    ("joint", Ref(N::Joint)),
    ("actuator", Ref(N::Actuator)),
    ("tendon", Ref(N::Tendon)),
    ("body", Ref(N::Body)),
    ("geom1", Ref(N::Geom)),
    ("geom2", Ref(N::Geom)),
    ("body1", Ref(N::Body)),
    ("body2", Ref(N::Body)),
    ("objtype", Str),
    ("objname", Str),
    ("reftype", Str),
    ("refname", Str),
    ("nsample", Int),
    ("dim", Int),
];

const TENDON_ATTRS: &[(&str, AttrType)] = &[
    ("name", Name(N::Tendon)),
    ("class", Ref(N::Class)),
    ("group", Int),
    ("limited", LIMITED),
    ("actuatorfrclimited", LIMITED),
    ("range", Reals(2, 2)),
    ("actuatorfrcrange", Reals(2, 2)),
    ("solreflimit", Reals(2, 2)),
    ("solimplimit", Reals(3, 5)),
    ("solreffriction", Reals(2, 2)),
    ("solimpfriction", Reals(3, 5)),
    ("frictionloss", Real),
    ("margin", Real),
    ("springlength", Reals(1, 2)),
    ("stiffness", Real),
    ("damping", Real),
    ("armature", Real),
    ("width", Real),
    ("material", Ref(N::Material)),
    ("rgba", Reals(4, 4)),
    ("user", RealList),
];

const EQUALITY_COMMON: &[(&str, AttrType)] = &[
    ("name", Name(N::Equality)),
    ("class", Ref(N::Class)),
    ("active", Bool),
    ("solref", Reals(2, 2)),
    ("solimp", Reals(3, 5)),
];

fn attrs(kind: Kind) -> &'static [(&'static str, AttrType)] {
    use Kind as K;
    match kind {
        K::Mujoco => &[("model", Str)],
        K::Compiler => &[
            ("angle", Keyword(&["radian", "degree"])),
            ("coordinate", Keyword(&["local", "global"])),
            ("meshdir", Str),
            ("texturedir", Str),
            ("assetdir", Str),
            ("autolimits", Bool),
            ("boundmass", Real),
            ("boundinertia", Real),
            ("settotalmass", Real),
            ("balanceinertia", Bool),
            ("strippath", Bool),
            ("fitaabb", Bool),
            ("eulerseq", Str),
            ("discardvisual", Bool),
            ("convexhull", Bool),
            ("usethread", Bool),
            ("fusestatic", Bool),
            ("inertiafromgeom", Keyword(&["false", "true", "auto"])),
            ("inertiagrouprange", Ints(2)),
            ("exactmeshinertia", Bool),
            ("alignfree", Bool),
            ("saveinertial", Bool),
        ],
        K::Option => &[
            ("timestep", Real),
            ("apirate", Real),
            ("impratio", Real),
            ("tolerance", Real),
            ("ls_tolerance", Real),
            ("noslip_tolerance", Real),
            ("ccd_tolerance", Real),
            ("gravity", Reals(3, 3)),
            ("wind", Reals(3, 3)),
            ("magnetic", Reals(3, 3)),
            ("density", Real),
            ("viscosity", Real),
            ("o_margin", Real),
            ("o_solref", Reals(2, 2)),
            ("o_solimp", Reals(3, 5)),
            ("o_friction", Reals(5, 5)),
            (
                "integrator",
                Keyword(&["Euler", "RK4", "implicit", "implicitfast"]),
            ),
            ("cone", Keyword(&["pyramidal", "elliptic"])),
            ("jacobian", Keyword(&["dense", "sparse", "auto"])),
            ("solver", Keyword(&["PGS", "CG", "Newton"])),
            ("iterations", Int),
            ("ls_iterations", Int),
            ("noslip_iterations", Int),
            ("ccd_iterations", Int),
            ("sdf_iterations", Int),
            ("sdf_initpoints", Int),
            ("actuatorgroupdisable", IntList),
        ],
        K::Flag => &[
            ("constraint", ENABLE),
            ("equality", ENABLE),
            ("frictionloss", ENABLE),
            ("limit", ENABLE),
            ("contact", ENABLE),
            ("passive", ENABLE),
            ("gravity", ENABLE),
            ("clampctrl", ENABLE),
            ("warmstart", ENABLE),
            ("filterparent", ENABLE),
            ("actuation", ENABLE),
            ("refsafe", ENABLE),
            ("sensor", ENABLE),
            ("midphase", ENABLE),
            ("eulerdamp", ENABLE),
            ("autoreset", ENABLE),
            ("nativeccd", ENABLE),
            ("override", ENABLE),
            ("energy", ENABLE),
            ("fwdinv", ENABLE),
            ("invdiscrete", ENABLE),
            ("multiccd", ENABLE),
            ("island", ENABLE),
            ("sleep", ENABLE),
        ],
        K::Size => &[
            ("njmax", Int),
            ("nconmax", Int),
            ("nstack", Int),
            ("nuserdata", Int),
            ("nkey", Int),
            ("nuser_body", Int),
            ("nuser_jnt", Int),
            ("nuser_geom", Int),
            ("nuser_site", Int),
            ("nuser_cam", Int),
            ("nuser_tendon", Int),
            ("nuser_actuator", Int),
            ("nuser_sensor", Int),
            ("memory", Str),
        ],
        K::VisGlobal => &[
            ("fovy", Real),
            ("ipd", Real),
            ("azimuth", Real),
            ("elevation", Real),
            ("linewidth", Real),
            ("glow", Real),
            ("offwidth", Int),
            ("offheight", Int),
            ("realtime", Real),
            ("ellipsoidinertia", Bool),
            ("orthographic", Bool),
        ],
        K::VisQuality => &[
            ("shadowsize", Int),
            ("offsamples", Int),
            ("numslices", Int),
            ("numstacks", Int),
            ("numquads", Int),
        ],
        K::VisHeadlight => &[
            ("ambient", Reals(3, 3)),
            ("diffuse", Reals(3, 3)),
            ("specular", Reals(3, 3)),
            ("active", Int),
        ],
        K::VisMap => &[
            ("stiffness", Real),
            ("stiffnessrot", Real),
            ("force", Real),
            ("torque", Real),
            ("alpha", Real),
            ("fogstart", Real),
            ("fogend", Real),
            ("znear", Real),
            ("zfar", Real),
            ("haze", Real),
            ("shadowclip", Real),
            ("shadowscale", Real),
            ("actuatortendon", Real),
        ],
        K::Statistic => &[
            ("meaninertia", Real),
            ("meanmass", Real),
            ("meansize", Real),
            ("extent", Real),
            ("center", Reals(3, 3)),
        ],
        K::Default => &[("class", Name(N::Class))],
        K::DefaultEquality => &EQUALITY_COMMON[1..],
        K::DefaultTendon => &TENDON_ATTRS[1..],
        K::Numeric => &[
            ("name", Name(N::Numeric)),
            ("size", Int),
            ("data", RealList),
        ],
        K::Text => &[("name", Name(N::Text)), ("data", Str)],
        K::Mesh => &[
            ("name", Name(N::Mesh)),
            ("class", Ref(N::Class)),
            ("content_type", Str),
            ("file", File),
            ("vertex", RealList),
            ("normal", RealList),
            ("texcoord", RealList),
            ("face", IntList),
            ("refpos", Reals(3, 3)),
            ("refquat", Reals(4, 4)),
            ("scale", Reals(3, 3)),
            ("smoothnormal", Bool),
            ("maxhullvert", Int),
            ("inertia", Keyword(&["convex", "exact", "legacy", "shell"])),
        ],
        K::Texture => &[
            ("name", Name(N::Texture)),
            ("type", Keyword(&["2d", "cube", "skybox"])),
            ("colorspace", Keyword(&["auto", "linear", "sRGB"])),
            ("content_type", Str),
            ("file", File),
            ("fileright", File),
            ("fileleft", File),
            ("fileup", File),
            ("filedown", File),
            ("filefront", File),
            ("fileback", File),
            ("gridsize", Ints(2)),
            ("gridlayout", Str),
            ("builtin", Keyword(&["none", "gradient", "checker", "flat"])),
            ("rgb1", Reals(3, 3)),
            ("rgb2", Reals(3, 3)),
            ("mark", Keyword(&["none", "edge", "cross", "random"])),
            ("markrgb", Reals(3, 3)),
            ("random", Real),
            ("width", Int),
            ("height", Int),
            ("hflip", Bool),
            ("vflip", Bool),
            ("nchannel", Int),
        ],
        K::Material => &[
            ("name", Name(N::Material)),
            ("class", Ref(N::Class)),
            ("texture", Ref(N::Texture)),
            ("texrepeat", Reals(2, 2)),
            ("texuniform", Bool),
            ("emission", Real),
            ("specular", Real),
            ("shininess", Real),
            ("reflectance", Real),
            ("metallic", Real),
            ("roughness", Real),
            ("rgba", Reals(4, 4)),
        ],
        K::Hfield => &[
            ("name", Name(N::Hfield)),
            ("content_type", Str),
            ("file", File),
            ("nrow", Int),
            ("ncol", Int),
            ("size", Reals(4, 4)),
            ("elevation", RealList),
        ],
        K::Body => &[
            ("name", Name(N::Body)),
            ("childclass", Ref(N::Class)),
            ("mocap", Bool),
            ("gravcomp", Real),
            ("user", RealList),
        ],
        K::Inertial => &[
            ("mass", Real),
            ("diaginertia", Reals(3, 3)),
            ("fullinertia", Reals(6, 6)),
        ],
        K::Joint => &[
            ("name", Name(N::Joint)),
            ("class", Ref(N::Class)),
            ("type", Keyword(&["free", "ball", "slide", "hinge"])),
            ("group", Int),
            ("pos", Reals(3, 3)),
            ("axis", Reals(3, 3)),
            ("springdamper", Reals(2, 2)),
            ("limited", LIMITED),
            ("actuatorfrclimited", LIMITED),
            ("solreflimit", Reals(2, 2)),
            ("solimplimit", Reals(3, 5)),
            ("solreffriction", Reals(2, 2)),
            ("solimpfriction", Reals(3, 5)),
            ("stiffness", Real),
            ("range", Reals(2, 2)),
            ("actuatorfrcrange", Reals(2, 2)),
            ("actuatorgravcomp", Bool),
            ("margin", Real),
            ("ref", Real),
            ("springref", Real),
            ("armature", Real),
            ("damping", Real),
            ("frictionloss", Real),
            ("user", RealList),
        ],
        K::Freejoint => &[
            ("name", Name(N::Joint)),
            ("group", Int),
            ("align", Keyword(&["false", "true", "auto"])),
        ],
        K::Geom => &[
            ("name", Name(N::Geom)),
            ("class", Ref(N::Class)),
            (
                "type",
                Keyword(&[
                    "plane",
                    "hfield",
                    "sphere",
                    "capsule",
                    "ellipsoid",
                    "cylinder",
                    "box",
                    "mesh",
                    "sdf",
                ]),
            ),
            ("contype", Int),
            ("conaffinity", Int),
            ("condim", Int),
            ("group", Int),
            ("priority", Int),
            ("size", Reals(1, 3)),
            ("material", Ref(N::Material)),
            ("rgba", Reals(4, 4)),
            ("friction", Reals(1, 3)),
            ("mass", Real),
            ("density", Real),
            ("shellinertia", Bool),
            ("solmix", Real),
            ("solref", Reals(2, 2)),
            ("solimp", Reals(3, 5)),
            ("margin", Real),
            ("gap", Real),
            ("fromto", Reals(6, 6)),
            ("hfield", Ref(N::Hfield)),
            ("mesh", Ref(N::Mesh)),
            ("fitscale", Real),
            ("fluidshape", Keyword(&["none", "ellipsoid"])),
            ("fluidcoef", Reals(5, 5)),
            ("user", RealList),
        ],
        K::Site => &[
            ("name", Name(N::Site)),
            ("class", Ref(N::Class)),
            (
                "type",
                Keyword(&["sphere", "capsule", "ellipsoid", "cylinder", "box"]),
            ),
            ("group", Int),
            ("material", Ref(N::Material)),
            ("rgba", Reals(4, 4)),
            ("size", Reals(1, 3)),
            ("fromto", Reals(6, 6)),
            ("user", RealList),
        ],
        K::Camera => &[
            ("name", Name(N::Camera)),
            ("class", Ref(N::Class)),
            (
                "mode",
                Keyword(&["fixed", "track", "trackcom", "targetbody", "targetbodycom"]),
            ),
            ("target", Ref(N::Body)),
            ("orthographic", Bool),
            ("fovy", Real),
            ("ipd", Real),
            ("resolution", Ints(2)),
            ("focal", Reals(2, 2)),
            ("focalpixel", Reals(2, 2)),
            ("principal", Reals(2, 2)),
            ("principalpixel", Reals(2, 2)),
            ("sensorsize", Reals(2, 2)),
            ("user", RealList),
        ],
        K::Light => &[
            ("name", Name(N::Light)),
            ("class", Ref(N::Class)),
            (
                "mode",
                Keyword(&["fixed", "track", "trackcom", "targetbody", "targetbodycom"]),
            ),
            ("target", Ref(N::Body)),
            ("pos", Reals(3, 3)),
            ("directional", Bool),
            ("type", Keyword(&["spot", "directional", "point", "image"])),
            ("castshadow", Bool),
            ("active", Bool),
            ("dir", Reals(3, 3)),
            ("attenuation", Reals(3, 3)),
            ("cutoff", Real),
            ("exponent", Real),
            ("ambient", Reals(3, 3)),
            ("diffuse", Reals(3, 3)),
            ("specular", Reals(3, 3)),
            ("bulbradius", Real),
            ("intensity", Real),
            ("range", Real),
        ],
        K::Frame => &[("name", Name(N::Frame)), ("childclass", Ref(N::Class))],
        K::Pair => &[
            ("name", Name(N::Pair)),
            ("class", Ref(N::Class)),
            ("geom1", Ref(N::Geom)),
            ("geom2", Ref(N::Geom)),
            ("condim", Int),
            ("friction", Reals(1, 5)),
            ("solref", Reals(2, 2)),
            ("solreffriction", Reals(2, 2)),
            ("solimp", Reals(3, 5)),
            ("gap", Real),
            ("margin", Real),
        ],
        K::Exclude => &[
            ("name", Name(N::Exclude)),
            ("body1", Ref(N::Body)),
            ("body2", Ref(N::Body)),
        ],
        K::Connect => &[
            ("name", Name(N::Equality)),
            ("class", Ref(N::Class)),
            ("active", Bool),
            ("solref", Reals(2, 2)),
            ("solimp", Reals(3, 5)),
            ("body1", Ref(N::Body)),
            ("body2", Ref(N::Body)),
            ("site1", Ref(N::Site)),
            ("site2", Ref(N::Site)),
            ("anchor", Reals(3, 3)),
        ],
        K::Weld => &[
            ("name", Name(N::Equality)),
            ("class", Ref(N::Class)),
            ("active", Bool),
            ("solref", Reals(2, 2)),
            ("solimp", Reals(3, 5)),
            ("body1", Ref(N::Body)),
            ("body2", Ref(N::Body)),
            ("site1", Ref(N::Site)),
            ("site2", Ref(N::Site)),
            ("relpose", Reals(7, 7)),
            ("anchor", Reals(3, 3)),
            ("torquescale", Real),
        ],
        K::EqJoint => &[
            ("name", Name(N::Equality)),
            ("class", Ref(N::Class)),
            ("active", Bool),
            ("solref", Reals(2, 2)),
            ("solimp", Reals(3, 5)),
            ("joint1", Ref(N::Joint)),
            ("joint2", Ref(N::Joint)),
            ("polycoef", Reals(5, 5)),
        ],
        K::EqTendon => &[
            ("name", Name(N::Equality)),
            ("class", Ref(N::Class)),
            ("active", Bool),
            ("solref", Reals(2, 2)),
            ("solimp", Reals(3, 5)),
            ("tendon1", Ref(N::Tendon)),
            ("tendon2", Ref(N::Tendon)),
            ("polycoef", Reals(5, 5)),
        ],
        K::Fixed | K::Spatial => TENDON_ATTRS,
        K::TendonJoint => &[("joint", Ref(N::Joint)), ("coef", Real)],
        K::TendonSite => &[("site", Ref(N::Site))],
        K::TendonGeom => &[("geom", Ref(N::Geom)), ("sidesite", Ref(N::Site))],
        K::Pulley => &[("divisor", Real)],
        K::Key => &[
            ("name", Name(N::Key)),
            ("time", Real),
            ("qpos", RealList),
            ("qvel", RealList),
            ("act", RealList),
            ("ctrl", RealList),
            ("mpos", RealList),
            ("mquat", RealList),
        ],
        K::Include => &[("file", File)],
        k if k.is_actuator() => ACTUATOR_ATTRS,
        k if k.is_sensor() => SENSOR_ATTRS,
        _ => &[],
    }
}

/// The kind of a document root tag (`mujoco`, or `mujocoinclude` for included fragments).
pub fn root_kind(tag: &str) -> Option<Kind> {
    (tag == "mujoco" || tag == "mujocoinclude").then_some(Kind::Mujoco)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_tag_means_different_kinds_by_place() {
        assert_eq!(Kind::Body.child("joint"), Some(Kind::Joint));
        assert_eq!(Kind::Fixed.child("joint"), Some(Kind::TendonJoint));
        assert_eq!(Kind::Equality.child("joint"), Some(Kind::EqJoint));
        assert_eq!(Kind::Default.child("tendon"), Some(Kind::DefaultTendon));
        assert_eq!(Kind::Actuator.child("geom"), None);
    }

    #[test]
    fn namespaces_and_types() {
        assert_eq!(Kind::Position.namespace(), Some(Namespace::Actuator));
        assert_eq!(Kind::Touch.namespace(), Some(Namespace::Sensor));
        assert_eq!(Kind::Geom.attr_type("size"), Some(AttrType::Reals(1, 3)));
        assert_eq!(Kind::Geom.attr_type("euler"), Some(AttrType::Reals(3, 3)));
        assert_eq!(Kind::Geom.attr_type("nonsense"), None);
        assert!(Kind::Geom.takes_class() && !Kind::Body.takes_class());
    }
}
