//! A restricted reader of Python pickles that never executes code: it rebuilds numpy arrays,
//! lists, dicts, tuples, strings, bytes and scalars, and refuses every other global (any
//! callable a pickle names: `os.system`, `builtins.eval`, a class) and every opcode that
//! builds arbitrary objects, with an error naming the global or opcode and its byte offset.
//!
//! [`read_with`] and [`Allow::TorchModules`] also read the pickled PyTorch modules of the DAPG
//! expert policies (mjrl's `MLP` saved with a 2018 PyTorch): the few module classes named in
//! [`Allow::TorchModules`] become plain [`Value::Object`] records holding their `BUILD` state,
//! tensors become arrays, and each tensor storage, a nested legacy `torch.save` blob, is read as
//! data. Nothing is instantiated or called.
//!
//! Memo-shared containers are expanded when the value is finished; a [`budget`](read_with)
//! bounds what that expansion may hold, so a small pickle cannot claim unbounded memory.
//!
//! Written here, not taken from a crate, for a measured reason (on the DAPG door pickle,
//! protocol 3): `serde-pickle` 1.2 refuses it ("unresolved global reference", without naming
//! the global or its place), and with `replace_unresolved_globals` turns every global, an
//! `os.system` as well, into `None` and keeps only each `BUILD` state, which drops the dtype
//! name (`f8`) of every array: the element type is lost and nothing is refused.
//! `candle-core` 0.9's pickle module stops at the first array ("unknown op-code 67":
//! `SHORT_BINBYTES`, which numpy uses for array data).
//!
//! The numpy arrays are taken apart as numpy pickles them, without calling numpy:
//! `numpy.core.multiarray._reconstruct(numpy.ndarray, (0,), b'b')` makes an empty array whose
//! `BUILD` state `(version, shape, dtype, is_fortran, data)` fills it, and
//! `numpy.dtype('f8', 0, 1)` a dtype whose `BUILD` state gives the byte order. Python 2
//! strings (`BINSTRING`) read as latin-1, as `pickle.load(f, encoding='latin1')` reads them.

use crate::error::DtypeError;
use std::collections::HashMap;

/// Why a pickle could not be read: what, and at which byte of the file.
#[derive(Debug, thiserror::Error)]
#[error("byte {offset}: {message}")]
pub struct PickleError {
    /// Offset of the opcode concerned.
    pub offset: usize,
    /// What went wrong.
    pub message: String,
}

/// A numeric numpy array, in C (row-major) order.
#[derive(Clone, Debug, PartialEq)]
pub struct NdArray {
    /// The shape (empty for a numpy scalar).
    pub shape: Vec<usize>,
    /// The numpy type string: byte order then kind and size (`<f8`, `|u1`, `<i4`).
    pub dtype: String,
    /// The elements' bytes, C order.
    pub data: Vec<u8>,
}

impl NdArray {
    /// The elements as f64 (floats of 4 or 8 bytes, integers, booleans).
    pub fn to_f64(&self) -> Result<Vec<f64>, DtypeError> {
        let (order, kind, size) = split_dtype(&self.dtype)?;
        let big = order == '>';
        let mut out = Vec::with_capacity(self.data.len() / size.max(1));
        for c in self.data.chunks_exact(size) {
            let mut b = [0u8; 8];
            if big {
                // Right-align and reverse: the value in little-endian order.
                for (i, x) in c.iter().rev().enumerate() {
                    b[i] = *x;
                }
            } else {
                b[..size].copy_from_slice(c);
            }
            let sign_extend = |bits: u32| {
                let v = u64::from_le_bytes(b);
                ((v << (64 - bits)) as i64 >> (64 - bits)) as f64
            };
            out.push(match (kind, size) {
                ('f', 8) => f64::from_le_bytes(b),
                ('f', 4) => f32::from_le_bytes(b[..4].try_into().expect("4")) as f64,
                ('i', n) => sign_extend(8 * n as u32),
                ('u', _) | ('b', 1) => u64::from_le_bytes(b) as f64,
                _ => return Err(DtypeError::NotNumeric(self.dtype.clone())),
            });
        }
        Ok(out)
    }
}

/// A decoded pickle.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// `None`.
    None,
    /// A bool.
    Bool(bool),
    /// An int (within 64 bits).
    Int(i64),
    /// A float.
    Float(f64),
    /// A str.
    Str(String),
    /// bytes.
    Bytes(Vec<u8>),
    /// A list.
    List(Vec<Value>),
    /// A tuple.
    Tuple(Vec<Value>),
    /// A dict, in insertion order.
    Dict(Vec<(Value, Value)>),
    /// A numpy array (or numpy scalar, of shape `[]`), or a torch tensor's values.
    Array(NdArray),
    /// An instance of one of the classes [`Allow::TorchModules`] admits, as a plain record:
    /// its class and the state its `BUILD` gave it (`None` when it had none).
    Object {
        /// `module.Class`.
        class: String,
        /// The instance's `__dict__` (a dict), as pickled.
        state: Box<Value>,
    },
    /// A reference to a library function (`torch.tanh`), by its dotted name; never called.
    Function(String),
}

/// Which globals a pickle may name.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Allow {
    /// numpy arrays and scalars and plain Python data (the DAPG demonstration pickles).
    #[default]
    Data,
    /// Also the pickled PyTorch modules of the DAPG expert policies: the classes
    /// `mjrl.policies.gaussian_mlp.MLP`, `mjrl.utils.fc_network.FCNetwork`,
    /// `torch.nn.modules.container.ModuleList` and `torch.nn.modules.linear.Linear` (as
    /// records), `collections.OrderedDict` (a dict), torch's tensor and parameter rebuilders
    /// and legacy storages (arrays), `getattr(torch._C._VariableFunctions, name)` (a
    /// [`Value::Function`]) and the 2018 backend marker
    /// `torch.nn.backends.thnn._get_thnn_function_backend()` (`None`).
    TorchModules,
}

/// The default expansion budget of [`read_with`]: 512 MiB, counted as 32 bytes a value plus
/// the bytes of every array, string and bytes value.
pub const DEFAULT_BUDGET: usize = 512 << 20;

impl Value {
    /// The value under string key `key` of a dict.
    pub fn get(&self, key: &str) -> Option<&Value> {
        match self {
            Value::Dict(items) => items
                .iter()
                .find(|(k, _)| matches!(k, Value::Str(s) if s == key))
                .map(|(_, v)| v),
            _ => None,
        }
    }

    /// What kind of value this is, with its article, for error messages ("an int").
    pub fn kind(&self) -> &'static str {
        match self {
            Value::None => "None",
            Value::Bool(_) => "a bool",
            Value::Int(_) => "an int",
            Value::Float(_) => "a float",
            Value::Str(_) => "a str",
            Value::Bytes(_) => "bytes",
            Value::List(_) => "a list",
            Value::Tuple(_) => "a tuple",
            Value::Dict(_) => "a dict",
            Value::Array(_) => "a numpy array",
            Value::Object { .. } => "an object",
            Value::Function(_) => "a function",
        }
    }
}

/// The globals a pickle may name: numpy's array and dtype rebuilders, and the latin-1
/// encoding of Python 2 strings. Nothing they do is run; the reader does it itself.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Global {
    Reconstruct,
    Ndarray,
    Dtype,
    Scalar,
    Encode,
    /// A class admitted as a record: index into [`RECORD_CLASSES`].
    Class(usize),
    OrderedDict,
    ThnnBackend,
    Getattr,
    VariableFunctions,
    RebuildTensor,
    RebuildParameter,
    LoadFromBytes,
    /// `torch.<Kind>Storage` inside a legacy storage blob, with its numpy element type.
    Storage(&'static str),
}

/// The classes [`Allow::TorchModules`] turns into [`Value::Object`] records.
const RECORD_CLASSES: &[&str] = &[
    "mjrl.policies.gaussian_mlp.MLP",
    "mjrl.utils.fc_network.FCNetwork",
    "torch.nn.modules.container.ModuleList",
    "torch.nn.modules.linear.Linear",
];

/// What a pickle being read may name: the outer pickle's profile, or the inside of a legacy
/// torch storage blob (which names only its storage type).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Context {
    Outer(Allow),
    StorageBlob,
}

fn allowed(context: Context, module: &str, name: &str) -> Option<Global> {
    let multiarray = matches!(module, "numpy.core.multiarray" | "numpy._core.multiarray");
    if context == Context::StorageBlob {
        let dtype = match (module, name) {
            ("torch", "FloatStorage") => "<f4",
            ("torch", "DoubleStorage") => "<f8",
            ("torch", "LongStorage") => "<i8",
            ("torch", "IntStorage") => "<i4",
            ("torch", "ByteStorage") => "|u1",
            _ => return None,
        };
        return Some(Global::Storage(dtype));
    }
    let data = match (module, name) {
        (_, "_reconstruct") if multiarray => Some(Global::Reconstruct),
        (_, "scalar") if multiarray => Some(Global::Scalar),
        ("numpy", "ndarray") => Some(Global::Ndarray),
        ("numpy", "dtype") => Some(Global::Dtype),
        ("_codecs", "encode") => Some(Global::Encode),
        _ => None,
    };
    if data.is_some() || context != Context::Outer(Allow::TorchModules) {
        return data;
    }
    let dotted = format!("{module}.{name}");
    if let Some(i) = RECORD_CLASSES.iter().position(|c| *c == dotted) {
        return Some(Global::Class(i));
    }
    match (module, name) {
        ("collections", "OrderedDict") => Some(Global::OrderedDict),
        ("torch.nn.backends.thnn", "_get_thnn_function_backend") => Some(Global::ThnnBackend),
        ("builtins" | "__builtin__", "getattr") => Some(Global::Getattr),
        ("torch._C", "_VariableFunctions") => Some(Global::VariableFunctions),
        ("torch._utils", "_rebuild_tensor_v2") => Some(Global::RebuildTensor),
        ("torch._utils", "_rebuild_parameter") => Some(Global::RebuildParameter),
        ("torch.storage", "_load_from_bytes") => Some(Global::LoadFromBytes),
        _ => None,
    }
}

/// The first pickle of a legacy `torch.save` blob: protocol 2, the magic number
/// 0x1950a86a20f9469cfc6c as a 10-byte LONG1, STOP.
const LEGACY_MAGIC: &[u8] = b"\x80\x02\x8a\x0a\x6c\xfc\x9c\x46\xf9\x20\x6a\xa8\x50\x19.";

/// A value under construction; containers refer to other nodes by index, so that the memo
/// and the stack share them as Python shares objects.
#[derive(Clone, Debug)]
enum Node {
    Leaf(Value),
    List(Vec<usize>),
    Tuple(Vec<usize>),
    Dict(Vec<(usize, usize)>),
    Global(Global),
    Dtype {
        descr: String,
        order: char,
    },
    /// An array made by `_reconstruct`, waiting for its `BUILD` state.
    EmptyArray,
    Array(NdArray),
    /// A record of an admitted class; its state node once `BUILD` gave one.
    Object {
        class: usize,
        state: Option<usize>,
    },
    /// A torch storage: its elements, flat.
    Storage(NdArray),
    /// A persistent id inside a storage blob: the storage `key`, its element type and count,
    /// filled from the blob's raw data after the pickles.
    PendingStorage {
        key: String,
        dtype: &'static str,
        len: usize,
    },
}

#[derive(Clone, Copy)]
enum Item {
    Node(usize),
    Mark,
}

/// Splits `<f8` into ('<', 'f', 8); `?` (bool) is `b1`.
fn split_dtype(t: &str) -> Result<(char, char, usize), DtypeError> {
    let mut c = t.chars();
    let order = c.next().ok_or(DtypeError::Empty)?;
    let rest: String = c.collect();
    let rest = if rest == "?" { "b1".to_string() } else { rest };
    let kind = rest
        .chars()
        .next()
        .ok_or_else(|| DtypeError::NoKind(t.to_string()))?;
    let size: usize = rest[kind.len_utf8()..]
        .parse()
        .map_err(|_| DtypeError::NoSize(t.to_string()))?;
    let ok = matches!(
        (kind, size),
        ('f', 4 | 8) | ('i' | 'u', 1 | 2 | 4 | 8) | ('b', 1)
    );
    if !ok {
        return Err(DtypeError::NotNumeric(t.to_string()));
    }
    Ok((order, kind, size))
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    /// Offset of the opcode being read.
    op: usize,
    nodes: Vec<Node>,
    stack: Vec<Item>,
    memo: HashMap<u64, usize>,
    context: Context,
    /// The expansion budget, for its error message.
    budget: usize,
}

impl<'a> Reader<'a> {
    fn err(&self, m: impl Into<String>) -> PickleError {
        PickleError {
            offset: self.op,
            message: m.into(),
        }
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], PickleError> {
        if n > self.bytes.len() - self.pos {
            return Err(self.err(format!(
                "truncated: {n} bytes wanted, {} left",
                self.bytes.len() - self.pos
            )));
        }
        let s = &self.bytes[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn uint(&mut self, n: usize) -> Result<u64, PickleError> {
        let mut b = [0u8; 8];
        b[..n].copy_from_slice(self.take(n)?);
        Ok(u64::from_le_bytes(b))
    }

    fn len(&mut self, n: usize) -> Result<usize, PickleError> {
        let v = self.uint(n)?;
        usize::try_from(v).map_err(|_| self.err("length too large"))
    }

    fn line(&mut self) -> Result<String, PickleError> {
        let rest = &self.bytes[self.pos..];
        let end = rest
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| self.err("truncated: no end of line"))?;
        self.pos += end + 1;
        String::from_utf8(rest[..end].to_vec()).map_err(|_| self.err("a text line is not UTF-8"))
    }

    fn text(&mut self, n: usize) -> Result<String, PickleError> {
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|_| self.err("a str is not UTF-8"))
    }

    fn push(&mut self, n: Node) {
        self.nodes.push(n);
        self.stack.push(Item::Node(self.nodes.len() - 1));
    }

    fn push_leaf(&mut self, v: Value) {
        self.push(Node::Leaf(v));
    }

    fn pop(&mut self) -> Result<usize, PickleError> {
        match self.stack.pop() {
            Some(Item::Node(i)) => Ok(i),
            Some(Item::Mark) => Err(self.err("a mark where a value was expected")),
            None => Err(self.err("the stack is empty")),
        }
    }

    fn top(&self) -> Result<usize, PickleError> {
        match self.stack.last() {
            Some(Item::Node(i)) => Ok(*i),
            _ => Err(self.err("no value on the stack")),
        }
    }

    /// The values above the topmost mark, which is removed.
    fn pop_mark(&mut self) -> Result<Vec<usize>, PickleError> {
        let m = self
            .stack
            .iter()
            .rposition(|i| matches!(i, Item::Mark))
            .ok_or_else(|| self.err("no mark on the stack"))?;
        let items = self.stack.split_off(m + 1);
        self.stack.pop();
        Ok(items
            .into_iter()
            .map(|i| match i {
                Item::Node(n) => n,
                Item::Mark => unreachable!("the topmost mark"),
            })
            .collect())
    }

    fn memo_get(&self, k: u64) -> Result<usize, PickleError> {
        self.memo
            .get(&k)
            .copied()
            .ok_or_else(|| self.err(format!("memo entry {k} was never stored")))
    }

    fn extend_list(&mut self, items: Vec<usize>) -> Result<(), PickleError> {
        let l = self.top()?;
        match &mut self.nodes[l] {
            Node::List(v) => {
                v.extend(items);
                Ok(())
            }
            _ => Err(self.err("APPEND to something that is not a list")),
        }
    }

    fn set_items(&mut self, items: Vec<usize>) -> Result<(), PickleError> {
        if items.len() % 2 != 0 {
            return Err(self.err("SETITEMS with a key without a value"));
        }
        let d = self.top()?;
        match &mut self.nodes[d] {
            Node::Dict(v) => {
                v.extend(items.chunks(2).map(|p| (p[0], p[1])));
                Ok(())
            }
            _ => Err(self.err("SETITEM on something that is not a dict")),
        }
    }

    fn global(&mut self, module: &str, name: &str) -> Result<(), PickleError> {
        match allowed(self.context, module, name) {
            Some(g) => {
                self.push(Node::Global(g));
                Ok(())
            }
            None => {
                let accepts = match self.context {
                    Context::Outer(Allow::Data) => {
                        "numpy arrays, lists, dicts, tuples, strings, bytes and scalars"
                    }
                    Context::Outer(Allow::TorchModules) => {
                        "plain data, numpy arrays and the mjrl/torch module records and tensors of a DAPG policy"
                    }
                    Context::StorageBlob => "a torch storage type",
                };
                Err(self.err(format!(
                    "global '{module}.{name}' is refused: the restricted reader accepts only {accepts}, and never calls anything a pickle names"
                )))
            }
        }
    }

    fn tuple(&self, i: usize, what: &str) -> Result<Vec<usize>, PickleError> {
        match &self.nodes[i] {
            Node::Tuple(v) => Ok(v.clone()),
            _ => Err(self.err(format!("{what}: not a tuple"))),
        }
    }

    fn leaf(&self, i: usize) -> Option<&Value> {
        match &self.nodes[i] {
            Node::Leaf(v) => Some(v),
            _ => None,
        }
    }

    fn str_of(&self, i: usize, what: &str) -> Result<String, PickleError> {
        match self.leaf(i) {
            Some(Value::Str(s)) => Ok(s.clone()),
            _ => Err(self.err(format!("{what}: not a str"))),
        }
    }

    /// Bytes, or a latin-1 str (a Python 2 string read as latin-1).
    fn bytes_of(&self, i: usize, what: &str) -> Result<Vec<u8>, PickleError> {
        match self.leaf(i) {
            Some(Value::Bytes(b)) => Ok(b.clone()),
            Some(Value::Str(s)) => s
                .chars()
                .map(|c| u8::try_from(c as u32).ok())
                .collect::<Option<Vec<u8>>>()
                .ok_or_else(|| self.err(format!("{what}: a str beyond latin-1"))),
            _ => Err(self.err(format!("{what}: not bytes"))),
        }
    }

    fn int_of(&self, i: usize, what: &str) -> Result<i64, PickleError> {
        match self.leaf(i) {
            Some(Value::Int(v)) => Ok(*v),
            Some(Value::Bool(b)) => Ok(*b as i64),
            _ => Err(self.err(format!("{what}: not an int"))),
        }
    }

    fn dtype_of(&self, i: usize, what: &str) -> Result<String, PickleError> {
        match &self.nodes[i] {
            Node::Dtype { descr, order } => Ok(format!("{order}{descr}")),
            _ => Err(self.err(format!("{what}: not a numpy dtype"))),
        }
    }

    fn reduce(&mut self) -> Result<(), PickleError> {
        let args = self.pop()?;
        let f = self.pop()?;
        let Node::Global(g) = self.nodes[f] else {
            return Err(self.err("REDUCE calls something that is not an allowed global"));
        };
        let a = self.tuple(args, "REDUCE arguments")?;
        let node = match (g, a.as_slice()) {
            (Global::Reconstruct, [cls, _shape, _code]) => {
                if !matches!(self.nodes[*cls], Node::Global(Global::Ndarray)) {
                    return Err(self.err("_reconstruct of something other than numpy.ndarray"));
                }
                Node::EmptyArray
            }
            (Global::Dtype, [descr, ..]) => {
                let descr = self.str_of(*descr, "numpy.dtype's type")?;
                // Checked here so that a refused dtype is named where it appears.
                split_dtype(&format!("|{descr}")).map_err(|m| self.err(m.to_string()))?;
                Node::Dtype { descr, order: '|' }
            }
            (Global::Scalar, [dtype, data]) => {
                let dtype = self.dtype_of(*dtype, "numpy scalar")?;
                let data = self.bytes_of(*data, "numpy scalar data")?;
                self.array(vec![], dtype, data, false)?
            }
            (Global::Encode, [s, enc]) => {
                let enc = self.str_of(*enc, "_codecs.encode's encoding")?;
                if !matches!(enc.as_str(), "latin1" | "latin-1") {
                    return Err(self.err(format!("_codecs.encode to '{enc}' is refused")));
                }
                Node::Leaf(Value::Bytes(self.bytes_of(*s, "_codecs.encode's str")?))
            }
            (Global::OrderedDict, []) => Node::Dict(vec![]),
            // The 2018 module backend: a marker with nothing in it.
            (Global::ThnnBackend, []) => Node::Leaf(Value::None),
            (Global::Getattr, [owner, name]) => {
                if !matches!(self.nodes[*owner], Node::Global(Global::VariableFunctions)) {
                    return Err(self.err(
                        "getattr is accepted only on torch._C._VariableFunctions (a torch function)",
                    ));
                }
                let name = self.str_of(*name, "getattr's attribute")?;
                Node::Leaf(Value::Function(format!("torch.{name}")))
            }
            (Global::LoadFromBytes, [blob]) => {
                let blob = self.bytes_of(*blob, "torch storage bytes")?;
                let at = self.op;
                Node::Storage(legacy_storage(&blob).map_err(|e| PickleError {
                    offset: at,
                    message: format!(
                        "the legacy torch storage blob here, at its byte {}: {}",
                        e.offset, e.message
                    ),
                })?)
            }
            (Global::RebuildTensor, [storage, offset, size, stride, ..]) => {
                self.tensor(*storage, *offset, *size, *stride)?
            }
            (Global::RebuildParameter, [tensor, ..]) => match &self.nodes[*tensor] {
                Node::Array(a) => Node::Array(a.clone()),
                _ => return Err(self.err("_rebuild_parameter of something that is not a tensor")),
            },
            (g, a) => {
                return Err(self.err(format!(
                    "{g:?} called with {} arguments is refused",
                    a.len()
                )));
            }
        };
        self.push(node);
        Ok(())
    }

    /// `_rebuild_tensor_v2(storage, offset, size, stride, ...)`: the tensor's elements gathered
    /// from the storage in C order, each index checked against the storage.
    fn tensor(
        &self,
        storage: usize,
        offset: usize,
        size: usize,
        stride: usize,
    ) -> Result<Node, PickleError> {
        let Node::Storage(st) = &self.nodes[storage] else {
            return Err(self.err("_rebuild_tensor_v2 of something that is not a torch storage"));
        };
        let dims = |i: usize, what: &str| -> Result<Vec<usize>, PickleError> {
            self.tuple(i, what)?
                .into_iter()
                .map(|j| {
                    let v = self.int_of(j, what)?;
                    usize::try_from(v).map_err(|_| self.err(format!("{what}: a negative value")))
                })
                .collect()
        };
        let shape = dims(size, "tensor size")?;
        let strides = dims(stride, "tensor stride")?;
        let offset = usize::try_from(self.int_of(offset, "tensor storage offset")?)
            .map_err(|_| self.err("a negative tensor storage offset"))?;
        if strides.len() != shape.len() {
            return Err(self.err(format!(
                "tensor size {shape:?} and stride {strides:?} differ in length"
            )));
        }
        let (_, _, elem) = split_dtype(&st.dtype).map_err(|m| self.err(m.to_string()))?;
        let have = st.data.len() / elem;
        let n: usize = shape.iter().product();
        if n > 0 {
            // The furthest element read must lie inside the storage.
            let last = shape
                .iter()
                .zip(&strides)
                .try_fold(offset, |acc, (&d, &s)| {
                    acc.checked_add((d - 1).checked_mul(s)?)
                });
            if last.is_none_or(|l| l >= have) {
                return Err(self.err(format!(
                    "tensor of size {shape:?}, stride {strides:?} and offset {offset} reaches past its storage of {have} elements"
                )));
            }
        }
        let mut data = Vec::with_capacity(n * elem);
        let mut idx = vec![0usize; shape.len()];
        for _ in 0..n {
            let at = offset + idx.iter().zip(&strides).map(|(i, s)| i * s).sum::<usize>();
            data.extend_from_slice(&st.data[at * elem..(at + 1) * elem]);
            for d in (0..shape.len()).rev() {
                idx[d] += 1;
                if idx[d] < shape[d] {
                    break;
                }
                idx[d] = 0;
            }
        }
        Ok(Node::Array(NdArray {
            shape,
            dtype: st.dtype.clone(),
            data,
        }))
    }

    /// `NEWOBJ` of an admitted class with no arguments: an empty record.
    fn newobj(&mut self) -> Result<(), PickleError> {
        let below = self.stack.len().checked_sub(2).map(|i| self.stack[i]);
        let class = match below {
            Some(Item::Node(n)) => match self.nodes[n] {
                Node::Global(Global::Class(c)) => Some(c),
                _ => None,
            },
            _ => None,
        };
        let Some(class) = class else {
            return Err(self.err(
                "opcode NEWOBJ is refused: it makes arbitrary objects (only the admitted module classes become records)",
            ));
        };
        let args = self.pop()?;
        self.pop()?;
        if !self.tuple(args, "NEWOBJ arguments")?.is_empty() {
            return Err(self.err(format!(
                "NEWOBJ of {} with arguments is refused",
                RECORD_CLASSES[class]
            )));
        }
        self.push(Node::Object { class, state: None });
        Ok(())
    }

    /// `BINPERSID` inside a storage blob: `('storage', type, key, location, size, view)`.
    fn persistent_id(&mut self) -> Result<(), PickleError> {
        if self.context != Context::StorageBlob {
            return Err(self.err(
                "opcode BINPERSID is refused: it makes arbitrary objects (persistent ids are read only inside a torch storage blob)",
            ));
        }
        let pid = self.pop()?;
        let t = self.tuple(pid, "persistent id")?;
        let [tag, ty, key, _location, size, view] = t.as_slice() else {
            return Err(self.err("persistent id is not (tag, type, key, location, size, view)"));
        };
        if self.str_of(*tag, "persistent id tag")? != "storage" {
            return Err(self.err("a persistent id that is not a storage"));
        }
        let Node::Global(Global::Storage(dtype)) = self.nodes[*ty] else {
            return Err(self.err("persistent id without a torch storage type"));
        };
        if !matches!(self.leaf(*view), Some(Value::None)) {
            return Err(self.err("storage views are refused"));
        }
        let key = self.str_of(*key, "storage key")?;
        let len = usize::try_from(self.int_of(*size, "storage size")?)
            .map_err(|_| self.err("a negative storage size"))?;
        self.push(Node::PendingStorage { key, dtype, len });
        Ok(())
    }

    /// An array from its parts, checked: the data fills the shape exactly.
    fn array(
        &self,
        shape: Vec<usize>,
        dtype: String,
        data: Vec<u8>,
        fortran: bool,
    ) -> Result<Node, PickleError> {
        let (_, _, size) = split_dtype(&dtype).map_err(|m| self.err(m.to_string()))?;
        let n: usize = shape.iter().product();
        if data.len() != n * size {
            return Err(self.err(format!(
                "array of shape {shape:?} and dtype {dtype} needs {} bytes, has {}",
                n * size,
                data.len()
            )));
        }
        let data = if fortran && shape.len() > 1 {
            // Column-major to row-major: element (i0, i1, ...) sits at i0 + s0 * (i1 + ...).
            let mut out = Vec::with_capacity(data.len());
            let mut idx = vec![0usize; shape.len()];
            for _ in 0..n {
                let mut off = 0;
                for d in (0..shape.len()).rev() {
                    off = off * shape[d] + idx[d];
                }
                out.extend_from_slice(&data[off * size..(off + 1) * size]);
                for d in (0..shape.len()).rev() {
                    idx[d] += 1;
                    if idx[d] < shape[d] {
                        break;
                    }
                    idx[d] = 0;
                }
            }
            out
        } else {
            data
        };
        Ok(Node::Array(NdArray { shape, dtype, data }))
    }

    fn build(&mut self) -> Result<(), PickleError> {
        let state = self.pop()?;
        let obj = self.top()?;
        let s = match self.nodes[obj] {
            Node::Object { .. } => Vec::new(),
            _ => self.tuple(state, "BUILD state")?,
        };
        match self.nodes[obj] {
            Node::Dtype { .. } => {
                // (version, byte order, subarray, names, fields, elsize, alignment, flags[, metadata])
                if s.len() < 5 {
                    return Err(self.err("numpy dtype state too short"));
                }
                let order = self.str_of(s[1], "numpy dtype byte order")?;
                let structured = s[2..5]
                    .iter()
                    .any(|i| !matches!(self.leaf(*i), Some(Value::None)));
                if structured {
                    return Err(self.err("structured numpy dtypes are refused"));
                }
                let order = match order.as_str() {
                    "<" | ">" | "|" => order.chars().next().expect("one char"),
                    "=" => '<',
                    o => return Err(self.err(format!("numpy byte order '{o}'"))),
                };
                if let Node::Dtype { order: o, .. } = &mut self.nodes[obj] {
                    *o = order;
                }
            }
            Node::EmptyArray => {
                // (version, shape, dtype, is_fortran, data), or without the version.
                let s = if s.len() == 5 { &s[1..] } else { &s[..] };
                let [shape, dtype, fortran, data] = s else {
                    return Err(self.err("numpy array state is not (shape, dtype, fortran, data)"));
                };
                let shape = self
                    .tuple(*shape, "numpy array shape")?
                    .into_iter()
                    .map(|i| {
                        let v = self.int_of(i, "numpy array shape")?;
                        usize::try_from(v).map_err(|_| self.err("a negative array dimension"))
                    })
                    .collect::<Result<Vec<_>, _>>()?;
                let dtype = self.dtype_of(*dtype, "numpy array dtype")?;
                let fortran = self.int_of(*fortran, "numpy array order flag")? != 0;
                let data = self.bytes_of(*data, "numpy array data")?;
                self.nodes[obj] = self.array(shape, dtype, data, fortran)?;
            }
            Node::Object { class, state: None } => {
                if !matches!(self.nodes[state], Node::Dict(_)) {
                    return Err(self.err(format!(
                        "BUILD state of {} is not a dict",
                        RECORD_CLASSES[class]
                    )));
                }
                self.nodes[obj] = Node::Object {
                    class,
                    state: Some(state),
                };
            }
            _ => {
                return Err(self.err(
                    "BUILD is refused on anything but a numpy array or dtype, or once on an admitted module record (it would set an object's state)",
                ));
            }
        }
        Ok(())
    }

    /// One opcode; true at STOP.
    fn step(&mut self) -> Result<bool, PickleError> {
        self.op = self.pos;
        let op = self.take(1)?[0];
        match op {
            0x80 => {
                let p = self.take(1)?[0];
                if p > 5 {
                    return Err(self.err(format!("pickle protocol {p} is unknown")));
                }
            }
            0x95 => {
                self.take(8)?;
            }
            b'.' => return Ok(true),
            b'(' => self.stack.push(Item::Mark),
            b')' => self.push(Node::Tuple(vec![])),
            b']' => self.push(Node::List(vec![])),
            b'}' => self.push(Node::Dict(vec![])),
            b'a' => {
                let v = self.pop()?;
                self.extend_list(vec![v])?;
            }
            b'e' => {
                let items = self.pop_mark()?;
                self.extend_list(items)?;
            }
            b's' => {
                let v = self.pop()?;
                let k = self.pop()?;
                self.set_items(vec![k, v])?;
            }
            b'u' => {
                let items = self.pop_mark()?;
                self.set_items(items)?;
            }
            b't' => {
                let items = self.pop_mark()?;
                self.push(Node::Tuple(items));
            }
            0x85..=0x87 => {
                let n = (op - 0x84) as usize;
                let mut items = (0..n).map(|_| self.pop()).collect::<Result<Vec<_>, _>>()?;
                items.reverse();
                self.push(Node::Tuple(items));
            }
            b'l' => {
                let items = self.pop_mark()?;
                self.push(Node::List(items));
            }
            b'd' => {
                let items = self.pop_mark()?;
                self.push(Node::Dict(vec![]));
                self.set_items(items)?;
            }
            b'q' | b'r' | 0x94 | b'p' => {
                let k = match op {
                    b'q' => self.uint(1)?,
                    b'r' => self.uint(4)?,
                    b'p' => {
                        let l = self.line()?;
                        l.parse().map_err(|_| self.err(format!("PUT key '{l}'")))?
                    }
                    _ => self.memo.len() as u64,
                };
                let t = self.top()?;
                self.memo.insert(k, t);
            }
            b'h' | b'j' | b'g' => {
                let k = match op {
                    b'h' => self.uint(1)?,
                    b'j' => self.uint(4)?,
                    _ => {
                        let l = self.line()?;
                        l.parse().map_err(|_| self.err(format!("GET key '{l}'")))?
                    }
                };
                let i = self.memo_get(k)?;
                self.stack.push(Item::Node(i));
            }
            b'J' => {
                let v = i32::from_le_bytes(self.take(4)?.try_into().expect("4"));
                self.push_leaf(Value::Int(v as i64));
            }
            b'K' => {
                let v = self.uint(1)?;
                self.push_leaf(Value::Int(v as i64));
            }
            b'M' => {
                let v = self.uint(2)?;
                self.push_leaf(Value::Int(v as i64));
            }
            0x8a => {
                let n = self.len(1)?;
                if n > 8 {
                    return Err(self.err("an int beyond 64 bits"));
                }
                let b = self.take(n)?;
                let neg = b.last().is_some_and(|x| x & 0x80 != 0);
                let mut w = [if neg { 0xff } else { 0 }; 8];
                w[..n].copy_from_slice(b);
                self.push_leaf(Value::Int(i64::from_le_bytes(w)));
            }
            b'I' | b'L' => {
                let l = self.line()?;
                let t = l.trim_end_matches('L');
                let v = match t {
                    "00" => Value::Bool(false),
                    "01" => Value::Bool(true),
                    _ => Value::Int(t.parse().map_err(|_| self.err(format!("int '{l}'")))?),
                };
                self.push_leaf(v);
            }
            b'G' => {
                let v = f64::from_be_bytes(self.take(8)?.try_into().expect("8"));
                self.push_leaf(Value::Float(v));
            }
            b'F' => {
                let l = self.line()?;
                let v = l.parse().map_err(|_| self.err(format!("float '{l}'")))?;
                self.push_leaf(Value::Float(v));
            }
            b'N' => self.push_leaf(Value::None),
            0x88 => self.push_leaf(Value::Bool(true)),
            0x89 => self.push_leaf(Value::Bool(false)),
            b'X' | 0x8c | 0x8d => {
                let n = match op {
                    b'X' => self.len(4)?,
                    0x8c => self.len(1)?,
                    _ => self.len(8)?,
                };
                let s = self.text(n)?;
                self.push_leaf(Value::Str(s));
            }
            b'C' | b'B' | 0x8e => {
                let n = match op {
                    b'C' => self.len(1)?,
                    b'B' => self.len(4)?,
                    _ => self.len(8)?,
                };
                let b = self.take(n)?.to_vec();
                self.push_leaf(Value::Bytes(b));
            }
            b'U' | b'T' => {
                let n = if op == b'U' {
                    self.len(1)?
                } else {
                    self.len(4)?
                };
                let s = self.take(n)?.iter().map(|&b| b as char).collect();
                self.push_leaf(Value::Str(s));
            }
            b'c' => {
                let module = self.line()?;
                let name = self.line()?;
                self.global(&module, &name)?;
            }
            0x93 => {
                let name = self.pop()?;
                let module = self.pop()?;
                let (module, name) = (
                    self.str_of(module, "STACK_GLOBAL module")?,
                    self.str_of(name, "STACK_GLOBAL name")?,
                );
                self.global(&module, &name)?;
            }
            b'R' => self.reduce()?,
            b'b' => self.build()?,
            0x81 => self.newobj()?,
            b'Q' => self.persistent_id()?,
            b'i' | b'o' | 0x92 | b'P' | 0x82..=0x84 => {
                let name = match op {
                    b'i' => "INST",
                    b'o' => "OBJ",
                    0x92 => "NEWOBJ_EX",
                    b'P' => "PERSID",
                    _ => "EXT",
                };
                return Err(self.err(format!(
                    "opcode {name} is refused: it makes arbitrary objects"
                )));
            }
            _ => return Err(self.err(format!("unknown or unsupported opcode 0x{op:02x}"))),
        }
        Ok(false)
    }

    /// The finished value of node `i`; `depth` guards against self-referencing containers,
    /// `left` is what the expansion may still hold (see [`DEFAULT_BUDGET`]).
    fn value(&self, i: usize, depth: usize, left: &mut usize) -> Result<Value, PickleError> {
        if depth > 200 {
            return Err(self.err("nested more than 200 deep (or refers to itself)"));
        }
        let bytes = match &self.nodes[i] {
            Node::Leaf(Value::Str(s)) => s.len(),
            Node::Leaf(Value::Bytes(b)) => b.len(),
            Node::Array(a) | Node::Storage(a) => a.data.len(),
            _ => 0,
        };
        let cost = 32 + bytes;
        if cost > *left {
            return Err(self.err(format!(
                "the pickle expands past the reader's budget of {} (memo-shared containers repeated over and over); nothing more is read",
                if self.budget >= 1 << 20 {
                    format!("{} MiB", self.budget >> 20)
                } else {
                    format!("{} KiB", self.budget >> 10)
                }
            )));
        }
        *left -= cost;
        let all = |v: &[usize], left: &mut usize| {
            v.iter()
                .map(|&j| self.value(j, depth + 1, left))
                .collect::<Result<Vec<_>, _>>()
        };
        Ok(match &self.nodes[i] {
            Node::Leaf(v) => v.clone(),
            Node::List(v) => Value::List(all(v, left)?),
            Node::Tuple(v) => Value::Tuple(all(v, left)?),
            Node::Dict(v) => {
                let mut items = Vec::with_capacity(v.len());
                for &(k, x) in v {
                    items.push((
                        self.value(k, depth + 1, left)?,
                        self.value(x, depth + 1, left)?,
                    ));
                }
                Value::Dict(items)
            }
            Node::Array(a) | Node::Storage(a) => Value::Array(a.clone()),
            Node::Object { class, state } => Value::Object {
                class: RECORD_CLASSES[*class].to_string(),
                state: Box::new(match state {
                    Some(s) => self.value(*s, depth + 1, left)?,
                    None => Value::None,
                }),
            },
            Node::EmptyArray => return Err(self.err("a numpy array without its state")),
            Node::Global(g) => return Err(self.err(format!("a bare global {g:?} in the data"))),
            Node::Dtype { .. } => return Err(self.err("a bare numpy dtype in the data")),
            Node::PendingStorage { .. } => {
                return Err(self.err("a storage persistent id outside a storage blob"));
            }
        })
    }

    fn new(bytes: &'a [u8], context: Context, budget: usize) -> Reader<'a> {
        Reader {
            bytes,
            pos: 0,
            op: 0,
            nodes: Vec::new(),
            stack: Vec::new(),
            memo: HashMap::new(),
            context,
            budget,
        }
    }

    /// Reads one pickle from the current position to its STOP; returns its top node. The
    /// stack and memo start empty, as for every pickle.
    fn run(&mut self) -> Result<usize, PickleError> {
        self.stack.clear();
        self.memo.clear();
        loop {
            if self.pos >= self.bytes.len() {
                self.op = self.pos;
                return Err(self.err("truncated: the pickle ends before STOP"));
            }
            if self.step()? {
                break;
            }
        }
        self.pop()
    }
}

/// Decodes a pickle of plain data and numpy arrays ([`Allow::Data`]), with the default
/// budget. Nothing in the pickle is executed.
pub fn read(bytes: &[u8]) -> Result<Value, PickleError> {
    read_with(bytes, Allow::Data, DEFAULT_BUDGET)
}

/// Decodes a pickle, accepting what `allow` admits and refusing everything else (see the
/// module documentation); the finished value may hold at most `budget` bytes (32 a value plus
/// the bytes of arrays, strings and bytes). Nothing in the pickle is executed.
pub fn read_with(bytes: &[u8], allow: Allow, budget: usize) -> Result<Value, PickleError> {
    let mut r = Reader::new(bytes, Context::Outer(allow), budget);
    let top = r.run()?;
    let mut left = budget;
    r.value(top, 0, &mut left)
}

/// The elements of a legacy `torch.save` blob of one storage, as `torch.storage.
/// _load_from_bytes` would load it, without running anything: five pickles (the magic
/// number, the protocol version 1001, the system info, the storage as a persistent id, the
/// list of storage keys) followed, per key, by the element count (8 bytes, little-endian) and
/// the elements.
fn legacy_storage(blob: &[u8]) -> Result<NdArray, PickleError> {
    let mut r = Reader::new(blob, Context::StorageBlob, DEFAULT_BUDGET);
    if !blob.starts_with(LEGACY_MAGIC) {
        return Err(r.err("not a legacy torch.save blob: its magic number is missing"));
    }
    r.pos = LEGACY_MAGIC.len();
    let version = r.run()?;
    if r.int_of(version, "the protocol version")? != 1001 {
        return Err(r.err("legacy torch.save protocol version is not 1001"));
    }
    let info = r.run()?;
    let mut left = DEFAULT_BUDGET;
    let info = r.value(info, 0, &mut left)?;
    if info.get("little_endian") != Some(&Value::Bool(true)) {
        return Err(r.err("the storage was saved on a big-endian machine: refused"));
    }
    let top = r.run()?;
    let Node::PendingStorage { key, dtype, len } = r.nodes[top].clone() else {
        return Err(r.err("the blob holds something other than one storage"));
    };
    let keys = r.run()?;
    let keys = r.value(keys, 0, &mut left)?;
    if keys != Value::List(vec![Value::Str(key.clone())]) {
        return Err(r.err(format!("the blob's key list is not ['{key}']")));
    }
    r.op = r.pos;
    let count = r.len(8)?;
    if count != len {
        return Err(r.err(format!(
            "storage '{key}' holds {count} elements, its persistent id says {len}"
        )));
    }
    let (_, _, elem) = split_dtype(dtype).map_err(|m| r.err(m.to_string()))?;
    let n = count
        .checked_mul(elem)
        .ok_or_else(|| r.err("storage size overflows"))?;
    let data = r.take(n)?.to_vec();
    if r.pos != blob.len() {
        r.op = r.pos;
        return Err(r.err(format!(
            "{} bytes after the storage's data",
            blob.len() - r.pos
        )));
    }
    Ok(NdArray {
        shape: vec![count],
        dtype: dtype.to_string(),
        data,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_global_that_would_run_code_is_refused_with_its_name_and_offset() {
        // cos\nsystem\n(S'echo pwned'\ntR.  (protocol 0: os.system('echo pwned'))
        let evil = b"cos\nsystem\n(S'echo pwned'\ntR.";
        let e = read(evil).unwrap_err();
        assert_eq!(e.offset, 0);
        assert!(
            e.to_string().contains("global 'os.system' is refused"),
            "{e}"
        );
        // The same through STACK_GLOBAL (protocol 4), after a frame and two strings.
        let mut p4 = vec![0x80, 4, 0x95];
        p4.extend_from_slice(&20u64.to_le_bytes());
        p4.extend_from_slice(b"\x8c\x08builtins\x8c\x04eval\x93");
        let e = read(&p4).unwrap_err();
        assert!(e.to_string().contains("'builtins.eval' is refused"), "{e}");
        assert_eq!(e.offset, 27, "{e}");
    }

    #[test]
    fn object_building_opcodes_and_state_on_plain_values_are_refused() {
        let e = read(b"\x80\x02]q\x00\x81.").unwrap_err();
        assert!(e.to_string().contains("NEWOBJ is refused"), "{e}");
        // BUILD on a list would set an object's state.
        let e = read(b"\x80\x02](tb.").unwrap_err();
        assert!(e.to_string().contains("BUILD is refused"), "{e}");
        let e = read(b"\x80\x02]").unwrap_err();
        assert!(e.to_string().contains("ends before STOP"), "{e}");
    }

    #[test]
    fn plain_values_and_a_fortran_ordered_array_decode() {
        // {'a': [1, -2, 3.5, None, True], 'b': (b'xy', 'z')} in protocol 2.
        let mut p = b"\x80\x02}q\x00(X\x01\x00\x00\x00a]q\x01(K\x01J\xfe\xff\xff\xffG".to_vec();
        p.extend_from_slice(&3.5f64.to_be_bytes());
        p.extend_from_slice(b"N\x88eX\x01\x00\x00\x00bC\x02xyX\x01\x00\x00\x00z\x86u.");
        let v = read(&p).unwrap();
        assert_eq!(
            v.get("a"),
            Some(&Value::List(vec![
                Value::Int(1),
                Value::Int(-2),
                Value::Float(3.5),
                Value::None,
                Value::Bool(true)
            ]))
        );
        assert_eq!(
            v.get("b"),
            Some(&Value::Tuple(vec![
                Value::Bytes(b"xy".to_vec()),
                Value::Str("z".into())
            ]))
        );
        // np.asfortranarray([[1, 2, 3], [4, 5, 6]], dtype='<i4'), as numpy pickles it.
        let mut p = b"\x80\x03cnumpy.core.multiarray\n_reconstruct\ncnumpy\nndarray\nK\x00\x85C\x01b\x87R(K\x01K\x02K\x03\x86cnumpy\ndtype\nX\x02\x00\x00\x00i4K\x00K\x01\x87R(K\x03X\x01\x00\x00\x00<NNNJ\xff\xff\xff\xffJ\xff\xff\xff\xffK\x00tb\x88C\x18".to_vec();
        for x in [1i32, 4, 2, 5, 3, 6] {
            p.extend_from_slice(&x.to_le_bytes());
        }
        p.extend_from_slice(b"tb.");
        let Value::Array(a) = read(&p).unwrap() else {
            panic!("not an array")
        };
        assert_eq!(
            (a.shape.as_slice(), a.dtype.as_str()),
            ([2, 3].as_slice(), "<i4")
        );
        assert_eq!(a.to_f64().unwrap(), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }
}
