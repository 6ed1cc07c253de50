//! Procedural, parametric tools and props for the MAPLE tool tasks, at real-world size.
//!
//! Every asset is a set of convex solid parts (so each part is its own exact, cheap collision
//! geometry), each of a [`Material`] with a density; mass and inertia come from the geometry
//! (parry3d). Assets carry the sites their tasks read. Coordinates: metres, z up, the origin on
//! the surface the asset rests on (its base centre), so an asset placed at z = 0 sits on the table.
//!
//! ```
//! let pan = dexforge_assets::tools::build("pan", &[("radius", 0.12)]).unwrap();
//! assert!(pan.site("pan_handle").is_some());
//! let (mass, _, inertia, _) = pan.mass_properties();
//! assert!(mass > 1.0 && inertia.iter().all(|i| *i > 0.0));
//! ```

use crate::mesh::{Mesh, MeshDefect};
use dexforge_mjcf::math::{Mat3, Vec3, mat_to_quat, rot_y, rot_z};
use dexforge_mjcf::{
    Body, Freejoint, Geom, Inertial, Material as MjMaterial, Mesh as MjMesh, Mjcf, Site,
};
use std::f64::consts::{FRAC_PI_2, TAU};

/// A material: density and colour.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Name (used for the MJCF material).
    pub name: &'static str,
    /// kg/m^3.
    pub density: f64,
    /// Colour.
    pub rgba: [f64; 4],
}

/// Cast iron / steel cookware.
pub const STEEL: Material = Material {
    name: "steel",
    density: 7850.0,
    rgba: [0.25, 0.25, 0.27, 1.0],
};
/// Aluminium (iron soleplates, drill chucks).
pub const ALUMINIUM: Material = Material {
    name: "aluminium",
    density: 2700.0,
    rgba: [0.75, 0.76, 0.78, 1.0],
};
/// Hard plastic (handles, housings).
pub const PLASTIC: Material = Material {
    name: "plastic",
    density: 1100.0,
    rgba: [0.1, 0.1, 0.12, 1.0],
};
/// Coloured plastic for tool housings.
pub const HOUSING: Material = Material {
    name: "housing",
    density: 1100.0,
    rgba: [0.85, 0.35, 0.1, 1.0],
};
/// Wood (brush handles, boards, stands).
pub const WOOD: Material = Material {
    name: "wood",
    density: 700.0,
    rgba: [0.62, 0.45, 0.28, 1.0],
};
/// Canvas on a board's face.
pub const CANVAS: Material = Material {
    name: "canvas",
    density: 600.0,
    rgba: [0.95, 0.94, 0.9, 1.0],
};
/// Paint-brush bristles (a loose bundle, so a low effective density).
pub const BRISTLE: Material = Material {
    name: "bristle",
    density: 500.0,
    rgba: [0.9, 0.82, 0.6, 1.0],
};
/// Glazed ceramic (cups).
pub const CERAMIC: Material = Material {
    name: "ceramic",
    density: 2300.0,
    rgba: [0.8, 0.85, 0.9, 1.0],
};
/// Glass-ceramic cooktop surface.
pub const GLASS: Material = Material {
    name: "glass",
    density: 2500.0,
    rgba: [0.05, 0.05, 0.06, 1.0],
};
/// Denim, lying flat (effective density of a folded garment).
pub const DENIM: Material = Material {
    name: "denim",
    density: 400.0,
    rgba: [0.2, 0.3, 0.55, 1.0],
};

/// How a part reaches MuJoCo: as its own primitive where it is one (cheap, exact collisions),
/// otherwise as a convex mesh.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// The part's mesh (convex).
    Mesh,
    /// A box with these half sizes, at the part's pose.
    Box([f64; 3]),
    /// A cylinder of this radius and half length along the part's z axis, at its pose.
    Cylinder(f64, f64),
    /// A capsule of this radius and cylinder half length along the part's z axis.
    Capsule(f64, f64),
}

/// One convex solid part of an asset.
#[derive(Clone, Debug)]
pub struct Part {
    /// Part name, unique in the asset (geom `<asset>_<part>`).
    pub name: String,
    /// The convex solid, in asset coordinates (used for mass properties, checks and STL).
    pub mesh: Mesh,
    /// Its material.
    pub material: Material,
    /// How the part is handed to MuJoCo.
    pub shape: Shape,
    /// Centre of a primitive shape, in asset coordinates.
    pub pos: [f64; 3],
    /// Orientation of a primitive shape.
    pub rot: Mat3,
}

/// A generated asset.
#[derive(Clone, Debug)]
pub struct Asset {
    /// Asset name.
    pub name: String,
    /// Convex parts.
    pub parts: Vec<Part>,
    /// Named sites (position in asset coordinates).
    pub sites: Vec<(String, [f64; 3])>,
    /// A tool that moves freely (true), or a fixture that stays put (false).
    pub free: bool,
    /// The parameters it was built with.
    pub params: Vec<(String, f64)>,
    /// Contact stiffness (MuJoCo solref: time constant, damping ratio) of its geoms, when
    /// stiffer than MuJoCo's default is needed (thin, light tools gripped by fingers).
    pub solref: Option<[f64; 2]>,
}

/// An asset the library can build, with its parameters and their defaults.
#[derive(Clone, Copy, Debug)]
pub struct AssetKind {
    /// Name.
    pub name: &'static str,
    /// What it is.
    pub summary: &'static str,
    /// Parameters: name, default, meaning.
    pub params: &'static [(&'static str, f64, &'static str)],
    build: fn(&P) -> Asset,
}

/// Parameter lookup with defaults.
struct P<'a> {
    kind: &'a AssetKind,
    values: Vec<(String, f64)>,
}

impl P<'_> {
    fn get(&self, name: &str) -> f64 {
        self.values
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| *v)
            .unwrap_or_else(|| panic!("asset '{}' has no parameter '{name}'", self.kind.name))
    }
}

/// Why an asset could not be built.
#[derive(Debug, thiserror::Error)]
pub enum AssetError {
    /// No such asset.
    #[error("unknown asset '{0}'; known assets: {known}", known = list().iter().map(|k| k.name).collect::<Vec<_>>().join(", "))]
    Unknown(String),
    /// No such parameter.
    #[error("asset '{asset}' has no parameter '{param}'; its parameters: {known}")]
    UnknownParam {
        /// The asset.
        asset: String,
        /// The parameter given.
        param: String,
        /// Its parameters.
        known: String,
    },
    /// A parameter value that is not a positive finite length or mass.
    #[error("asset '{asset}': parameter '{param}' = {value} must be finite and positive")]
    BadValue {
        /// The asset.
        asset: String,
        /// The parameter.
        param: String,
        /// The value given.
        value: f64,
    },
    /// A generated part failed its mesh check.
    #[error("asset '{asset}', part '{part}': {defect}")]
    BadMesh {
        /// The asset.
        asset: String,
        /// The part.
        part: String,
        /// What is wrong.
        defect: MeshDefect,
    },
    /// The MJCF could not be built.
    #[error(transparent)]
    Mjcf(#[from] dexforge_mjcf::Error),
}

/// Every asset the library builds.
pub fn list() -> &'static [AssetKind] {
    &KINDS
}

/// Builds asset `name` with `params` overriding defaults; every part is checked.
pub fn build(name: &str, params: &[(&str, f64)]) -> Result<Asset, AssetError> {
    let kind = KINDS
        .iter()
        .find(|k| k.name == name)
        .ok_or_else(|| AssetError::Unknown(name.into()))?;
    let mut values: Vec<(String, f64)> = kind
        .params
        .iter()
        .map(|(n, d, _)| (n.to_string(), *d))
        .collect();
    for (n, v) in params {
        let slot =
            values
                .iter_mut()
                .find(|(k, _)| k == n)
                .ok_or_else(|| AssetError::UnknownParam {
                    asset: name.into(),
                    param: n.to_string(),
                    known: kind
                        .params
                        .iter()
                        .map(|p| p.0)
                        .collect::<Vec<_>>()
                        .join(", "),
                })?;
        if !(v.is_finite() && *v > 0.0) {
            return Err(AssetError::BadValue {
                asset: name.into(),
                param: n.to_string(),
                value: *v,
            });
        }
        slot.1 = *v;
    }
    let asset = (kind.build)(&P { kind, values });
    for p in &asset.parts {
        p.mesh.check().map_err(|defect| AssetError::BadMesh {
            asset: name.into(),
            part: p.name.clone(),
            defect,
        })?;
    }
    Ok(asset)
}

impl Asset {
    /// A site's position.
    pub fn site(&self, name: &str) -> Option<[f64; 3]> {
        self.sites.iter().find(|(n, _)| n == name).map(|(_, p)| *p)
    }

    /// The value of parameter `name` the asset was built with (every parameter of its kind,
    /// defaults included).
    pub fn param(&self, name: &str) -> Option<f64> {
        self.params.iter().find(|(k, _)| k == name).map(|(_, v)| *v)
    }

    /// Mass (kg), centre of mass, principal moments and the principal frame as a quaternion
    /// (w, x, y, z), all in asset coordinates.
    pub fn mass_properties(&self) -> (f64, [f64; 3], [f64; 3], [f64; 4]) {
        let total: parry3d_f64::mass_properties::MassProperties = self
            .parts
            .iter()
            .map(|p| p.mesh.mass_properties(p.material.density))
            .sum();
        let c = total.local_com;
        let i = total.principal_inertia();
        let q = total.principal_inertia_local_frame;
        (
            total.mass(),
            [c.x, c.y, c.z],
            [i.x, i.y, i.z],
            [q.w, q.x, q.y, q.z],
        )
    }

    /// Height of the asset's top above its base.
    pub fn height(&self) -> f64 {
        self.parts
            .iter()
            .map(|p| p.mesh.bounds().1[2])
            .fold(0.0, f64::max)
    }

    /// The asset as an MJCF body named after it (with a free joint for tools) placed at
    /// `pos` with yaw `yaw`, plus the mesh assets and files it needs, added to `m`.
    pub fn add_to(&self, m: &mut Mjcf, pos: [f64; 3], yaw: f64) -> Result<(), AssetError> {
        let mut body = Body::new(&self.name)
            .pos(pos)
            .axisangle([0.0, 0.0, 1.0, yaw]);
        if self.free {
            let (mass, com, inertia, quat) = self.mass_properties();
            body = body
                .add(Freejoint::new(&format!("{}_free", self.name)))
                .add(Inertial::new(com, mass).quat(quat).diaginertia(inertia));
        }
        let mut materials: Vec<Material> = Vec::new();
        for p in &self.parts {
            let geom_name = format!("{}_{}", self.name, p.name);
            if !materials.contains(&p.material) {
                materials.push(p.material);
            }
            let mat = format!("{}_{}", self.name, p.material.name);
            let geom = match p.shape {
                Shape::Mesh => {
                    let file = format!("{geom_name}.stl");
                    m.add_file(&file, p.mesh.to_stl());
                    // Explicit unit scale: scenes that hold the Adroit hand default meshes to mm.
                    m.asset()
                        .add(MjMesh::file(&geom_name, &file).scale([1.0; 3]));
                    Geom::mesh(&geom_name)
                }
                Shape::Box(half) => Geom::cuboid(half),
                Shape::Cylinder(r, half) => Geom::cylinder(r, half),
                Shape::Capsule(r, half) => Geom::capsule(r, half),
            };
            let geom = match p.shape {
                Shape::Mesh => geom,
                _ => geom.pos(p.pos).quat(mat_to_quat(&p.rot)),
            };
            let geom = geom.name(&geom_name).material(&mat).condim(3);
            body = body.add(match self.solref {
                Some(r) => geom.solref(r),
                None => geom,
            });
        }
        for mat in materials {
            m.asset().add(
                MjMaterial::new(&format!("{}_{}", self.name, mat.name))
                    .rgba(mat.rgba)
                    .specular(0.3),
            );
        }
        for (name, p) in &self.sites {
            body = body.add(
                Site::new(name)
                    .pos(*p)
                    .size(&[0.006])
                    .rgba([0.9, 0.2, 0.2, 0.0])
                    .group(4),
            );
        }
        m.worldbody().add(body);
        Ok(())
    }

    /// The asset alone, resting on a floor, as a loadable model.
    pub fn to_mjcf(&self) -> Result<Mjcf, AssetError> {
        let mut m = Mjcf::new(&self.name);
        m.worldbody().add(dexforge_mjcf::Light::new(
            [0.0, -0.5, 1.5],
            [0.0, 0.3, -1.0],
        ));
        m.worldbody().add(
            Geom::plane([1.0, 1.0, 0.05])
                .name("floor")
                .rgba([0.6, 0.6, 0.6, 1.0]),
        );
        self.add_to(&mut m, [0.0, 0.0, 0.0], 0.0)?;
        Ok(m)
    }
}

/// A convex mesh part.
fn part(name: &str, mesh: Mesh, material: Material) -> Part {
    Part {
        name: name.into(),
        mesh,
        material,
        shape: Shape::Mesh,
        pos: [0.0; 3],
        rot: Mat3::identity(),
    }
}

/// A box part with half sizes `half` centred at `pos`, rotated by `rot`.
fn boxed(name: &str, half: [f64; 3], pos: [f64; 3], rot: Mat3, material: Material) -> Part {
    let mesh = Mesh::cuboid(half).transformed(&rot, pos);
    Part {
        name: name.into(),
        mesh,
        material,
        shape: Shape::Box(half),
        pos,
        rot,
    }
}

/// An axis-aligned box part.
fn block(name: &str, half: [f64; 3], pos: [f64; 3], material: Material) -> Part {
    boxed(name, half, pos, Mat3::identity(), material)
}

/// A part whose round `shape` (cylinder or capsule, with `mesh` along z from 0 to `length`)
/// runs from `pos` along the rotated z axis for `length`.
#[allow(clippy::too_many_arguments)]
fn axial(
    name: &str,
    shape: fn(f64, f64) -> Shape,
    mesh: Mesh,
    r: f64,
    length: f64,
    pos: [f64; 3],
    rot: Mat3,
    material: Material,
) -> Part {
    let centre = Vec3::from(pos) + rot.column(2) * length / 2.0;
    Part {
        name: name.into(),
        mesh: mesh.transformed(&rot, pos),
        material,
        shape: shape(r, length / 2.0),
        pos: centre.into(),
        rot,
    }
}

/// A cylinder part of radius `r` whose axis runs from `pos` (the base centre) along the
/// rotated z axis for `length`.
fn cyl(name: &str, r: f64, length: f64, pos: [f64; 3], rot: Mat3, material: Material) -> Part {
    let mesh = Mesh::cylinder(r, 0.0, length, SEG);
    axial(name, Shape::Cylinder, mesh, r, length, pos, rot, material)
}

/// A capsule part of radius `r` whose cylinder runs from `pos` along the rotated z axis for
/// `length` (the rounded ends extend `r` beyond).
fn capsule(name: &str, r: f64, length: f64, pos: [f64; 3], rot: Mat3, material: Material) -> Part {
    let mesh = Mesh::capsule(r, 0.0, length, SEG);
    axial(name, Shape::Capsule, mesh, r, length, pos, rot, material)
}

/// A ring (hollow cylinder wall) as `k` boxes around the axis, each as wide as the wall and
/// as long as its share of the mid-circle; one box is centred on the +x axis.
fn ring(prefix: &str, r_in: f64, r_out: f64, z0: f64, z1: f64, k: usize, m: Material) -> Vec<Part> {
    let r_mid = 0.5 * (r_in + r_out);
    let half = [
        0.5 * (r_out - r_in),
        r_mid * (std::f64::consts::PI / k as f64).tan(),
        0.5 * (z1 - z0),
    ];
    (0..k)
        .map(|i| {
            let a = TAU * i as f64 / k as f64;
            let pos = [r_mid * a.cos(), r_mid * a.sin(), 0.5 * (z0 + z1)];
            boxed(&format!("{prefix}{i}"), half, pos, rot_z(a), m)
        })
        .collect()
}

fn asset(name: &str, p: &P, free: bool, parts: Vec<Part>, sites: Vec<(&str, [f64; 3])>) -> Asset {
    Asset {
        name: name.into(),
        parts,
        sites: sites.into_iter().map(|(n, s)| (n.to_string(), s)).collect(),
        free,
        params: p.values.clone(),
        solref: None,
    }
}

const SEG: usize = 24;

fn pan(p: &P) -> Asset {
    let (r, depth, wall) = (p.get("radius"), p.get("depth"), p.get("wall"));
    let (len, hr) = (p.get("handle_length"), p.get("handle_thickness"));
    let mut parts = vec![cyl("bottom", r, wall, [0.0; 3], Mat3::identity(), STEEL)];
    parts.extend(ring("wall", r - wall, r, wall, depth, 16, STEEL));
    let hz = depth - hr;
    parts.push(block(
        "handle",
        [len / 2.0, hr, hr * 0.6],
        [r + len / 2.0 - wall, 0.0, hz],
        PLASTIC,
    ));
    asset(
        "pan",
        p,
        true,
        parts,
        vec![
            ("pan_bottom", [0.0, 0.0, 0.0]),
            ("pan_handle", [r + len * 0.6, 0.0, hz]),
        ],
    )
}

fn stove(p: &P) -> Asset {
    let (half, h, pr) = (p.get("half_width"), p.get("height"), p.get("plate_radius"));
    let parts = vec![
        block("body", [half, half, h / 2.0], [0.0, 0.0, h / 2.0], HOUSING),
        cyl("plate", pr, 0.004, [0.0, 0.0, h], Mat3::identity(), GLASS),
    ];
    asset(
        "stove",
        p,
        false,
        parts,
        vec![("plate_center", [0.0, 0.0, h + 0.004])],
    )
}

fn cup(p: &P) -> Asset {
    let (r, h, wall) = (p.get("radius"), p.get("height"), p.get("wall"));
    let mut parts = vec![cyl("bottom", r, wall, [0.0; 3], Mat3::identity(), CERAMIC)];
    parts.extend(ring("wall", r - wall, r, wall, h, 8, CERAMIC));
    asset("cup", p, true, parts, vec![("cup_mouth", [0.0, 0.0, h])])
}

fn brush(p: &P) -> Asset {
    let (len, r) = (p.get("handle_length"), p.get("handle_radius"));
    let (fl, bl) = (p.get("ferrule_length"), p.get("bristle_length"));
    let (bw, bt) = (p.get("bristle_width"), p.get("bristle_thickness"));
    let parts = vec![
        // Capsules: MuJoCo collides them analytically, which keeps a light, thin tool stable.
        capsule(
            "handle",
            r,
            len - 2.0 * r,
            [0.0, 0.0, r],
            Mat3::identity(),
            WOOD,
        ),
        capsule(
            "ferrule",
            r * 1.3,
            fl,
            [0.0, 0.0, len],
            Mat3::identity(),
            ALUMINIUM,
        ),
        block(
            "tip",
            [bw / 2.0, bt / 2.0, bl / 2.0],
            [0.0, 0.0, len + fl + bl / 2.0],
            BRISTLE,
        ),
    ];
    let mut a = asset(
        "brush",
        p,
        true,
        parts,
        vec![
            ("brush_handle", [0.0, 0.0, len * 0.45]),
            ("brush_tip", [0.0, 0.0, len + fl + bl]),
        ],
    );
    // Fingers closing on a thin, 50 g handle would sink into MuJoCo's default soft contact
    // and squeeze the brush out: stiffer contacts (time constant 5 ms, 2.5 physics steps).
    a.solref = Some([0.005, 1.0]);
    a
}

fn board(p: &P) -> Asset {
    let (w, h, t) = (p.get("width"), p.get("height"), p.get("thickness"));
    let lift = p.get("lift");
    let zc = lift + h / 2.0;
    // The board stands upright, its front face towards -y (towards the hand).
    let (xl, xr) = (-w / 2.0 + 0.03, w / 2.0 - 0.03);
    let parts = vec![
        block("panel", [w / 2.0, t / 2.0, h / 2.0], [0.0, 0.0, zc], WOOD),
        block(
            "front",
            [w / 2.0 - 0.005, 0.001, h / 2.0 - 0.005],
            [0.0, -t / 2.0 - 0.001, zc],
            CANVAS,
        ),
        block("foot_left", [0.02, 0.08, 0.01], [xl, 0.0, 0.01], WOOD),
        block("foot_right", [0.02, 0.08, 0.01], [xr, 0.0, 0.01], WOOD),
        block(
            "post_left",
            [0.01, 0.01, lift / 2.0],
            [xl, t / 2.0 + 0.011, lift / 2.0 + 0.02],
            WOOD,
        ),
        block(
            "post_right",
            [0.01, 0.01, lift / 2.0],
            [xr, t / 2.0 + 0.011, lift / 2.0 + 0.02],
            WOOD,
        ),
    ];
    asset(
        "board",
        p,
        false,
        parts,
        vec![("board_face", [0.0, -t / 2.0 - 0.002, zc])],
    )
}

fn drill(p: &P) -> Asset {
    let (l, hh) = (p.get("body_length"), p.get("body_height"));
    let gh = p.get("grip_height");
    let bit = p.get("bit_length");
    let base_h = 0.035;
    let grip_top = base_h + gh;
    let body_z = grip_top + hh / 2.0;
    let along_x = rot_y(FRAC_PI_2);
    // Bit axis along +x; the grip hangs below the rear of the housing onto a battery base.
    let parts = vec![
        block(
            "battery",
            [0.05, 0.04, base_h / 2.0],
            [-0.02, 0.0, base_h / 2.0],
            PLASTIC,
        ),
        block(
            "grip",
            [0.022, 0.02, gh / 2.0],
            [-0.02, 0.0, base_h + gh / 2.0],
            HOUSING,
        ),
        block(
            "trigger",
            [0.008, 0.008, 0.012],
            [0.008, 0.0, grip_top - 0.016],
            PLASTIC,
        ),
        block(
            "body",
            [l / 2.0, 0.03, hh / 2.0],
            [l / 2.0 - 0.06, 0.0, body_z],
            HOUSING,
        ),
        part(
            "chuck",
            Mesh::frustum(0.02, 0.014, 0.0, 0.04, 16)
                .transformed(&along_x, [l - 0.06, 0.0, body_z]),
            ALUMINIUM,
        ),
        cyl("bit", 0.003, bit, [l - 0.02, 0.0, body_z], along_x, STEEL),
    ];
    asset(
        "drill",
        p,
        true,
        parts,
        vec![
            ("drill_trigger", [0.016, 0.0, grip_top - 0.016]),
            ("drill_bit_tip", [l - 0.02 + bit, 0.0, body_z]),
            ("drill_handle", [-0.02, 0.0, base_h + gh / 2.0]),
        ],
    )
}

fn iron(p: &P) -> Asset {
    let (l, w) = (p.get("length"), p.get("width"));
    let t = p.get("soleplate_thickness");
    // A pointed soleplate: nose at +x.
    let outline = [
        [-l / 2.0, -w / 2.0],
        [l / 6.0, -w / 2.0],
        [l / 2.0, 0.0],
        [l / 6.0, w / 2.0],
        [-l / 2.0, w / 2.0],
    ];
    let body_outline: Vec<[f64; 2]> = outline.iter().map(|q| [q[0] * 0.85, q[1] * 0.8]).collect();
    let hz = t + 0.04 + 0.035;
    let parts = vec![
        part("soleplate", Mesh::prism(&outline, 0.0, t), ALUMINIUM),
        part("body", Mesh::prism(&body_outline, t, t + 0.04), HOUSING),
        block(
            "post_rear",
            [0.01, 0.012, 0.02],
            [-l * 0.35, 0.0, t + 0.06],
            PLASTIC,
        ),
        block(
            "post_front",
            [0.01, 0.012, 0.02],
            [l * 0.15, 0.0, t + 0.06],
            PLASTIC,
        ),
        block(
            "handle",
            [l * 0.3, 0.014, 0.012],
            [-l * 0.1, 0.0, hz],
            PLASTIC,
        ),
    ];
    asset(
        "iron",
        p,
        true,
        parts,
        vec![
            ("iron_bottom", [0.0, 0.0, 0.0]),
            ("iron_handle", [-l * 0.1, 0.0, hz]),
        ],
    )
}

/// Number of marker sites along the pants' right leg.
pub const LEG_MARKERS: usize = 8;

fn pants(p: &P) -> Asset {
    let (leg_l, leg_w, t) = (p.get("leg_length"), p.get("leg_width"), p.get("thickness"));
    let waist_w = 2.0 * leg_w + 0.02;
    // Lying flat, waist at +y, legs towards -y; the right leg is the one at +x.
    let xr = leg_w / 2.0 + 0.01;
    let parts = vec![
        block(
            "waist",
            [waist_w / 2.0, 0.06, t / 2.0],
            [0.0, leg_l / 2.0 + 0.06, t / 2.0],
            DENIM,
        ),
        block(
            "leg_left",
            [leg_w / 2.0, leg_l / 2.0, t / 2.0],
            [-xr, 0.0, t / 2.0],
            DENIM,
        ),
        block(
            "leg_right",
            [leg_w / 2.0, leg_l / 2.0, t / 2.0],
            [xr, 0.0, t / 2.0],
            DENIM,
        ),
    ];
    let sites: Vec<(String, [f64; 3])> = (0..LEG_MARKERS)
        .map(|k| {
            let y = leg_l / 2.0 - leg_l * (k as f64 + 0.5) / LEG_MARKERS as f64;
            (format!("leg_marker_{k}"), [xr, y, t])
        })
        .collect();
    Asset {
        name: "pants".into(),
        parts,
        sites,
        free: false,
        params: p.values.clone(),
        solref: None,
    }
}

fn table(p: &P) -> Asset {
    let (half, t, leg) = (
        p.get("half_width"),
        p.get("top_thickness"),
        p.get("leg_length"),
    );
    let mut parts = vec![block(
        "top",
        [half, half, t / 2.0],
        [0.0, 0.0, -t / 2.0],
        WOOD,
    )];
    for (i, (x, y)) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)]
        .iter()
        .enumerate()
    {
        let pos = [x * (half - 0.05), y * (half - 0.05), -t - leg / 2.0];
        parts.push(block(
            &format!("leg{i}"),
            [0.03, 0.03, leg / 2.0],
            pos,
            WOOD,
        ));
    }
    asset(
        "table",
        p,
        false,
        parts,
        vec![("table_top", [0.0, 0.0, 0.0])],
    )
}

/// The asset table: each kind is named after the function that builds it, with its summary
/// and its parameters (name = default, meaning).
macro_rules! kinds {
    ($($build:ident, $summary:literal { $($param:ident = $default:literal, $meaning:literal;)* })*) => {
        [$(AssetKind {
            name: stringify!($build),
            summary: $summary,
            params: &[$((stringify!($param), $default, $meaning)),*],
            build: $build,
        }),*]
    };
}

static KINDS: [AssetKind; 9] = kinds! {
    pan, "frying pan with a handle" {
        radius = 0.11, "outer radius of the pan (m)";
        depth = 0.04, "height of the wall (m)";
        wall = 0.004, "thickness of bottom and wall (m)";
        handle_length = 0.17, "length of the handle (m)";
        handle_thickness = 0.012, "half height/width of the handle (m)";
    }
    stove, "cooktop with an induction plate" {
        half_width = 0.15, "half width of the cooktop (m)";
        height = 0.05, "height of the cooktop (m)";
        plate_radius = 0.09, "radius of the induction plate (m)";
    }
    cup, "cup that holds the paint brush" {
        radius = 0.027, "outer radius (m); a narrow brush jar, so the brush leans little";
        height = 0.1, "height (m)";
        wall = 0.004, "wall thickness (m)";
    }
    brush, "paint brush: handle, ferrule, bristle head" {
        handle_length = 0.16, "handle length (m)";
        handle_radius = 0.008, "handle radius (m)";
        ferrule_length = 0.02, "ferrule length (m)";
        bristle_length = 0.025, "bristle length (m)";
        bristle_width = 0.022, "bristle head width (m)";
        bristle_thickness = 0.007, "bristle head thickness (m)";
    }
    board, "canvas board on a stand, front face towards -y" {
        width = 0.3, "board width (m)";
        height = 0.24, "board height (m)";
        thickness = 0.02, "board thickness (m)";
        lift = 0.03, "height of the board's lower edge above the table (m)";
    }
    drill, "electric drill: battery base, grip, trigger, housing, chuck, bit" {
        body_length = 0.18, "housing length (m)";
        body_height = 0.06, "housing height (m)";
        grip_height = 0.1, "grip height (m)";
        bit_length = 0.06, "drill bit length (m)";
    }
    iron, "clothes iron: soleplate, body, handle" {
        length = 0.24, "soleplate length (m)";
        width = 0.11, "soleplate width (m)";
        soleplate_thickness = 0.008, "soleplate thickness (m)";
    }
    pants, "pair of pants lying flat, 8 markers along the right leg" {
        leg_length = 0.36, "leg length (m)";
        leg_width = 0.12, "leg width (m)";
        thickness = 0.008, "thickness lying flat (m)";
    }
    table, "table, top surface at z = 0" {
        half_width = 0.45, "half width of the top (m)";
        top_thickness = 0.05, "top thickness (m)";
        leg_length = 0.7, "leg length (m)";
    }
};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_asset_builds_checks_and_compiles_alone() {
        for k in list() {
            let a = build(k.name, &[]).unwrap();
            for p in &a.parts {
                p.mesh.check().unwrap();
                if let Shape::Box(h) = p.shape {
                    let want = 8.0 * h[0] * h[1] * h[2];
                    assert!(
                        (p.mesh.volume() - want).abs() < 1e-12,
                        "{}: mesh and primitive agree",
                        p.name
                    );
                }
            }
            // Primitive poses survive the quaternion conversion.
            for p in a.parts.iter().filter(|p| p.shape != Shape::Mesh) {
                let q = mat_to_quat(&p.rot);
                let back = dexforge_mjcf::math::quat_to_mat(q);
                for r in 0..3 {
                    for c in 0..3 {
                        assert!((back[(r, c)] - p.rot[(r, c)]).abs() < 1e-12);
                    }
                }
            }
            let (mass, _, inertia, _) = a.mass_properties();
            assert!(mass > 0.0, "{}", k.name);
            // Positive definite, and a physical inertia (triangle inequality).
            let [a1, a2, a3] = inertia;
            assert!(a1 > 0.0 && a2 > 0.0 && a3 > 0.0, "{}: {inertia:?}", k.name);
            assert!(a1 + a2 >= a3 * 0.999 && a2 + a3 >= a1 * 0.999 && a1 + a3 >= a2 * 0.999);
            a.to_mjcf().unwrap().compile().unwrap();
        }
    }

    #[test]
    fn masses_are_real_world_and_parameters_apply() {
        let mass = |n: &str, p: &[(&str, f64)]| build(n, p).unwrap().mass_properties().0;
        assert!((1.0..3.0).contains(&mass("pan", &[])));
        assert!((0.02..0.1).contains(&mass("brush", &[])));
        assert!((0.5..2.5).contains(&mass("drill", &[])));
        assert!((0.5..2.5).contains(&mass("iron", &[])));
        assert!(mass("pan", &[("radius", 0.14)]) > mass("pan", &[]));
        let e = build("pan", &[("handle", 1.0)]).unwrap_err().to_string();
        assert!(
            e.contains("no parameter 'handle'") && e.contains("handle_length"),
            "{e}"
        );
        assert!(build("pan", &[("radius", -1.0)]).is_err());
        assert!(
            build("kettle", &[])
                .unwrap_err()
                .to_string()
                .contains("pan")
        );
        let pants = build("pants", &[]).unwrap();
        let markers: Vec<_> = (0..LEG_MARKERS)
            .map(|k| pants.site(&format!("leg_marker_{k}")).unwrap())
            .collect();
        let gaps: Vec<f64> = markers
            .windows(2)
            .map(|w| (w[1][1] - w[0][1]).abs())
            .collect();
        assert!(
            gaps.iter().all(|g| (g - gaps[0]).abs() < 1e-12),
            "equidistant"
        );
    }
}
