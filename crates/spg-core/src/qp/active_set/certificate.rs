//! The certificate (the module doc, "The certificate"): the KKT measures of the point a run
//! ended at — stationarity, primal and dual feasibility, complementarity, conditioning — and the
//! verdict on them.

// Index loops below mirror the matrix formulas they implement (rows, columns, strides).
#![allow(clippy::needless_range_loop)]

use super::{ActiveSetSolver, KktResiduals, Side};
use crate::qp::SolveFailure;
use crate::qp::dense::{DoubleDouble, dot, inf_norm, solve_upper_transposed};

/// Joints up to which [`ActiveSetSolver::measured_error`] keeps its residual on the stack.
const MAX_EXACT_JOINTS: usize = 32;

impl ActiveSetSolver {
    /// The certificate's measures of the current point `z = z_W` with the current working set
    /// and multipliers (module doc, "The certificate").
    pub fn residuals(&mut self) -> KktResiduals {
        self.measures(None)
    }

    /// [`ActiveSetSolver::residuals`], with the dual measure taken as given where the
    /// iterations have just computed it for this point and working set.
    pub(super) fn measures(&mut self, dual: Option<f64>) -> KktResiduals {
        let (n, m) = (self.n, self.m);
        let mut out = KktResiduals::default();
        // Stationarity, from x itself: the residual against the largest magnitude of the terms
        // that make up any of its components (a normwise backward error: the rounding of one
        // large multiplier spreads over every component through the others), floored at
        // ρ(1 + |x|_∞), below which a residual cannot move x by more than it (the cost curves
        // by at least ρ).
        for j in 0..n {
            let rx = self.rho * self.z[j];
            self.f.g[j] = rx;
            self.f.w[j] = rx.abs();
        }
        for c in 0..m {
            if self.side[c] == Side::Inactive {
                continue;
            }
            let t = self.bound(c);
            let s = self.row_value(c, &self.z) - t;
            // s's own rounding: it is a difference of a_iᵀx and t.
            let magnitude = self.row_scale(c, &self.z) - 1.0 + t.abs();
            let a = &self.normal[c * n..(c + 1) * n];
            for j in 0..n {
                self.f.g[j] += a[j] * s;
                self.f.w[j] += a[j].abs() * magnitude;
            }
        }
        for (col, &c) in self.hard.iter().enumerate() {
            let l = self.f.lambda[col];
            let a = &self.normal[c * n..(c + 1) * n];
            for j in 0..n {
                self.f.g[j] -= l * a[j];
                self.f.w[j] += (l * a[j]).abs();
            }
        }
        let floor = self.rho * (1.0 + inf_norm(&self.z[..n]));
        let scale = self.f.w[..n].iter().fold(floor, |a, v| a.max(*v));
        out.stationarity = inf_norm(&self.f.g[..n]) / scale;
        // … and the step of x that the residual asks for, within the working constraints.
        let x_scale = 1.0 + inf_norm(&self.z[..n]);
        let mut step = self.newton_step(None) / x_scale;
        out.conditioning = self.error_bound() / x_scale;
        if step > self.tolerance || out.conditioning > self.tolerance {
            // Rounding in the residual itself, or a pessimistic bound: measure instead.
            let measured = self.measured_error() / x_scale;
            step = step.min(measured);
            out.conditioning = out.conditioning.min(measured);
        }
        out.stationarity = out.stationarity.max(step);
        // Primal feasibility and complementarity.
        for c in 0..self.count() {
            let working = self.side[c] != Side::Inactive;
            if self.is_own(c) && working {
                continue;
            }
            let v = self.row_value(c, &self.z);
            let inside = v >= self.lower[c] && v <= self.upper[c];
            if inside && !working {
                continue;
            }
            let scale = self.row_scale(c, &self.z);
            out.primal = out.primal.max(self.violation(c, v, scale));
            if working {
                out.complementarity = out.complementarity.max((v - self.bound(c)).abs() / scale);
            }
        }
        // Dual signs, each on its own scale (the iterations' last look at them, if known).
        out.dual = match dual {
            Some(dual) => dual,
            None => {
                let mut worst = 0.0_f64;
                for c in 0..self.count() {
                    if self.side[c] != Side::Inactive {
                        worst = worst.max(self.wrong_sign(c));
                    }
                }
                worst
            }
        };
        out
    }

    /// The error of `x` against the working set's exact minimiser, measured: one step of
    /// iterative refinement from residuals computed in double-double arithmetic — the working
    /// hard constraints' `e = C_W x − b` and the gradient's `r = ρx + A_Wᵀs − C_Wᵀλ` — of which
    /// the step `d = Q₁R⁻ᵀe + Z(ZᵀHZ)⁻¹Zᵀ(r − H Q₁R⁻ᵀe)` is returned as `|d|_∞`. Where the
    /// a-priori bound is pessimistic (structured rows, residuals that lie in well-curved
    /// directions), this is what decides.
    pub(super) fn measured_error(&mut self) -> f64 {
        let (n, k) = (self.n, self.hard.len());
        // d₁ = Q₁ R⁻ᵀ e: the least change that puts x back on the working constraints.
        for col in 0..k {
            let c = self.hard[col];
            let mut e = DoubleDouble::default();
            for j in 0..n {
                e.add_product(self.normal[c * n + j], self.z[j]);
            }
            e.add(-self.bound(c));
            self.f.w[col] = e.value();
        }
        solve_upper_transposed(&self.f.r, n, k, &mut self.f.w);
        for i in 0..n {
            self.f.y[i] = (0..k)
                .map(|col| self.f.q[i * n + col] * self.f.w[col])
                .sum();
        }
        // r − H d₁, with r accurate.
        let mut r = [DoubleDouble::default(); MAX_EXACT_JOINTS];
        let exact = n <= MAX_EXACT_JOINTS;
        if !exact {
            return f64::INFINITY;
        }
        for j in 0..n {
            r[j].add_product(self.rho, self.z[j]);
            r[j].add(-self.rho * self.f.y[j]);
        }
        for &c in &self.soft {
            let a = &self.normal[c * n..(c + 1) * n];
            let mut s = DoubleDouble::default();
            for j in 0..n {
                s.add_product(a[j], self.z[j]);
            }
            s.add(-self.bound(c));
            let ad: f64 = dot(a, &self.f.y);
            for j in 0..n {
                r[j].add_product(a[j], s.hi);
                r[j].add(a[j] * s.lo - a[j] * ad);
            }
        }
        for (col, &c) in self.hard.iter().enumerate() {
            for j in 0..n {
                r[j].add_product(-self.f.lambda[col], self.normal[c * n + j]);
            }
        }
        for j in 0..n {
            self.f.g[j] = r[j].value();
        }
        self.newton_step(None);
        (0..n)
            .map(|i| (self.f.y[i] + self.f.d[i]).abs())
            .fold(0.0, f64::max)
    }

    /// The certificate of the point a run ended at: `Ok(hot)` if it passes.
    pub(super) fn certify(&mut self, hot: bool) -> Result<bool, SolveFailure> {
        let r = self.measures(Some(self.f.dual));
        if r.max() <= self.tolerance {
            Ok(hot)
        } else if r.conditioning > self.tolerance
            && r.stationarity
                .max(r.primal)
                .max(r.dual)
                .max(r.complementarity)
                <= self.tolerance
        {
            Err(SolveFailure::IllConditioned)
        } else {
            Err(SolveFailure::NotCertified)
        }
    }
}
