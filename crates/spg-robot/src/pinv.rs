//! The damped pseudoinverse of `Jᵀ`, which maps joint torques to the static wrench
//! `h_s = J⁺ᵀ τ_s` (paper eq. 4 and Sec. III-B).

use nalgebra::{Matrix6, SymmetricEigen, Vector6};

use crate::Jacobian;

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
    let eig = SymmetricEigen::new(jjt);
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
    let w = u * Matrix6::from_diagonal(&gains) * u.transpose();
    // Column by column: a fixed 6 × 6 times 6-vector product touches no heap.
    for (src, mut dst) in j.column_iter().zip(out.column_iter_mut()) {
        dst.copy_from(&(w * src));
    }
    PinvInfo {
        min_singular_value: min_sv,
        damped,
    }
}
