//! One working-set solve (the module doc, "One working-set solve"): the factorisation of the
//! working hard constraints, the least-squares solve of the own rows in their null space, the
//! hard multipliers, and the solve's first-order error bound.

// Index loops below mirror the matrix formulas they implement (rows, columns, strides).
#![allow(clippy::needless_range_loop)]

use super::{ActiveSetSolver, INDEPENDENCE_TOLERANCE, ROUNDING, Side};
use crate::qp::SolveFailure;
use crate::qp::dense::{
    dot, frobenius_upper, reflect_column, reflect_from, reflector, solve_upper,
    solve_upper_transposed, triangular_condition,
};

/// The buffers of one working-set solve, all n × n or (m + n) × n, row-major with stride n.
pub(super) struct Factors {
    /// `Q` of `C_Wᵀ = Q [R; 0]`, explicit: columns `0..k` span the working normals, `k..n` are
    /// the null space `Z`.
    pub(super) q: Vec<f64>,
    /// `R` of that factorisation (upper triangle of its first k rows).
    pub(super) r: Vec<f64>,
    /// `R_B` of `[A_W Z; √ρ I] = Q_B [R_B; 0]` (upper triangle of its first n − k rows), and its
    /// working space.
    pub(super) b: Vec<f64>,
    /// Scratch for the triangular inverses of the error bound (of `R`, then of `R_B`).
    pub(super) b_inv: Vec<f64>,
    /// The least-squares right-hand side, then `Q_Bᵀ` times it.
    pub(super) rhs: Vec<f64>,
    /// Householder scalars, and `R`'s diagonal while its place holds a reflector.
    pub(super) beta: Vec<f64>,
    pub(super) diagonal: Vec<f64>,
    /// The bounds the own rows of the working set are held at, `t`.
    pub(super) t: Vec<f64>,
    /// `y`, then scratch vectors of n.
    pub(super) y: Vec<f64>,
    pub(super) w: Vec<f64>,
    pub(super) d: Vec<f64>,
    pub(super) g: Vec<f64>,
    /// Multipliers of the working hard constraints.
    pub(super) lambda: Vec<f64>,
    /// `|x_p|` and `|[t − A_W x_p; 0]|` of the last solve, for its error bound.
    pub(super) x_p_norm: f64,
    /// The largest wrong-sign measure at the iterations' last look.
    pub(super) dual: f64,
    pub(super) rhs_norm: f64,
}

impl Factors {
    pub(super) fn new(n: usize, m: usize) -> Factors {
        Factors {
            q: vec![0.0; n * n],
            r: vec![0.0; n * n],
            b: vec![0.0; (m + n) * n],
            b_inv: vec![0.0; n * n],
            rhs: vec![0.0; m + n],
            beta: vec![0.0; n],
            diagonal: vec![0.0; n],
            t: vec![0.0; m],
            y: vec![0.0; n],
            w: vec![0.0; n],
            d: vec![0.0; n],
            g: vec![0.0; n],
            lambda: vec![0.0; n],
            x_p_norm: 0.0,
            dual: 0.0,
            rhs_norm: 0.0,
        }
    }
}

impl ActiveSetSolver {
    /// Solves for the working set's minimiser `z_W` and the hard multipliers (module doc, "One
    /// working-set solve"): the working set's bounds, then its three stages.
    pub(super) fn solve_working_set(&mut self) -> Result<(), SolveFailure> {
        let (n, m) = (self.n, self.m);
        let k = self.hard.len();
        if k > n {
            // More hard constraints than unknowns (a hot start whose old set met a newly
            // collapsed interval) cannot be independent.
            return Err(SolveFailure::SingularWorkingSet);
        }
        self.soft.clear();
        for c in 0..m {
            if self.side[c] != Side::Inactive {
                self.soft.push(c);
            }
        }
        // The bounds the working constraints are held at: hard ones in `w`, own rows in `t`.
        for i in 0..k {
            self.f.w[i] = self.bound(self.hard[i]);
        }
        for i in 0..self.soft.len() {
            self.f.t[i] = self.bound(self.soft[i]);
        }
        self.f.x_p_norm = self.factor_hard()?;
        self.f.rhs_norm = self.solve_soft();
        self.hard_multipliers();
        if self
            .z_w
            .iter()
            .chain(&self.f.lambda[..k])
            .all(|v| v.is_finite())
        {
            Ok(())
        } else {
            Err(SolveFailure::SingularWorkingSet)
        }
    }

    /// Stage 1: `C_Wᵀ = Q [R; 0]` (the working normals as the columns of an n × k matrix in
    /// `r`), `Q` explicit, and the particular solution `x_p = Q₁ R⁻ᵀ b` into `z_W`'s `x`.
    /// Returns `|x_p|`.
    fn factor_hard(&mut self) -> Result<f64, SolveFailure> {
        let n = self.n;
        let k = self.hard.len();
        let f = &mut self.f;
        for (col, &c) in self.hard.iter().enumerate() {
            let normal = &self.normal[c * n..(c + 1) * n];
            for (i, v) in normal.iter().enumerate() {
                f.r[i * n + col] = *v;
            }
        }
        for col in 0..k {
            let (beta, alpha) = reflector(&mut f.r, n, n, col);
            let norm = self.norm[self.hard[col]];
            if alpha.is_nan() || alpha.abs() <= INDEPENDENCE_TOLERANCE * norm {
                return Err(SolveFailure::SingularWorkingSet);
            }
            f.beta[col] = beta;
            for other in col + 1..k {
                reflect_column(&mut f.r, n, n, col, beta, other);
            }
            // R's diagonal waits in `diagonal` while the reflector's vector is needed.
            f.diagonal[col] = alpha;
        }
        // Q = H₀ H₁ … H_{k−1}, applied to the identity from the last reflector on.
        f.q.fill(0.0);
        for i in 0..n {
            f.q[i * n + i] = 1.0;
        }
        for col in (0..k).rev() {
            // Columns before `col` are still those of the identity where H_col acts.
            for other in col..n {
                reflect_from(&f.r, &mut f.q, n, n, col, f.beta[col], other);
            }
        }
        for col in 0..k {
            f.r[col * n + col] = f.diagonal[col];
        }
        // x_p = Q₁ R⁻ᵀ b.
        solve_upper_transposed(&f.r, n, k, &mut f.w);
        let x = &mut self.z_w[..n];
        for (i, xi) in x.iter_mut().enumerate() {
            *xi = (0..k).map(|col| f.q[i * n + col] * f.w[col]).sum();
        }
        Ok(x.iter().map(|v| v * v).sum::<f64>().sqrt())
    }

    /// Stage 2: `y` from `[√ρ I; A_W Z] y ≈ [0; t − A_W x_p]`, added to `x` as `Z y`, then the
    /// own rows' slacks. The `√ρ I` block makes the QR sparse: column `col`'s reflector touches
    /// row `col` (R's row) and the `A_W Z` rows only, so it is built and applied over those
    /// `1 + m_W` rows. Returns `|t − A_W x_p|`.
    fn solve_soft(&mut self) -> f64 {
        let (n, m) = (self.n, self.m);
        let k = self.hard.len();
        let p = n - k;
        let f = &mut self.f;
        let x = &mut self.z_w[..n];
        let mw = self.soft.len();
        let root = self.rho.sqrt();
        let mut rhs_norm = 0.0;
        for row in 0..p {
            f.b[row * n..row * n + p].fill(0.0);
            f.b[row * n + row] = root;
            f.rhs[row] = 0.0;
        }
        if p > 0 && mw == 0 {
            // No own row pulls: y = 0, and R_B = √ρ I.
            f.y[..p].fill(0.0);
        } else if p > 0 {
            for (i, &c) in self.soft.iter().enumerate() {
                let a = &self.normal[c * n..(c + 1) * n];
                let row = (p + i) * n;
                if k == 0 {
                    // Z = I exactly (no reflector was applied).
                    f.b[row..row + n].copy_from_slice(a);
                } else {
                    for col in 0..p {
                        f.b[row + col] = (0..n).map(|j| a[j] * f.q[j * n + k + col]).sum();
                    }
                }
                f.rhs[p + i] = f.t[i] - dot(a, x);
            }
            rhs_norm = f.rhs[p..p + mw].iter().map(|v| v * v).sum::<f64>().sqrt();
            sparse_least_squares(f, n, p, mw);
            f.y[..p].copy_from_slice(&f.rhs[..p]);
            solve_upper(&f.b, n, p, &mut f.y);
            if k == 0 {
                for (xi, yi) in x.iter_mut().zip(&f.y[..p]) {
                    *xi += yi;
                }
            } else {
                for (i, xi) in x.iter_mut().enumerate() {
                    *xi += (0..p)
                        .map(|col| f.q[i * n + k + col] * f.y[col])
                        .sum::<f64>();
                }
            }
        }
        // The own rows' slacks: s_i = a_iᵀx − t_i in the working set, 0 outside it.
        for c in 0..m {
            self.z_w[n + c] = 0.0;
        }
        for (i, &c) in self.soft.iter().enumerate() {
            let s = dot(&self.normal[c * n..(c + 1) * n], &self.z_w[..n]) - f.t[i];
            self.z_w[n + c] = s;
        }
        rhs_norm
    }

    /// Stage 3: `R λ = Q₁ᵀ g`, `g = ρx + A_Wᵀ s`.
    fn hard_multipliers(&mut self) {
        let n = self.n;
        let k = self.hard.len();
        let f = &mut self.f;
        let (x, s) = self.z_w.split_at(n);
        for j in 0..n {
            f.g[j] = self.rho * x[j];
        }
        for &c in &self.soft {
            let a = &self.normal[c * n..(c + 1) * n];
            for j in 0..n {
                f.g[j] += a[j] * s[c];
            }
        }
        for col in 0..k {
            f.lambda[col] = (0..n).map(|i| f.q[i * n + col] * f.g[i]).sum();
        }
        solve_upper(&f.r, n, k, &mut f.lambda);
    }

    /// The first-order error bound of the last working-set solve (module doc, "conditioning"),
    /// in `x`'s units.
    pub(super) fn error_bound(&mut self) -> f64 {
        let (n, k) = (self.n, self.hard.len());
        let p = n - k;
        let f = &mut self.f;
        let y_norm = f.y[..p].iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut bound = 0.0;
        if k > 0 {
            let kappa = triangular_condition(&f.r, n, k, &mut f.b_inv, &mut f.d);
            bound += kappa * (f.x_p_norm + y_norm);
        }
        if p > 0 {
            let b_norm = frobenius_upper(&f.b, n, p);
            let kappa = triangular_condition(&f.b, n, p, &mut f.b_inv, &mut f.d);
            let s = &self.z_w[n..];
            let residual = (self.soft.iter().map(|&c| s[c] * s[c]).sum::<f64>()
                + self.rho * y_norm * y_norm)
                .sqrt();
            bound += kappa * y_norm + kappa * (f.rhs_norm + kappa * residual) / b_norm;
        }
        let bound = ROUNDING * bound;
        if bound.is_nan() { f64::INFINITY } else { bound }
    }
}

/// The Householder QR of `[√ρ I; A_W Z]` (p columns, its `√ρ I` block in rows `0..p` of `b`,
/// the `m_W` rows of `A_W Z` below), each reflector applied to the columns after it and to the
/// right-hand side `rhs`: `b`'s leading p × p triangle becomes `R_B`, `rhs` becomes `Q_Bᵀ rhs`.
fn sparse_least_squares(f: &mut Factors, n: usize, p: usize, mw: usize) {
    for col in 0..p {
        let lower = |i: usize| (p + i) * n + col;
        let x0 = f.b[col * n + col];
        let below: f64 = (0..mw).map(|i| f.b[lower(i)] * f.b[lower(i)]).sum();
        let norm = (x0 * x0 + below).sqrt();
        let alpha = if x0 > 0.0 { -norm } else { norm };
        let v0 = x0 - alpha;
        let beta = 1.0 / (norm * v0.abs());
        for other in col + 1..p {
            let w = beta
                * (v0 * f.b[col * n + other]
                    + (0..mw)
                        .map(|i| f.b[lower(i)] * f.b[(p + i) * n + other])
                        .sum::<f64>());
            f.b[col * n + other] -= w * v0;
            for i in 0..mw {
                let v = f.b[lower(i)];
                f.b[(p + i) * n + other] -= w * v;
            }
        }
        let w =
            beta * (v0 * f.rhs[col] + (0..mw).map(|i| f.b[lower(i)] * f.rhs[p + i]).sum::<f64>());
        f.rhs[col] -= w * v0;
        for i in 0..mw {
            let v = f.b[lower(i)];
            f.rhs[p + i] -= w * v;
        }
        f.b[col * n + col] = alpha;
    }
}
