//! A dense primal active-set method for the level QP, on the slack-eliminated problem, with
//! orthogonal factorisations, hot-started from the previous step's working set.
//!
//! **The problem it solves.** For fixed `x = q̇_v` the best slack of an own row is its distance
//! outside its interval, so the level (eqs. 10–13) is the n-variable problem
//! ```text
//! min ½ρ|x|² + ½ Σ_own dist(a_iᵀx, [β_m,i, β_M,i])²   s.t.  l_c ≤ c_cᵀx ≤ u_c (held rows, joints)
//! ```
//! (the reduction of Escande, Mansard & Wieber, "Hierarchical quadratic programming", IJRR
//! 2014, that makes slack variables free in active-set methods). The method is the classical primal
//! active-set method for strictly convex QPs (Nocedal & Wright, *Numerical Optimization*, 2nd
//! ed., Algorithm 16.3) in the variables `z = (x, s)` of eq. 10, where the working set `W` holds
//! two kinds of members:
//! - an **own row** at a side `t_i` (`β_m` or `β_M`; always, for an equality row): its slack is
//!   `s_i = a_iᵀx − t_i` and it adds `½ s_i²` to the cost. An own row outside `W` has `s_i = 0`
//!   and must lie inside its interval. Own rows carry their own slack coordinate, so they never
//!   make a working set singular, and they never enter a constraint matrix below;
//! - a **hard constraint** (a held row within its hold band, eq. 12, or a joint bound, eq. 13) at
//!   one side, or fixed where its interval is collapsed.
//!
//! **One working-set solve** (Golub & Van Loan, *Matrix Computations*, 4th ed., §6.2 — the
//! null-space method for equality-constrained least squares): the minimiser of
//! `½ρ|x|² + ½|A_W x − t|²` subject to `C_W x = b` comes from two Householder QR factorisations,
//! never from normal equations, so the conditioning of rows 600 times a joint row against a ρ of
//! 1e-8 is not squared:
//! 1. `C_Wᵀ = Q [R; 0]` (n × k, k ≤ n hard constraints): the particular point
//!    `x_p = Q₁ R⁻ᵀ b` and the null space `Z = Q₂` of the working hard constraints;
//! 2. `x = x_p + Z y` with `y` the least-squares solution of `[A_W Z; √ρ I] y ≈ [t − A_W x_p; 0]`
//!    (`Zᵀx_p = 0`, so `ρ|x|² = ρ|x_p|² + ρ|y|²`), by a second QR, `R_B`;
//! 3. the hard multipliers from `R λ = Q₁ᵀ g`, `g = ρx + A_Wᵀ s` the cost's gradient.
//!
//! A hard constraint joins `W` only if the part of its normal outside the span of the working
//! normals, `|Zᵀc|`, is at least [`INDEPENDENCE_TOLERANCE`] of `|c|`: a dependent constraint
//! does not move along a step (exactly, in exact arithmetic), and adding it would make `R`
//! singular. So `k ≤ n`, and a singular working set can only come from a hot start whose old
//! hard set has become dependent (then the method starts cold).
//!
//! **Hot start.** The working set that solved the level at the previous step is tried first: on
//! most steps its minimiser is feasible and its multipliers have the right signs, and the level
//! costs one working-set solve. If the minimiser is feasible but a multiplier has the wrong sign,
//! the method continues from it; if it is infeasible, the method starts cold from the level
//! above's solution (feasible for the hard constraints: it held them itself) clamped into the
//! joint bounds, with the own rows at their best slacks and the constraints active there as the
//! working set. A run that continued from the hot start and ends where the certificate does not
//! pass is run once more, cold, before the level is handed on (at a contact's onset the path from
//! the old working set can end short where the cold path does not).
//!
//! **Iterations.** From a feasible `z`, step towards the working set's minimiser `z_W`; a
//! constraint that blocks the step joins `W`; at `z_W`, of the members whose sign is wrong
//! beyond the tolerance (each on its own scale, see below) the one that pushes hardest on the
//! cost's gradient leaves `W` (Dantzig's rule on normalised constraints); when none is wrong,
//! `z_W` is optimal. One iteration is one working-set solve. After
//! [`crate::SolverConfig::active_set_max_iterations`] the method gives up, or earlier where the
//! step's iteration budget leaves the level less ([`LevelSolver::limit_next_solve`]).
//!
//! **The certificate** ([`KktResiduals`], every measure against
//! [`crate::SolverConfig::certificate_tolerance`]). An answer is returned only if
//! - *stationarity*, recomputed from `x` itself (`s_i = a_iᵀx − t_i`), holds twice over: the
//!   residual `r = ρx + Σ a_i s_i − Σ λ_k c_k` against the largest magnitude of the terms that
//!   make up any of its components (a normwise backward error: the rounding of one large
//!   multiplier spreads over every component), floored at `ρ(1 + |x|_∞)`; and the step of `x`
//!   that `r` asks for within the working constraints, `Z(ZᵀHZ)⁻¹Zᵀr`, within
//!   `tol · (1 + |x|_∞)` — in the directions only ρ curves, a small residual is a large error;
//! - *primal feasibility*: every hard constraint, and every own row outside `W`, lies in its
//!   interval within `tol · (1 + Σ_j |c_j x_j|)`, its own row's scale;
//! - *complementarity*: every working hard constraint is at its bound, to the same scale;
//! - *dual signs*, each on its own scale, by how far `x` would move were the member released:
//!   for a hard constraint's wrong-signed multiplier `λ_k`, `|λ_k| / (dᵀHd) · |d|_∞` with `d`
//!   the cheapest direction that moves that constraint alone (`C_W d = e_k`, minimal in
//!   `H = ρI + A_WᵀA_W`); for an own row on the wrong side of the bound it is held at, the
//!   Newton step without its term and its curvature (and its distance on its row scale), all
//!   within `tol · (1 + |x|_∞)` — not relative to the largest multiplier, which would let one
//!   strong row loosen every other sign test;
//! - *conditioning*: the solve's error — the first-order bound of the two least-squares solves
//!   (Golub & Van Loan, Theorem 6.1.6: `ε(κ|y| + κ|b|/|B| + κ²|r|/|B|)`, `κ` the Frobenius
//!   condition number, `ε` a few unit roundoffs), or, where that bound (or the stationarity
//!   step) exceeds the tolerance, the error measured by one step of iterative refinement from
//!   residuals computed in double-double arithmetic — is within `tol · (1 + |x|_∞)`.
//!
//! The QP is strictly convex, so these conditions make a certified point the unique optimum to
//! the stated accuracy; `crates/spg-core/tests/exact_reference.rs` checks that against exact
//! rational arithmetic. Anything else is reported as a [`SolveFailure`] (`NotCertified`, or
//! `IllConditioned` where only the solve's error fails) and the level goes to Clarabel.

// Index loops below mirror the matrix formulas they implement (rows, columns, strides).
#![allow(clippy::needless_range_loop)]

mod certificate;
mod factor;

use self::factor::Factors;
use super::{LevelProblem, LevelSolver, SolveFailure, SolveResult, SolveStatus};
use crate::config::SolverConfig;
use crate::qp::dense::{dot, inf_norm, solve_upper, solve_upper_transposed};
use crate::task::RowKind;

/// A hard constraint is linearly independent of the working hard constraints when the part of
/// its normal outside their span is at least this fraction of its length.
pub const INDEPENDENCE_TOLERANCE: f64 = 1e-10;

/// A constraint blocks a step only if the step moves it by more than this fraction of the
/// certificate tolerance (relative to `1 + |c_cᵀz|`): a constraint that moves less is at its
/// bound to within rounding and lets the step pass.
const MOTION_TOLERANCE: f64 = 0.01;

/// The error bound's unit: a few unit roundoffs (the factorisations' backward errors are a
/// small multiple of `ε` for these sizes).
const ROUNDING: f64 = 4.0 * f64::EPSILON;

/// Where a constraint stands in the working set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Not in the working set.
    Inactive,
    /// Held at its lower bound (multiplier ≥ 0).
    Lower,
    /// Held at its upper bound (multiplier ≤ 0).
    Upper,
    /// An equality (`l_c = u_c`), always in the working set, multiplier free.
    Fixed,
}

/// The certificate's measures of a candidate, each relative to its own scale (see the module's
/// doc); the answer is certified when the largest is within the tolerance.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct KktResiduals {
    /// Largest `|ρx_j + Σ a_ij s_i − Σ λ_k c_kj|` over the sum of its terms' magnitudes.
    pub stationarity: f64,
    /// Largest violation of a hard constraint, or of an own row outside the working set, over
    /// its row scale `1 + Σ_j |c_j x_j|`.
    pub primal: f64,
    /// Largest wrong sign: an own row in the working set on the wrong side of its bound (over its
    /// row scale), or the motion of `x` were a wrong-signed hard constraint released (over
    /// `1 + |x|_∞`).
    pub dual: f64,
    /// Largest distance of a working hard constraint from its bound over its row scale.
    pub complementarity: f64,
    /// The first-order error bound of the working-set solve over `1 + |x|_∞`.
    pub conditioning: f64,
}

impl KktResiduals {
    /// The largest of the five.
    pub fn max(&self) -> f64 {
        self.stationarity
            .max(self.primal)
            .max(self.dual)
            .max(self.complementarity)
            .max(self.conditioning)
    }
}

/// The primal active-set solver of one level, with fixed-capacity buffers.
pub struct ActiveSetSolver {
    n: usize,
    /// Own rows m; constraints `0..m` are own rows.
    m: usize,
    /// Held rows h; constraints `m..m + h` are held rows, `m + h..m + h + n` the joints.
    h: usize,
    max_iterations: u32,
    /// The next solve's limit: the cap, or less where the step's budget leaves less
    /// ([`LevelSolver::limit_next_solve`]).
    limit: u32,
    tolerance: f64,
    rho: f64,
    /// `c_c` restricted to `x` (row-major, constraints × n).
    normal: Vec<f64>,
    /// `|c_c|` (without the slack coordinate of own rows).
    norm: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    side: Vec<Side>,
    /// The working set that solved the previous step, if the previous solve succeeded.
    previous: Vec<Side>,
    has_previous: bool,
    /// Whether the last run continued from the previous step's working set (a failure there is
    /// retried cold).
    hot_path: bool,
    /// The working hard constraints, in the order of `C_W`'s rows and of `lambda`.
    hard: Vec<usize>,
    /// The own rows in the working set.
    soft: Vec<usize>,
    /// The factorisation of the current working set (see [`Factors`]).
    f: Factors,
    /// The current iterate `z = (x, s)` and the working set's minimiser `z_W`.
    z: Vec<f64>,
    z_w: Vec<f64>,
}

impl ActiveSetSolver {
    /// Buffers for a level with n joints, m own rows and h held rows.
    pub fn new(n: usize, m: usize, h: usize, config: &SolverConfig) -> ActiveSetSolver {
        let count = m + h + n;
        ActiveSetSolver {
            n,
            m,
            h,
            max_iterations: config.active_set_max_iterations,
            limit: config.active_set_max_iterations,
            tolerance: config.certificate_tolerance,
            rho: 1.0,
            normal: vec![0.0; count * n],
            norm: vec![0.0; count],
            lower: vec![0.0; count],
            upper: vec![0.0; count],
            side: vec![Side::Inactive; count],
            previous: vec![Side::Inactive; count],
            has_previous: false,
            hot_path: false,
            hard: Vec::with_capacity(n),
            soft: Vec::with_capacity(m),
            f: Factors::new(n, m),
            z: vec![0.0; n + m],
            z_w: vec![0.0; n + m],
        }
    }

    /// Forgets the previous step's working set: the next solve starts cold (as after a failed
    /// solve). For measuring a level's cost ([`crate::bound`]).
    pub fn start_cold(&mut self) {
        self.has_previous = false;
    }

    /// Number of constraints (own rows, held rows, joints).
    fn count(&self) -> usize {
        self.m + self.h + self.n
    }

    fn is_own(&self, c: usize) -> bool {
        c < self.m
    }

    fn normal(&self, c: usize) -> &[f64] {
        &self.normal[c * self.n..(c + 1) * self.n]
    }

    /// `c_cᵀx`, the constraint's value without its slack.
    fn row_value(&self, c: usize, x: &[f64]) -> f64 {
        dot(self.normal(c), &x[..self.n])
    }

    /// `c_cᵀz` (for an own row, `a_iᵀx − s_i`).
    fn value(&self, c: usize, z: &[f64]) -> f64 {
        let x = self.row_value(c, z);
        if self.is_own(c) { x - z[self.n + c] } else { x }
    }

    /// `1 + Σ_j |c_cj x_j|`: the scale a constraint's value is judged against (the magnitude of
    /// the terms that make it up, so also the scale of its rounding).
    fn row_scale(&self, c: usize, x: &[f64]) -> f64 {
        1.0 + self
            .normal(c)
            .iter()
            .zip(&x[..self.n])
            .map(|(a, v)| (a * v).abs())
            .sum::<f64>()
    }

    /// Copies the problem into the constraint buffers. Fails on a problem of another size, on
    /// non-finite data and on own rows whose bounds cross.
    fn load(&mut self, problem: &LevelProblem<'_>) -> Result<(), SolveFailure> {
        let (n, m) = (self.n, self.m);
        if problem.n() != n
            || problem.own_rows().len() != m
            || problem.held_rows().len() != self.h
            || problem.joint_bounds().len() != n
        {
            return Err(SolveFailure::ProblemSize);
        }
        self.rho = problem.rho();
        if !(self.rho.is_finite() && self.rho > 0.0) {
            return Err(SolveFailure::NonFinite);
        }
        let own = problem.own_rows();
        let joints = problem.joint_bounds();
        for c in 0..self.count() {
            let (row, lo, hi) = if c < m {
                let r = own.start + c;
                let (lo, hi) = problem.own_bounds(r);
                (Some(r), lo, hi)
            } else if c < m + self.h {
                let r = c - m;
                let (lo, hi) = problem.held_bounds(r);
                (Some(r), lo, hi)
            } else {
                let j = c - m - self.h;
                (None, joints[j].lower, joints[j].upper)
            };
            let normal = &mut self.normal[c * n..(c + 1) * n];
            match row {
                Some(r) => {
                    for (j, v) in normal.iter_mut().enumerate() {
                        *v = problem.a(r, j);
                    }
                }
                None => {
                    normal.fill(0.0);
                    normal[c - m - self.h] = 1.0;
                }
            }
            self.norm[c] = normal.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !self.norm[c].is_finite()
                || lo.is_nan()
                || hi.is_nan()
                || lo == f64::INFINITY
                || hi == f64::NEG_INFINITY
            {
                return Err(SolveFailure::NonFinite);
            }
            if lo > hi {
                return Err(SolveFailure::CrossedBounds);
            }
            self.lower[c] = lo;
            self.upper[c] = hi;
        }
        // Own equality rows are always in the working set.
        for c in 0..m {
            if problem.kind(own.start + c) == RowKind::Equality {
                self.upper[c] = self.lower[c];
            }
        }
        Ok(())
    }

    /// The side a constraint may take now, given the side it had: equalities are fixed, a side
    /// with an infinite bound is dropped.
    fn admissible(&self, c: usize, side: Side) -> Side {
        if self.lower[c] == self.upper[c] {
            return Side::Fixed;
        }
        match side {
            Side::Lower if self.lower[c].is_finite() => Side::Lower,
            Side::Upper if self.upper[c].is_finite() => Side::Upper,
            _ => Side::Inactive,
        }
    }

    /// Makes the working set of the constraints to which `sides` gives a side.
    fn set_working(&mut self, sides: impl Fn(&Self, usize) -> Side) {
        self.hard.clear();
        for c in 0..self.count() {
            let s = self.admissible(c, sides(self, c));
            self.side[c] = s;
            if s != Side::Inactive && !self.is_own(c) {
                self.hard.push(c);
            }
        }
    }

    /// Adds constraint c at `side` to the working set. A hard constraint joins only when it is
    /// independent of the working ones, so there are at most n of them.
    fn add(&mut self, c: usize, side: Side) -> Result<(), SolveFailure> {
        if !self.is_own(c) {
            if self.hard.len() == self.n {
                return Err(SolveFailure::SingularWorkingSet);
            }
            self.hard.push(c);
        }
        self.side[c] = side;
        Ok(())
    }

    /// Takes constraint c out of the working set.
    fn remove(&mut self, c: usize) {
        if let Some(p) = self.hard.iter().position(|&h| h == c) {
            self.hard.swap_remove(p);
        }
        self.side[c] = Side::Inactive;
    }

    /// The bound a working constraint is held at (`t_i` of an own row).
    fn bound(&self, c: usize) -> f64 {
        match self.side[c] {
            Side::Upper => self.upper[c],
            _ => self.lower[c],
        }
    }
    /// How far `x` would move were working hard constraint `col` (its position in `hard`)
    /// released: `|λ| / (dᵀHd) · |d|_∞`, `d` the direction of least `dᵀHd` that moves it alone
    /// (`C_W d = e_col`, `H = ρI + A_WᵀA_W`), from the current factorisation.
    fn release_motion(&mut self, col: usize) -> f64 {
        let (n, k) = (self.n, self.hard.len());
        let p = n - k;
        let f = &mut self.f;
        // d₀ = Q₁ R⁻ᵀ e_col satisfies C_W d₀ = e_col.
        f.w[..k].fill(0.0);
        f.w[col] = 1.0;
        solve_upper_transposed(&f.r, n, k, &mut f.w);
        for i in 0..n {
            f.d[i] = (0..k).map(|c| f.q[i * n + c] * f.w[c]).sum();
        }
        // Plus Z y_d, y_d = −(ZᵀHZ)⁻¹ ZᵀH d₀ with ZᵀHZ = R_BᵀR_B and ZᵀH d₀ = Zᵀ A_Wᵀ A_W d₀.
        if p > 0 {
            f.g.fill(0.0);
            for &c in &self.soft {
                let a = &self.normal[c * n..(c + 1) * n];
                let u = dot(a, &f.d);
                for j in 0..n {
                    f.g[j] += a[j] * u;
                }
            }
            for c in 0..p {
                f.w[c] = -(0..n).map(|i| f.q[i * n + k + c] * f.g[i]).sum::<f64>();
            }
            solve_upper_transposed(&f.b, n, p, &mut f.w);
            solve_upper(&f.b, n, p, &mut f.w);
            for i in 0..n {
                f.d[i] += (0..p).map(|c| f.q[i * n + k + c] * f.w[c]).sum::<f64>();
            }
        }
        let mut curvature = self.rho * dot(&f.d, &f.d);
        for &c in &self.soft {
            let u = dot(&self.normal[c * n..(c + 1) * n], &f.d);
            curvature += u * u;
        }
        let reach = f.d.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        self.f.lambda[col].abs() / curvature * reach
    }

    /// `Z (ZᵀHZ)⁻¹ Zᵀ v` for the vector in `f.g` (the step of `x` that a force `v` on the cost's
    /// gradient asks for, within the working hard constraints), left in `f.d`; returns `|·|_∞`.
    /// `ZᵀHZ = R_BᵀR_B` comes from the current factorisation. With `release = Some(s_i)`, `v`
    /// is an own row's `a_i s_i` and that row's curvature `a_i a_iᵀ` is taken out of `H` first
    /// (Sherman–Morrison), as when it leaves the working set.
    fn newton_step(&mut self, release: Option<f64>) -> f64 {
        let (n, k) = (self.n, self.hard.len());
        let p = n - k;
        let f = &mut self.f;
        if p == 0 {
            f.d.fill(0.0);
            return 0.0;
        }
        for c in 0..p {
            f.w[c] = (0..n).map(|i| f.q[i * n + k + c] * f.g[i]).sum();
        }
        solve_upper_transposed(&f.b, n, p, &mut f.w);
        let mut factor = 1.0;
        if let Some(slack) = release {
            // With u = Zᵀa_i and Zᵀv = u s_i: (M − uuᵀ)⁻¹ u = M⁻¹u / (1 − uᵀM⁻¹u), and
            // uᵀM⁻¹u = |R_B⁻ᵀu|² = |w|² / s_i² < 1 (M − uuᵀ ≥ ρI).
            let q: f64 = f.w[..p].iter().map(|v| v * v).sum::<f64>() / (slack * slack);
            factor = 1.0 / (1.0 - q).max(f64::EPSILON);
        }
        solve_upper(&f.b, n, p, &mut f.w);
        let mut reach = 0.0_f64;
        for i in 0..n {
            f.d[i] = factor * (0..p).map(|c| f.q[i * n + k + c] * f.w[c]).sum::<f64>();
            reach = reach.max(f.d[i].abs());
        }
        reach
    }

    /// How wrong working constraint c's sign is, on its own scale (module doc, "dual signs");
    /// 0 when right.
    fn wrong_sign(&mut self, c: usize) -> f64 {
        let x_scale = 1.0 + inf_norm(&self.z[..self.n]);
        if self.is_own(c) {
            // λ_i = −s_i: a row held at β_m must be at or below it (s ≤ 0); s from x itself.
            let s = self.row_value(c, &self.z) - self.bound(c);
            let wrong = match self.side[c] {
                Side::Lower => s,
                Side::Upper => -s,
                Side::Fixed | Side::Inactive => 0.0,
            };
            if wrong <= 0.0 {
                return 0.0;
            }
            // On the row's own scale, and by how far x would move were the row released: its
            // term a_i s_i leaves the gradient and its curvature a_i a_iᵀ the Hessian.
            let n = self.n;
            for j in 0..n {
                self.f.g[j] = self.normal[c * n + j] * s;
            }
            let motion = self.newton_step(Some(s));
            return (wrong / self.row_scale(c, &self.z)).max(motion / x_scale);
        }
        let col = self.hard.iter().position(|&h| h == c).unwrap_or(0);
        let lambda = self.f.lambda[col];
        let wrong = match self.side[c] {
            Side::Lower => lambda < 0.0,
            Side::Upper => lambda > 0.0,
            Side::Fixed | Side::Inactive => false,
        };
        if wrong {
            self.release_motion(col) / x_scale
        } else {
            0.0
        }
    }

    /// The working constraint to release: of those whose sign is wrong beyond the tolerance
    /// (each on its own scale, [`ActiveSetSolver::wrong_sign`]), the one that pushes hardest —
    /// the largest force `|λ_k| |c_k|` (`|s_i| |a_i|` for an own row) on the cost's gradient
    /// (Dantzig's rule on normalised constraints: choosing by the release motion instead makes
    /// the iterations wander between nearly collapsed rows).
    fn worst_multiplier(&mut self) -> Option<usize> {
        let mut worst = None;
        let mut worst_force = 0.0;
        self.f.dual = 0.0;
        for c in 0..self.count() {
            if self.side[c] == Side::Inactive {
                continue;
            }
            let wrong = self.wrong_sign(c);
            self.f.dual = self.f.dual.max(wrong);
            if wrong <= self.tolerance {
                continue;
            }
            let force = if self.is_own(c) {
                (self.row_value(c, &self.z) - self.bound(c)).abs() * self.norm[c]
            } else {
                let col = self.hard.iter().position(|&h| h == c).unwrap_or(0);
                self.f.lambda[col].abs() * self.norm[c]
            };
            if worst.is_none() || force > worst_force {
                worst_force = force;
                worst = Some(c);
            }
        }
        worst
    }

    /// How far `v` lies outside constraint c's interval, relative to `scale`.
    fn violation(&self, c: usize, v: f64, scale: f64) -> f64 {
        (self.lower[c] - v).max(v - self.upper[c]).max(0.0) / scale
    }

    fn feasible(&self, z: &[f64]) -> bool {
        (0..self.count()).all(|c| {
            let v = self.value(c, z);
            // The scale is needed only where the interval is left.
            (v >= self.lower[c] && v <= self.upper[c])
                || self.violation(c, v, self.row_scale(c, z)) <= self.tolerance
        })
    }

    /// Whether hard constraint c is independent of the working hard constraints (its normal's
    /// part in the null space `Z` of the current factorisation).
    fn independent(&self, c: usize) -> bool {
        let (n, k) = (self.n, self.hard.len());
        let normal = self.normal(c);
        let outside: f64 = (k..n)
            .map(|col| {
                let v: f64 = (0..n).map(|i| self.f.q[i * n + col] * normal[i]).sum();
                v * v
            })
            .sum();
        outside.sqrt() >= INDEPENDENCE_TOLERANCE * self.norm[c]
    }

    /// The step length along `z → z_W` that keeps every constraint outside the working set
    /// feasible, and the constraint (with its side) that blocks it, if any. A constraint whose
    /// value moves by less than a hundredth of the certificate tolerance over the whole step does
    /// not block, nor does a hard constraint dependent on the working ones (it does not move).
    fn ratio_test(&self) -> (f64, Option<(usize, Side)>) {
        let mut alpha = 1.0;
        let mut block = None;
        for c in 0..self.count() {
            if self.side[c] != Side::Inactive {
                continue;
            }
            let from = self.value(c, &self.z);
            let d = self.value(c, &self.z_w) - from;
            let threshold = MOTION_TOLERANCE * self.tolerance * self.row_scale(c, &self.z);
            let (limit, side) = if d < -threshold && self.lower[c].is_finite() {
                (self.lower[c], Side::Lower)
            } else if d > threshold && self.upper[c].is_finite() {
                (self.upper[c], Side::Upper)
            } else {
                continue;
            };
            let a = ((limit - from) / d).max(0.0);
            if a < alpha && (self.is_own(c) || self.independent(c)) {
                alpha = a;
                block = Some((c, side));
            }
        }
        (alpha, block)
    }

    /// The cold start: the level above's `q̇_v` clamped into the joint bounds, the own rows at
    /// their best slacks, and the constraints active there as the working set.
    fn cold_start(&mut self, start: &[f64]) {
        let (n, m, h) = (self.n, self.m, self.h);
        for (j, &x) in start.iter().enumerate().take(n) {
            let c = m + h + j;
            self.z[j] = x.max(self.lower[c]).min(self.upper[c]);
        }
        for c in 0..m {
            let v = self.row_value(c, &self.z);
            self.z[n + c] = v - v.max(self.lower[c]).min(self.upper[c]);
        }
        self.set_working(|s, c| {
            if c < m {
                // The slack's sign says which side the row lies beyond.
                let slack = s.z[n + c];
                if slack < 0.0 {
                    Side::Lower
                } else if slack > 0.0 {
                    Side::Upper
                } else {
                    Side::Inactive
                }
            } else if c >= m + h {
                let x = s.z[c - m - h];
                if x == s.lower[c] {
                    Side::Lower
                } else if x == s.upper[c] {
                    Side::Upper
                } else {
                    Side::Inactive
                }
            } else {
                // A held row lies inside its band: the level above held it there.
                Side::Inactive
            }
        });
    }

    /// The primal active-set iterations from a feasible `z` whose working constraints hold with
    /// equality. `fresh` says that `z_W` and `λ` of the current working set are already known and
    /// `z = z_W`.
    fn iterate(&mut self, iterations: &mut u32, mut fresh: bool) -> Result<(), SolveFailure> {
        loop {
            if !fresh {
                if *iterations >= self.limit {
                    return Err(if self.limit < self.max_iterations {
                        SolveFailure::IterationBudget
                    } else {
                        SolveFailure::IterationLimit
                    });
                }
                self.solve_working_set()?;
                *iterations += 1;
                let (alpha, block) = self.ratio_test();
                if let Some((c, side)) = block {
                    for (z, z_w) in self.z.iter_mut().zip(&self.z_w) {
                        *z += alpha * (z_w - *z);
                    }
                    self.add(c, side)?;
                    continue;
                }
                self.z.copy_from_slice(&self.z_w);
            }
            fresh = false;
            match self.worst_multiplier() {
                Some(c) => self.remove(c),
                None => return Ok(()),
            }
        }
    }

    fn run(&mut self, start: &[f64], iterations: &mut u32) -> Result<bool, SolveFailure> {
        // Hot start: the previous working set, if its minimiser is feasible now.
        self.hot_path = false;
        if self.has_previous {
            self.set_working(|s, c| s.previous[c]);
            if self.solve_working_set().is_ok() {
                *iterations += 1;
                if self.feasible(&self.z_w) {
                    self.z.copy_from_slice(&self.z_w);
                    self.hot_path = true;
                    self.iterate(iterations, true)?;
                    return Ok(true);
                }
            }
        }
        self.cold_start(start);
        self.iterate(iterations, false)?;
        Ok(false)
    }
}

impl LevelSolver for ActiveSetSolver {
    fn solve(
        &mut self,
        problem: &LevelProblem<'_>,
        start: &[f64],
        qdot_v: &mut [f64],
    ) -> SolveResult {
        let mut iterations = 0;
        if start.len() != self.n || qdot_v.len() != self.n {
            self.limit = self.max_iterations;
            return SolveResult::failed(SolveFailure::ProblemSize);
        }
        let loaded = self.load(problem);
        let mut outcome = loaded.and_then(|()| {
            self.run(start, &mut iterations)
                .and_then(|hot| self.certify(hot))
        });
        if outcome.is_err() && loaded.is_ok() && self.hot_path {
            // The path from the previous step's working set can end where the certificate does
            // not pass while the path from the level above's solution ends where it does (a
            // contact's onset moves the optimum far): once more, cold, before the level is
            // handed on.
            self.has_previous = false;
            outcome = self
                .run(start, &mut iterations)
                .and_then(|hot| self.certify(hot));
        }
        self.limit = self.max_iterations;
        match outcome {
            Ok(hot_started) => {
                self.previous.copy_from_slice(&self.side);
                self.has_previous = true;
                qdot_v.copy_from_slice(&self.z[..self.n]);
                SolveResult {
                    status: SolveStatus::Solved,
                    iterations,
                    hot_started,
                    working_set: self.hard.len() + self.soft.len(),
                }
            }
            Err(failure) => {
                // The next solve starts cold.
                self.has_previous = false;
                SolveResult {
                    status: SolveStatus::Failed(failure),
                    iterations,
                    hot_started: false,
                    working_set: 0,
                }
            }
        }
    }

    fn limit_next_solve(&mut self, iterations: u32) {
        self.limit = iterations.clamp(1, self.max_iterations);
    }
}

#[cfg(test)]
mod tests;
