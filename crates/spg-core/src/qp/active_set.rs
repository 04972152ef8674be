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

use super::{LevelProblem, LevelSolver, SolveFailure, SolveResult, SolveStatus};
use crate::config::SolverConfig;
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

/// The buffers of one working-set solve, all n × n or (m + n) × n, row-major with stride n.
struct Factors {
    /// `Q` of `C_Wᵀ = Q [R; 0]`, explicit: columns `0..k` span the working normals, `k..n` are
    /// the null space `Z`.
    q: Vec<f64>,
    /// `R` of that factorisation (upper triangle of its first k rows).
    r: Vec<f64>,
    /// `R_B` of `[A_W Z; √ρ I] = Q_B [R_B; 0]` (upper triangle of its first n − k rows), and its
    /// working space.
    b: Vec<f64>,
    /// Scratch for the triangular inverses of the error bound (of `R`, then of `R_B`).
    b_inv: Vec<f64>,
    /// The least-squares right-hand side, then `Q_Bᵀ` times it.
    rhs: Vec<f64>,
    /// Householder scalars, and `R`'s diagonal while its place holds a reflector.
    beta: Vec<f64>,
    diagonal: Vec<f64>,
    /// The bounds the own rows of the working set are held at, `t`.
    t: Vec<f64>,
    /// `y`, then scratch vectors of n.
    y: Vec<f64>,
    w: Vec<f64>,
    d: Vec<f64>,
    g: Vec<f64>,
    /// Multipliers of the working hard constraints.
    lambda: Vec<f64>,
    /// `|x_p|` and `|[t − A_W x_p; 0]|` of the last solve, for its error bound.
    x_p_norm: f64,
    /// The largest wrong-sign measure at the iterations' last look.
    dual: f64,
    rhs_norm: f64,
}

impl Factors {
    fn new(n: usize, m: usize) -> Factors {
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

    /// Solves for the working set's minimiser `z_W` and the hard multipliers (module doc, "One
    /// working-set solve").
    fn solve_working_set(&mut self) -> Result<(), SolveFailure> {
        let (n, m) = (self.n, self.m);
        let k = self.hard.len();
        if k > n {
            // More hard constraints than unknowns (a hot start whose old set met a newly
            // collapsed interval) cannot be independent.
            return Err(SolveFailure::SingularWorkingSet);
        }
        let p = n - k;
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
        let f = &mut self.f;
        // 1. C_Wᵀ = Q [R; 0]: the working normals as the columns of an n × k matrix in `r`.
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
        let x_p_norm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        // 2. y from [√ρ I; A_W Z] y ≈ [0; t − A_W x_p]. The √ρ I block makes the QR sparse:
        //    column `col`'s reflector touches row `col` (R's row) and the A_W Z rows only, so
        //    it is built and applied over those 1 + m_W rows.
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
                let w = beta
                    * (v0 * f.rhs[col]
                        + (0..mw).map(|i| f.b[lower(i)] * f.rhs[p + i]).sum::<f64>());
                f.rhs[col] -= w * v0;
                for i in 0..mw {
                    let v = f.b[lower(i)];
                    f.rhs[p + i] -= w * v;
                }
                f.b[col * n + col] = alpha;
            }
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
        // 3. R λ = Q₁ᵀ g, g = ρx + A_Wᵀ s.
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
        f.x_p_norm = x_p_norm;
        f.rhs_norm = rhs_norm;
        if self.z_w.iter().chain(&f.lambda[..k]).all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(SolveFailure::SingularWorkingSet)
        }
    }

    /// The first-order error bound of the last working-set solve (module doc, "conditioning"),
    /// in `x`'s units.
    fn error_bound(&mut self) -> f64 {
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

    /// The certificate's measures of the current point `z = z_W` with the current working set
    /// and multipliers (module doc, "The certificate").
    pub fn residuals(&mut self) -> KktResiduals {
        self.measures(None)
    }

    /// [`ActiveSetSolver::residuals`], with the dual measure taken as given where the
    /// iterations have just computed it for this point and working set.
    fn measures(&mut self, dual: Option<f64>) -> KktResiduals {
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
    fn measured_error(&mut self) -> f64 {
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

/// Joints up to which [`ActiveSetSolver::measured_error`] keeps its residual on the stack.
const MAX_EXACT_JOINTS: usize = 32;

/// A sum kept as an unevaluated pair `hi + lo`, about twice the working precision (Dekker's
/// and Knuth's error-free transformations; Ogita, Rump & Oishi, "Accurate sum and dot product",
/// SIAM J. Sci. Comput. 2005).
#[derive(Clone, Copy, Debug, Default)]
struct DoubleDouble {
    hi: f64,
    lo: f64,
}

impl DoubleDouble {
    fn add(&mut self, x: f64) {
        let s = self.hi + x;
        let b = s - self.hi;
        self.lo += (self.hi - (s - b)) + (x - b);
        self.hi = s;
    }

    /// Adds `a b` exactly (Dekker's product by splitting, no fused multiply-add needed).
    fn add_product(&mut self, a: f64, b: f64) {
        let p = a * b;
        let (ah, al) = split(a);
        let (bh, bl) = split(b);
        let e = ((ah * bh - p) + ah * bl + al * bh) + al * bl;
        self.add(p);
        self.lo += e;
    }

    fn value(self) -> f64 {
        self.hi + self.lo
    }
}

/// Dekker's split of `a` into two halves of 26 bits each (`a = hi + lo` exactly).
fn split(a: f64) -> (f64, f64) {
    let t = 134_217_729.0 * a;
    let hi = t - (t - a);
    (hi, a - hi)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0_f64, |a, x| a.max(x.abs()))
}

/// The Householder reflector `H = I − β v vᵀ` that zeroes column `col` of the `rows`-row matrix
/// `a` (row-major, `stride`) below its diagonal: `v` is written over the column from the diagonal
/// down; returns `(β, α)` with `H a_col = α e_col`. A zero column gives `β = 0, α = 0`.
fn reflector(a: &mut [f64], rows: usize, stride: usize, col: usize) -> (f64, f64) {
    let norm = (col..rows)
        .map(|i| a[i * stride + col] * a[i * stride + col])
        .sum::<f64>()
        .sqrt();
    if norm == 0.0 {
        return (0.0, 0.0);
    }
    let x0 = a[col * stride + col];
    let alpha = if x0 > 0.0 { -norm } else { norm };
    let v0 = x0 - alpha;
    a[col * stride + col] = v0;
    (1.0 / (norm * v0.abs()), alpha)
}

/// Applies reflector `col` (stored in `a`'s column `col`) to `a`'s column `other`.
fn reflect_column(a: &mut [f64], rows: usize, stride: usize, col: usize, beta: f64, other: usize) {
    let w: f64 = (col..rows)
        .map(|i| a[i * stride + col] * a[i * stride + other])
        .sum::<f64>()
        * beta;
    for i in col..rows {
        a[i * stride + other] -= w * a[i * stride + col];
    }
}

/// Applies reflector `col` (stored in `a`'s column `col`) to column `other` of `target`.
fn reflect_from(
    a: &[f64],
    target: &mut [f64],
    rows: usize,
    stride: usize,
    col: usize,
    beta: f64,
    other: usize,
) {
    let w: f64 = (col..rows)
        .map(|i| a[i * stride + col] * target[i * stride + other])
        .sum::<f64>()
        * beta;
    for i in col..rows {
        target[i * stride + other] -= w * a[i * stride + col];
    }
}

/// Overwrites `v[..k]` with `R⁻¹ v`, R the upper triangle of `r`'s first k rows.
fn solve_upper(r: &[f64], stride: usize, k: usize, v: &mut [f64]) {
    for i in (0..k).rev() {
        let mut x = v[i];
        for j in i + 1..k {
            x -= r[i * stride + j] * v[j];
        }
        v[i] = x / r[i * stride + i];
    }
}

/// Overwrites `v[..k]` with `R⁻ᵀ v`.
fn solve_upper_transposed(r: &[f64], stride: usize, k: usize, v: &mut [f64]) {
    for i in 0..k {
        let mut x = v[i];
        for j in 0..i {
            x -= r[j * stride + i] * v[j];
        }
        v[i] = x / r[i * stride + i];
    }
}

/// `|R|_F` of the upper triangle of `r`'s first k rows.
fn frobenius_upper(r: &[f64], stride: usize, k: usize) -> f64 {
    (0..k)
        .flat_map(|i| (i..k).map(move |j| (i, j)))
        .map(|(i, j)| r[i * stride + j] * r[i * stride + j])
        .sum::<f64>()
        .sqrt()
}

/// `|R|_F |R⁻¹|_F`, the inverse computed column by column into `inverse` (`column` scratch).
fn triangular_condition(
    r: &[f64],
    stride: usize,
    k: usize,
    inverse: &mut [f64],
    column: &mut [f64],
) -> f64 {
    let mut squares = 0.0;
    for col in 0..k {
        // Column `col` of R⁻¹ lives in rows 0..=col: the leading triangle's solve.
        column[..=col].fill(0.0);
        column[col] = 1.0;
        solve_upper(r, stride, col + 1, column);
        for i in 0..k {
            let v = if i <= col { column[i] } else { 0.0 };
            inverse[i * stride + col] = v;
            squares += v * v;
        }
    }
    frobenius_upper(r, stride, k) * squares.sqrt()
}

impl ActiveSetSolver {
    /// The certificate of the point a run ended at: `Ok(hot)` if it passes.
    fn certify(&mut self, hot: bool) -> Result<bool, SolveFailure> {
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

/// The certificate and the factorisations on hand-made data: what the module's doc says each
/// measure is, computed by hand for known points.
#[cfg(test)]
mod tests {
    use super::*;
    use crate::limits::{BoundSource, Interval};
    use crate::qp::Rows;

    /// One joint, `ρ = 0.5`, one own range row `1 ≤ 2q̇ − s ≤ 3` and the joint bound
    /// `q̇ ≤ 4/9`. The optimum: the row at its lower side (`s = 2·4/9 − 1 = −1/9`), the joint
    /// exactly at its bound with multiplier `ρq̇ + 2s = 2/9 − 2/9 = 0`.
    fn data() -> (Rows, [Interval; 1]) {
        let mut rows = Rows::new(vec![RowKind::Range], 1);
        rows.a[(0, 0)] = 2.0;
        rows.lower[0] = 1.0;
        rows.upper[0] = 3.0;
        let joints = [Interval {
            lower: -10.0,
            upper: 4.0 / 9.0,
            lower_source: BoundSource::Unbounded,
            upper_source: BoundSource::Position,
        }];
        (rows, joints)
    }

    fn problem<'a>(rows: &'a Rows, joints: &'a [Interval]) -> LevelProblem<'a> {
        LevelProblem::new(rows, 0..1, 0.5, 1e-6, joints)
    }

    fn loaded() -> ActiveSetSolver {
        let (rows, joints) = data();
        let mut solver = ActiveSetSolver::new(1, 1, 0, &SolverConfig::default());
        solver.load(&problem(&rows, &joints)).unwrap();
        solver
    }

    /// The measures at `x` with these working constraints (constraint, side) and, for the hard
    /// one, multiplier `lambda`.
    fn at(x: f64, working: &[(usize, Side)], lambda: f64) -> KktResiduals {
        let mut s = loaded();
        s.set_working(|_, c| {
            working
                .iter()
                .find(|w| w.0 == c)
                .map_or(Side::Inactive, |w| w.1)
        });
        s.solve_working_set().unwrap();
        s.z[0] = x;
        s.z[1] = if s.side[0] == Side::Inactive {
            0.0
        } else {
            2.0 * x - s.bound(0)
        };
        s.f.lambda[0] = lambda;
        s.residuals()
    }

    fn close(a: f64, b: f64, what: &str) {
        assert!((a - b).abs() <= 1e-15, "{what}: {a} against {b}");
    }

    #[test]
    fn at_the_optimum_every_measure_vanishes_and_the_solver_finds_it() {
        let r = at(4.0 / 9.0, &[(0, Side::Lower), (1, Side::Upper)], 0.0);
        assert!(r.max() <= 1e-15, "{r:?}");
        let (rows, joints) = data();
        let mut solver = ActiveSetSolver::new(1, 1, 0, &SolverConfig::default());
        let mut x = [0.0];
        let result = solver.solve(&problem(&rows, &joints), &[0.0], &mut x);
        assert_eq!(result.status, SolveStatus::Solved);
        close(x[0], 4.0 / 9.0, "q̇");
    }

    #[test]
    fn a_wrong_multiplier_shows_in_stationarity_and_in_its_release_motion() {
        // The joint's multiplier 0.3 (upper side: wrong sign) instead of 0: ρx + 2s − λ =
        // 2/9 − 2/9 − 0.3, over the terms' magnitudes ρ|x| + |a|(|ax| + |t|) + |λ| =
        // 2/9 + 2 (8/9 + 1) + 0.3 = 4.3 (the joint fixes x: no Newton step). Released, the joint
        // moves x by λ / (dᵀHd) |d| with d = 1 (its own direction), dᵀHd = ρ + 2² = 4.5.
        let r = at(4.0 / 9.0, &[(0, Side::Lower), (1, Side::Upper)], 0.3);
        close(r.stationarity, 0.3 / 4.3, "stationarity");
        close(r.dual, 0.3 / 4.5 / (1.0 + 4.0 / 9.0), "dual");
        close(r.primal, 0.0, "primal");
        close(r.complementarity, 0.0, "complementarity");
    }

    #[test]
    fn an_infeasible_point_shows_in_primal_feasibility_and_complementarity() {
        // x = 0.6 is past the joint's bound 4/9; the row held at its lower side 1 has s = 0.2
        // (the wrong side: above its lower bound).
        let r = at(0.6, &[(0, Side::Lower), (1, Side::Upper)], 0.0);
        close(r.primal, (0.6 - 4.0 / 9.0) / 1.6, "primal");
        close(
            r.complementarity,
            (0.6 - 4.0 / 9.0) / 1.6,
            "complementarity",
        );
        close(r.dual, 0.2 / (1.0 + 1.2), "dual");
        // ρx + 2s = 0.3 + 0.4 over ρ|x| + |a|(|ax| + |t|) = 0.3 + 2 (1.2 + 1).
        close(r.stationarity, 0.7 / 4.7, "stationarity");
    }

    #[test]
    fn householder_factors_and_triangular_solves_are_exact_on_small_matrices() {
        // The column (3, 4): reflected to (−5, 0), v = (8, 4), β = 1/(5·8); the same column
        // beside it is reflected alike.
        let mut a = [3.0, 3.0, 4.0, 4.0];
        let (beta, alpha) = reflector(&mut a, 2, 2, 0);
        assert_eq!((beta, alpha), (1.0 / 40.0, -5.0));
        reflect_column(&mut a, 2, 2, 0, beta, 1);
        close(a[1], -5.0, "Hx₀");
        close(a[3], 0.0, "Hx₁");
        // R = [[2, 1], [0, 4]]: R⁻¹(3, 4) = (1, 1), R⁻ᵀ(2, 9) = (1, 2).
        let r = [2.0, 1.0, 0.0, 4.0];
        let mut v = [3.0, 4.0];
        solve_upper(&r, 2, 2, &mut v);
        assert_eq!(v, [1.0, 1.0]);
        let mut v = [2.0, 9.0];
        solve_upper_transposed(&r, 2, 2, &mut v);
        assert_eq!(v, [1.0, 2.0]);
        // |R|_F = √21, R⁻¹ = [[1/2, −1/8], [0, 1/4]], |R⁻¹|_F = √(1/4 + 1/64 + 1/16).
        let (mut inv, mut col) = ([0.0; 4], [0.0; 2]);
        let kappa = triangular_condition(&r, 2, 2, &mut inv, &mut col);
        close(
            kappa,
            21f64.sqrt() * (0.25 + 1.0 / 64.0 + 1.0 / 16.0_f64).sqrt(),
            "κ",
        );
        assert_eq!(inv, [0.5, -0.125, 0.0, 0.25]);
    }

    #[test]
    fn a_dependent_hard_constraint_neither_joins_nor_blocks() {
        // Two joints, two held rows q̇₀ + q̇₁ ∈ [−1, 1] and 2q̇₀ + 2q̇₁ ∈ [−2, 2] (the same
        // constraint), one own row q̇₀ + q̇₁ = 3: the optimum holds one of them at its upper side.
        let mut rows = Rows::new(vec![RowKind::Range, RowKind::Range, RowKind::Equality], 2);
        for (r, k) in [(0, 1.0), (1, 2.0), (2, 1.0)] {
            rows.a[(r, 0)] = k;
            rows.a[(r, 1)] = k;
        }
        (rows.lower[0], rows.upper[0]) = (-1.0, 1.0);
        (rows.lower[1], rows.upper[1]) = (-2.0, 2.0);
        (rows.lower[2], rows.upper[2]) = (3.0, 3.0);
        let joints = [Interval::unbounded(), Interval::unbounded()];
        let p = LevelProblem::new(&rows, 2..3, 0.01, 1e-6, &joints);
        let mut solver = ActiveSetSolver::new(2, 1, 2, &SolverConfig::default());
        let mut x = [0.0; 2];
        let r = solver.solve(&p, &[0.0; 2], &mut x);
        assert_eq!(r.status, SolveStatus::Solved);
        assert_eq!(solver.hard.len(), 1, "{:?}", solver.hard);
        // The second row is the tighter within its band: 2(q̇₀ + q̇₁) = 2 + 1e-6 (1 + 0), split
        // evenly.
        let edge = 1.0 + 5e-7;
        close(x[0], edge / 2.0, "q̇₀");
        close(x[1], edge / 2.0, "q̇₁");
    }
}
