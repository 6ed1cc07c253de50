//! The element tree: one [`Element`] per MJCF element, attributes in a stable order.

use crate::error::{Error, Location, Origin, Result};
use crate::schema::{Kind, ORIENTATION_ATTRS};
use crate::value::Value;
use std::path::Path;
use std::sync::Arc;

/// One MJCF element: its kind, attributes (in insertion order, which the writer keeps),
/// children, and where it came from.
///
/// ```
/// use dexforge_mjcf::{Element, Kind};
/// let mut geom = Element::new(Kind::Geom);
/// geom.set("size", [0.1, 0.2]).unwrap();
/// assert!(geom.set("size", "a b").is_err()); // checked on assignment
/// assert!(geom.set("mystery", "kept").is_ok()); // unknown attributes are kept verbatim
/// ```
#[derive(Clone, Debug)]
pub struct Element {
    kind: Kind,
    attrs: Vec<(String, Value)>,
    children: Vec<Element>,
    origin: Option<Origin>,
    /// Directory that this element's relative file attributes resolve against, when fixed
    /// (set for parsed assets, so that a model moved or attached elsewhere still finds them).
    asset_base: Option<Arc<Path>>,
}

impl PartialEq for Element {
    /// Equal kinds, attributes and children; where an element came from does not matter.
    fn eq(&self, other: &Self) -> bool {
        self.kind == other.kind && self.attrs == other.attrs && self.children == other.children
    }
}

/// Orientation in any of MJCF's five forms. Setting one on an element removes the others.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Orientation {
    /// Unit quaternion (w, x, y, z).
    Quat([f64; 4]),
    /// Axis (x, y, z) and angle.
    AxisAngle([f64; 4]),
    /// Euler angles, in the compiler's `eulerseq` (default xyz).
    Euler([f64; 3]),
    /// The frame's x and y axes.
    XyAxes([f64; 6]),
    /// The frame's z axis (minimal rotation from (0, 0, 1)).
    ZAxis([f64; 3]),
}

impl Orientation {
    /// The attribute name and value of this orientation.
    pub fn attr(&self) -> (&'static str, Value) {
        match self {
            Orientation::Quat(q) => ("quat", Value::from(*q)),
            Orientation::AxisAngle(a) => ("axisangle", Value::from(*a)),
            Orientation::Euler(e) => ("euler", Value::from(*e)),
            Orientation::XyAxes(x) => ("xyaxes", Value::from(*x)),
            Orientation::ZAxis(z) => ("zaxis", Value::from(*z)),
        }
    }
}

impl Element {
    /// A new, empty element of `kind`.
    pub fn new(kind: Kind) -> Self {
        Element {
            kind,
            attrs: Vec::new(),
            children: Vec::new(),
            origin: None,
            asset_base: None,
        }
    }

    /// The element kind.
    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// The `name` attribute (for `<default>`, the `class`).
    pub fn name(&self) -> Option<&str> {
        let key = if self.kind == Kind::Default {
            "class"
        } else {
            "name"
        };
        self.get(key).and_then(Value::as_str)
    }

    /// An attribute's value.
    pub fn get(&self, attr: &str) -> Option<&Value> {
        self.attrs.iter().find(|(n, _)| n == attr).map(|(_, v)| v)
    }

    /// An attribute as text (names, references, keywords, paths).
    pub fn get_str(&self, attr: &str) -> Option<&str> {
        self.get(attr).and_then(Value::as_str)
    }

    /// An attribute as a vector of reals.
    pub fn get_reals(&self, attr: &str) -> Option<Vec<f64>> {
        self.get(attr).and_then(Value::as_reals)
    }

    /// Sets an attribute, checking the value against the schema when the attribute is
    /// known. A text value for a typed attribute is parsed. Setting one orientation form
    /// removes the others.
    pub fn set(&mut self, attr: &str, value: impl Into<Value>) -> Result<&mut Self> {
        let mut value = value.into();
        if let Some(ty) = self.kind.attr_type(attr) {
            if let Value::Str(s) = &value {
                value = Value::parse(s, ty).map_err(|message| self.bad_attr(attr, message))?;
            } else {
                value
                    .check(ty)
                    .map_err(|message| self.bad_attr(attr, message))?;
            }
        }
        if self.kind.has_pose() && ORIENTATION_ATTRS.contains(&attr) {
            self.attrs
                .retain(|(n, _)| n == attr || !ORIENTATION_ATTRS.contains(&n.as_str()));
        }
        self.put(attr, value);
        Ok(self)
    }

    /// Sets the orientation, removing any other orientation form.
    pub fn set_orientation(&mut self, o: Orientation) -> &mut Self {
        let (attr, value) = o.attr();
        self.attrs
            .retain(|(n, _)| !ORIENTATION_ATTRS.contains(&n.as_str()));
        self.put(attr, value);
        self
    }

    /// Sets an attribute without checking it (the caller guarantees the type).
    pub(crate) fn put(&mut self, attr: &str, value: Value) {
        match self.attrs.iter_mut().find(|(n, _)| n == attr) {
            Some(slot) => slot.1 = value,
            None => self.attrs.push((attr.to_string(), value)),
        }
    }

    /// Removes an attribute, returning its value.
    pub fn remove(&mut self, attr: &str) -> Option<Value> {
        let i = self.attrs.iter().position(|(n, _)| n == attr)?;
        Some(self.attrs.remove(i).1)
    }

    /// The attributes in writing order.
    pub fn attrs(&self) -> impl Iterator<Item = (&str, &Value)> {
        self.attrs.iter().map(|(n, v)| (n.as_str(), v))
    }

    pub(crate) fn attrs_mut(&mut self) -> impl Iterator<Item = (&str, &mut Value)> {
        self.attrs.iter_mut().map(|(n, v)| (n.as_str(), v))
    }

    /// The children in document order.
    pub fn children(&self) -> &[Element] {
        &self.children
    }

    /// The children, mutable.
    pub fn children_mut(&mut self) -> &mut Vec<Element> {
        &mut self.children
    }

    /// Appends a child, checking that MJCF allows it here. Returns the added child.
    pub fn push(&mut self, child: impl Into<Element>) -> Result<&mut Element> {
        let child = child.into();
        if !self.kind.allows(child.kind) {
            return Err(Error::UnknownElement {
                at: child.location(),
                tag: child.kind.tag().into(),
                parent: self.kind.tag().into(),
            });
        }
        self.children.push(child);
        Ok(self.children.last_mut().expect("just pushed"))
    }

    /// Appends a child that the type system already checked.
    pub(crate) fn push_checked(&mut self, child: Element) -> &mut Element {
        debug_assert!(
            self.kind.allows(child.kind),
            "{:?} in {:?}",
            child.kind,
            self.kind
        );
        self.children.push(child);
        self.children.last_mut().expect("just pushed")
    }

    /// Where this element came from, if it was parsed.
    pub fn origin(&self) -> Option<&Origin> {
        self.origin.as_ref()
    }

    pub(crate) fn set_origin(&mut self, origin: Option<Origin>) {
        self.origin = origin;
    }

    /// The directory this element's relative file attributes resolve against, when fixed.
    pub fn asset_base(&self) -> Option<&Path> {
        self.asset_base.as_deref()
    }

    /// Fixes the directory this element's relative file attributes resolve against.
    pub fn set_asset_base(&mut self, dir: impl AsRef<Path>) {
        self.asset_base = Some(Arc::from(dir.as_ref()));
    }

    pub(crate) fn asset_base_arc(&self) -> Option<Arc<Path>> {
        self.asset_base.clone()
    }

    pub(crate) fn set_asset_base_arc(&mut self, dir: Option<Arc<Path>>) {
        self.asset_base = dir;
    }

    /// A description of this element for messages.
    pub fn location(&self) -> Location {
        let element = match self.name() {
            Some(n) => format!("{} '{n}'", self.kind.tag()),
            None => self.kind.tag().to_string(),
        };
        Location {
            origin: self.origin.clone(),
            element,
        }
    }

    pub(crate) fn bad_attr(&self, attr: &str, message: impl std::fmt::Display) -> Error {
        Error::BadAttribute {
            at: self.location(),
            attr: attr.into(),
            message: message.to_string(),
        }
    }

    /// The first element of `kind` named `name` in this subtree (depth first, document order).
    pub fn find(&self, kind: Kind, name: &str) -> Option<&Element> {
        if self.kind == kind && self.name() == Some(name) {
            return Some(self);
        }
        self.children.iter().find_map(|c| c.find(kind, name))
    }

    /// Mutable [`Element::find`].
    pub fn find_mut(&mut self, kind: Kind, name: &str) -> Option<&mut Element> {
        if self.kind == kind && self.name() == Some(name) {
            return Some(self);
        }
        self.children
            .iter_mut()
            .find_map(|c| c.find_mut(kind, name))
    }

    /// Every element of `kind` in this subtree, in document order.
    pub fn find_all(&self, kind: Kind) -> Vec<&Element> {
        let mut out = Vec::new();
        self.visit(&mut |e| {
            if e.kind == kind {
                out.push(e)
            }
        });
        out
    }

    /// Calls `f` on this element and every descendant, in document order.
    pub fn visit<'a>(&'a self, f: &mut impl FnMut(&'a Element)) {
        f(self);
        for c in &self.children {
            c.visit(f);
        }
    }

    /// Calls `f` on this element and every descendant, in document order, mutably.
    pub fn visit_mut(&mut self, f: &mut impl FnMut(&mut Element)) {
        f(self);
        for c in &mut self.children {
            c.visit_mut(f);
        }
    }
}
