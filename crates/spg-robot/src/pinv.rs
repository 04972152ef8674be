//! The damped pseudoinverse of `Jᵀ`, which maps joint torques to the static wrench
//! `h_s = J⁺ᵀ τ_s` (paper eq. 4 and Sec. III-B).

use nalgebra::{DMatrix, Matrix6, SymmetricEigen, Vector6};

use crate::{Jacobian, ModelError};

/// Singular-value-wise damping of the pseudoinverse.
///
/// With the singular values `σ_k` of `J` (6 × n), `J⁺ᵀ = U diag(σ_k / (σ_k² + λ_k²)) Vᵀ`, where
/// `λ_k² = λ_max² (1 − (σ_k/ε)²)` for `σ_k < ε` and 0 otherwise. Away from singularities (every
/// `σ_k ≥ ε`) this is exactly the Moore–Penrose pseudoinverse. Near one, the gain `σ/(σ² + λ²)`
/// of a direction stays continuous in `σ` and goes to zero with it instead of diverging like
/// `1/σ`: with the default `ε = λ_max` the denominator is the constant `ε²` below `ε`, so the
/// gain falls linearly from `1/ε` to 0. A wrench direction the arm cannot resist at all (σ = 0)
/// is estimated as zero.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinvDamping {
    /// `ε`: singular values below it are damped.
    pub threshold: f64,
    /// `λ_max`: the damping reached at `σ = 0`.
    pub max_damping: f64,
}

impl Default for PinvDamping {
    /// `ε = 0.04`, `λ_max = 0.04` (a wrist or elbow this close to stretched).
    fn default() -> Self {
        PinvDamping {
            threshold: 0.04,
            max_damping: 0.04,
        }
    }
}

/// What [`jacobian_transpose_pinv`] found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinvInfo {
    /// The smallest of the six singular values of `J` (0 when n < 6).
    pub min_singular_value: f64,
    /// Whether any singular value was damped.
    pub damped: bool,
}

/// Writes the damped pseudoinverse of `Jᵀ` (6 × n) into `out`. Allocates nothing.
///
/// Computed from the eigen-decomposition `J Jᵀ = U diag(σ²) Uᵀ` as
/// `J⁺ᵀ = U diag(1/(σ² + λ²)) Uᵀ J`.
pub fn jacobian_transpose_pinv(j: &Jacobian, damping: PinvDamping, out: &mut Jacobian) -> PinvInfo {
    let mut jjt = Matrix6::<f64>::zeros();
    for c in j.column_iter() {
        let c: Vector6<f64> = c.into_owned();
        jjt.ger(1.0, &c, &c, 1.0);
    }
    let (w, info) = damped_inverse(&jjt, damping);
    // Column by column: a fixed 6 × 6 times 6-vector product touches no heap.
    for (src, mut dst) in j.column_iter().zip(out.column_iter_mut()) {
        dst.copy_from(&(w * src));
    }
    info
}

/// Writes Khatib's dynamically consistent generalised inverse of `Jᵀ`,
/// `J̄ᵀ = (J M⁻¹ Jᵀ)⁻¹ J M⁻¹` (6 × n), into `out`: the wrench at the frame that the joint torques
/// `τ` balance when the arm's inertia `M` is taken into account, `h = J̄ᵀ τ` (paper Sec. III-B).
///
/// Damped as [`jacobian_transpose_pinv`], on the singular values of `J M^(−1/2)` (the square
/// roots of the eigenvalues of `J M⁻¹ Jᵀ`), with `ε` and `λ_max` scaled by `sqrt(n / tr M)` so that
/// they keep their meaning for an arm of unit mean inertia. `mass` (n × n, `M(q)`) is overwritten
/// by its Cholesky factor; `scratch` (6 × n) receives `J M⁻¹`. Allocates nothing. Fails when `M`
/// is not positive definite.
pub fn dynamically_consistent_pinv(
    j: &Jacobian,
    mass: &mut DMatrix<f64>,
    damping: PinvDamping,
    scratch: &mut Jacobian,
    out: &mut Jacobian,
) -> Result<PinvInfo, ModelError> {
    let n = j.ncols();
    let trace = mass.trace();
    if !cholesky_in_place(mass) {
        return Err(ModelError::MassNotPositiveDefinite);
    }
    // Rows of J M⁻¹: solve M x = J[r, :]ᵀ with the factor.
    for r in 0..6 {
        for c in 0..n {
            scratch[(r, c)] = j[(r, c)];
        }
        for c in 0..n {
            let mut v = scratch[(r, c)];
            for k in 0..c {
                v -= mass[(c, k)] * scratch[(r, k)];
            }
            scratch[(r, c)] = v / mass[(c, c)];
        }
        for c in (0..n).rev() {
            let mut v = scratch[(r, c)];
            for k in c + 1..n {
                v -= mass[(k, c)] * scratch[(r, k)];
            }
            scratch[(r, c)] = v / mass[(c, c)];
        }
    }
    let mut a = Matrix6::<f64>::zeros();
    for (jc, xc) in j.column_iter().zip(scratch.column_iter()) {
        let jc: Vector6<f64> = jc.into_owned();
        let xc: Vector6<f64> = xc.into_owned();
        a.ger(1.0, &jc, &xc, 1.0);
    }
    // J M⁻¹ Jᵀ is symmetric; average away rounding.
    let a = 0.5 * (a + a.transpose());
    let scale = (n as f64 / trace).sqrt();
    let scaled = PinvDamping {
        threshold: damping.threshold * scale,
        max_damping: damping.max_damping * scale,
    };
    let (w, info) = damped_inverse(&a, scaled);
    for (src, mut dst) in scratch.column_iter().zip(out.column_iter_mut()) {
        dst.copy_from(&(w * src));
    }
    Ok(info)
}

/// `U diag(1/(σ_k² + λ_k²)) Uᵀ` for the symmetric positive semi-definite `a = U diag(σ²) Uᵀ`,
/// with the damping of [`PinvDamping`].
fn damped_inverse(a: &Matrix6<f64>, damping: PinvDamping) -> (Matrix6<f64>, PinvInfo) {
    let eig = SymmetricEigen::new(*a);
    let mut gains = Vector6::<f64>::zeros();
    let mut min_sv = f64::INFINITY;
    let mut damped = false;
    let eps = damping.threshold;
    for (k, &e) in eig.eigenvalues.iter().enumerate() {
        let s2 = e.max(0.0);
        let s = s2.sqrt();
        min_sv = min_sv.min(s);
        let lambda2 = if s < eps && eps > 0.0 {
            damped = true;
            damping.max_damping.powi(2) * (1.0 - (s / eps).powi(2))
        } else {
            0.0
        };
        let denom = s2 + lambda2;
        gains[k] = if denom > 0.0 { 1.0 / denom } else { 0.0 };
    }
    let u = &eig.eigenvectors;
    (
        u * Matrix6::from_diagonal(&gains) * u.transpose(),
        PinvInfo {
            min_singular_value: min_sv,
            damped,
        },
    )
}

/// Overwrites the lower triangle of the symmetric `m` with its Cholesky factor `L` (`m = L Lᵀ`).
/// False when `m` is not positive definite.
fn cholesky_in_place(m: &mut DMatrix<f64>) -> bool {
    let n = m.nrows();
    for c in 0..n {
        let mut d = m[(c, c)];
        for k in 0..c {
            d -= m[(c, k)] * m[(c, k)];
        }
        // Not positive, or NaN.
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        m[(c, c)] = d;
        for r in c + 1..n {
            let mut v = m[(r, c)];
            for k in 0..c {
                v -= m[(r, k)] * m[(c, k)];
            }
            m[(r, c)] = v / d;
        }
    }
    true
}
