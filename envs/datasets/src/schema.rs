//! The one description of a dataset's columns: each feature's key, dtype, per-step shape and
//! (optionally) the names of its components, declared once and shared by the writer
//! ([`EpisodeBuffer`]), the store ([`crate::Dataset`]) and the LeRobot exporter. Every frame
//! appended is checked against it, as LeRobot checks frames against its features.

use std::collections::BTreeMap;

use crate::error::{DatasetError, FrameError, NotStorable, SchemaError, UnknownChoice};

/// Element type of a feature: the numeric dtypes of numpy and zarr.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dtype {
    /// Booleans (`|b1`).
    Bool,
    /// 8-bit signed integers (`|i1`).
    Int8,
    /// 16-bit signed integers (`<i2`).
    Int16,
    /// 32-bit signed integers (`<i4`).
    Int32,
    /// 64-bit signed integers (`<i8`).
    Int64,
    /// Bytes (`|u1`; camera images are H x W x 3 of them).
    Uint8,
    /// 16-bit unsigned integers (`<u2`).
    Uint16,
    /// 32-bit unsigned integers (`<u4`).
    Uint32,
    /// 64-bit unsigned integers (`<u8`).
    Uint64,
    /// Single-precision reals (`<f4`).
    Float32,
    /// Double-precision reals (`<f8`).
    Float64,
}

impl Dtype {
    /// The zarr v2 (numpy) type string, little-endian.
    pub fn zarr(self) -> &'static str {
        match self {
            Dtype::Bool => "|b1",
            Dtype::Int8 => "|i1",
            Dtype::Int16 => "<i2",
            Dtype::Int32 => "<i4",
            Dtype::Int64 => "<i8",
            Dtype::Uint8 => "|u1",
            Dtype::Uint16 => "<u2",
            Dtype::Uint32 => "<u4",
            Dtype::Uint64 => "<u8",
            Dtype::Float32 => "<f4",
            Dtype::Float64 => "<f8",
        }
    }

    /// The zarr v3 (and numpy) name: `bool`, `int8` ... `float64`.
    pub fn name(self) -> &'static str {
        match self {
            Dtype::Bool => "bool",
            Dtype::Int8 => "int8",
            Dtype::Int16 => "int16",
            Dtype::Int32 => "int32",
            Dtype::Int64 => "int64",
            Dtype::Uint8 => "uint8",
            Dtype::Uint16 => "uint16",
            Dtype::Uint32 => "uint32",
            Dtype::Uint64 => "uint64",
            Dtype::Float32 => "float32",
            Dtype::Float64 => "float64",
        }
    }

    /// True for the dtypes whose values are held as reals in a [`Column::F64`] (every dtype
    /// but bytes).
    pub fn is_real(self) -> bool {
        self != Dtype::Uint8
    }

    /// Whether `x` can be stored in this dtype without changing its meaning: booleans are 0
    /// or 1, integers whole and in range, reals finite (float32 rounds, within its range).
    pub fn check(self, x: f64) -> Result<(), NotStorable> {
        let whole = |lo: f64, hi: f64| {
            if x.fract() == 0.0 && x >= lo && x <= hi {
                Ok(())
            } else {
                Err(NotStorable::NotWhole {
                    value: x,
                    dtype: self.name(),
                    lo,
                    hi,
                })
            }
        };
        match self {
            Dtype::Bool if x == 0.0 || x == 1.0 => Ok(()),
            Dtype::Bool => Err(NotStorable::NotBool(x)),
            Dtype::Int8 => whole(i8::MIN as f64, i8::MAX as f64),
            Dtype::Int16 => whole(i16::MIN as f64, i16::MAX as f64),
            Dtype::Int32 => whole(i32::MIN as f64, i32::MAX as f64),
            Dtype::Int64 => whole(-(2f64.powi(63)), 2f64.powi(63) - 1024.0),
            Dtype::Uint8 => whole(0.0, 255.0),
            Dtype::Uint16 => whole(0.0, u16::MAX as f64),
            Dtype::Uint32 => whole(0.0, u32::MAX as f64),
            Dtype::Uint64 => whole(0.0, 2f64.powi(64) - 2048.0),
            Dtype::Float32 if x.is_finite() && (x as f32).is_finite() => Ok(()),
            Dtype::Float32 if x.is_finite() => Err(NotStorable::BeyondFloat32(x)),
            Dtype::Float32 | Dtype::Float64 if x.is_finite() => Ok(()),
            Dtype::Float32 | Dtype::Float64 => Err(NotStorable::NotFinite(x)),
        }
    }
}

/// The dtype a recording stores its reals in (observations, actions, rewards): float32, as
/// Diffusion Policy and LeRobot store them (the default), or float64. Flags are bool and the
/// simulator state float64 either way.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Reals {
    /// Single precision.
    #[default]
    Float32,
    /// Double precision.
    Float64,
}

impl Reals {
    /// The dtype the reals are stored in.
    pub fn dtype(self) -> Dtype {
        match self {
            Reals::Float32 => Dtype::Float32,
            Reals::Float64 => Dtype::Float64,
        }
    }

    /// The choice a stored dtype makes: float64 for float64, float32 for anything else that
    /// rounds reals (float32 itself).
    pub fn of(dtype: Dtype) -> Option<Reals> {
        match dtype {
            Dtype::Float32 => Some(Reals::Float32),
            Dtype::Float64 => Some(Reals::Float64),
            _ => None,
        }
    }
}

impl std::str::FromStr for Reals {
    type Err = UnknownChoice;
    fn from_str(s: &str) -> Result<Self, UnknownChoice> {
        match s {
            "float32" => Ok(Reals::Float32),
            "float64" => Ok(Reals::Float64),
            _ => Err(UnknownChoice {
                what: "dtype",
                got: s.to_string(),
                choices: "float32 or float64",
            }),
        }
    }
}

impl std::fmt::Display for Reals {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.dtype().name())
    }
}

/// One column of a dataset.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Feature {
    /// The array's key (`data/<key>` in the store).
    pub key: String,
    /// Element type.
    pub dtype: Dtype,
    /// Shape of one step (empty for a scalar per step).
    pub shape: Vec<usize>,
    /// Names of the components of one step (e.g. the joints of an action), when known.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub names: Option<Vec<String>>,
}

impl Feature {
    /// A feature without component names.
    pub fn new(key: &str, dtype: Dtype, shape: &[usize]) -> Feature {
        Feature {
            key: key.to_string(),
            dtype,
            shape: shape.to_vec(),
            names: None,
        }
    }

    /// The same feature with names for its components.
    pub fn with_names(mut self, names: Vec<String>) -> Feature {
        self.names = Some(names);
        self
    }

    /// Values in one step.
    pub fn step_len(&self) -> usize {
        self.shape.iter().product::<usize>()
    }
}

/// The features of a dataset, in key order.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Schema {
    features: BTreeMap<String, Feature>,
}

/// A schema error that names no file yet ([`DatasetError::at`] places it).
fn bad(source: SchemaError) -> DatasetError {
    DatasetError::Schema { path: None, source }
}

impl Schema {
    /// Whether episodes of `episode`'s features can be stored in a dataset of these: the
    /// same keys, each with the same per-step shape and kind of element (real or bytes; a
    /// store's own dtype holds the values), and the same component names where both have
    /// names.
    pub fn accepts(&self, episode: &Schema) -> bool {
        self.features.len() == episode.features.len() && episode.features().all(|f| self.fits(f))
    }

    /// Whether feature `f` can be stored as this schema's feature of the same key (see
    /// [`Schema::accepts`]).
    pub fn fits(&self, f: &Feature) -> bool {
        self.get(&f.key).is_some_and(|g| {
            g.shape == f.shape
                && g.dtype.is_real() == f.dtype.is_real()
                && (g.names.is_none() || f.names.is_none() || g.names == f.names)
        })
    }

    /// A schema of `features`; an error on a repeated key, an empty key, or names whose count
    /// differs from the values per step.
    pub fn new(features: impl IntoIterator<Item = Feature>) -> Result<Schema, DatasetError> {
        let mut map = BTreeMap::new();
        for f in features {
            if f.key.is_empty() || f.key.contains('/') {
                return Err(bad(SchemaError::BadKey { key: f.key }));
            }
            if let Some(n) = &f.names {
                if n.len() != f.step_len() {
                    return Err(bad(SchemaError::NamesLen {
                        names: n.len(),
                        per_step: f.step_len(),
                        key: f.key,
                    }));
                }
            }
            if let Some(old) = map.insert(f.key.clone(), f) {
                return Err(bad(SchemaError::Twice { key: old.key }));
            }
        }
        Ok(Schema { features: map })
    }

    /// The features, in key order.
    pub fn features(&self) -> impl Iterator<Item = &Feature> {
        self.features.values()
    }

    /// The feature `key`, if declared.
    pub fn get(&self, key: &str) -> Option<&Feature> {
        self.features.get(key)
    }

    /// True when no feature is declared.
    pub fn is_empty(&self) -> bool {
        self.features.is_empty()
    }

    /// The schema as JSON (a list of features), as kept in the store's attributes.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::to_value(self.features.values().collect::<Vec<_>>()).expect("plain data")
    }

    /// The schema from [`Schema::to_json`]'s form.
    pub fn from_json(v: &serde_json::Value) -> Result<Schema, DatasetError> {
        let list: Vec<Feature> =
            serde_json::from_value(v.clone()).map_err(|e| bad(SchemaError::Parse(e)))?;
        Schema::new(list)
    }

    /// Checks an episode's columns: the same keys as the schema, each with its dtype and
    /// per-step shape, all with the same number of steps (returned).
    pub fn check_columns(&self, columns: &BTreeMap<String, Column>) -> Result<usize, DatasetError> {
        if self.features.keys().ne(columns.keys()) {
            return Err(bad(SchemaError::Keys {
                got: columns.keys().cloned().collect(),
                expected: self.features.keys().cloned().collect(),
            }));
        }
        let mut steps = None;
        for (key, col) in columns {
            let f = &self.features[key];
            if f.dtype.is_real() != col.dtype().is_real() || f.shape != col.tail() {
                return Err(bad(SchemaError::Column {
                    key: key.clone(),
                    got_dtype: col.dtype().name(),
                    got_shape: col.tail().to_vec(),
                    dtype: f.dtype.name(),
                    shape: f.shape.clone(),
                }));
            }
            let n = col.steps();
            match steps {
                None => steps = Some(n),
                Some(s) if s != n => {
                    return Err(bad(SchemaError::Steps {
                        key: key.clone(),
                        steps: n,
                        others: s,
                    }));
                }
                _ => {}
            }
        }
        match steps {
            Some(s) if s > 0 => Ok(s),
            _ => Err(bad(SchemaError::Empty)),
        }
    }
}

/// One step's value of one feature.
#[derive(Clone, Copy, Debug)]
pub enum Value<'a> {
    /// Reals.
    F64(&'a [f64]),
    /// Bytes.
    U8(&'a [u8]),
}

/// An episode being recorded: frames are checked against the schema as they arrive.
#[derive(Clone, Debug)]
pub struct EpisodeBuffer {
    schema: Schema,
    columns: BTreeMap<String, Column>,
    frames: usize,
}

impl EpisodeBuffer {
    /// An empty episode of `schema`.
    pub fn new(schema: &Schema) -> EpisodeBuffer {
        let columns = schema
            .features()
            .map(|f| {
                let tail = f.shape.clone();
                let col = if f.dtype.is_real() {
                    Column::F64 { tail, data: vec![] }
                } else {
                    Column::U8 { tail, data: vec![] }
                };
                (f.key.clone(), col)
            })
            .collect();
        EpisodeBuffer {
            schema: schema.clone(),
            columns,
            frames: 0,
        }
    }

    /// Frames added so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Adds one frame: every feature of the schema exactly once, with its dtype and its number
    /// of values per step. On an error nothing is added; the error names the frame and key.
    pub fn add_frame(&mut self, frame: &[(&str, Value<'_>)]) -> Result<(), DatasetError> {
        let at = |source| DatasetError::BadFrame {
            frame: self.frames,
            source,
        };
        for (i, (key, value)) in frame.iter().enumerate() {
            let f = self.schema.get(key).ok_or_else(|| {
                at(FrameError::Unknown {
                    key: key.to_string(),
                    known: self.schema.features.keys().cloned().collect(),
                })
            })?;
            if frame[..i].iter().any(|(k, _)| k == key) {
                return Err(at(FrameError::Twice {
                    key: key.to_string(),
                }));
            }
            let (dtype, len) = match value {
                Value::F64(v) => (Dtype::Float64, v.len()),
                Value::U8(v) => (Dtype::Uint8, v.len()),
            };
            if dtype.is_real() != f.dtype.is_real() {
                return Err(at(FrameError::Kind {
                    key: key.to_string(),
                    got: dtype.name(),
                    expected: f.dtype.name(),
                }));
            }
            if len != f.step_len() {
                return Err(at(FrameError::Len {
                    key: key.to_string(),
                    got: len,
                    shape: f.shape.clone(),
                    expected: f.step_len(),
                }));
            }
            if let Value::F64(v) = value {
                for (j, &x) in v.iter().enumerate() {
                    f.dtype.check(x).map_err(|source| {
                        at(FrameError::Value {
                            key: key.to_string(),
                            index: j,
                            source,
                        })
                    })?;
                }
            }
        }
        if let Some(missing) = self
            .schema
            .features
            .keys()
            .find(|k| !frame.iter().any(|(f, _)| f == k))
        {
            return Err(at(FrameError::Missing {
                key: missing.clone(),
            }));
        }
        for (key, value) in frame {
            match (self.columns.get_mut(*key).expect("checked"), value) {
                (Column::F64 { data, .. }, Value::F64(v)) => data.extend_from_slice(v),
                (Column::U8 { data, .. }, Value::U8(v)) => data.extend_from_slice(v),
                _ => unreachable!("dtype checked above"),
            }
        }
        self.frames += 1;
        Ok(())
    }

    /// The episode's columns, for [`crate::Dataset::append_episode`].
    pub fn columns(&self) -> &BTreeMap<String, Column> {
        &self.columns
    }

    /// The schema the frames follow.
    pub fn schema(&self) -> &Schema {
        &self.schema
    }
}

/// One column of an episode: `steps x tail` values.
#[derive(Clone, Debug, PartialEq)]
pub enum Column {
    /// Values of any dtype but bytes, as reals (stored in the feature's dtype).
    F64 {
        /// Shape of one step.
        tail: Vec<usize>,
        /// Values, step-major.
        data: Vec<f64>,
    },
    /// Bytes (images, stored as uint8).
    U8 {
        /// Shape of one step.
        tail: Vec<usize>,
        /// Values, step-major.
        data: Vec<u8>,
    },
}

impl Column {
    /// Shape of one step.
    pub fn tail(&self) -> &[usize] {
        match self {
            Column::F64 { tail, .. } | Column::U8 { tail, .. } => tail,
        }
    }
    pub(crate) fn step_len(&self) -> usize {
        self.tail().iter().product::<usize>().max(1)
    }
    /// Number of steps held.
    pub fn steps(&self) -> usize {
        let n = match self {
            Column::F64 { data, .. } => data.len(),
            Column::U8 { data, .. } => data.len(),
        };
        n / self.step_len()
    }
    /// The dtype a new array for this column gets.
    pub fn dtype(&self) -> Dtype {
        match self {
            Column::F64 { .. } => Dtype::Float64,
            Column::U8 { .. } => Dtype::Uint8,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema() -> Schema {
        Schema::new([
            Feature::new("action", Dtype::Float64, &[2]).with_names(vec!["a".into(), "b".into()]),
            Feature::new("img_top", Dtype::Uint8, &[1, 1, 3]),
        ])
        .unwrap()
    }

    #[test]
    fn frames_that_do_not_fit_the_schema_are_refused_and_not_added() {
        let mut ep = EpisodeBuffer::new(&schema());
        let img = [1u8, 2, 3];
        ep.add_frame(&[
            ("action", Value::F64(&[0.0, 1.0])),
            ("img_top", Value::U8(&img)),
        ])
        .unwrap();
        let cases: [(&[(&str, Value)], &str); 5] = [
            (&[("action", Value::F64(&[0.0]))], "has 1 values"),
            (
                &[("action", Value::F64(&[0.0, 1.0]))],
                "'img_top' is missing",
            ),
            (
                &[("action", Value::U8(&[0, 1])), ("img_top", Value::U8(&img))],
                "'action' is uint8, the schema says float64",
            ),
            (
                &[
                    ("action", Value::F64(&[0.0, f64::NAN])),
                    ("img_top", Value::U8(&img)),
                ],
                "'action'[1]: NaN is not finite",
            ),
            (
                &[
                    ("act", Value::F64(&[0.0, 1.0])),
                    ("img_top", Value::U8(&img)),
                ],
                "unknown feature 'act'",
            ),
        ];
        for (frame, want) in cases {
            let e = ep.add_frame(frame).unwrap_err().to_string();
            assert!(e.contains(want) && e.contains("frame 1"), "{e}");
        }
        // The frame and key are the error's own fields, not only its message.
        let e = ep
            .add_frame(&[("action", Value::F64(&[0.0, 1.0]))])
            .unwrap_err();
        assert!(
            matches!(&e, DatasetError::BadFrame { frame: 1, source: FrameError::Missing { key } } if key == "img_top"),
            "{e:?}"
        );
        assert_eq!(ep.frames(), 1);
        let Column::F64 { data, .. } = &ep.columns()["action"] else {
            panic!("action is f64")
        };
        assert_eq!(data, &[0.0, 1.0]);
    }

    #[test]
    fn a_schema_round_trips_through_json_and_refuses_bad_declarations() {
        let s = schema();
        assert_eq!(Schema::from_json(&s.to_json()).unwrap(), s);
        let twice = Schema::new([
            Feature::new("x", Dtype::Float64, &[]),
            Feature::new("x", Dtype::Float64, &[1]),
        ]);
        assert!(twice.unwrap_err().to_string().contains("declared twice"));
        let names = Schema::new([Feature::new("x", Dtype::Float64, &[3]).with_names(vec![])]);
        assert!(names.unwrap_err().to_string().contains("0 names for 3"));
    }
}
