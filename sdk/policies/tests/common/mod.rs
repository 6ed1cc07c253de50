//! Helpers shared by the integration tests.
#![allow(dead_code)]

use dexforge_policies::Tensor;

/// The largest absolute element of `t`.
pub fn max_abs(t: &Tensor) -> f32 {
    t.abs()
        .unwrap()
        .flatten_all()
        .unwrap()
        .max(0)
        .unwrap()
        .to_scalar::<f32>()
        .unwrap()
}

/// The largest absolute element of `a - b`.
pub fn max_abs_diff(a: &Tensor, b: &Tensor) -> f32 {
    max_abs(&(a - b).unwrap())
}

/// Asserts that two weight maps hold the same tensors, bit for bit.
pub fn assert_same_weights(
    a: &std::collections::BTreeMap<String, Tensor>,
    b: &std::collections::BTreeMap<String, Tensor>,
) {
    assert_eq!(a.len(), b.len());
    for (k, t) in a {
        assert_eq!(max_abs_diff(t, &b[k]), 0.0, "{k} differs");
    }
}
