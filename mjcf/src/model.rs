//! [`Mjcf`]: a whole model (the `<mujoco>` tree plus in-memory asset files), with section
//! access, attachment of one model into another, saving and compiling.

use crate::element::Element;
use crate::error::{Error, Location, Result};
use crate::parse;
use crate::schema::{AttrType, FILE_ATTRS, Kind, Namespace};
use crate::value::Value;
use crate::write;
use std::collections::{BTreeMap, HashMap};
use std::path::{Component, Path, PathBuf};

/// Top-level sections in the order the writer creates them.
const SECTION_ORDER: &[Kind] = &[
    Kind::Compiler,
    Kind::Option,
    Kind::Size,
    Kind::Visual,
    Kind::Statistic,
    Kind::Default,
    Kind::Custom,
    Kind::Asset,
    Kind::Worldbody,
    Kind::Contact,
    Kind::Equality,
    Kind::Tendon,
    Kind::Actuator,
    Kind::Sensor,
    Kind::Keyframe,
];

/// Sections that hold one set of global settings (merged, not appended, on attach).
const GLOBAL_SECTIONS: &[Kind] = &[
    Kind::Compiler,
    Kind::Option,
    Kind::Size,
    Kind::Visual,
    Kind::Statistic,
];

/// A complete MJCF model.
///
/// ```
/// use dexforge_mjcf::{Mjcf, Body, Geom, Joint};
/// let mut m = Mjcf::new("pendulum");
/// m.worldbody().add(
///     Body::new("bob").pos([0.0, 0.0, 1.0])
///         .add(Joint::hinge("swing").axis([0.0, 1.0, 0.0]))
///         .add(Geom::sphere(0.05).mass(1.0)),
/// );
/// let model = m.compile().unwrap();
/// assert_eq!(model.ffi().nq, 1);
/// ```
#[derive(Clone, Debug)]
pub struct Mjcf {
    root: Element,
    /// Directory that relative paths of elements without a fixed base resolve against.
    dir: PathBuf,
    /// Asset files held in memory (procedural meshes, textures), by file attribute value.
    files: BTreeMap<String, Vec<u8>>,
}

/// Where an asset file's bytes come from.
enum FileSource<'a> {
    Memory(&'a str, &'a [u8]),
    Disk(PathBuf),
}

/// Accessors of the top-level sections, each handing out the section's builder (the section
/// is created on first use).
macro_rules! sections {
    ($($(#[$doc:meta])* $name:ident => $builder:ident($kind:ident);)*) => {
        $($(#[$doc])*
        pub fn $name(&mut self) -> crate::builder::$builder<'_> {
            crate::builder::$builder::new(self.section(Kind::$kind))
        })*
    };
}

impl Mjcf {
    /// An empty model named `model`, with angles in radians.
    pub fn new(model: &str) -> Self {
        let mut root = Element::new(Kind::Mujoco);
        root.put("model", Value::from(model));
        let mut m = Mjcf {
            root,
            dir: PathBuf::from("."),
            files: BTreeMap::new(),
        };
        m.section(Kind::Compiler)
            .put("angle", Value::from("radian"));
        m
    }

    /// Parses an MJCF file and everything it includes.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let abs = absolute(path);
        Ok(Mjcf {
            root: parse::parse_file(path)?,
            dir: abs.parent().map(Path::to_path_buf).unwrap_or_default(),
            files: BTreeMap::new(),
        })
    }

    /// Parses MJCF text. `path` names the text in messages; includes and asset files resolve
    /// against its directory.
    pub fn from_xml(xml: &str, path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let abs = absolute(path);
        Ok(Mjcf {
            root: parse::parse_text(xml, path)?,
            dir: abs.parent().map(Path::to_path_buf).unwrap_or_default(),
            files: BTreeMap::new(),
        })
    }

    /// The `<mujoco>` element.
    pub fn root(&self) -> &Element {
        &self.root
    }

    /// The `<mujoco>` element, mutable.
    pub fn root_mut(&mut self) -> &mut Element {
        &mut self.root
    }

    /// The model name.
    pub fn name(&self) -> &str {
        self.root.get_str("model").unwrap_or("")
    }

    /// The directory relative paths resolve against.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Sets the directory relative paths resolve against.
    pub fn set_dir(&mut self, dir: impl Into<PathBuf>) {
        self.dir = dir.into();
    }

    /// The first top-level section of `kind` (`Kind::Asset`, `Kind::Actuator`, ...), created
    /// in canonical order if missing.
    pub fn section(&mut self, kind: Kind) -> &mut Element {
        assert!(
            SECTION_ORDER.contains(&kind),
            "{kind:?} is not a top-level section"
        );
        let children = self.root.children_mut();
        if let Some(i) = children.iter().position(|c| c.kind() == kind) {
            return &mut children[i];
        }
        let rank = |k: Kind| {
            SECTION_ORDER
                .iter()
                .position(|s| *s == k)
                .unwrap_or(usize::MAX)
        };
        let at = children
            .iter()
            .position(|c| rank(c.kind()) > rank(kind))
            .unwrap_or(children.len());
        children.insert(at, Element::new(kind));
        &mut children[at]
    }

    /// The first top-level section of `kind`, if present.
    pub fn get_section(&self, kind: Kind) -> Option<&Element> {
        self.root.children().iter().find(|c| c.kind() == kind)
    }

    sections! {
        /// `<worldbody>`, for adding bodies.
        worldbody => WorldbodyMut(Worldbody);
        /// `<asset>`, for adding meshes, textures and materials.
        asset => AssetMut(Asset);
        /// `<actuator>`.
        actuator => ActuatorMut(Actuator);
        /// `<sensor>`.
        sensor => SensorMut(Sensor);
        /// `<contact>`.
        contact => ContactMut(Contact);
        /// `<equality>`.
        equality => EqualityMut(Equality);
        /// `<tendon>`.
        tendon => TendonMut(Tendon);
        /// The top-level `<default>` (class `main`).
        default => DefaultMut(Default);
        /// `<keyframe>`.
        keyframe => KeyframeMut(Keyframe);
    }

    /// The first element of `kind` named `name`.
    pub fn find(&self, kind: Kind, name: &str) -> Option<&Element> {
        self.root.find(kind, name)
    }

    /// The first element of `kind` named `name`, mutable.
    pub fn find_mut(&mut self, kind: Kind, name: &str) -> Option<&mut Element> {
        self.root.find_mut(kind, name)
    }

    /// Every element of `kind`, in document order.
    pub fn find_all(&self, kind: Kind) -> Vec<&Element> {
        self.root.find_all(kind)
    }

    /// Holds an asset file in memory under `name` (the value a `file` attribute uses).
    pub fn add_file(&mut self, name: &str, bytes: Vec<u8>) {
        self.files.insert(name.to_string(), bytes);
    }

    /// The in-memory asset files.
    pub fn files(&self) -> &BTreeMap<String, Vec<u8>> {
        &self.files
    }

    /// The XML of the model as it stands (paths as written). Byte-identical for equal models.
    pub fn to_xml(&self) -> String {
        write::write(&self.root).xml
    }

    /// Attaches `child` into this model, inside body `parent_body` (`None`: the world).
    ///
    /// Every name of the child, and every reference to one, gets `prefix` (a `/` is added
    /// when missing), so the two models cannot clash. The child's default classes become
    /// classes `prefix + name`; its top-level defaults become class `prefix + "main"`, which
    /// the attachment frame and the child's non-body elements select. The child's global
    /// settings (compiler, option, size, visual, statistic) are merged; a setting both models
    /// give with different values is an error. Returns the new `<frame>` holding the child's
    /// bodies, so the caller can place it.
    pub fn attach(
        &mut self,
        child: &Mjcf,
        prefix: &str,
        parent_body: Option<&str>,
    ) -> Result<&mut Element> {
        let fail = |message: String| Error::Attach {
            child: child.name().to_string(),
            message,
        };
        let conflict = |c: SettingConflict| fail(c.to_string());
        let mut prefix = prefix.to_string();
        if !prefix.is_empty() && !prefix.ends_with('/') {
            prefix.push('/');
        }
        if child
            .get_section(Kind::Keyframe)
            .is_some_and(|k| !k.children().is_empty())
        {
            return Err(fail(
                "models with keyframes cannot be attached (their qpos would not line up)".into(),
            ));
        }
        if let Some(b) = parent_body {
            if self.find(Kind::Body, b).is_none() {
                return Err(fail(format!("parent body '{b}' not found")));
            }
        }
        let mut croot = child.flattened_root()?;
        child.anchor_files(&mut croot);
        let main_class = format!("{prefix}main");
        scope_names(&mut croot, &prefix);

        // In-memory files travel with their elements, under prefixed keys.
        croot.visit_mut(&mut |e| {
            for a in FILE_ATTRS {
                if let Some(Value::Str(f)) = e.get(a).cloned() {
                    if child.files.contains_key(&f) {
                        e.put(a, Value::Str(format!("{prefix}{f}")));
                    }
                }
            }
        });
        for (k, v) in &child.files {
            self.files.insert(format!("{prefix}{k}"), v.clone());
        }

        // With an empty prefix the child shares the parent's namespace, main class included.
        let shared_main = prefix.is_empty();
        let mut defaults = Element::new(Kind::Default);
        let mut frame = Element::new(Kind::Frame);
        if !shared_main {
            defaults.put("class", Value::Str(main_class.clone()));
            frame.put("childclass", Value::Str(main_class.clone()));
        }
        for mut section in std::mem::take(croot.children_mut()) {
            match section.kind() {
                k if GLOBAL_SECTIONS.contains(&k) => {
                    if k == Kind::Compiler {
                        for d in ["meshdir", "texturedir", "assetdir"] {
                            section.remove(d);
                        }
                    }
                    match self.root.children_mut().iter_mut().find(|c| c.kind() == k) {
                        Some(mine) => merge_global(mine, &section).map_err(conflict)?,
                        None => {
                            *self.section(k) = section;
                        }
                    }
                }
                Kind::Default => {
                    // The child's top-level default becomes the scoped main class.
                    for a in section.attrs() {
                        if a.0 != "class" {
                            defaults.put(a.0, a.1.clone());
                        }
                    }
                    defaults
                        .children_mut()
                        .extend(std::mem::take(section.children_mut()));
                    if shared_main {
                        // The child's main-class defaults must agree with the parent's.
                        let mine = self.section(Kind::Default);
                        for c in std::mem::take(defaults.children_mut()) {
                            let same = mine
                                .children_mut()
                                .iter_mut()
                                .find(|m| m.kind() == c.kind() && c.kind() != Kind::Default);
                            match same {
                                Some(m) => merge_global(m, &c).map_err(conflict)?,
                                None => mine.children_mut().push(c),
                            }
                        }
                    }
                }
                Kind::Worldbody => {
                    frame
                        .children_mut()
                        .extend(std::mem::take(section.children_mut()));
                }
                k => {
                    if !shared_main
                        && matches!(
                            k,
                            Kind::Asset
                                | Kind::Tendon
                                | Kind::Actuator
                                | Kind::Equality
                                | Kind::Contact
                        )
                    {
                        for e in section.children_mut() {
                            if e.kind().takes_class() && e.get("class").is_none() {
                                e.put("class", Value::Str(main_class.clone()));
                            }
                        }
                    }
                    let children = std::mem::take(section.children_mut());
                    self.section(k).children_mut().extend(children);
                }
            }
        }
        if !shared_main {
            self.section(Kind::Default).children_mut().push(defaults);
        }
        let target = match parent_body {
            Some(b) => self.root.find_mut(Kind::Body, b).expect("checked above"),
            None => self.section(Kind::Worldbody),
        };
        Ok(target.push_checked(frame))
    }

    /// A copy with every `<include>` replaced by the file's contents.
    pub fn flattened(&self) -> Result<Mjcf> {
        let root = self.flattened_root()?;
        let mut m = self.clone();
        m.root = root;
        Ok(m)
    }

    /// The element tree with every `<include>` replaced by the file's contents (without
    /// copying the model's in-memory files, as [`Mjcf::flattened`] does).
    fn flattened_root(&self) -> Result<Element> {
        if self.root.find_all(Kind::Include).is_empty() {
            return Ok(self.root.clone());
        }
        // Re-parse through the writer so includes resolve with the usual rules and checks.
        let path = self.dir.join(format!(
            "{}.xml",
            if self.name().is_empty() {
                "model"
            } else {
                self.name()
            }
        ));
        let mut root = parse::parse_text(&self.to_xml(), &path)?;
        restore_provenance(&self.root, &mut root, &path);
        Ok(root)
    }

    /// Checks that no name is used twice in one namespace.
    pub fn check_names(&self) -> Result<()> {
        let mut seen: HashMap<(Namespace, String), Location> = HashMap::new();
        let mut err = None;
        fn walk(
            e: &Element,
            seen: &mut HashMap<(Namespace, String), Location>,
            err: &mut Option<Error>,
        ) {
            let ns = match e.kind() {
                Kind::Default => Some(Namespace::Class),
                k => k.namespace(),
            };
            if let (Some(ns), Some(name)) = (ns, e.name()) {
                if !name.is_empty() && err.is_none() {
                    let key = (ns, name.to_string());
                    if let Some(first) = seen.get(&key) {
                        *err = Some(Error::DuplicateName {
                            at: e.location(),
                            namespace: ns.as_str(),
                            name: name.to_string(),
                            first: first.clone(),
                        });
                    } else {
                        seen.insert(key, e.location());
                    }
                }
            }
            for c in e.children() {
                // Elements inside a default class are templates, not named objects.
                if e.kind() == Kind::Default && c.kind() != Kind::Default {
                    continue;
                }
                walk(c, seen, err);
            }
        }
        walk(&self.root, &mut seen, &mut err);
        err.map_or(Ok(()), Err)
    }

    /// Checks what MuJoCo would put into its messages as a format string: a `%` in a name,
    /// a reference or other text (MuJoCo 3.17 formats some of its messages twice, so a
    /// class named `%n` aborts the process), and a `class` or `childclass` naming a default
    /// class the model does not define (MuJoCo's message for it is one of those).
    pub fn check_printable(&self) -> Result<()> {
        let mut classes: Vec<&str> = vec!["main"];
        self.root.visit(&mut |e| {
            if e.kind() == Kind::Default {
                classes.extend(e.get_str("class"));
            }
        });
        let mut err = None;
        self.root.visit(&mut |e| {
            if err.is_some() {
                return;
            }
            for (attr, value) in e.attrs() {
                let Value::Str(text) = value else { continue };
                let ty = e.kind().attr_type(attr);
                // File names reach MuJoCo only as the names compile gives them.
                if text.contains('%') && ty != Some(AttrType::File) {
                    err = Some(e.bad_attr(
                        attr,
                        format!("'{text}': '%' is not allowed (MuJoCo would read it as a format)"),
                    ));
                    return;
                }
                let class_ref = ty == Some(AttrType::Ref(Namespace::Class));
                if class_ref && !classes.contains(&text.as_str()) {
                    err = Some(e.bad_attr(attr, format!("unknown default class '{text}'")));
                    return;
                }
            }
        });
        err.map_or(Ok(()), Err)
    }

    /// Fixes the base directory of relative asset files that have none yet, from this
    /// model's directory and compiler settings.
    fn anchor_files(&self, root: &mut Element) {
        let (meshes, textures) = parse::asset_dirs(&self.root, &self.dir);
        root.visit_mut(&mut |e| {
            if e.asset_base().is_some() || !FILE_ATTRS.iter().any(|a| e.get(a).is_some()) {
                return;
            }
            match e.kind() {
                Kind::Mesh | Kind::Hfield => e.set_asset_base(&meshes),
                Kind::Texture => e.set_asset_base(&textures),
                _ => {}
            }
        });
    }

    /// A flattened copy of the tree in which every file attribute has been replaced by
    /// `place(source)`, and the compiler's asset directories removed.
    fn with_files_placed(
        &self,
        mut place: impl FnMut(FileSource<'_>) -> Result<String>,
    ) -> Result<Element> {
        let mut root = self.flattened_root()?;
        self.anchor_files(&mut root);
        let mut result = Ok(());
        root.visit_mut(&mut |e| {
            if e.kind() == Kind::Compiler {
                for d in ["meshdir", "texturedir", "assetdir"] {
                    e.remove(d);
                }
            }
            for a in FILE_ATTRS {
                if result.is_err() {
                    return;
                }
                let Some(Value::Str(file)) = e.get(a).cloned() else {
                    continue;
                };
                let source = match self.files.get(&file) {
                    Some(bytes) => FileSource::Memory(&file, bytes),
                    None => {
                        let p = Path::new(&file);
                        let path = if p.is_absolute() {
                            p.to_path_buf()
                        } else {
                            e.asset_base()
                                .map(Path::to_path_buf)
                                .unwrap_or_else(|| self.dir.clone())
                                .join(p)
                        };
                        if !path.is_file() {
                            result = Err(Error::MissingAsset {
                                at: e.location(),
                                attr: a.to_string(),
                                file: file.clone(),
                                resolved: path,
                            });
                            return;
                        }
                        FileSource::Disk(path)
                    }
                };
                match place(source) {
                    Ok(v) => e.put(a, Value::Str(v)),
                    Err(err) => result = Err(err),
                }
            }
        });
        result.map(|_| root)
    }

    /// Writes the model to `path`, with asset paths rewritten to resolve from the new
    /// location (files on disk stay where they are; in-memory files are written next to
    /// the model under `assets/`).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<()> {
        self.save_impl(path.as_ref(), false)
    }

    /// Writes the model to `path` and copies every file it references into `assets/` beside
    /// it, so the folder loads standalone anywhere.
    pub fn save_with_assets(&self, path: impl AsRef<Path>) -> Result<()> {
        self.save_impl(path.as_ref(), true)
    }

    fn save_impl(&self, path: &Path, copy: bool) -> Result<()> {
        let out_dir = absolute(path)
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let assets = out_dir.join("assets");
        let mut used: HashMap<String, PathBuf> = HashMap::new();
        let mut written: Vec<(PathBuf, Vec<u8>)> = Vec::new();
        let mut unique = |base: &str, origin: PathBuf| -> String {
            let (stem, ext) = match base.rfind('.') {
                Some(i) => (&base[..i], &base[i..]),
                None => (base, ""),
            };
            let mut name = base.to_string();
            let mut n = 1;
            while let Some(prev) = used.get(&name) {
                if *prev == origin {
                    break;
                }
                n += 1;
                name = format!("{stem}_{n}{ext}");
            }
            used.insert(name.clone(), origin);
            name
        };
        let root = self.with_files_placed(|source| match source {
            FileSource::Memory(key, bytes) => {
                let name = unique(&sanitize(key), PathBuf::from(format!("memory:{key}")));
                written.push((assets.join(&name), bytes.to_vec()));
                Ok(format!("assets/{name}"))
            }
            FileSource::Disk(p) if copy => {
                let abs = absolute(&p);
                let base = abs
                    .file_name()
                    .map(|f| f.to_string_lossy().to_string())
                    .unwrap_or_default();
                let name = unique(&base, abs.clone());
                let bytes =
                    dexforge_io::read(&abs, dexforge_io::MESH).map_err(|e| Error::io(&abs, e))?;
                written.push((assets.join(&name), bytes));
                Ok(format!("assets/{name}"))
            }
            FileSource::Disk(p) => Ok(relative_path(&absolute(&p), &out_dir)
                .to_string_lossy()
                .into_owned()),
        })?;
        // Every file staged first and renamed into place together: a failed write (a full
        // disk) leaves no partial folder, and the folders it created are removed.
        let failed = |e: dexforge_io::WriteError| Error::io(&e.path, e.source);
        let mut out = dexforge_io::Output::new();
        for (p, bytes) in written {
            out.stage(&p, &bytes).map_err(failed)?;
        }
        out.stage(path, write::write(&root).xml.as_bytes())
            .map_err(failed)?;
        out.commit().map_err(failed)
    }

    /// Compiles the model with MuJoCo, entirely in memory: the XML and every asset file go
    /// through MuJoCo's virtual file system. Errors name the element MuJoCo complains about
    /// and, for parsed input, its file and line.
    pub fn compile(&self) -> Result<mujoco_rs::prelude::MjModel> {
        self.check_printable()?;
        self.check_names()?;
        let mut vfs_files: Vec<(String, Vec<u8>)> = Vec::new();
        let root = self.with_files_placed(|source| {
            let n = vfs_files.len();
            let (name, bytes) = match source {
                FileSource::Memory(key, bytes) => (sanitize(key), bytes.to_vec()),
                FileSource::Disk(p) => {
                    let bytes =
                        dexforge_io::read(&p, dexforge_io::MESH).map_err(|e| Error::io(&p, e))?;
                    (
                        p.file_name()
                            .map(|f| sanitize(&f.to_string_lossy()))
                            .unwrap_or_default(),
                        bytes,
                    )
                }
            };
            let key = format!("f{n}_{name}");
            vfs_files.push((key.clone(), bytes));
            Ok(key)
        })?;
        let written = write::write(&root);
        crate::compile::load(&written, &vfs_files)
    }
}

/// Prefixes every name and every reference in `root` (default classes included).
fn scope_names(root: &mut Element, prefix: &str) {
    let is_top_default = |e: &Element| e.kind() == Kind::Default;
    // The top-level <default> is class main whether or not it says so.
    for c in root.children_mut().iter_mut().filter(|c| is_top_default(c)) {
        c.put("class", Value::from("main"));
    }
    root.visit_mut(&mut |e| {
        let kind = e.kind();
        let has_objtype = e.get("objtype").is_some();
        let has_reftype = e.get("reftype").is_some();
        for (name, value) in e.attrs_mut() {
            let scoped = match kind.attr_type(name) {
                Some(AttrType::Name(_)) => true,
                Some(AttrType::Ref(Namespace::Body)) => value.as_str() != Some("world"),
                Some(AttrType::Ref(_)) => true,
                _ => (name == "objname" && has_objtype) || (name == "refname" && has_reftype),
            };
            if let (true, Value::Str(s)) = (scoped, value) {
                if !s.is_empty() {
                    *s = format!("{prefix}{s}");
                }
            }
        }
    });
}

/// One global setting two attached models give different values.
#[derive(Debug, thiserror::Error)]
#[error("<{section}> {setting}: this model has '{mine}', the attached one '{theirs}'")]
struct SettingConflict {
    section: &'static str,
    setting: String,
    mine: String,
    theirs: String,
}

/// Merges global settings `theirs` into `mine`; differing values of one setting conflict.
fn merge_global(mine: &mut Element, theirs: &Element) -> std::result::Result<(), SettingConflict> {
    // Settings whose absence means a default that differs from common explicit values.
    let implicit = |kind: Kind, attr: &str| match (kind, attr) {
        (Kind::Compiler, "angle") => Some(Value::from("degree")),
        (Kind::Compiler, "eulerseq") => Some(Value::from("xyz")),
        _ => None,
    };
    for (name, value) in theirs.attrs() {
        let current = mine
            .get(name)
            .cloned()
            .or_else(|| implicit(mine.kind(), name));
        match current {
            Some(v) if v != *value => {
                return Err(SettingConflict {
                    section: mine.kind().tag(),
                    setting: name.to_string(),
                    mine: v.to_string(),
                    theirs: value.to_string(),
                });
            }
            Some(_) if mine.get(name).is_some() => {}
            _ => mine.put(name, value.clone()),
        }
    }
    for c in theirs.children() {
        match mine
            .children_mut()
            .iter_mut()
            .find(|m| m.kind() == c.kind() && c.kind() != Kind::Flag)
        {
            Some(m) => merge_global(m, c)?,
            None => mine.children_mut().push(c.clone()),
        }
    }
    Ok(())
}

/// After [`Mjcf::flattened`]'s re-parse, every element of the written tree names the made-up
/// file `main` and resolves files against its folder, while the elements spliced from includes
/// name their own file. The former line up one to one, in document order, with the elements of
/// `from` other than its includes: give them back their origin and their asset directory.
fn restore_provenance(from: &Element, to: &mut Element, main: &Path) {
    let mut old = Vec::new();
    from.visit(&mut |e| {
        if e.kind() != Kind::Include {
            old.push((e.kind(), e.origin().cloned(), e.asset_base_arc()));
        }
    });
    let mut old = old.into_iter();
    let mut aligned = true;
    to.visit_mut(&mut |e| {
        let written = e.origin().is_none_or(|o| &*o.file == main);
        if !aligned || !written {
            return;
        }
        match old.next() {
            Some((kind, origin, base)) if kind == e.kind() => {
                e.set_origin(origin);
                if base.is_some() {
                    e.set_asset_base_arc(base);
                }
            }
            // The writer left something out: stop rather than mislabel what follows.
            _ => aligned = false,
        }
    });
}

fn sanitize(key: &str) -> String {
    key.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '.' || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// `path` made absolute against the current directory, without touching the file system.
pub(crate) fn absolute(path: &Path) -> PathBuf {
    let p = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir().unwrap_or_default().join(path)
    };
    normalize(&p)
}

fn normalize(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
}

/// `target` relative to directory `base` (both absolute).
fn relative_path(target: &Path, base: &Path) -> PathBuf {
    let t: Vec<_> = target.components().collect();
    let b: Vec<_> = base.components().collect();
    let common = t.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..b.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths() {
        assert_eq!(
            relative_path(Path::new("/a/b/c.stl"), Path::new("/a/d")),
            PathBuf::from("../b/c.stl")
        );
        assert_eq!(
            relative_path(Path::new("/a/b/c.stl"), Path::new("/a/b")),
            PathBuf::from("c.stl")
        );
    }

    #[test]
    fn sections_are_created_in_canonical_order() {
        let mut m = Mjcf::new("x");
        m.section(Kind::Actuator);
        m.section(Kind::Worldbody);
        m.section(Kind::Asset);
        let order: Vec<_> = m.root().children().iter().map(|c| c.kind()).collect();
        assert_eq!(
            order,
            [Kind::Compiler, Kind::Asset, Kind::Worldbody, Kind::Actuator]
        );
    }
}
