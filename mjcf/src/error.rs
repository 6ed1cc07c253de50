//! Errors. Every error says what is wrong and where: the file and line for parsed input,
//! the element (kind and name) for models built in code.

use std::fmt;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Where an element came from in a parsed file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Origin {
    /// The file the element was read from.
    pub file: Arc<Path>,
    /// Its 1-based line in that file.
    pub line: u32,
}

impl fmt::Display for Origin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.file.display(), self.line)
    }
}

/// An element's place, for messages: its source position when known, and a description
/// such as `geom 'C_palm0'`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Location {
    /// Source file and line, for parsed elements.
    pub origin: Option<Origin>,
    /// The element's tag and name.
    pub element: String,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.origin {
            Some(o) => write!(f, "{o}: <{}>", self.element),
            None => write!(f, "<{}>", self.element),
        }
    }
}

/// Everything that can go wrong reading, building, writing or compiling MJCF.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The input is empty.
    #[error("{}: file is empty", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The input is not well-formed XML.
    #[error("{}:{line}: not well-formed XML: {message}", path.display())]
    Xml {
        /// The file.
        path: PathBuf,
        /// Line of the problem.
        line: u32,
        /// What the XML reader said.
        message: String,
    },
    /// The root element is not `<mujoco>` (or `<mujocoinclude>` in an included file).
    #[error("{at}: the root element must be <mujoco>, found <{found}>")]
    BadRoot {
        /// Where.
        at: Location,
        /// The tag found.
        found: String,
    },
    /// An element that MJCF does not allow here.
    #[error("{at}: unknown element <{tag}> inside <{parent}>")]
    UnknownElement {
        /// Where.
        at: Location,
        /// The offending tag.
        tag: String,
        /// The tag of the element it appears in.
        parent: String,
    },
    /// An attribute whose value does not fit its type.
    #[error("{at}: attribute '{attr}': {message}")]
    BadAttribute {
        /// Where.
        at: Location,
        /// The attribute.
        attr: String,
        /// What is wrong.
        message: String,
    },
    /// An `<include>` whose file does not exist.
    #[error("{at}: included file '{file}' not found (looked for {})", resolved.display())]
    MissingInclude {
        /// Where the include is.
        at: Location,
        /// The file attribute as written.
        file: String,
        /// The path it resolved to.
        resolved: PathBuf,
    },
    /// A file includes itself, directly or through others.
    #[error("{at}: include cycle: {chain}")]
    IncludeCycle {
        /// Where the include that closes the cycle is.
        at: Location,
        /// The files of the cycle, in order.
        chain: String,
    },
    /// A mesh, texture or height field file that does not exist.
    #[error("{at}: {attr} '{file}' not found (looked for {})", resolved.display())]
    MissingAsset {
        /// The asset element.
        at: Location,
        /// The attribute naming the file.
        attr: String,
        /// The file as written.
        file: String,
        /// The path it resolved to.
        resolved: PathBuf,
    },
    /// Elements nested deeper than the parser follows.
    #[error("{at}: elements nested more than {limit} deep")]
    TooDeep {
        /// The element at which the limit was passed.
        at: Location,
        /// The deepest nesting read.
        limit: usize,
    },
    /// A name used twice in one namespace.
    #[error("{at}: {namespace} name '{name}' is already used at {first}")]
    DuplicateName {
        /// The second use.
        at: Location,
        /// The namespace (geom, joint, ...).
        namespace: &'static str,
        /// The name.
        name: String,
        /// The first use.
        first: Location,
    },
    /// Two models cannot be combined.
    #[error("cannot attach '{child}': {message}")]
    Attach {
        /// The attached model's name.
        child: String,
        /// Why.
        message: String,
    },
    /// An element or attribute looked up by name does not exist.
    #[error("{0}")]
    NotFound(String),
    /// MuJoCo rejected the model.
    #[error("{}MuJoCo: {message}", at.as_ref().map(|a| format!("{a}: ")).unwrap_or_default())]
    Compile {
        /// The element MuJoCo named, when its message names a line.
        at: Option<Location>,
        /// MuJoCo's message.
        message: String,
    },
}

impl Error {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Shorthand for results in this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
