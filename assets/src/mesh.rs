//! Triangle meshes: convex solid primitives, rigid transforms, binary STL and OBJ output,
//! STL (binary or ASCII) and OBJ input, validity checks, and mass properties (through parry3d) at a given density.

use dexforge_mjcf::math::{Mat3, Vec3};
use parry3d_f64::mass_properties::MassProperties;
use parry3d_f64::math::Vector;
use std::collections::HashMap;
use std::f64::consts::TAU;
use std::path::Path;

/// A triangle mesh; triangles are counter-clockwise seen from outside.
#[derive(Clone, Debug, PartialEq)]
pub struct Mesh {
    /// Vertex positions, metres.
    pub vertices: Vec<[f64; 3]>,
    /// Triangles as vertex indices.
    pub faces: Vec<[u32; 3]>,
}

/// What [`Mesh::check`] found wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MeshDefect {
    /// An edge is not shared by exactly two triangles in opposite directions.
    #[error("not watertight: edge {0}-{1} is used {2} times in this direction")]
    Open(u32, u32, usize),
    /// A triangle with (near) zero area.
    #[error("degenerate triangle {0} (area {1:e} m^2)")]
    Degenerate(usize, f64),
    /// The enclosed volume is negative: normals point inwards.
    #[error("normals point inwards (signed volume {0:e} m^3)")]
    Inward(f64),
    /// A face index refers to a missing vertex.
    #[error("triangle {0} refers to vertex {1}, but there are {2} vertices")]
    BadIndex(usize, u32, usize),
}

impl Mesh {
    /// A box with half sizes `h`, centred at the origin.
    pub fn cuboid(h: [f64; 3]) -> Mesh {
        let v: Vec<[f64; 3]> = (0..8)
            .map(|i| {
                [
                    if i & 1 == 0 { -h[0] } else { h[0] },
                    if i & 2 == 0 { -h[1] } else { h[1] },
                    if i & 4 == 0 { -h[2] } else { h[2] },
                ]
            })
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let mut faces = Vec::new();
        for q in quads {
            faces.push([q[0], q[1], q[2]]);
            faces.push([q[0], q[2], q[3]]);
        }
        Mesh { vertices: v, faces }
    }

    /// A prism: the convex polygon `outline` (x, y, counter-clockwise) extruded over
    /// z in [z0, z1].
    pub fn prism(outline: &[[f64; 2]], z0: f64, z1: f64) -> Mesh {
        let n = outline.len() as u32;
        let mut vertices: Vec<[f64; 3]> = outline.iter().map(|p| [p[0], p[1], z0]).collect();
        vertices.extend(outline.iter().map(|p| [p[0], p[1], z1]));
        let mut faces = Vec::new();
        for i in 1..n - 1 {
            faces.push([0, i + 1, i]); // bottom, facing -z
            faces.push([n, n + i, n + i + 1]); // top, facing +z
        }
        for i in 0..n {
            let j = (i + 1) % n;
            faces.push([i, j, n + j]);
            faces.push([i, n + j, n + i]);
        }
        Mesh { vertices, faces }
    }

    /// A cylinder of radius `r` along z over [z0, z1], with `segments` sides.
    pub fn cylinder(r: f64, z0: f64, z1: f64, segments: usize) -> Mesh {
        Mesh::prism(&circle(r, segments), z0, z1)
    }

    /// A frustum (truncated cone) along z: radius `r0` at z0, `r1` at z1.
    pub fn frustum(r0: f64, r1: f64, z0: f64, z1: f64, segments: usize) -> Mesh {
        let mut m = Mesh::cylinder(1.0, z0, z1, segments);
        let n = segments;
        for (i, v) in m.vertices.iter_mut().enumerate() {
            let r = if i < n { r0 } else { r1 };
            v[0] *= r;
            v[1] *= r;
        }
        m
    }

    /// A solid of revolution about z: `profile` lists (radius, z) from the bottom pole
    /// (radius 0) to the top pole (radius 0), z increasing; convex profiles give convex solids.
    pub fn lathe(profile: &[(f64, f64)], segments: usize) -> Mesh {
        let inner = &profile[1..profile.len() - 1];
        let mut vertices = vec![[0.0, 0.0, profile[0].1]];
        for &(r, z) in inner {
            for p in circle(r, segments) {
                vertices.push([p[0], p[1], z]);
            }
        }
        let top = vertices.len() as u32;
        vertices.push([0.0, 0.0, profile[profile.len() - 1].1]);
        let n = segments as u32;
        let ring = |k: u32, i: u32| 1 + k * n + (i % n);
        let mut faces = Vec::new();
        for i in 0..n {
            faces.push([0, ring(0, i + 1), ring(0, i)]);
        }
        for k in 0..inner.len() as u32 - 1 {
            for i in 0..n {
                faces.push([ring(k, i), ring(k, i + 1), ring(k + 1, i + 1)]);
                faces.push([ring(k, i), ring(k + 1, i + 1), ring(k + 1, i)]);
            }
        }
        let last = inner.len() as u32 - 1;
        for i in 0..n {
            faces.push([top, ring(last, i), ring(last, i + 1)]);
        }
        Mesh { vertices, faces }
    }

    /// A capsule along z: radius `r`, cylinder part from z0 to z1, hemispherical ends.
    pub fn capsule(r: f64, z0: f64, z1: f64, segments: usize) -> Mesh {
        let k = 4;
        let mut profile = vec![(0.0, z0 - r)];
        for i in 1..=k {
            let a = std::f64::consts::FRAC_PI_2 * i as f64 / k as f64;
            profile.push((r * a.sin(), z0 - r * a.cos()));
        }
        for i in 0..k {
            let a = std::f64::consts::FRAC_PI_2 * i as f64 / k as f64;
            profile.push((r * a.cos(), z1 + r * a.sin()));
        }
        profile.push((0.0, z1 + r));
        Mesh::lathe(&profile, segments)
    }

    /// One convex segment of a ring (inner radius `r_in`, outer `r_out`) between angles a0
    /// and a1 (radians, a1 - a0 < pi), over z in [z0, z1]. A ring is `k` of these.
    pub fn ring_segment(r_in: f64, r_out: f64, a0: f64, a1: f64, z0: f64, z1: f64) -> Mesh {
        let p = |r: f64, a: f64| [r * a.cos(), r * a.sin()];
        Mesh::prism(
            &[p(r_in, a0), p(r_out, a0), p(r_out, a1), p(r_in, a1)],
            z0,
            z1,
        )
    }

    /// The mesh moved by rotation `rot` then translation `t`.
    pub fn transformed(&self, rot: &Mat3, t: [f64; 3]) -> Mesh {
        let t = Vec3::from(t);
        let vertices = self
            .vertices
            .iter()
            .map(|v| (rot * Vec3::from(*v) + t).into())
            .collect();
        Mesh {
            vertices,
            faces: self.faces.clone(),
        }
    }

    /// The mesh translated by `t`.
    pub fn translated(&self, t: [f64; 3]) -> Mesh {
        self.transformed(&Mat3::identity(), t)
    }

    /// Signed enclosed volume (positive for outward normals).
    pub fn volume(&self) -> f64 {
        self.faces
            .iter()
            .map(|f| {
                let [a, b, c] = f.map(|i| Vec3::from(self.vertices[i as usize]));
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    /// Axis-aligned bounds (min, max).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let mut lo = [f64::MAX; 3];
        let mut hi = [f64::MIN; 3];
        for v in &self.vertices {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        (lo, hi)
    }

    /// Checks that the mesh is a valid closed solid: indices in range, no degenerate
    /// triangle, every edge shared by two triangles in opposite directions, outward normals.
    pub fn check(&self) -> Result<(), MeshDefect> {
        let n = self.vertices.len();
        let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
        for (t, f) in self.faces.iter().enumerate() {
            if let Some(&i) = f.iter().find(|&&i| i as usize >= n) {
                return Err(MeshDefect::BadIndex(t, i, n));
            }
            let [a, b, c] = f.map(|i| Vec3::from(self.vertices[i as usize]));
            let area = 0.5 * (b - a).cross(&(c - a)).norm();
            if area < 1e-12 {
                return Err(MeshDefect::Degenerate(t, area));
            }
            for k in 0..3 {
                *edges.entry((f[k], f[(k + 1) % 3])).or_default() += 1;
            }
        }
        for (&(a, b), &count) in &edges {
            if count != 1 || edges.get(&(b, a)) != Some(&1) {
                return Err(MeshDefect::Open(a, b, count));
            }
        }
        let v = self.volume();
        if v <= 0.0 {
            return Err(MeshDefect::Inward(v));
        }
        Ok(())
    }

    /// Mass properties of the solid at `density` (kg/m^3), about the mesh origin's frame.
    pub fn mass_properties(&self, density: f64) -> MassProperties {
        let v: Vec<Vector> = self
            .vertices
            .iter()
            .map(|p| Vector::new(p[0], p[1], p[2]))
            .collect();
        MassProperties::from_convex_polyhedron(density, &v, &self.faces)
    }

    /// Binary STL bytes.
    pub fn to_stl(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(84 + 50 * self.faces.len());
        let mut header = [0u8; 80];
        header[..21].copy_from_slice(b"dexforge binary STL \0");
        out.extend_from_slice(&header);
        out.extend_from_slice(&(self.faces.len() as u32).to_le_bytes());
        for f in &self.faces {
            let [a, b, c] = f.map(|i| self.vertices[i as usize]);
            let nrm = (Vec3::from(b) - Vec3::from(a)).cross(&(Vec3::from(c) - Vec3::from(a)));
            let len = nrm.norm().max(1e-300);
            for x in nrm.iter().map(|x| x / len).chain(a).chain(b).chain(c) {
                out.extend_from_slice(&(x as f32).to_le_bytes());
            }
            out.extend_from_slice(&[0, 0]);
        }
        out
    }

    /// ASCII STL text of a solid named `name`, each coordinate written as the f32 binary STL
    /// stores (so that both read back the same).
    pub fn to_ascii_stl(&self, name: &str) -> String {
        let mut s = format!("solid {name}\n");
        for f in &self.faces {
            let [a, b, c] = f.map(|i| Vec3::from(self.vertices[i as usize]));
            let n = (b - a).cross(&(c - a)).normalize();
            s.push_str(&format!(
                "  facet normal {} {} {}\n    outer loop\n",
                n.x as f32, n.y as f32, n.z as f32
            ));
            for v in [a, b, c] {
                let v = v.map(|x| x as f32);
                s.push_str(&format!("      vertex {} {} {}\n", v.x, v.y, v.z));
            }
            s.push_str("    endloop\n  endfacet\n");
        }
        s + &format!("endsolid {name}\n")
    }

    /// Wavefront OBJ text.
    pub fn to_obj(&self) -> String {
        let mut s = String::from("# dexforge mesh\n");
        for v in &self.vertices {
            s.push_str(&format!("v {} {} {}\n", v[0], v[1], v[2]));
        }
        for f in &self.faces {
            s.push_str(&format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1));
        }
        s
    }

    /// Parses STL bytes, binary or ASCII (through `stl_io`; vertices are merged by exact
    /// position). A file whose size is that of the binary STL its header announces is binary,
    /// even when its free-text header starts with `solid`; otherwise one starting with `solid`
    /// is ASCII. Errors describe the file's structure and never quote its bytes.
    pub fn from_stl(bytes: &[u8]) -> Result<Mesh, MeshError> {
        let declared = (bytes.len() >= 84)
            .then(|| u32::from_le_bytes(bytes[80..84].try_into().expect("4 bytes")) as u64);
        let binary_size = declared.is_some_and(|n| bytes.len() as u64 == 84 + 50 * n);
        let text = bytes.trim_ascii_start();
        let read = |data: Vec<u8>| stl_io::read_stl(&mut std::io::Cursor::new(data));
        let indexed = if !binary_size && text.starts_with(b"solid") {
            // stl_io wants `solid NAME` on the first line; some writers leave the name out.
            let rest = &text[5..];
            let eol = rest.iter().position(|&c| c == b'\n').unwrap_or(rest.len());
            let mut data = b"solid mesh".to_vec();
            data.extend_from_slice(&rest[eol..]);
            read(data).map_err(|e| MeshError::Stl {
                ascii: true,
                what: without_quotes(&e.to_string()),
            })?
        } else {
            let Some(n) = declared else {
                return Err(MeshError::Stl {
                    ascii: false,
                    what: format!(
                        "{} bytes is too short for one, and an ASCII STL starts with 'solid'",
                        bytes.len()
                    ),
                });
            };
            if (bytes.len() as u64) < 84 + 50 * n {
                return Err(MeshError::Stl {
                    ascii: false,
                    what: format!(
                        "the header says {n} triangles, the file holds {} \
                         (an ASCII STL starts with 'solid')",
                        (bytes.len() - 84) / 50
                    ),
                });
            }
            // The 80-byte header is free text: blanked, one starting `solid ` is not taken for
            // ASCII.
            let mut data = bytes[..84 + 50 * n as usize].to_vec();
            data[..80].fill(0);
            read(data).map_err(|e| MeshError::Stl {
                ascii: false,
                what: e.to_string(),
            })?
        };
        Ok(Mesh {
            vertices: indexed
                .vertices
                .iter()
                .map(|v| v.0.map(f64::from))
                .collect(),
            faces: indexed
                .faces
                .iter()
                .map(|f| f.vertices.map(|i| i as u32))
                .collect(),
        })
    }

    /// Parses Wavefront OBJ text (through `tobj`): every object and group of the file, its
    /// polygons split into triangles; points, lines, normals, texture coordinates and materials
    /// are ignored.
    pub fn from_obj(bytes: &[u8]) -> Result<Mesh, MeshError> {
        let options = tobj::LoadOptions {
            triangulate: true,
            ignore_points: true,
            ignore_lines: true,
            ..tobj::LoadOptions::default()
        };
        let (models, _) = tobj::load_obj_buf(&mut std::io::Cursor::new(bytes), &options, |_| {
            Ok(Default::default())
        })
        .map_err(MeshError::Obj)?;
        let mut m = Mesh {
            vertices: Vec::new(),
            faces: Vec::new(),
        };
        for model in &models {
            let base = m.vertices.len() as u32;
            let p = &model.mesh.positions;
            m.vertices
                .extend(p.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
            m.faces.extend(
                model
                    .mesh
                    .indices
                    .chunks_exact(3)
                    .map(|t| [base + t[0], base + t[1], base + t[2]]),
            );
        }
        if m.faces.is_empty() {
            return Err(MeshError::NoFaces);
        }
        Ok(m)
    }

    /// Parses a mesh file's bytes by the file's extension: `.stl` (binary or ASCII, see
    /// [`Mesh::from_stl`]) or `.obj` ([`Mesh::from_obj`]).
    pub fn from_file_bytes(bytes: &[u8], path: &Path) -> Result<Mesh, MeshError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        match ext.as_str() {
            "stl" => Mesh::from_stl(bytes),
            "obj" => Mesh::from_obj(bytes),
            _ => Err(MeshError::UnknownFormat(
                path.extension()
                    .map_or(String::new(), |e| format!(".{}", e.to_string_lossy())),
            )),
        }
    }

    /// Reads a mesh file ([`Mesh::from_file_bytes`]); errors name the file.
    pub fn read(path: &Path) -> Result<Mesh, MeshFileError> {
        let at = |error| MeshFileError {
            path: path.to_path_buf(),
            error,
        };
        let bytes = dexforge_io::read(path, dexforge_io::MESH).map_err(|e| at(MeshError::Io(e)))?;
        Mesh::from_file_bytes(&bytes, path).map_err(at)
    }
}

/// The mesh files read, for messages.
pub const MESH_FORMATS: &str = "mesh files are .stl (binary or ASCII) or .obj";

/// Why a mesh's bytes are not a mesh. The messages describe the file's structure and never
/// quote its bytes.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// An STL file that cannot be read.
    #[error("{} STL: {what}", if *ascii { "ASCII" } else { "binary" })]
    Stl {
        /// Whether it was read as ASCII.
        ascii: bool,
        /// What is wrong.
        what: String,
    },
    /// An OBJ file `tobj` refuses.
    #[error("OBJ: {0}")]
    Obj(#[source] tobj::LoadError),
    /// An OBJ file without a face.
    #[error("OBJ: the file holds no faces")]
    NoFaces,
    /// A file name whose extension is no mesh format.
    #[error("unknown mesh format '{0}'; {MESH_FORMATS}")]
    UnknownFormat(String),
    /// The file could not be read.
    #[error("{0}")]
    Io(#[source] std::io::Error),
}

/// A mesh file that cannot be read: the file, and why.
#[derive(Debug, thiserror::Error)]
#[error("{}: {error}", path.display())]
pub struct MeshFileError {
    /// The file.
    pub path: std::path::PathBuf,
    /// Why.
    #[source]
    pub error: MeshError,
}

/// A reader's message without what it quotes of the file (`expected "facet", got "..."`
/// becomes `expected "facet"`), so that no error shows a file's contents.
fn without_quotes(msg: &str) -> String {
    let head = msg.split(", got").next().unwrap_or(msg);
    match head.split_once(": ") {
        Some((h, _)) => h.to_string(),
        None => head.to_string(),
    }
}

/// A counter-clockwise regular polygon of `n` corners on a circle of radius `r`.
pub fn circle(r: f64, n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|i| {
            let a = TAU * i as f64 / n as f64;
            [r * a.cos(), r * a.sin()]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn primitives_are_closed_outward_solids_with_the_right_volume() {
        let b = Mesh::cuboid([0.1, 0.2, 0.3]);
        b.check().unwrap();
        assert!((b.volume() - 0.2 * 0.4 * 0.6).abs() < 1e-12);
        let c = Mesh::cylinder(0.05, 0.0, 0.1, 64);
        c.check().unwrap();
        let exact = std::f64::consts::PI * 0.05f64.powi(2) * 0.1;
        assert!((c.volume() - exact).abs() / exact < 0.01);
        Mesh::frustum(0.1, 0.05, 0.0, 0.2, 24).check().unwrap();
        Mesh::ring_segment(0.08, 0.1, 0.0, 0.5, 0.0, 0.05)
            .check()
            .unwrap();
        let cap = Mesh::capsule(0.01, 0.0, 0.1, 32);
        cap.check().unwrap();
        let exact = std::f64::consts::PI * 1e-4 * 0.1 + 4.0 / 3.0 * std::f64::consts::PI * 1e-6;
        assert!(
            (cap.volume() - exact).abs() / exact < 0.03,
            "{} vs {exact}",
            cap.volume()
        );
        b.transformed(&dexforge_mjcf::math::rot_x(0.3), [1.0, 2.0, 3.0])
            .check()
            .unwrap();
    }

    #[test]
    fn defects_are_found() {
        let mut m = Mesh::cuboid([0.1; 3]);
        m.faces.pop();
        assert!(matches!(m.check(), Err(MeshDefect::Open(..))));
        let mut m = Mesh::cuboid([0.1; 3]);
        for f in &mut m.faces {
            f.swap(1, 2);
        }
        assert!(matches!(m.check(), Err(MeshDefect::Inward(_))));
        let mut m = Mesh::cuboid([0.1; 3]);
        m.faces[0] = [0, 0, 1];
        assert!(matches!(m.check(), Err(MeshDefect::Degenerate(..))));
    }

    #[test]
    fn mass_properties_match_closed_forms_and_stl_round_trips() {
        let h = [0.1, 0.2, 0.3];
        let mp = Mesh::cuboid(h).mass_properties(1000.0);
        let m = 1000.0 * 8.0 * h[0] * h[1] * h[2];
        assert!((mp.mass() - m).abs() < 1e-9);
        let i = mp.principal_inertia();
        let mut got = [i.x, i.y, i.z];
        got.sort_by(f64::total_cmp);
        let mut want = [
            m / 3.0 * (h[1] * h[1] + h[2] * h[2]),
            m / 3.0 * (h[0] * h[0] + h[2] * h[2]),
            m / 3.0 * (h[0] * h[0] + h[1] * h[1]),
        ];
        want.sort_by(f64::total_cmp);
        for k in 0..3 {
            assert!(
                (got[k] - want[k]).abs() / want[k] < 1e-9,
                "{got:?} {want:?}"
            );
        }
        let c = Mesh::cylinder(0.05, 0.0, 0.1, 16);
        let back = Mesh::from_stl(&c.to_stl()).unwrap();
        assert_eq!(back.faces.len(), c.faces.len());
        back.check().unwrap();
        assert!(c.to_obj().lines().filter(|l| l.starts_with("f ")).count() == c.faces.len());
    }

    #[test]
    fn ascii_stl_and_obj_read_as_the_same_solid_as_binary_stl() {
        let shape = Mesh::cylinder(0.03, 0.0, 0.02, 24).translated([0.01, -0.02, 0.0]);
        let binary = Mesh::from_stl(&shape.to_stl()).unwrap();
        let want = binary.mass_properties(800.0);
        let text = shape.to_ascii_stl("puck");
        for first_line in ["solid puck", "solid", "  solid"] {
            let t = text.replacen("solid puck", first_line, 1);
            assert_eq!(
                Mesh::from_stl(t.as_bytes()).unwrap(),
                binary,
                "{first_line:?}"
            );
        }
        let obj = Mesh::from_file_bytes(shape.to_obj().as_bytes(), Path::new("puck.OBJ")).unwrap();
        obj.check().unwrap();
        let got = obj.mass_properties(800.0);
        assert!((got.mass() - want.mass()).abs() / want.mass() < 1e-6);
        let (a, b) = (got.principal_inertia(), want.principal_inertia());
        assert!((a - b).length() / b.length() < 1e-5, "{a:?} vs {b:?}");
        assert!((got.local_com - want.local_com).length() < 1e-7);
        // A binary file whose free-text header starts with `solid ` is still binary.
        let mut stl = shape.to_stl();
        stl[..12].copy_from_slice(b"solid export");
        assert_eq!(Mesh::from_stl(&stl).unwrap(), binary);
    }

    #[test]
    fn unreadable_meshes_are_refused_without_quoting_them() {
        let secret = "solid x\n  facet normal 0 0 0\n    outer loop\n      vertex hunter2 0 0\n";
        let e = Mesh::from_stl(secret.as_bytes()).unwrap_err().to_string();
        assert!(
            e.starts_with("ASCII STL: ") && !e.contains("hunter2"),
            "{e}"
        );
        let e = Mesh::from_stl(&[7u8; 200]).unwrap_err().to_string();
        assert!(e.contains("header says 117901063 triangles"), "{e}");
        let e = Mesh::from_obj(b"root:$6$hunter2:19000:0:99999:7:::\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("OBJ: ") && !e.contains("hunter2"), "{e}");
        let e = Mesh::from_file_bytes(b"ply", Path::new("a.ply"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown mesh format '.ply'"), "{e}");
    }
}
