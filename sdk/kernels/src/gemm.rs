//! One GEMM (OpenBLAS's, or gemm's) written straight into its destination.

/// Which kernels a product runs on, chosen per network from measurements on an AVX2 machine
/// (BENCHMARKS.md, "Throughput").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernels {
    /// OpenBLAS's `sgemm` where dexforge-kernels is built with its `openblas` feature (the
    /// default), else gemm's: the ViT's linear layers (tokens x 768/3072), where OpenBLAS ran
    /// 3-18 % faster than gemm alone and the whole ViT-B/16 a quarter faster.
    PreferBlas,
    /// gemm's kernels (those of candle's own CPU matmul): the ResNet's convolutions, where
    /// OpenBLAS was up to twice as slow at 64-256 channels and ResNet-50 a sixth slower.
    Gemm,
    /// gemm's kernels where the CPU has AVX-512 (gemm's `x86-v4` kernels), else as
    /// [`Kernels::PreferBlas`]: the DiT's training products (640 x 512 x 2048 and the like),
    /// where on an AVX-512 EPYC gemm ran 110-146 GFLOP/s on one thread against OpenBLAS's
    /// 56-83 (its runtime dispatch picks its AVX2 kernels there).
    ByCpu,
}

impl Kernels {
    /// [`Kernels::ByCpu`] resolved for this CPU.
    fn resolved(self) -> Kernels {
        if self != Kernels::ByCpu {
            return self;
        }
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx512f") {
            return Kernels::Gemm;
        }
        Kernels::PreferBlas
    }
}

/// How a GEMM operand is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stored {
    /// As the product reads it: `rows x cols`, row-major.
    AsIs,
    /// Transposed: the product reads the transpose of the row-major `cols x rows` matrix held
    /// (a linear layer's `[out, in]` weight read as `in x out`), with no copy.
    Transposed,
}

/// `dst (m x n) = [dst +] lhs (m x k) * rhs (k x n)`, all row-major and contiguous, on as many
/// threads as rayon's pool has. With `accumulate` the product is added to what `dst` holds, as
/// BLAS's `beta = 1` does (torch's `addmm` adds a linear layer's bias that way).
///
/// Like torch's, the result is reproducible for the same shapes and thread count, not across
/// them: a row's last bits can depend on the number of rows multiplied with it.
pub fn matmul_into(
    dst: &mut [f32],
    lhs: &[f32],
    rhs: &[f32],
    mkn: (usize, usize, usize),
    accumulate: bool,
    kernels: Kernels,
) {
    gemm_into(
        dst,
        (lhs, Stored::AsIs),
        (rhs, Stored::AsIs),
        mkn,
        accumulate,
        kernels,
    );
}

/// [`matmul_into`] with either operand possibly stored transposed: `lhs` holds `m x k`
/// (or `k x m` when [`Stored::Transposed`]) and `rhs` `k x n` (or `n x k`). A linear layer's
/// backward pass multiplies by its weight and by its input transposed this way.
pub fn gemm_into(
    dst: &mut [f32],
    (lhs, lhs_as): (&[f32], Stored),
    (rhs, rhs_as): (&[f32], Stored),
    (m, k, n): (usize, usize, usize),
    accumulate: bool,
    kernels: Kernels,
) {
    assert!(dst.len() == m * n && lhs.len() == m * k && rhs.len() == k * n);
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        if !accumulate {
            dst.fill(0.0);
        }
        return;
    }
    let kernels = kernels.resolved();
    // BLAS takes 32-bit dimensions; a product beyond them (never a real network's) runs on gemm.
    #[cfg(feature = "openblas")]
    if kernels == Kernels::PreferBlas && [m, k, n].iter().all(|&d| i32::try_from(d).is_ok()) {
        openblas::sgemm(dst, (lhs, lhs_as), (rhs, rhs_as), (m, k, n), accumulate);
        return;
    }
    #[cfg(not(feature = "openblas"))]
    let _ = kernels;
    gemm_kernels(dst, (lhs, lhs_as), (rhs, rhs_as), (m, k, n), accumulate);
}

fn gemm_kernels(
    dst: &mut [f32],
    (lhs, lhs_as): (&[f32], Stored),
    (rhs, rhs_as): (&[f32], Stored),
    (m, k, n): (usize, usize, usize),
    accumulate: bool,
) {
    let threads = rayon::current_num_threads();
    let par = if threads > 1 {
        gemm::Parallelism::Rayon(threads)
    } else {
        gemm::Parallelism::None
    };
    // (column stride, row stride) of each operand as the product reads it.
    let (lhs_cs, lhs_rs) = match lhs_as {
        Stored::AsIs => (1, k as isize),
        Stored::Transposed => (m as isize, 1),
    };
    let (rhs_cs, rhs_rs) = match rhs_as {
        Stored::AsIs => (1, n as isize),
        Stored::Transposed => (k as isize, 1),
    };
    // SAFETY: the three slices hold exactly the m x n, m x k (or k x m) and k x n (or n x k)
    // row-major matrices that the strides above describe, and `dst` is borrowed mutably, so
    // nothing else aliases it.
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
            lhs_cs,
            lhs_rs,
            rhs.as_ptr(),
            rhs_cs,
            rhs_rs,
            1.0,
            1.0,
            false,
            false,
            false,
            par,
        );
    }
}

#[cfg(feature = "openblas")]
mod openblas {
    use super::Stored;
    use std::sync::atomic::{AtomicUsize, Ordering};

    unsafe extern "C" {
        // OpenBLAS's own (not CBLAS) call; sets the size of its thread pool.
        fn openblas_set_num_threads(n: std::ffi::c_int);
    }

    /// The thread count last given to OpenBLAS (0: none yet), so that it follows rayon's pool
    /// (`RAYON_NUM_THREADS`, the CLI's thread options) without a call on every product.
    static THREADS: AtomicUsize = AtomicUsize::new(0);

    pub(super) fn sgemm(
        dst: &mut [f32],
        (lhs, lhs_as): (&[f32], Stored),
        (rhs, rhs_as): (&[f32], Stored),
        (m, k, n): (usize, usize, usize),
        accumulate: bool,
    ) {
        let threads = rayon::current_num_threads().max(1);
        if THREADS.swap(threads, Ordering::Relaxed) != threads {
            // SAFETY: a plain setter of OpenBLAS's pool size, safe to call at any time.
            unsafe { openblas_set_num_threads(threads.min(i32::MAX as usize) as std::ffi::c_int) };
        }
        // In range: the caller only comes here when every dimension fits an i32.
        let dim = |v: usize| v as i32;
        use cblas_sys::CBLAS_LAYOUT::CblasRowMajor;
        use cblas_sys::CBLAS_TRANSPOSE::{CblasNoTrans, CblasTrans};
        let (ta, lda) = match lhs_as {
            Stored::AsIs => (CblasNoTrans, k),
            Stored::Transposed => (CblasTrans, m),
        };
        let (tb, ldb) = match rhs_as {
            Stored::AsIs => (CblasNoTrans, n),
            Stored::Transposed => (CblasTrans, k),
        };
        // SAFETY: the slices hold exactly the row-major matrices that the dimensions, transpose
        // flags and leading dimensions describe (checked by the caller), and `dst` is borrowed
        // mutably, so nothing else aliases it.
        unsafe {
            cblas_sys::cblas_sgemm(
                CblasRowMajor,
                ta,
                tb,
                dim(m),
                dim(n),
                dim(k),
                1.0,
                lhs.as_ptr(),
                dim(lda),
                rhs.as_ptr(),
                dim(ldb),
                if accumulate { 1.0 } else { 0.0 },
                dst.as_mut_ptr(),
                dim(n),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every storage of both operands on every kernel choice, against a float64 product of
    /// the same matrices, with and without accumulation.
    #[test]
    fn transposed_operands_give_the_plain_product() {
        let (m, k, n) = (37, 53, 29);
        let a: Vec<f32> = (0..m * k)
            .map(|i| ((i * 31) % 17) as f32 / 8.0 - 1.0)
            .collect();
        let b: Vec<f32> = (0..k * n)
            .map(|i| ((i * 13) % 11) as f32 / 5.0 - 1.0)
            .collect();
        let at: Vec<f32> = (0..k * m).map(|i| a[(i % m) * k + i / m]).collect();
        let bt: Vec<f32> = (0..n * k).map(|i| b[(i % k) * n + i / k]).collect();
        let exact: Vec<f64> = (0..m * n)
            .map(|ij| {
                let (i, j) = (ij / n, ij % n);
                (0..k)
                    .map(|p| a[i * k + p] as f64 * b[p * n + j] as f64)
                    .sum()
            })
            .collect();
        for kernels in [Kernels::PreferBlas, Kernels::Gemm, Kernels::ByCpu] {
            for (lhs, rhs) in [
                ((&a, Stored::AsIs), (&b, Stored::AsIs)),
                ((&at, Stored::Transposed), (&b, Stored::AsIs)),
                ((&a, Stored::AsIs), (&bt, Stored::Transposed)),
                ((&at, Stored::Transposed), (&bt, Stored::Transposed)),
            ] {
                for accumulate in [false, true] {
                    let mut dst = vec![if accumulate { 0.5 } else { f32::NAN }; m * n];
                    let lhs = (lhs.0.as_slice(), lhs.1);
                    let rhs = (rhs.0.as_slice(), rhs.1);
                    gemm_into(&mut dst, lhs, rhs, (m, k, n), accumulate, kernels);
                    let add = if accumulate { 0.5 } else { 0.0 };
                    for (d, e) in dst.iter().zip(&exact) {
                        assert!(
                            (*d as f64 - e - add).abs() < 1e-4,
                            "{kernels:?} {:?} {:?}",
                            lhs.1,
                            rhs.1
                        );
                    }
                }
            }
        }
    }
}
