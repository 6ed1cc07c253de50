//! The CPU paths' kernels: one GEMM on gemm's kernels written straight into its destination, and
//! zero-copy access to a tensor's floats, so that a layer's epilogue (bias, BatchNorm, residual,
//! activation) is one parallel pass over the GEMM's output instead of one candle op per step.

use candle_core::{Storage, Tensor};

/// `dst (m x n) = [dst +] lhs (m x k) * rhs (k x n)`, all row-major and contiguous, over rayon's
/// threads (the kernels and threading candle's own CPU matmul uses). With `accumulate` the
/// product is added to what `dst` holds, as BLAS's `beta = 1` does (torch's `addmm` adds a
/// linear layer's bias that way).
pub(crate) fn matmul_into(
    dst: &mut [f32],
    lhs: &[f32],
    rhs: &[f32],
    (m, k, n): (usize, usize, usize),
    accumulate: bool,
) {
    assert!(dst.len() == m * n && lhs.len() == m * k && rhs.len() == k * n);
    let threads = rayon::current_num_threads();
    let par = if threads > 1 {
        gemm::Parallelism::Rayon(threads)
    } else {
        gemm::Parallelism::None
    };
    // SAFETY: the three slices hold exactly the m x n, m x k and k x n row-major matrices that
    // the strides below describe, and `dst` is borrowed mutably, so nothing else aliases it.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            lhs.as_ptr(),
            1,
            k as isize,
            rhs.as_ptr(),
            1,
            n as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            par,
        );
    }
}

/// Runs `f` on the floats of a contiguous `f32` CPU tensor, without copying them; `None` for
/// any other tensor (another device or dtype, or strided).
pub(crate) fn with_f32<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> R) -> Option<R> {
    let (storage, layout) = t.storage_and_layout();
    let (start, end) = layout.contiguous_offsets()?;
    match &*storage {
        Storage::Cpu(cpu) => cpu.as_slice::<f32>().ok().map(|s| f(&s[start..end])),
        _ => None,
    }
}

/// torch's exact GELU, `0.5 x (1 + erf(x / sqrt 2))`, in place and in parallel; the same
/// expression, and so the same bits, as candle's `gelu_erf` (which runs on one thread).
pub(crate) fn gelu_erf_in_place(xs: &mut [f32]) {
    use rayon::prelude::*;
    xs.par_chunks_mut(1 << 14).for_each(|c| {
        for v in c {
            *v = (libm::erff(*v * std::f32::consts::FRAC_1_SQRT_2) + 1.0) * 0.5 * *v;
        }
    });
}
