//! Linear solves: symmetric positive definite systems and damped least squares.

use crate::{MatX, VecX};
use nalgebra::{SMatrix, SVector};

/// Solves the symmetric positive definite system `a x = b` (nalgebra's Cholesky); None if `a`
/// is not positive definite.
///
/// ```
/// use dexforge_math::{MatX, VecX, solve_spd};
/// let a = MatX::from_row_slice(2, 2, &[4.0, 1.0, 1.0, 3.0]);
/// let x = solve_spd(a.clone(), &VecX::from_vec(vec![1.0, 2.0])).unwrap();
/// assert!((a * &x - VecX::from_vec(vec![1.0, 2.0])).norm() < 1e-12);
/// assert!(solve_spd(MatX::from_row_slice(1, 1, &[-1.0]), &VecX::from_vec(vec![1.0])).is_none());
/// ```
pub fn solve_spd(a: MatX, b: &VecX) -> Option<VecX> {
    Some(nalgebra::Cholesky::new(a)?.solve(b))
}

/// One damped least-squares step for `J dq ≈ e`:
/// `dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e`, each component then clamped to `±max_step` when set.
///
/// The step is computed through the smaller of the two normal-equation systems: `J Jᵀ`
/// (rows × rows) when J is wide, or the identical `(Jᵀ J + λ² I)⁻¹ Jᵀ e` (columns × columns)
/// when J is tall, which also avoids squaring the conditioning of a tall J's null space.
///
/// ```
/// use dexforge_math::{DampedLeastSquares, MatX, VecX};
/// // Two joints moving one coordinate: the step splits the error between them.
/// let j = MatX::from_row_slice(1, 2, &[1.0, 1.0]);
/// let dls = DampedLeastSquares { lambda: 0.0, max_step: None };
/// let dq = dls.step(&j, &VecX::from_vec(vec![1.0])).unwrap();
/// assert!((dq[0] - 0.5).abs() < 1e-12 && (dq[1] - 0.5).abs() < 1e-12);
/// let clamped = DampedLeastSquares { lambda: 0.0, max_step: Some(0.1) };
/// assert_eq!(clamped.step(&j, &VecX::from_vec(vec![1.0])).unwrap().as_slice(), &[0.1, 0.1]);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DampedLeastSquares {
    /// Damping λ: how much a step is shortened where J is near singular.
    pub lambda: f64,
    /// Largest change of any component in one step, if any.
    pub max_step: Option<f64>,
}

impl DampedLeastSquares {
    /// The step for Jacobian `j` (rows: residual components, columns: unknowns) and residual
    /// `e`; None when the damped system is not positive definite (λ = 0 and J rank-deficient).
    pub fn step(&self, j: &MatX, e: &VecX) -> Option<VecX> {
        let l2 = self.lambda * self.lambda;
        let mut dq = if j.nrows() <= j.ncols() {
            let mut a = j * j.transpose();
            for i in 0..a.nrows() {
                a[(i, i)] += l2;
            }
            j.tr_mul(&solve_spd(a, e)?)
        } else {
            let mut a = j.tr_mul(j);
            for i in 0..a.nrows() {
                a[(i, i)] += l2;
            }
            solve_spd(a, &j.tr_mul(e))?
        };
        if let Some(m) = self.max_step {
            dq.iter_mut().for_each(|x| *x = x.clamp(-m, m));
        }
        Some(dq)
    }

    /// The step with a secondary motion `z` projected onto J's null space:
    /// `dq = J⁺ e + (I − J⁺ J) z`, `J⁺ = Jᵀ (J Jᵀ + λ² I)⁻¹`, each component then clamped to
    /// `±max_step` when set. To first order `z` moves the unknowns without changing `J dq`
    /// (exactly so when λ = 0 and J has full row rank): a posture pull that leaves the
    /// primary task alone. None when `J Jᵀ + λ² I` is singular.
    ///
    /// Fixed sizes (an arm's 6 × n Jacobian): the projector needs `J⁺` as a matrix, so it is
    /// formed from nalgebra's inverse of the R × R system rather than by a solve per column.
    ///
    /// ```
    /// use dexforge_math::{DampedLeastSquares, nalgebra::{SMatrix, SVector}};
    /// // One coordinate from two joints; z pulls along (1, -1), which leaves it unchanged.
    /// let j = SMatrix::<f64, 1, 2>::new(1.0, 1.0);
    /// let dls = DampedLeastSquares { lambda: 0.0, max_step: None };
    /// let (e, z) = (SVector::<f64, 1>::new(1.0), SVector::<f64, 2>::new(0.2, -0.2));
    /// let dq = dls.step_with_nullspace(&j, &e, &z).unwrap();
    /// assert!((dq - SVector::<f64, 2>::new(0.7, 0.3)).norm() < 1e-12);
    /// ```
    pub fn step_with_nullspace<const R: usize, const C: usize>(
        &self,
        j: &SMatrix<f64, R, C>,
        e: &SVector<f64, R>,
        z: &SVector<f64, C>,
    ) -> Option<SVector<f64, C>> {
        let l2 = self.lambda * self.lambda;
        let a = j * j.transpose() + SMatrix::<f64, R, R>::identity() * l2;
        let pinv = j.transpose() * a.try_inverse()?;
        let null = SMatrix::<f64, C, C>::identity() - pinv * j;
        let mut dq = pinv * e + null * z;
        if let Some(m) = self.max_step {
            dq.iter_mut().for_each(|x| *x = x.clamp(-m, m));
        }
        Some(dq)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wide_and_tall_jacobians_give_the_same_damped_step() {
        let j = MatX::from_row_slice(2, 3, &[1.0, 0.5, -0.2, 0.3, 2.0, 0.7]);
        let e = VecX::from_vec(vec![0.4, -0.3]);
        let dls = DampedLeastSquares {
            lambda: 0.1,
            max_step: None,
        };
        let wide = dls.step(&j, &e).unwrap();
        // The same system stacked with zero rows is tall; the push-through identity makes
        // both forms equal.
        let mut tall = MatX::zeros(4, 3);
        tall.view_mut((0, 0), (2, 3)).copy_from(&j);
        let mut e4 = VecX::zeros(4);
        e4.rows_mut(0, 2).copy_from(&e);
        let t = dls.step(&tall, &e4).unwrap();
        assert!((wide - t).norm() < 1e-12);
        // Undamped and square: the exact solution.
        let sq = MatX::from_row_slice(2, 2, &[2.0, 1.0, 0.0, 3.0]);
        let exact = DampedLeastSquares {
            lambda: 0.0,
            max_step: None,
        };
        let x = exact.step(&sq, &e).unwrap();
        assert!((sq * x - e).norm() < 1e-12);
        // Rank-deficient without damping is refused, with damping solved.
        let flat = MatX::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
        assert!(exact.step(&flat, &VecX::from_vec(vec![1.0, 0.0])).is_none());
        assert!(dls.step(&flat, &VecX::from_vec(vec![1.0, 0.0])).is_some());
    }

    #[test]
    fn the_null_space_step_adds_only_what_leaves_the_residual_alone() {
        let j = SMatrix::<f64, 2, 3>::new(1.0, 0.5, -0.2, 0.3, 2.0, 0.7);
        let e = SVector::<f64, 2>::new(0.4, -0.3);
        let z = SVector::<f64, 3>::new(0.05, -0.1, 0.2);
        let dls = DampedLeastSquares {
            lambda: 0.1,
            max_step: None,
        };
        // Without a secondary motion it is the plain damped step.
        let plain = dls
            .step(
                &MatX::from_column_slice(2, 3, j.as_slice()),
                &VecX::from_column_slice(e.as_slice()),
            )
            .unwrap();
        let zero = dls.step_with_nullspace(&j, &e, &SVector::zeros()).unwrap();
        assert!((VecX::from_column_slice(zero.as_slice()) - plain).norm() < 1e-12);
        // Undamped, z changes dq but not J dq, and the primary task is solved exactly.
        let exact = DampedLeastSquares {
            lambda: 0.0,
            max_step: None,
        };
        let dq0 = exact
            .step_with_nullspace(&j, &e, &SVector::zeros())
            .unwrap();
        let dq = exact.step_with_nullspace(&j, &e, &z).unwrap();
        assert!((j * dq - e).norm() < 1e-12);
        assert!((dq - dq0).norm() > 1e-3 && (j * (dq - dq0)).norm() < 1e-12);
        // A z in the null space already passes through whole.
        let n = j.row(0).transpose().cross(&j.row(1).transpose());
        let through = exact.step_with_nullspace(&j, &e, &n).unwrap();
        assert!((through - dq0 - n).norm() < 1e-12);
        // Clamped, and a singular undamped system refused.
        let clamped = DampedLeastSquares {
            lambda: 0.1,
            max_step: Some(0.01),
        };
        let c = clamped.step_with_nullspace(&j, &e, &z).unwrap();
        assert!(c.iter().all(|x| x.abs() <= 0.01));
        let flat = SMatrix::<f64, 2, 2>::new(1.0, 0.0, 0.0, 0.0);
        assert!(
            exact
                .step_with_nullspace(&flat, &SVector::zeros(), &SVector::zeros())
                .is_none()
        );
    }
}
