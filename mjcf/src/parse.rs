//! Reading existing MJCF files into the element tree. Includes are spliced in place (each
//! element remembers the file and line it came from); asset files are anchored to the
//! directories the compiler settings name, so the model can be written or compiled anywhere.

use crate::element::Element;
use crate::error::{Error, Location, Origin, Result};
use crate::schema::{FILE_ATTRS, Kind, root_kind};
use crate::value::Value;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Parses the MJCF file at `path` (and the files it includes) into its root element.
pub(crate) fn parse_file(path: &Path) -> Result<Element> {
    let text =
        dexforge_io::read_to_string(path, dexforge_io::MJCF).map_err(|e| Error::io(path, e))?;
    parse_text(&text, path)
}

/// Parses MJCF text; `path` names it in messages and anchors relative paths.
pub(crate) fn parse_text(text: &str, path: &Path) -> Result<Element> {
    let mut p = Parser {
        stack: vec![canonical(path)],
        depth: 0,
    };
    let mut root = Element::new(Kind::Mujoco);
    p.parse_document(text, path, &mut root, true)?;
    anchor_asset_files(&mut root, path.parent().unwrap_or(Path::new(".")));
    Ok(root)
}

/// How deep elements may nest (across includes). Real models nest a few dozen levels; the
/// element tree and the writer recurse, so a deeper file is refused before it can exhaust the
/// stack.
pub(crate) const MAX_DEPTH: usize = 256;

struct Parser {
    /// Files being parsed, outermost first, for cycle detection.
    stack: Vec<PathBuf>,
    /// Nesting depth of the element being read.
    depth: usize,
}

/// Byte offsets of line starts, so that an element's line is a binary search instead of
/// roxmltree's scan from the top of the text (which made parsing quadratic in file size).
struct Lines(Vec<usize>);

impl Lines {
    fn of(text: &str) -> Lines {
        let starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        Lines(starts)
    }

    /// The 1-based line holding byte `pos`.
    fn line(&self, pos: usize) -> u32 {
        self.0.partition_point(|&start| start <= pos) as u32
    }
}

/// What one document's elements need to say where they come from.
struct Source {
    lines: Lines,
    file: Arc<Path>,
}

fn canonical(path: &Path) -> PathBuf {
    path.canonicalize().unwrap_or_else(|_| path.to_path_buf())
}

impl Parser {
    /// Parses one document; its root's attributes and children go into `into`.
    fn parse_document(
        &mut self,
        text: &str,
        path: &Path,
        into: &mut Element,
        main: bool,
    ) -> Result<()> {
        if text.trim().is_empty() {
            return Err(Error::Empty { path: path.into() });
        }
        // roxmltree's reader recurses once per level, so the depth is checked first.
        let lines = Lines::of(text);
        if let Some(at) = too_deep(text, MAX_DEPTH.saturating_sub(self.depth) + 2) {
            return Err(Error::TooDeep {
                at: Location {
                    origin: Some(Origin {
                        file: Arc::from(path),
                        line: lines.line(at),
                    }),
                    element: "element".into(),
                },
                limit: MAX_DEPTH,
            });
        }
        let doc = roxmltree::Document::parse(text).map_err(|e| Error::Xml {
            path: path.into(),
            line: e.pos().row,
            message: e.to_string(),
        })?;
        let src = Source {
            lines,
            file: Arc::from(path),
        };
        let node = doc.root_element();
        let origin = src.origin(&node);
        let tag = node.tag_name().name();
        let ok = if main {
            tag == "mujoco"
        } else {
            root_kind(tag).is_some()
        };
        if !ok {
            return Err(Error::BadRoot {
                at: Location {
                    origin: Some(origin),
                    element: tag.into(),
                },
                found: tag.into(),
            });
        }
        if main {
            into.set_origin(Some(origin));
            read_attrs(&node, into)?;
        }
        self.parse_children(&src, &node, into)
    }

    fn parse_children(
        &mut self,
        src: &Source,
        node: &roxmltree::Node,
        parent: &mut Element,
    ) -> Result<()> {
        for child in node.children().filter(|n| n.is_element()) {
            let tag = child.tag_name().name();
            let origin = src.origin(&child);
            let Some(kind) = parent.kind().child(tag) else {
                return Err(Error::UnknownElement {
                    at: Location {
                        origin: Some(origin),
                        element: tag.into(),
                    },
                    tag: tag.into(),
                    parent: parent.kind().tag().into(),
                });
            };
            if kind == Kind::Include {
                self.include(&child, origin, parent, &src.file)?;
                continue;
            }
            if self.depth >= MAX_DEPTH {
                return Err(Error::TooDeep {
                    at: Location {
                        origin: Some(origin),
                        element: tag.into(),
                    },
                    limit: MAX_DEPTH,
                });
            }
            let mut el = Element::new(kind);
            el.set_origin(Some(origin));
            read_attrs(&child, &mut el)?;
            self.depth += 1;
            let read = self.parse_children(src, &child, &mut el);
            self.depth -= 1;
            read?;
            parent.push_checked(el);
        }
        Ok(())
    }

    fn include(
        &mut self,
        node: &roxmltree::Node,
        origin: Origin,
        parent: &mut Element,
        file: &Arc<Path>,
    ) -> Result<()> {
        let at = Location {
            origin: Some(origin),
            element: "include".into(),
        };
        let Some(name) = node.attribute("file") else {
            return Err(Error::BadAttribute {
                at,
                attr: "file".into(),
                message: "missing".into(),
            });
        };
        let dir = file.parent().unwrap_or(Path::new("."));
        let resolved = dir.join(name);
        if !resolved.is_file() {
            return Err(Error::MissingInclude {
                at,
                file: name.into(),
                resolved,
            });
        }
        let canon = canonical(&resolved);
        if let Some(i) = self.stack.iter().position(|p| *p == canon) {
            let mut chain: Vec<String> = self.stack[i..]
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            chain.push(canon.display().to_string());
            return Err(Error::IncludeCycle {
                at,
                chain: chain.join(" -> "),
            });
        }
        let text = dexforge_io::read_to_string(&resolved, dexforge_io::MJCF)
            .map_err(|e| Error::io(&resolved, e))?;
        self.stack.push(canon);
        let result = self.parse_document(&text, &resolved, parent, false);
        self.stack.pop();
        result
    }
}

/// The byte offset of the first element nested `limit` deep (the root is depth 1), if any:
/// a scan of the tags (comments, declarations, processing instructions and quoted
/// attribute values skipped) that needs no stack.
fn too_deep(text: &str, limit: usize) -> Option<usize> {
    let b = text.as_bytes();
    let (mut i, mut depth) = (0, 0usize);
    let skip_to = |from: usize, end: &str| {
        text[from..]
            .find(end)
            .map_or(b.len(), |k| from + k + end.len())
    };
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &text[i..];
        if rest.starts_with("<!--") {
            i = skip_to(i, "-->");
        } else if rest.starts_with("<![CDATA[") {
            i = skip_to(i, "]]>");
        } else if rest.starts_with("<?") {
            i = skip_to(i, "?>");
        } else if rest.starts_with("<!") {
            i = skip_to(i, ">");
        } else if rest.starts_with("</") {
            depth = depth.saturating_sub(1);
            i = skip_to(i, ">");
        } else {
            let start = i;
            // To the tag's end, past quoted values.
            let mut quote = None;
            i += 1;
            while i < b.len() {
                match (quote, b[i]) {
                    (None, b'"' | b'\'') => quote = Some(b[i]),
                    (Some(q), c) if c == q => quote = None,
                    (None, b'>') => break,
                    _ => {}
                }
                i += 1;
            }
            if b.get(i.wrapping_sub(1)) != Some(&b'/') {
                depth += 1;
                if depth >= limit {
                    return Some(start);
                }
            }
            i += 1;
        }
    }
    None
}

impl Source {
    fn origin(&self, node: &roxmltree::Node) -> Origin {
        Origin {
            file: self.file.clone(),
            line: self.lines.line(node.range().start),
        }
    }
}

fn read_attrs(node: &roxmltree::Node, el: &mut Element) -> Result<()> {
    for a in node.attributes() {
        let name = a.name();
        let value = match el.kind().attr_type(name) {
            Some(ty) => Value::parse(a.value(), ty).map_err(|m| el.bad_attr(name, m))?,
            None => Value::Str(a.value().to_string()),
        };
        el.put(name, value);
    }
    Ok(())
}

/// The directories that `<compiler>` gives for meshes and textures, relative to `model_dir`.
pub(crate) fn asset_dirs(root: &Element, model_dir: &Path) -> (PathBuf, PathBuf) {
    let mut meshdir = None;
    let mut texturedir = None;
    let mut assetdir = None;
    for c in root
        .children()
        .iter()
        .filter(|c| c.kind() == Kind::Compiler)
    {
        if let Some(d) = c.get_str("meshdir") {
            meshdir = Some(d.to_string());
        }
        if let Some(d) = c.get_str("texturedir") {
            texturedir = Some(d.to_string());
        }
        if let Some(d) = c.get_str("assetdir") {
            assetdir = Some(d.to_string());
        }
    }
    let pick = |d: Option<String>| model_dir.join(d.or(assetdir.clone()).unwrap_or_default());
    (pick(meshdir), pick(texturedir))
}

/// Gives every asset element with a relative file its fixed base directory.
fn anchor_asset_files(root: &mut Element, model_dir: &Path) {
    let (meshes, textures) = asset_dirs(root, model_dir);
    let (meshes, textures): (Arc<Path>, Arc<Path>) = (Arc::from(meshes), Arc::from(textures));
    root.visit_mut(&mut |e| {
        let has_file = FILE_ATTRS.iter().any(|a| e.get(a).is_some());
        if !has_file {
            return;
        }
        match e.kind() {
            Kind::Mesh | Kind::Hfield => e.set_asset_base_arc(Some(meshes.clone())),
            Kind::Texture => e.set_asset_base_arc(Some(textures.clone())),
            _ => {}
        }
    });
}
