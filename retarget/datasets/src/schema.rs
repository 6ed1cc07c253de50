//! The one description of a dataset's columns: each feature's key, dtype, per-step shape and
//! (optionally) the names of its components, declared once and shared by the writer
//! ([`EpisodeBuffer`]), the store ([`crate::Dataset`]) and the LeRobot exporter. Every frame
//! appended is checked against it, as LeRobot checks frames against its features.

use std::collections::BTreeMap;

use crate::DatasetError;
use crate::store::Column;

/// Element type of a feature.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Dtype {
    /// Real values, stored as float64.
    Float64,
    /// Bytes (camera images are H x W x 3 of them), stored as uint8.
    Uint8,
}

impl Dtype {
    /// The zarr (numpy) type string.
    pub fn zarr(self) -> &'static str {
        match self {
            Dtype::Float64 => "<f8",
            Dtype::Uint8 => "|u1",
        }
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

fn bad(what: impl std::fmt::Display) -> DatasetError {
    DatasetError {
        path: "schema".into(),
        message: what.to_string(),
    }
}

impl Schema {
    /// A schema of `features`; an error on a repeated key, an empty key, or names whose count
    /// differs from the values per step.
    pub fn new(features: impl IntoIterator<Item = Feature>) -> Result<Schema, DatasetError> {
        let mut map = BTreeMap::new();
        for f in features {
            if f.key.is_empty() || f.key.contains('/') {
                return Err(bad(format!(
                    "feature key '{}' is empty or has a '/'",
                    f.key
                )));
            }
            if let Some(n) = &f.names {
                if n.len() != f.step_len() {
                    return Err(bad(format!(
                        "feature '{}': {} names for {} values per step",
                        f.key,
                        n.len(),
                        f.step_len()
                    )));
                }
            }
            if let Some(old) = map.insert(f.key.clone(), f) {
                return Err(bad(format!("feature '{}' declared twice", old.key)));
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
            serde_json::from_value(v.clone()).map_err(|e| bad(format!("features: {e}")))?;
        Schema::new(list)
    }

    /// Checks an episode's columns: the same keys as the schema, each with its dtype and
    /// per-step shape, all with the same number of steps (returned).
    pub fn check_columns(&self, columns: &BTreeMap<String, Column>) -> Result<usize, DatasetError> {
        if self.features.keys().ne(columns.keys()) {
            return Err(bad(format!(
                "episode keys {:?} differ from the dataset's {:?}",
                columns.keys().collect::<Vec<_>>(),
                self.features.keys().collect::<Vec<_>>()
            )));
        }
        let mut steps = None;
        for (key, col) in columns {
            let f = &self.features[key];
            if f.dtype != col.dtype() || f.shape != col.tail() {
                return Err(bad(format!(
                    "column '{key}' is {:?} {:?} per step, the dataset's is {:?} {:?} (it changes shape or dtype)",
                    col.dtype(),
                    col.tail(),
                    f.dtype,
                    f.shape
                )));
            }
            let n = col.steps();
            match steps {
                None => steps = Some(n),
                Some(s) if s != n => {
                    return Err(bad(format!("column '{key}' has {n} steps, others {s}")));
                }
                _ => {}
            }
        }
        match steps {
            Some(s) if s > 0 => Ok(s),
            _ => Err(bad("an episode needs at least one step")),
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
                let col = match f.dtype {
                    Dtype::Float64 => Column::F64 { tail, data: vec![] },
                    Dtype::Uint8 => Column::U8 { tail, data: vec![] },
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
        let at = |m: String| bad(format!("frame {}: {m}", self.frames));
        for (i, (key, value)) in frame.iter().enumerate() {
            let f = self.schema.get(key).ok_or_else(|| {
                at(format!(
                    "unknown feature '{key}'; the schema has {:?}",
                    self.schema.features.keys().collect::<Vec<_>>()
                ))
            })?;
            if frame[..i].iter().any(|(k, _)| k == key) {
                return Err(at(format!("feature '{key}' given twice")));
            }
            let (dtype, len) = match value {
                Value::F64(v) => (Dtype::Float64, v.len()),
                Value::U8(v) => (Dtype::Uint8, v.len()),
            };
            if dtype != f.dtype {
                return Err(at(format!(
                    "'{key}' is {dtype:?}, the schema says {:?}",
                    f.dtype
                )));
            }
            if len != f.step_len() {
                return Err(at(format!(
                    "'{key}' has {len} values, the schema's shape {:?} holds {}",
                    f.shape,
                    f.step_len()
                )));
            }
            if let Value::F64(v) = value {
                if let Some(j) = v.iter().position(|x| !x.is_finite()) {
                    return Err(at(format!("'{key}'[{j}] is not finite ({})", v[j])));
                }
            }
        }
        if let Some(missing) = self
            .schema
            .features
            .keys()
            .find(|k| !frame.iter().any(|(f, _)| f == k))
        {
            return Err(at(format!("feature '{missing}' is missing")));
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
                "the schema says Float64",
            ),
            (
                &[
                    ("action", Value::F64(&[0.0, f64::NAN])),
                    ("img_top", Value::U8(&img)),
                ],
                "'action'[1] is not finite",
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
