//! The level solver before the slack-eliminated factorisation (`spg-core`'s
//! `qp/active_set.rs` as it was), kept for the `spg_step` bench only, so that the current solver
//! is timed beside it inside whole SPG steps of one binary. Built on spg-core's public level-QP
//! interface; not used anywhere else.

use spg_core::SolverConfig;
use spg_core::qp::{LevelProblem, LevelSolver, SolveFailure, SolveResult, SolveStatus};
use spg_core::task::RowKind;

/// A Cholesky pivot below this fraction of its diagonal entry makes the working set singular.
const PIVOT_TOLERANCE: f64 = 1e-14;

/// A constraint blocks a step only if the step moves it by more than this fraction of the
/// certificate tolerance (relative to `1 + |c_cᵀz|`).
const MOTION_TOLERANCE: f64 = 0.01;

/// Iterative-refinement steps of a working-set solve at most.
const REFINEMENT_STEPS: usize = 2;

/// Where a constraint stands in the working set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Side {
    /// Not in the working set.
    Inactive,
    /// Held at its lower bound (`c_cᵀz = l_c`, multiplier ≥ 0).
    Lower,
    /// Held at its upper bound (`c_cᵀz = u_c`, multiplier ≤ 0).
    Upper,
    /// An equality (`l_c = u_c`), always in the working set, multiplier free.
    Fixed,
}

/// KKT residuals of a candidate, each relative to its scale (see the module's doc).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct KktResiduals {
    /// Largest `|Hz − C_Wᵀλ|` component over `1 + Σ|λ_c||c_c|`.
    stationarity: f64,
    /// Largest violation of a constraint's interval over `1 + |c_cᵀz|`.
    primal: f64,
    /// Largest wrong-sign multiplier over `1 + max|λ|`.
    dual: f64,
    /// Largest distance of a working constraint from its bound over `1 + |c_cᵀz|`.
    complementarity: f64,
}

impl KktResiduals {
    /// The largest of the four.
    fn max(&self) -> f64 {
        self.stationarity
            .max(self.primal)
            .max(self.dual)
            .max(self.complementarity)
    }
}

/// The dense primal active-set solver of one level, with fixed-capacity buffers.
pub struct PreviousActiveSet {
    n: usize,
    /// Own rows m; constraints `0..m` are own rows.
    m: usize,
    /// Held rows h; constraints `m..m + h` are held rows, `m + h..m + h + n` the joints.
    h: usize,
    max_iterations: u32,
    tolerance: f64,
    rho: f64,
    /// `c_c` restricted to `q̇_v` (row-major, constraints × n).
    normal: Vec<f64>,
    /// `|c_c|` (with the slack coordinate of own rows).
    norm: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    side: Vec<Side>,
    /// The working set that solved the previous step, if the previous solve succeeded.
    previous: Vec<Side>,
    has_previous: bool,
    /// The constraints in the working set, in the order of `schur` and `lambda`.
    working: Vec<usize>,
    schur: Vec<f64>,
    lambda: Vec<f64>,
    correction: Vec<f64>,
    /// The current iterate `z = (q̇_v, s)` and the working set's minimiser `z_W`.
    z: Vec<f64>,
    z_w: Vec<f64>,
}

impl PreviousActiveSet {
    /// Buffers for a level with n joints, m own rows and h held rows.
    pub fn new(n: usize, m: usize, h: usize, config: &SolverConfig) -> PreviousActiveSet {
        let count = m + h + n;
        let capacity = n + m;
        PreviousActiveSet {
            n,
            m,
            h,
            max_iterations: config.active_set_max_iterations,
            tolerance: config.certificate_tolerance,
            rho: 1.0,
            normal: vec![0.0; count * n],
            norm: vec![0.0; count],
            lower: vec![0.0; count],
            upper: vec![0.0; count],
            side: vec![Side::Inactive; count],
            previous: vec![Side::Inactive; count],
            has_previous: false,
            working: Vec::with_capacity(capacity),
            schur: vec![0.0; capacity * capacity],
            lambda: vec![0.0; capacity],
            correction: vec![0.0; capacity],
            z: vec![0.0; n + m],
            z_w: vec![0.0; n + m],
        }
    }

    /// Number of constraints (own rows, held rows, joints).
    fn count(&self) -> usize {
        self.m + self.h + self.n
    }

    fn normal(&self, c: usize) -> &[f64] {
        &self.normal[c * self.n..(c + 1) * self.n]
    }

    /// `c_cᵀz`.
    fn value(&self, c: usize, z: &[f64]) -> f64 {
        let x: f64 = self
            .normal(c)
            .iter()
            .zip(&z[..self.n])
            .map(|(a, v)| a * v)
            .sum();
        if c < self.m { x - z[self.n + c] } else { x }
    }

    /// Copies the problem into the constraint buffers. Fails on non-finite data and on own rows
    /// whose bounds cross.
    fn load(&mut self, problem: &LevelProblem<'_>) -> Result<(), SolveFailure> {
        let (n, m) = (self.n, self.m);
        debug_assert_eq!(problem.own_rows().len(), m);
        debug_assert_eq!(problem.held_rows().len(), self.h);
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
            let squares: f64 = normal.iter().map(|v| v * v).sum::<f64>();
            self.norm[c] = (squares + if c < m { 1.0 } else { 0.0 }).sqrt();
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
    fn set_working(&mut self, sides: impl Fn(&Self, usize) -> Side) -> Result<(), SolveFailure> {
        self.working.clear();
        for c in 0..self.count() {
            let s = self.admissible(c, sides(self, c));
            if s == Side::Inactive {
                self.side[c] = s;
            } else {
                self.add(c, s)?;
            }
        }
        Ok(())
    }

    /// Adds constraint c at `side` to the working set. More constraints than unknowns cannot be
    /// linearly independent.
    fn add(&mut self, c: usize, side: Side) -> Result<(), SolveFailure> {
        if self.working.len() == self.lambda.len() {
            return Err(SolveFailure::SingularWorkingSet);
        }
        self.side[c] = side;
        self.working.push(c);
        Ok(())
    }

    fn bound(&self, c: usize) -> f64 {
        match self.side[c] {
            Side::Upper => self.upper[c],
            _ => self.lower[c],
        }
    }

    /// Solves for the working set's minimiser `z_W` and its multipliers `λ`.
    fn solve_working_set(&mut self) -> Result<(), SolveFailure> {
        let k = self.working.len();
        let inv_rho = 1.0 / self.rho;
        for p in 0..k {
            let cp = self.working[p];
            for q in 0..=p {
                let cq = self.working[q];
                let dot: f64 = self
                    .normal(cp)
                    .iter()
                    .zip(self.normal(cq))
                    .map(|(a, b)| a * b)
                    .sum();
                let slack = if p == q && cp < self.m { 1.0 } else { 0.0 };
                self.schur[p * k + q] = dot * inv_rho + slack;
            }
            self.lambda[p] = self.bound(cp);
        }
        if !cholesky(&mut self.schur[..k * k], k) {
            return Err(SolveFailure::SingularWorkingSet);
        }
        cholesky_solve(&self.schur[..k * k], k, &mut self.lambda[..k]);
        let geometry = Geometry {
            n: self.n,
            m: self.m,
            rho: self.rho,
            normal: &self.normal,
        };
        self.z_w.fill(0.0);
        accumulate_minimiser(&geometry, &self.working, &self.lambda, &mut self.z_w);
        // Iterative refinement. z_W is a sum of terms λ_c c_c / ρ that can be 10⁸ times larger than
        // z_W itself (an unreachable own row pulls against hard constraints with multipliers of
        // 10⁵), so the working constraints miss their bounds by that many ulps. Correct by the
        // residual of the bounds with the same factor, and add the correction's own (small)
        // terms to z_W rather than summing z_W anew.
        for _ in 0..REFINEMENT_STEPS {
            let mut worst = 0.0_f64;
            for p in 0..k {
                let c = self.working[p];
                let v = self.value(c, &self.z_w);
                let r = self.bound(c) - v;
                worst = worst.max(r.abs() / (1.0 + v.abs()));
                self.correction[p] = r;
            }
            if worst <= 0.01 * self.tolerance {
                break;
            }
            cholesky_solve(&self.schur[..k * k], k, &mut self.correction[..k]);
            accumulate_minimiser(&geometry, &self.working, &self.correction, &mut self.z_w);
            for p in 0..k {
                self.lambda[p] += self.correction[p];
            }
        }
        if self
            .z_w
            .iter()
            .chain(&self.lambda[..k])
            .all(|v| v.is_finite())
        {
            Ok(())
        } else {
            Err(SolveFailure::SingularWorkingSet)
        }
    }

    /// How far `v` lies outside constraint c's interval, relative to `1 + |v|`.
    fn violation(&self, c: usize, v: f64) -> f64 {
        (self.lower[c] - v).max(v - self.upper[c]).max(0.0) / (1.0 + v.abs())
    }

    fn feasible(&self, z: &[f64]) -> bool {
        (0..self.count()).all(|c| self.violation(c, self.value(c, z)) <= self.tolerance)
    }

    /// How far the multiplier of working constraint p (its position in `working`) has the
    /// wrong sign: positive when wrong, ≤ 0 when right.
    fn wrong_sign(&self, p: usize) -> f64 {
        match self.side[self.working[p]] {
            Side::Lower => -self.lambda[p],
            Side::Upper => self.lambda[p],
            Side::Fixed | Side::Inactive => 0.0,
        }
    }

    /// `1 + max|λ|`: the scale multipliers are judged against.
    fn multiplier_scale(&self) -> f64 {
        let k = self.working.len();
        1.0 + self.lambda[..k].iter().fold(0.0_f64, |a, l| a.max(l.abs()))
    }

    /// The working constraint (its position in `working`) whose multiplier has the most wrong
    /// sign beyond the tolerance.
    fn worst_multiplier(&self) -> Option<usize> {
        let mut worst = None;
        let mut worst_value = self.tolerance * self.multiplier_scale();
        for p in 0..self.working.len() {
            let wrong = self.wrong_sign(p);
            if wrong > worst_value {
                worst_value = wrong;
                worst = Some(p);
            }
        }
        worst
    }

    /// The step length along `z → z_W` that keeps every constraint outside the working set
    /// feasible, and the constraint (with its side) that blocks it, if any. A constraint whose
    /// value moves by less than a hundredth of the certificate tolerance over the whole step
    /// cannot block: that is how a constraint linearly dependent on the working set moves (not
    /// at all, in exact arithmetic), and adding it would make the working set singular.
    fn ratio_test(&self) -> (f64, Option<(usize, Side)>) {
        let mut alpha = 1.0;
        let mut block = None;
        for c in 0..self.count() {
            if self.side[c] != Side::Inactive {
                continue;
            }
            let from = self.value(c, &self.z);
            let d = self.value(c, &self.z_w) - from;
            let threshold = MOTION_TOLERANCE * self.tolerance * (1.0 + from.abs());
            let (limit, side) = if d < -threshold && self.lower[c].is_finite() {
                (self.lower[c], Side::Lower)
            } else if d > threshold && self.upper[c].is_finite() {
                (self.upper[c], Side::Upper)
            } else {
                continue;
            };
            let a = ((limit - from) / d).max(0.0);
            if a < alpha {
                alpha = a;
                block = Some((c, side));
            }
        }
        (alpha, block)
    }

    /// The cold start: the level above's `q̇_v` clamped into the joint bounds, the own rows at
    /// their best slacks, and the constraints active there as the working set.
    fn cold_start(&mut self, start: &[f64]) -> Result<(), SolveFailure> {
        let (n, m, h) = (self.n, self.m, self.h);
        for (j, &x) in start.iter().enumerate().take(n) {
            let c = m + h + j;
            self.z[j] = x.max(self.lower[c]).min(self.upper[c]);
        }
        for c in 0..m {
            self.z[n + c] = 0.0;
            let v = self.value(c, &self.z);
            self.z[n + c] = v - v.max(self.lower[c]).min(self.upper[c]);
        }
        self.set_working(|s, c| {
            if c < m {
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
                Side::Inactive
            }
        })
    }

    /// The primal active-set iterations from a feasible `z` whose working constraints hold with
    /// equality. `fresh` says that `z_W` and `λ` of the current working set are already known and
    /// `z = z_W`.
    fn iterate(&mut self, iterations: &mut u32, mut fresh: bool) -> Result<(), SolveFailure> {
        loop {
            if !fresh {
                if *iterations >= self.max_iterations {
                    return Err(SolveFailure::IterationLimit);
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
                Some(p) => {
                    let c = self.working.swap_remove(p);
                    self.side[c] = Side::Inactive;
                }
                None => return Ok(()),
            }
        }
    }

    /// The KKT residuals of `z` with the current working set and multipliers.
    fn residuals(&self) -> KktResiduals {
        let (n, k) = (self.n, self.working.len());
        let mut out = KktResiduals::default();
        let mut scale = 1.0;
        for p in 0..k {
            scale += self.lambda[p].abs() * self.norm[self.working[p]];
        }
        for j in 0..n + self.m {
            let mut r = if j < n {
                self.rho * self.z[j]
            } else {
                self.z[j]
            };
            for p in 0..k {
                let c = self.working[p];
                let cj = if j < n {
                    self.normal[c * n + j]
                } else if c == j - n {
                    -1.0
                } else {
                    0.0
                };
                r -= self.lambda[p] * cj;
            }
            out.stationarity = out.stationarity.max(r.abs() / scale);
        }
        for c in 0..self.count() {
            out.primal = out.primal.max(self.violation(c, self.value(c, &self.z)));
        }
        let lambda_scale = self.multiplier_scale();
        for p in 0..k {
            let c = self.working[p];
            out.dual = out.dual.max(self.wrong_sign(p).max(0.0) / lambda_scale);
            let v = self.value(c, &self.z);
            out.complementarity = out
                .complementarity
                .max((v - self.bound(c)).abs() / (1.0 + v.abs()));
        }
        out
    }

    fn run(&mut self, start: &[f64], iterations: &mut u32) -> Result<bool, SolveFailure> {
        // Hot start: the previous working set, if its minimiser is feasible now.
        if self.has_previous
            && self.set_working(|s, c| s.previous[c]).is_ok()
            && self.solve_working_set().is_ok()
        {
            *iterations += 1;
            if self.feasible(&self.z_w) {
                self.z.copy_from_slice(&self.z_w);
                self.iterate(iterations, true)?;
                return Ok(true);
            }
        }
        self.cold_start(start)?;
        self.iterate(iterations, false)?;
        Ok(false)
    }
}

/// The constraint normals' `q̇_v` parts (row-major, n per constraint), with n, m and ρ.
struct Geometry<'a> {
    n: usize,
    m: usize,
    rho: f64,
    normal: &'a [f64],
}

/// Cholesky factorisation `S = L Lᵀ` of the symmetric k × k matrix whose lower triangle is in
/// `s` (row-major), in place. False if a pivot falls below [`PIVOT_TOLERANCE`] of its diagonal
/// entry (or is NaN): the matrix is numerically singular.
fn cholesky(s: &mut [f64], k: usize) -> bool {
    for p in 0..k {
        let diagonal = s[p * k + p];
        let mut d = diagonal;
        for r in 0..p {
            d -= s[p * k + r] * s[p * k + r];
        }
        if d.is_nan() || d <= PIVOT_TOLERANCE * diagonal {
            return false;
        }
        let d = d.sqrt();
        s[p * k + p] = d;
        for q in p + 1..k {
            let mut v = s[q * k + p];
            for r in 0..p {
                v -= s[q * k + r] * s[p * k + r];
            }
            s[q * k + p] = v / d;
        }
    }
    true
}

/// Overwrites `v` with `(L Lᵀ)⁻¹ v`, L the factor [`cholesky`] left in `l`.
fn cholesky_solve(l: &[f64], k: usize, v: &mut [f64]) {
    for p in 0..k {
        let mut x = v[p];
        for r in 0..p {
            x -= l[p * k + r] * v[r];
        }
        v[p] = x / l[p * k + p];
    }
    for p in (0..k).rev() {
        let mut x = v[p];
        for r in p + 1..k {
            x -= l[r * k + p] * v[r];
        }
        v[p] = x / l[p * k + p];
    }
}

/// `z += H⁻¹ C_Wᵀ μ`, with `μ[p]` the multiplier (or correction) of working constraint p.
fn accumulate_minimiser(g: &Geometry<'_>, working: &[usize], mu: &[f64], z: &mut [f64]) {
    let inv_rho = 1.0 / g.rho;
    for (&c, &l) in working.iter().zip(mu) {
        for (z, a) in z[..g.n].iter_mut().zip(&g.normal[c * g.n..(c + 1) * g.n]) {
            *z += l * a * inv_rho;
        }
        if c < g.m {
            z[g.n + c] -= l;
        }
    }
}

impl LevelSolver for PreviousActiveSet {
    fn solve(
        &mut self,
        problem: &LevelProblem<'_>,
        start: &[f64],
        qdot_v: &mut [f64],
    ) -> SolveResult {
        let mut iterations = 0;
        let outcome = self
            .load(problem)
            .and_then(|()| self.run(start, &mut iterations));
        let outcome = outcome.and_then(|hot| {
            if self.residuals().max() <= self.tolerance {
                Ok(hot)
            } else {
                Err(SolveFailure::NotCertified)
            }
        });
        match outcome {
            Ok(hot_started) => {
                self.previous.copy_from_slice(&self.side);
                self.has_previous = true;
                qdot_v.copy_from_slice(&self.z[..self.n]);
                SolveResult {
                    status: SolveStatus::Solved,
                    iterations,
                    hot_started,
                    working_set: self.working.len(),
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
}
