//! Typed builders for the elements a task author writes. Each builder owns an [`Element`];
//! its methods exist only where MJCF has the attribute, take values of the right shape,
//! and accept as children only the kinds MJCF allows there.
//!
//! ```
//! use dexforge_mjcf::{Mjcf, Body, Geom, GeomType, Joint, Site, Actuator};
//! let mut m = Mjcf::new("slider");
//! m.worldbody().add(
//!     Body::new("cart")
//!         .add(Joint::slide("x").axis([1.0, 0.0, 0.0]).range([-1.0, 1.0]))
//!         .add(Geom::new(GeomType::Box).size(&[0.1, 0.1, 0.1]).mass(2.0))
//!         .add(Site::new("tip").pos([0.1, 0.0, 0.0])),
//! );
//! m.actuator().add(Actuator::position("drive", "x", 10.0).ctrlrange([-1.0, 1.0]));
//! assert_eq!(m.compile().unwrap().ffi().nu, 1);
//! ```

use crate::element::{Element, Orientation};
use crate::error::Result;
use crate::schema::Kind;
use crate::value::Value;

macro_rules! element_type {
    ($(#[$doc:meta])* $T:ident) => {
        $(#[$doc])*
        #[derive(Clone, Debug)]
        pub struct $T(Element);

        impl From<$T> for Element {
            fn from(x: $T) -> Element {
                x.0
            }
        }

        impl $T {
            /// The element built so far.
            pub fn element(&self) -> &Element {
                &self.0
            }

            /// Sets any attribute by name, checked against the schema (for attributes this
            /// builder has no method for).
            pub fn attr(mut self, name: &str, value: impl Into<Value>) -> Result<Self> {
                self.0.set(name, value)?;
                Ok(self)
            }

            /// The default class to take attribute defaults from.
            pub fn class(mut self, class: &str) -> Self {
                self.0.put("class", Value::from(class));
                self
            }

            fn of(kind: Kind) -> Self {
                $T(Element::new(kind))
            }

            fn with(mut self, attr: &str, value: impl Into<Value>) -> Self {
                self.0.put(attr, value.into());
                self
            }
        }
    };
}

macro_rules! setters {
    ($T:ident { $($(#[$doc:meta])* $method:ident($ty:ty) => $attr:literal;)* }) => {
        impl $T {
            $(
                $(#[$doc])*
                pub fn $method(self, v: $ty) -> Self {
                    self.with($attr, v)
                }
            )*
        }
    };
}

macro_rules! pose {
    ($T:ident) => {
        impl $T {
            /// Position in the parent frame.
            pub fn pos(self, p: [f64; 3]) -> Self {
                self.with("pos", p)
            }
            /// Orientation in any MJCF form; replaces a previous one.
            pub fn orientation(mut self, o: Orientation) -> Self {
                self.0.set_orientation(o);
                self
            }
            /// Orientation as a unit quaternion (w, x, y, z).
            pub fn quat(self, q: [f64; 4]) -> Self {
                self.orientation(Orientation::Quat(q))
            }
            /// Orientation as Euler angles (compiler `eulerseq`, radians in dexforge models).
            pub fn euler(self, e: [f64; 3]) -> Self {
                self.orientation(Orientation::Euler(e))
            }
            /// Orientation as axis and angle.
            pub fn axisangle(self, a: [f64; 4]) -> Self {
                self.orientation(Orientation::AxisAngle(a))
            }
            /// Orientation from the frame's x and y axes.
            pub fn xyaxes(self, a: [f64; 6]) -> Self {
                self.orientation(Orientation::XyAxes(a))
            }
            /// Orientation from the frame's z axis.
            pub fn zaxis(self, z: [f64; 3]) -> Self {
                self.orientation(Orientation::ZAxis(z))
            }
        }
    };
}

macro_rules! children {
    ($T:ident : $Trait:ident) => {
        impl $T {
            /// Adds a child element.
            pub fn add(mut self, child: impl $Trait) -> Self {
                self.0.push_checked(child.into());
                self
            }
        }
    };
}

macro_rules! allowed_in {
    ($Trait:ident : $($T:ident),*) => {
        $(impl $Trait for $T {})*
    };
}

/// Elements allowed inside a `<body>`.
pub trait BodyChild: Into<Element> {}
/// Elements allowed inside `<worldbody>` and `<frame>`.
pub trait WorldChild: Into<Element> {}
/// Elements allowed inside `<asset>`.
pub trait AssetChild: Into<Element> {}
/// Elements allowed inside `<actuator>`.
pub trait ActuatorChild: Into<Element> {}
/// Elements allowed inside `<sensor>`.
pub trait SensorChild: Into<Element> {}
/// Elements allowed inside `<contact>`.
pub trait ContactChild: Into<Element> {}
/// Elements allowed inside `<equality>`.
pub trait EqualityChild: Into<Element> {}
/// Elements allowed inside `<tendon>`.
pub trait TendonChild: Into<Element> {}
/// Elements allowed inside `<default>`.
pub trait DefaultChild: Into<Element> {}
/// Elements allowed inside `<keyframe>`.
pub trait KeyframeChild: Into<Element> {}

/// Geom shapes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GeomType {
    /// Infinite plane (size: half x, half y, grid spacing).
    Plane,
    /// Sphere (size: radius).
    Sphere,
    /// Capsule (size: radius, half length).
    Capsule,
    /// Ellipsoid (size: three radii).
    Ellipsoid,
    /// Cylinder (size: radius, half length).
    Cylinder,
    /// Box (size: three half sizes).
    Box,
    /// Mesh (given by the `mesh` attribute).
    Mesh,
    /// Height field.
    Hfield,
}

impl GeomType {
    /// The MJCF keyword.
    pub fn as_str(self) -> &'static str {
        match self {
            GeomType::Plane => "plane",
            GeomType::Sphere => "sphere",
            GeomType::Capsule => "capsule",
            GeomType::Ellipsoid => "ellipsoid",
            GeomType::Cylinder => "cylinder",
            GeomType::Box => "box",
            GeomType::Mesh => "mesh",
            GeomType::Hfield => "hfield",
        }
    }
}

element_type!(
    /// `<body>`: a rigid body and the elements attached to it.
    Body
);
pose!(Body);
children!(Body: BodyChild);
setters!(Body {
    /// Default class for the elements inside this body.
    childclass(&str) => "childclass";
    /// Moves by mocap instead of physics.
    mocap(bool) => "mocap";
    /// Gravity compensation factor.
    gravcomp(f64) => "gravcomp";
});
impl Body {
    /// A body named `name`.
    pub fn new(name: &str) -> Self {
        Self::of(Kind::Body).with("name", name)
    }
}

element_type!(
    /// `<frame>`: a coordinate frame grouping elements without a body of its own.
    Frame
);
pose!(Frame);
children!(Frame: WorldChild);
setters!(Frame {
    /// Name of the frame.
    name(&str) => "name";
    /// Default class for the elements inside.
    childclass(&str) => "childclass";
});
impl Frame {
    /// An unnamed frame.
    pub fn new() -> Self {
        Self::of(Kind::Frame)
    }
}
impl Default for Frame {
    fn default() -> Self {
        Frame::new()
    }
}

element_type!(
    /// `<inertial>`: explicit mass properties of a body.
    Inertial
);
pose!(Inertial);
setters!(Inertial {
    /// Principal moments of inertia.
    diaginertia([f64; 3]) => "diaginertia";
    /// Full inertia (ixx, iyy, izz, ixy, ixz, iyz).
    fullinertia([f64; 6]) => "fullinertia";
});
impl Inertial {
    /// Mass `mass` at `pos`.
    pub fn new(pos: [f64; 3], mass: f64) -> Self {
        Self::of(Kind::Inertial).with("pos", pos).with("mass", mass)
    }
}

element_type!(
    /// `<joint>`: a degree of freedom between a body and its parent.
    Joint
);
setters!(Joint {
    /// Position in the body frame.
    pos([f64; 3]) => "pos";
    /// Axis of rotation or translation.
    axis([f64; 3]) => "axis";
    /// Lower and upper limit.
    range([f64; 2]) => "range";
    /// Viscous damping.
    damping(f64) => "damping";
    /// Spring stiffness.
    stiffness(f64) => "stiffness";
    /// Rotor inertia added to the joint.
    armature(f64) => "armature";
    /// Dry friction.
    frictionloss(f64) => "frictionloss";
    /// Contact margin of the joint limit.
    margin(f64) => "margin";
    /// Spring reference position.
    springref(f64) => "springref";
    /// Visualisation group.
    group(i64) => "group";
});
impl Joint {
    fn typed(name: &str, ty: &str) -> Self {
        Self::of(Kind::Joint).with("name", name).with("type", ty)
    }
    /// A hinge (revolute) joint.
    pub fn hinge(name: &str) -> Self {
        Self::typed(name, "hinge")
    }
    /// A slide (prismatic) joint.
    pub fn slide(name: &str) -> Self {
        Self::typed(name, "slide")
    }
    /// A ball joint.
    pub fn ball(name: &str) -> Self {
        Self::typed(name, "ball")
    }
    /// Whether the range is enforced (`true`, `false`).
    pub fn limited(self, on: bool) -> Self {
        self.with("limited", if on { "true" } else { "false" })
    }
}

element_type!(
    /// `<freejoint>`: six free degrees of freedom.
    Freejoint
);
impl Freejoint {
    /// A free joint named `name`.
    pub fn new(name: &str) -> Self {
        Self::of(Kind::Freejoint).with("name", name)
    }
}

element_type!(
    /// `<geom>`: a shape for collision, mass and rendering.
    Geom
);
pose!(Geom);
setters!(Geom {
    /// Name.
    name(&str) => "name";
    /// Shape parameters (meaning depends on the type).
    size(&[f64]) => "size";
    /// Colour.
    rgba([f64; 4]) => "rgba";
    /// Material name.
    material(&str) => "material";
    /// Mesh name (type mesh).
    mesh_name(&str) => "mesh";
    /// Contact type bits.
    contype(i64) => "contype";
    /// Contact affinity bits.
    conaffinity(i64) => "conaffinity";
    /// Contact dimensionality (1, 3, 4, 6).
    condim(i64) => "condim";
    /// Visualisation group.
    group(i64) => "group";
    /// Contact priority.
    priority(i64) => "priority";
    /// Sliding, torsional and rolling friction.
    friction(&[f64]) => "friction";
    /// Mass (overrides density).
    mass(f64) => "mass";
    /// Density for mass from volume.
    density(f64) => "density";
    /// Contact margin.
    margin(f64) => "margin";
    /// Contact gap.
    gap(f64) => "gap";
    /// Contact solver reference.
    solref([f64; 2]) => "solref";
    /// Contact solver impedance.
    solimp(&[f64]) => "solimp";
    /// Capsule, cylinder or box between two points.
    fromto([f64; 6]) => "fromto";
});
impl Geom {
    /// A geom of type `ty`.
    pub fn new(ty: GeomType) -> Self {
        Self::of(Kind::Geom).with("type", ty.as_str())
    }
    /// A sphere of radius `r`.
    pub fn sphere(r: f64) -> Self {
        Self::new(GeomType::Sphere).size(&[r])
    }
    /// A capsule of radius `r` and half length `half`.
    pub fn capsule(r: f64, half: f64) -> Self {
        Self::new(GeomType::Capsule).size(&[r, half])
    }
    /// A cylinder of radius `r` and half height `half`.
    pub fn cylinder(r: f64, half: f64) -> Self {
        Self::new(GeomType::Cylinder).size(&[r, half])
    }
    /// A box with half sizes `half`.
    pub fn cuboid(half: [f64; 3]) -> Self {
        Self::new(GeomType::Box).size(&half)
    }
    /// A geom showing mesh asset `mesh`.
    pub fn mesh(mesh: &str) -> Self {
        Self::new(GeomType::Mesh).mesh_name(mesh)
    }
    /// A plane with half sizes and grid spacing.
    pub fn plane(size: [f64; 3]) -> Self {
        Self::new(GeomType::Plane).size(&size)
    }
}

/// Site shapes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SiteType {
    /// Sphere (size: radius).
    Sphere,
    /// Capsule.
    Capsule,
    /// Ellipsoid.
    Ellipsoid,
    /// Cylinder.
    Cylinder,
    /// Box (size: half sizes).
    Box,
}

element_type!(
    /// `<site>`: a named frame on a body, for sensors, success rules and retargeting.
    Site
);
pose!(Site);
setters!(Site {
    /// Size of the shape drawn.
    size(&[f64]) => "size";
    /// Colour.
    rgba([f64; 4]) => "rgba";
    /// Visualisation group.
    group(i64) => "group";
});
impl Site {
    /// A site named `name`.
    pub fn new(name: &str) -> Self {
        Self::of(Kind::Site).with("name", name)
    }
    /// The shape drawn for the site.
    pub fn shape(self, ty: SiteType) -> Self {
        let s = match ty {
            SiteType::Sphere => "sphere",
            SiteType::Capsule => "capsule",
            SiteType::Ellipsoid => "ellipsoid",
            SiteType::Cylinder => "cylinder",
            SiteType::Box => "box",
        };
        self.with("type", s)
    }
}

element_type!(
    /// `<camera>`.
    Camera
);
pose!(Camera);
setters!(Camera {
    /// Vertical field of view, degrees.
    fovy(f64) => "fovy";
    /// Body to look at (mode targetbody).
    target(&str) => "target";
});
impl Camera {
    /// A fixed camera named `name`.
    pub fn new(name: &str) -> Self {
        Self::of(Kind::Camera).with("name", name)
    }
    /// Tracking mode: fixed, track, trackcom, targetbody, targetbodycom.
    pub fn mode(self, mode: &str) -> Result<Self> {
        self.attr("mode", mode)
    }
}

element_type!(
    /// `<light>`.
    Light
);
setters!(Light {
    /// Name.
    name(&str) => "name";
    /// Position.
    pos([f64; 3]) => "pos";
    /// Direction.
    dir([f64; 3]) => "dir";
    /// Directional (true) or spot (false).
    directional(bool) => "directional";
    /// Diffuse colour.
    diffuse([f64; 3]) => "diffuse";
    /// Specular colour.
    specular([f64; 3]) => "specular";
    /// Ambient colour.
    ambient([f64; 3]) => "ambient";
    /// Whether it casts shadows.
    castshadow(bool) => "castshadow";
});
impl Light {
    /// A light at `pos` shining along `dir`.
    pub fn new(pos: [f64; 3], dir: [f64; 3]) -> Self {
        Self::of(Kind::Light).with("pos", pos).with("dir", dir)
    }
}

element_type!(
    /// `<mesh>` asset.
    Mesh
);
setters!(Mesh {
    /// Scale applied to the vertices.
    scale([f64; 3]) => "scale";
    /// Inertia computation (convex, exact, legacy, shell).
    inertia_mode(&str) => "inertia";
});
impl Mesh {
    /// Mesh `name` loaded from `file` (a path, or the name of a file held in memory by
    /// [`crate::Mjcf::add_file`]).
    pub fn file(name: &str, file: &str) -> Self {
        Self::of(Kind::Mesh).with("name", name).with("file", file)
    }
    /// Mesh `name` from vertices (x, y, z per vertex) and triangles.
    pub fn vertices(name: &str, vertex: &[f64], face: &[i64]) -> Self {
        Self::of(Kind::Mesh)
            .with("name", name)
            .with("vertex", vertex)
            .with("face", Value::Ints(face.to_vec()))
    }
}

element_type!(
    /// `<texture>` asset.
    Texture
);
setters!(Texture {
    /// Width in pixels of a builtin texture.
    width(i64) => "width";
    /// Height in pixels of a builtin texture.
    height(i64) => "height";
    /// First colour of a builtin texture.
    rgb1([f64; 3]) => "rgb1";
    /// Second colour of a builtin texture.
    rgb2([f64; 3]) => "rgb2";
    /// Colour of marks.
    markrgb([f64; 3]) => "markrgb";
});
impl Texture {
    /// A texture of `ty` (2d, cube, skybox) loaded from `file`.
    pub fn file(name: &str, ty: &str, file: &str) -> Result<Self> {
        Self::of(Kind::Texture)
            .with("name", name)
            .attr("type", ty)
            .map(|t| t.with("file", file))
    }
    /// A builtin texture of `ty` (2d, cube, skybox) with pattern `builtin` (gradient, checker, flat).
    pub fn builtin(name: &str, ty: &str, builtin: &str) -> Result<Self> {
        Self::of(Kind::Texture)
            .with("name", name)
            .attr("type", ty)?
            .attr("builtin", builtin)
    }
    /// Marks drawn on a builtin texture (none, edge, cross, random).
    pub fn mark(self, mark: &str) -> Result<Self> {
        self.attr("mark", mark)
    }
}

element_type!(
    /// `<material>` asset.
    Material
);
setters!(Material {
    /// Texture name.
    texture(&str) => "texture";
    /// Colour.
    rgba([f64; 4]) => "rgba";
    /// Specular intensity.
    specular(f64) => "specular";
    /// Shininess.
    shininess(f64) => "shininess";
    /// Reflectance.
    reflectance(f64) => "reflectance";
    /// Emission.
    emission(f64) => "emission";
    /// Texture repetitions.
    texrepeat([f64; 2]) => "texrepeat";
});
impl Material {
    /// A material named `name`.
    pub fn new(name: &str) -> Self {
        Self::of(Kind::Material).with("name", name)
    }
}

element_type!(
    /// An actuator: `<general>`, `<motor>`, `<position>` or `<velocity>`.
    Actuator
);
setters!(Actuator {
    /// Control range.
    ctrlrange([f64; 2]) => "ctrlrange";
    /// Force range.
    forcerange([f64; 2]) => "forcerange";
    /// Transmission gear.
    gear(&[f64]) => "gear";
    /// Gain parameters (general).
    gainprm(&[f64]) => "gainprm";
    /// Bias parameters (general).
    biasprm(&[f64]) => "biasprm";
    /// Dynamics parameters (general).
    dynprm(&[f64]) => "dynprm";
});
impl Actuator {
    fn on_joint(kind: Kind, name: &str, joint: &str) -> Self {
        Self::of(kind).with("name", name).with("joint", joint)
    }
    /// A `<general>` actuator on `joint` (set gains and biases with the other methods).
    pub fn general(name: &str, joint: &str) -> Self {
        Self::on_joint(Kind::General, name, joint)
    }
    /// A `<motor>` on `joint`.
    pub fn motor(name: &str, joint: &str) -> Self {
        Self::on_joint(Kind::Motor, name, joint)
    }
    /// A `<position>` servo on `joint` with gain `kp`.
    pub fn position(name: &str, joint: &str, kp: f64) -> Self {
        Self::on_joint(Kind::Position, name, joint).with("kp", kp)
    }
    /// A `<velocity>` servo on `joint` with gain `kv`.
    pub fn velocity(name: &str, joint: &str, kv: f64) -> Self {
        Self::on_joint(Kind::Velocity, name, joint).with("kv", kv)
    }
    /// Gain type (fixed, affine, muscle, user).
    pub fn gaintype(self, t: &str) -> Result<Self> {
        self.attr("gaintype", t)
    }
    /// Bias type (none, affine, muscle, user).
    pub fn biastype(self, t: &str) -> Result<Self> {
        self.attr("biastype", t)
    }
    /// Whether the control range is enforced.
    pub fn ctrllimited(self, on: bool) -> Self {
        self.with("ctrllimited", if on { "true" } else { "false" })
    }
}

element_type!(
    /// A sensor (`<touch>`, `<framepos>`, `<jointpos>`, ...).
    Sensor
);
setters!(Sensor {
    /// Noise standard deviation (not applied by MuJoCo; metadata).
    noise(f64) => "noise";
    /// Cut-off for the sensor output.
    cutoff(f64) => "cutoff";
});
impl Sensor {
    fn on(kind: Kind, name: &str, attr: &str, target: &str) -> Self {
        Self::of(kind).with("name", name).with(attr, target)
    }
    /// Touch sensor over the volume of `site`.
    pub fn touch(name: &str, site: &str) -> Self {
        Self::on(Kind::Touch, name, "site", site)
    }
    /// Force sensor at `site`.
    pub fn force(name: &str, site: &str) -> Self {
        Self::on(Kind::Force, name, "site", site)
    }
    /// Torque sensor at `site`.
    pub fn torque(name: &str, site: &str) -> Self {
        Self::on(Kind::Torque, name, "site", site)
    }
    /// Joint position.
    pub fn jointpos(name: &str, joint: &str) -> Self {
        Self::on(Kind::JointPos, name, "joint", joint)
    }
    /// Joint velocity.
    pub fn jointvel(name: &str, joint: &str) -> Self {
        Self::on(Kind::JointVel, name, "joint", joint)
    }
    /// Actuator force.
    pub fn actuatorfrc(name: &str, actuator: &str) -> Self {
        Self::on(Kind::ActuatorFrc, name, "actuator", actuator)
    }
    /// Position of an object (`objtype`: body, xbody, geom, site, camera).
    pub fn framepos(name: &str, objtype: &str, objname: &str) -> Self {
        Self::of(Kind::FramePos)
            .with("name", name)
            .with("objtype", objtype)
            .with("objname", objname)
    }
    /// Orientation of an object as a quaternion.
    pub fn framequat(name: &str, objtype: &str, objname: &str) -> Self {
        Self::of(Kind::FrameQuat)
            .with("name", name)
            .with("objtype", objtype)
            .with("objname", objname)
    }
}

element_type!(
    /// `<pair>`: an explicit contact pair.
    Pair
);
setters!(Pair {
    /// Contact dimensionality.
    condim(i64) => "condim";
    /// Friction (up to 5 values).
    friction(&[f64]) => "friction";
});
impl Pair {
    /// A contact pair between two geoms.
    pub fn new(geom1: &str, geom2: &str) -> Self {
        Self::of(Kind::Pair)
            .with("geom1", geom1)
            .with("geom2", geom2)
    }
}

element_type!(
    /// `<exclude>`: no contacts between two bodies.
    Exclude
);
impl Exclude {
    /// Excludes contacts between `body1` and `body2`.
    pub fn new(body1: &str, body2: &str) -> Self {
        Self::of(Kind::Exclude)
            .with("body1", body1)
            .with("body2", body2)
    }
}

element_type!(
    /// An equality constraint: `<connect>`, `<weld>` or `<joint>`.
    Equality
);
setters!(Equality {
    /// Name.
    name(&str) => "name";
    /// Whether active at start.
    active(bool) => "active";
    /// Solver reference.
    solref([f64; 2]) => "solref";
    /// Solver impedance.
    solimp(&[f64]) => "solimp";
    /// Relative pose of a weld (pos + quat).
    relpose([f64; 7]) => "relpose";
    /// Polynomial coupling of a joint equality.
    polycoef([f64; 5]) => "polycoef";
});
impl Equality {
    /// Welds `body1` to `body2`.
    pub fn weld(body1: &str, body2: &str) -> Self {
        Self::of(Kind::Weld)
            .with("body1", body1)
            .with("body2", body2)
    }
    /// Connects `body1` and `body2` at `anchor` (in body1's frame).
    pub fn connect(body1: &str, body2: &str, anchor: [f64; 3]) -> Self {
        Self::of(Kind::Connect)
            .with("body1", body1)
            .with("body2", body2)
            .with("anchor", anchor)
    }
    /// Couples `joint1` to `joint2`.
    pub fn joint(joint1: &str, joint2: &str) -> Self {
        Self::of(Kind::EqJoint)
            .with("joint1", joint1)
            .with("joint2", joint2)
    }
}

element_type!(
    /// A `<fixed>` tendon: a linear combination of joints.
    Tendon
);
setters!(Tendon {
    /// Length range.
    range([f64; 2]) => "range";
    /// Stiffness.
    stiffness(f64) => "stiffness";
    /// Damping.
    damping(f64) => "damping";
});
impl Tendon {
    /// A fixed tendon named `name`.
    pub fn fixed(name: &str) -> Self {
        Self::of(Kind::Fixed).with("name", name)
    }
    /// Adds `coef * joint` to the tendon length.
    pub fn joint(mut self, joint: &str, coef: f64) -> Self {
        let mut j = Element::new(Kind::TendonJoint);
        j.put("joint", Value::from(joint));
        j.put("coef", Value::from(coef));
        self.0.push_checked(j);
        self
    }
    /// Whether the range is enforced.
    pub fn limited(self, on: bool) -> Self {
        self.with("limited", if on { "true" } else { "false" })
    }
}

element_type!(
    /// A `<default>` class: attribute defaults for the elements that select it.
    DefaultClass
);
children!(DefaultClass: DefaultChild);
impl DefaultClass {
    /// A default class named `class`.
    pub fn new(class: &str) -> Self {
        Self::of(Kind::Default).with("class", class)
    }
}

element_type!(
    /// A `<key>`: a named state.
    Key
);
setters!(Key {
    /// Time.
    time(f64) => "time";
    /// Joint positions.
    qpos(&[f64]) => "qpos";
    /// Joint velocities.
    qvel(&[f64]) => "qvel";
    /// Controls.
    ctrl(&[f64]) => "ctrl";
});
impl Key {
    /// A keyframe named `name`.
    pub fn new(name: &str) -> Self {
        Self::of(Kind::Key).with("name", name)
    }
}

element_type!(
    /// `<include>`: splices another MJCF file in place.
    Include
);
impl Include {
    /// Includes `file` (relative to the model's directory).
    pub fn file(file: &str) -> Self {
        Self::of(Kind::Include).with("file", file)
    }
}

allowed_in!(BodyChild: Body, Frame, Inertial, Joint, Freejoint, Geom, Site, Camera, Light, Include);
allowed_in!(WorldChild: Body, Frame, Geom, Site, Camera, Light, Include);
allowed_in!(AssetChild: Mesh, Texture, Material, Include);
allowed_in!(ActuatorChild: Actuator, Include);
allowed_in!(SensorChild: Sensor, Include);
allowed_in!(ContactChild: Pair, Exclude, Include);
allowed_in!(EqualityChild: Equality, Include);
allowed_in!(TendonChild: Tendon, Include);
allowed_in!(DefaultChild: DefaultClass, Mesh, Material, Joint, Geom, Site, Camera, Light, Pair, Actuator);
allowed_in!(KeyframeChild: Key);

macro_rules! section {
    ($(#[$doc:meta])* $S:ident : $Trait:ident) => {
        $(#[$doc])*
        pub struct $S<'a>(&'a mut Element);

        impl<'a> $S<'a> {
            pub(crate) fn new(el: &'a mut Element) -> Self {
                $S(el)
            }
            /// Adds a child; returns it for further editing.
            pub fn add(&mut self, child: impl $Trait) -> &mut Element {
                self.0.push_checked(child.into())
            }
            /// The section element itself.
            pub fn element(&mut self) -> &mut Element {
                self.0
            }
        }
    };
}

section!(
    /// `<worldbody>` being edited.
    WorldbodyMut: WorldChild
);
section!(
    /// `<asset>` being edited.
    AssetMut: AssetChild
);
section!(
    /// `<actuator>` being edited.
    ActuatorMut: ActuatorChild
);
section!(
    /// `<sensor>` being edited.
    SensorMut: SensorChild
);
section!(
    /// `<contact>` being edited.
    ContactMut: ContactChild
);
section!(
    /// `<equality>` being edited.
    EqualityMut: EqualityChild
);
section!(
    /// `<tendon>` being edited.
    TendonMut: TendonChild
);
section!(
    /// The top-level `<default>` being edited.
    DefaultMut: DefaultChild
);
section!(
    /// `<keyframe>` being edited.
    KeyframeMut: KeyframeChild
);
