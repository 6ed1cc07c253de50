//! Attribute values: typed storage, parsing from MJCF text, shortest round-trip printing.

use crate::schema::AttrType;
use std::fmt;

/// A typed attribute value.
///
/// ```
/// use dexforge_mjcf::Value;
/// assert_eq!(Value::from([0.5, 0.0, 1e-7]).to_string(), "0.5 0 1e-7");
/// ```
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// Text, names, keywords and file paths.
    Str(String),
    /// One real number.
    Real(f64),
    /// A vector of real numbers.
    Reals(Vec<f64>),
    /// One integer.
    Int(i64),
    /// A vector of integers.
    Ints(Vec<i64>),
    /// `true` / `false`.
    Bool(bool),
}

impl Value {
    /// The value as text, if it is text.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }

    /// The value as a vector of reals (a single real or integer gives one element).
    pub fn as_reals(&self) -> Option<Vec<f64>> {
        match self {
            Value::Real(x) => Some(vec![*x]),
            Value::Reals(v) => Some(v.clone()),
            Value::Int(i) => Some(vec![*i as f64]),
            Value::Ints(v) => Some(v.iter().map(|i| *i as f64).collect()),
            _ => None,
        }
    }

    /// The value as one real number.
    pub fn as_real(&self) -> Option<f64> {
        match self {
            Value::Real(x) => Some(*x),
            Value::Int(i) => Some(*i as f64),
            Value::Reals(v) if v.len() == 1 => Some(v[0]),
            _ => None,
        }
    }

    /// Parses MJCF text as a value of type `ty`. The error says what was expected.
    pub fn parse(text: &str, ty: AttrType) -> Result<Value, ValueError> {
        let reals = || {
            let v = words::<f64>(text, "a number")?;
            finite(&v)?;
            Ok::<_, ValueError>(v)
        };
        let ints = || words::<i64>(text, "an integer");
        match ty {
            AttrType::Str | AttrType::File | AttrType::Name(_) | AttrType::Ref(_) => {
                Ok(Value::Str(text.to_string()))
            }
            AttrType::Keyword(options) => {
                let t = text.trim();
                if options.contains(&t) {
                    Ok(Value::Str(t.to_string()))
                } else {
                    Err(ValueError::NotOneOf {
                        text: t.to_string(),
                        options: options.join(", "),
                    })
                }
            }
            AttrType::Bool => match text.trim() {
                "true" => Ok(Value::Bool(true)),
                "false" => Ok(Value::Bool(false)),
                t => Err(ValueError::NotBool(t.to_string())),
            },
            AttrType::Real => {
                let v = reals()?;
                match v.as_slice() {
                    [x] => Ok(Value::Real(*x)),
                    _ => Err(ValueError::Count {
                        what: "number",
                        min: 1,
                        max: 1,
                        found: v.len(),
                    }),
                }
            }
            AttrType::Reals(min, max) => {
                let v = reals()?;
                check_count(v.len(), min, max)?;
                Ok(Value::Reals(v))
            }
            AttrType::RealList => Ok(Value::Reals(reals()?)),
            AttrType::Int => {
                let v = ints()?;
                match v.as_slice() {
                    [x] => Ok(Value::Int(*x)),
                    _ => Err(ValueError::Count {
                        what: "integer",
                        min: 1,
                        max: 1,
                        found: v.len(),
                    }),
                }
            }
            AttrType::Ints(n) => {
                let v = ints()?;
                check_count(v.len(), n, n)?;
                Ok(Value::Ints(v))
            }
            AttrType::IntList => Ok(Value::Ints(ints()?)),
        }
    }

    /// Checks that this value fits type `ty` (used when a value is assigned in code).
    pub fn check(&self, ty: AttrType) -> Result<(), ValueError> {
        match (ty, self) {
            (
                AttrType::Str | AttrType::File | AttrType::Name(_) | AttrType::Ref(_),
                Value::Str(_),
            ) => Ok(()),
            (AttrType::Keyword(_) | AttrType::Bool, Value::Str(s)) => {
                Value::parse(s, ty).map(|_| ())
            }
            (AttrType::Bool, Value::Bool(_)) => Ok(()),
            (AttrType::Real, Value::Real(x)) => finite(&[*x]),
            (AttrType::Real, Value::Int(_)) => Ok(()),
            (AttrType::Reals(min, max), Value::Reals(v)) => {
                check_count(v.len(), min, max).and_then(|()| finite(v))
            }
            (AttrType::Reals(min, max), Value::Real(x)) => {
                check_count(1, min, max).and_then(|()| finite(&[*x]))
            }
            (AttrType::RealList, Value::Reals(v)) => finite(v),
            (AttrType::RealList, Value::Real(x)) => finite(&[*x]),
            (AttrType::Int, Value::Int(_)) => Ok(()),
            (AttrType::Ints(n), Value::Ints(v)) => check_count(v.len(), n, n),
            (AttrType::IntList, Value::Ints(_) | Value::Int(_)) => Ok(()),
            (_, Value::Str(s)) => Value::parse(s, ty).map(|_| ()),
            (ty, v) => Err(ValueError::CannotHold {
                ty: describe(ty),
                value: format!("{v:?}"),
            }),
        }
    }
}

/// The whitespace-separated words of `text` parsed as `T`; the error names the first word that
/// is not `what` ("a number").
fn words<T: std::str::FromStr>(text: &str, what: &'static str) -> Result<Vec<T>, ValueError> {
    text.split_ascii_whitespace()
        .map(|w| {
            w.parse().map_err(|_| ValueError::NotA {
                word: w.to_string(),
                what,
            })
        })
        .collect()
}

/// MuJoCo takes NaN and infinity in any number and compiles a model that cannot be
/// simulated; they are refused where they are written.
fn finite(v: &[f64]) -> Result<(), ValueError> {
    match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(ValueError::NotFinite(*x)),
        None => Ok(()),
    }
}

fn check_count(n: usize, min: usize, max: usize) -> Result<(), ValueError> {
    if n < min || n > max {
        Err(ValueError::Count {
            what: "numbers",
            min,
            max,
            found: n,
        })
    } else {
        Ok(())
    }
}

/// Why a text or a value does not fit an attribute's type.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ValueError {
    /// A keyword that is none of the attribute's.
    #[error("'{text}' is not one of {options}")]
    NotOneOf {
        /// The text given.
        text: String,
        /// The keywords allowed, comma-separated.
        options: String,
    },
    /// A boolean that is neither `true` nor `false`.
    #[error("'{0}' is not true or false")]
    NotBool(String),
    /// A word that is not a number (or an integer).
    #[error("'{word}' is not {what}")]
    NotA {
        /// The word.
        word: String,
        /// What it should be (`a number`, `an integer`).
        what: &'static str,
    },
    /// NaN or infinity.
    #[error("{0} is not a finite number")]
    NotFinite(f64),
    /// The wrong count of numbers.
    #[error("expected {}, found {found}", count(*what, *min, *max))]
    Count {
        /// What is counted.
        what: &'static str,
        /// The fewest allowed.
        min: usize,
        /// The most allowed.
        max: usize,
        /// How many were given.
        found: usize,
    },
    /// A value of another kind than the attribute's type.
    #[error("a {ty} cannot hold {value}")]
    CannotHold {
        /// The attribute's type, in words.
        ty: String,
        /// The value.
        value: String,
    },
}

fn count(what: &str, min: usize, max: usize) -> String {
    match (what, min == max) {
        ("number", _) => "one number".into(),
        ("integer", _) => "one integer".into(),
        (_, true) => format!("{min} {what}"),
        (_, false) => format!("{min} to {max} {what}"),
    }
}

fn describe(ty: AttrType) -> String {
    match ty {
        AttrType::Real => "number".into(),
        AttrType::Reals(a, b) if a == b => format!("vector of {a} numbers"),
        AttrType::Reals(a, b) => format!("vector of {a} to {b} numbers"),
        AttrType::RealList => "list of numbers".into(),
        AttrType::Int => "integer".into(),
        AttrType::Ints(n) => format!("vector of {n} integers"),
        AttrType::IntList => "list of integers".into(),
        AttrType::Bool => "boolean".into(),
        AttrType::Keyword(k) => format!("keyword ({})", k.join(", ")),
        _ => "text attribute".into(),
    }
}

/// Formats a real with the fewest digits that parse back to the same `f64`.
pub fn fmt_real(x: f64) -> String {
    if x == 0.0 {
        return if x.is_sign_negative() {
            "-0".into()
        } else {
            "0".into()
        };
    }
    // Rust's Display and LowerExp both print shortest round-trip digits; prefer the plain
    // form unless the exponent form is clearly shorter (tiny or huge magnitudes).
    let plain = format!("{x}");
    let exp = format!("{x:e}");
    if exp.len() + 1 < plain.len() {
        exp
    } else {
        plain
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn join<T>(f: &mut fmt::Formatter<'_>, v: &[T], p: impl Fn(&T) -> String) -> fmt::Result {
            for (i, x) in v.iter().enumerate() {
                if i > 0 {
                    f.write_str(" ")?;
                }
                f.write_str(&p(x))?;
            }
            Ok(())
        }
        match self {
            Value::Str(s) => f.write_str(s),
            Value::Real(x) => f.write_str(&fmt_real(*x)),
            Value::Reals(v) => join(f, v, |x| fmt_real(*x)),
            Value::Int(i) => write!(f, "{i}"),
            Value::Ints(v) => join(f, v, |i| i.to_string()),
            Value::Bool(b) => write!(f, "{b}"),
        }
    }
}

/// `From` conversions into a [`Value`] variant: `source type, binding => value expression`.
macro_rules! value_from {
    ($($ty:ty, $x:ident => $make:expr;)*) => {
        $(impl From<$ty> for Value {
            fn from($x: $ty) -> Self {
                $make
            }
        })*
    };
}

value_from! {
    &str, s => Value::Str(s.to_string());
    String, s => Value::Str(s);
    &String, s => Value::Str(s.clone());
    f64, x => Value::Real(x);
    i64, i => Value::Int(i);
    i32, i => Value::Int(i as i64);
    bool, b => Value::Bool(b);
    &[f64], v => Value::Reals(v.to_vec());
    Vec<f64>, v => Value::Reals(v);
}
impl<const N: usize> From<[f64; N]> for Value {
    fn from(v: [f64; N]) -> Self {
        Value::Reals(v.to_vec())
    }
}
impl<const N: usize> From<[i64; N]> for Value {
    fn from(v: [i64; N]) -> Self {
        Value::Ints(v.to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reals_round_trip_with_shortest_text() {
        for x in [
            0.1,
            -0.75,
            1e-5,
            1.70667e-05,
            0.92388,
            3.25,
            600000.0,
            1e300,
            -0.0,
        ] {
            let s = fmt_real(x);
            assert_eq!(s.parse::<f64>().unwrap().to_bits(), x.to_bits(), "{s}");
        }
        assert_eq!(fmt_real(1.0), "1");
        assert_eq!(fmt_real(1e-5), "1e-5");
        assert_eq!(fmt_real(0.25), "0.25");
        assert_eq!(fmt_real(0.001), "0.001");
    }

    #[test]
    fn parse_checks_type_and_arity() {
        let t = AttrType::Reals(1, 3);
        assert_eq!(Value::parse("0.1 .2", t), Ok(Value::Reals(vec![0.1, 0.2])));
        assert!(
            Value::parse("a b", t)
                .unwrap_err()
                .to_string()
                .contains("'a' is not a number")
        );
        assert!(
            Value::parse("1 2 3 4", t)
                .unwrap_err()
                .to_string()
                .contains("1 to 3")
        );
        assert!(Value::parse("maybe", AttrType::Bool).is_err());
        assert!(Value::parse("1.5", AttrType::Int).is_err());
        assert!(
            Value::from([1.0, 2.0])
                .check(AttrType::Reals(3, 3))
                .is_err()
        );
    }
}
