//! The level QP in Clarabel's standard form, solved in place step after step: the reference
//! solver, and the fallback of the active-set method.
//!
//! Unknowns `(q̇_v, s)`. Own equality rows (`β_m = β_M`) go into Clarabel's zero cone;
//! everything else is a row of the non-negative cone `Gx ≤ h`. The sparsity pattern is fixed
//! when the level is built. The solver is created on the level's first solve (so its
//! equilibration sees real data) and then only updated in place (`update_A`, `update_b`):
//! Clarabel has no warm start, but reuses its factorisation structure.
//!
//! Solver settings (defaults in [`SolverConfig`]): presolve off (it would forbid in-place
//! updates), iterative refinement off and gap/feasibility tolerances of 1e-7 — on the five-level
//! Table I stack this halves the step time against Clarabel's defaults while changing the solution
//! by less than 1e-7. Tighter tolerances need the refinement back on: without it, Clarabel at
//! 1e-10 ends on inaccurate points that it still calls solved.

use std::ops::Range;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::{LevelProblem, LevelSolver, SolveFailure, SolveResult, SolveStatus};
use crate::config::SolverConfig;
use crate::task::RowKind;

#[derive(Clone, Copy, Debug)]
enum Constraint {
    OwnEq(usize),
    OwnUpper(usize),
    OwnLower(usize),
    HeldUpper(usize),
    HeldLower(usize),
    JointUpper(usize),
    JointLower(usize),
}

/// Clarabel's interior-point method on one level.
pub struct ClarabelSolver {
    n: usize,
    m: usize,
    constraints: Vec<Constraint>,
    num_eq: usize,
    colptr: Vec<usize>,
    entries: Vec<usize>,
    nzval: Vec<f64>,
    b: Vec<f64>,
    rho: f64,
    settings: DefaultSettings<f64>,
    solver: Option<DefaultSolver<f64>>,
}

impl ClarabelSolver {
    /// The solver of the level whose own rows are `kinds[own]`, holding all rows before them.
    pub fn new(kinds: &[RowKind], own: Range<usize>, n: usize, config: &SolverConfig) -> Self {
        let (offset, m) = (own.start, own.len());
        let mut constraints = Vec::new();
        for r in 0..m {
            if kinds[offset + r] == RowKind::Equality {
                constraints.push(Constraint::OwnEq(r));
            }
        }
        let num_eq = constraints.len();
        for r in 0..m {
            let kind = kinds[offset + r];
            if kind != RowKind::Equality {
                if kind.has_upper() {
                    constraints.push(Constraint::OwnUpper(r));
                }
                if kind.has_lower() {
                    constraints.push(Constraint::OwnLower(r));
                }
            }
        }
        for (r, kind) in kinds[..offset].iter().enumerate() {
            if kind.has_upper() {
                constraints.push(Constraint::HeldUpper(r));
            }
            if kind.has_lower() {
                constraints.push(Constraint::HeldLower(r));
            }
        }
        for j in 0..n {
            constraints.push(Constraint::JointUpper(j));
            constraints.push(Constraint::JointLower(j));
        }
        // Column-major pattern: q̇_v columns touch every task row and their own joint rows;
        // slack column k touches the rows of own row k.
        let mut colptr = vec![0];
        let mut entries = Vec::new();
        for col in 0..n + m {
            for (c, con) in constraints.iter().enumerate() {
                let touches = match *con {
                    Constraint::OwnEq(r) | Constraint::OwnUpper(r) | Constraint::OwnLower(r) => {
                        col < n || col - n == r
                    }
                    Constraint::HeldUpper(_) | Constraint::HeldLower(_) => col < n,
                    Constraint::JointUpper(j) | Constraint::JointLower(j) => col == j,
                };
                if touches {
                    entries.push(c);
                }
            }
            colptr.push(entries.len());
        }
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .max_iter(config.clarabel_max_iterations)
            .iterative_refinement_enable(config.clarabel_refinement)
            .tol_gap_abs(config.clarabel_tolerance)
            .tol_gap_rel(config.clarabel_tolerance)
            .tol_feas(config.clarabel_tolerance)
            .build()
            .expect("valid Clarabel settings");
        ClarabelSolver {
            n,
            m,
            nzval: vec![0.0; entries.len()],
            b: vec![0.0; constraints.len()],
            constraints,
            num_eq,
            colptr,
            entries,
            rho: f64::NAN,
            settings,
            solver: None,
        }
    }

    /// Writes the problem into Clarabel's `A` values and `b`; false if a value is not finite.
    fn fill(&mut self, problem: &LevelProblem<'_>) -> bool {
        let (n, off) = (self.n, problem.own_rows().start);
        for col in 0..n + self.m {
            for k in self.colptr[col]..self.colptr[col + 1] {
                let con = self.constraints[self.entries[k]];
                self.nzval[k] = match con {
                    Constraint::OwnEq(r) | Constraint::OwnUpper(r) if col < n => {
                        problem.a(off + r, col)
                    }
                    Constraint::OwnLower(r) if col < n => -problem.a(off + r, col),
                    Constraint::OwnEq(_) | Constraint::OwnUpper(_) => -1.0,
                    Constraint::OwnLower(_) => 1.0,
                    Constraint::HeldUpper(r) => problem.a(r, col),
                    Constraint::HeldLower(r) => -problem.a(r, col),
                    Constraint::JointUpper(_) => 1.0,
                    Constraint::JointLower(_) => -1.0,
                };
            }
        }
        let bounds = problem.joint_bounds();
        for (b, con) in self.b.iter_mut().zip(&self.constraints) {
            *b = match *con {
                Constraint::OwnEq(r) | Constraint::OwnUpper(r) => problem.own_bounds(off + r).1,
                Constraint::OwnLower(r) => -problem.own_bounds(off + r).0,
                Constraint::HeldUpper(r) => problem.held_bounds(r).1,
                Constraint::HeldLower(r) => -problem.held_bounds(r).0,
                Constraint::JointUpper(j) => bounds[j].upper,
                Constraint::JointLower(j) => -bounds[j].lower,
            };
        }
        self.nzval.iter().chain(&self.b).all(|v| v.is_finite())
    }

    /// Creates the Clarabel solver from the data [`ClarabelSolver::fill`] wrote: on the level's
    /// first solve (the only one on which this solver allocates beyond one buffer per solve),
    /// and again should ρ change.
    fn create(&mut self, rho: f64) {
        self.rho = rho;
        let (n, m) = (self.n, self.m);
        let diag: Vec<f64> = (0..n + m).map(|i| if i < n { rho } else { 1.0 }).collect();
        let p = CscMatrix::new(
            n + m,
            n + m,
            (0..=n + m).collect(),
            (0..n + m).collect(),
            diag,
        );
        let a = CscMatrix::new(
            self.constraints.len(),
            n + m,
            self.colptr.clone(),
            self.entries.clone(),
            self.nzval.clone(),
        );
        let cones = [
            SupportedConeT::ZeroConeT(self.num_eq),
            SupportedConeT::NonnegativeConeT(self.constraints.len() - self.num_eq),
        ];
        let q = vec![0.0; n + m];
        self.solver = DefaultSolver::new(&p, &q, &a, &self.b, &cones, self.settings.clone()).ok();
    }
}

impl LevelSolver for ClarabelSolver {
    fn solve(
        &mut self,
        problem: &LevelProblem<'_>,
        _start: &[f64],
        qdot_v: &mut [f64],
    ) -> SolveResult {
        if !self.fill(problem) {
            return SolveResult::failed(SolveFailure::NonFinite);
        }
        match &mut self.solver {
            Some(solver) if self.rho == problem.rho() => {
                let updated =
                    solver.update_A(&self.nzval).is_ok() && solver.update_b(&self.b).is_ok();
                if !updated {
                    return SolveResult::failed(SolveFailure::Clarabel(
                        SolverStatus::NumericalError,
                    ));
                }
            }
            _ => self.create(problem.rho()),
        }
        let Some(solver) = &mut self.solver else {
            return SolveResult::failed(SolveFailure::Clarabel(SolverStatus::NumericalError));
        };
        solver.solve();
        let sol = &solver.solution;
        let finite = sol.x.iter().all(|v| v.is_finite());
        let status = match sol.status {
            _ if !finite => {
                SolveStatus::Failed(SolveFailure::Clarabel(SolverStatus::NumericalError))
            }
            SolverStatus::Solved => SolveStatus::Solved,
            SolverStatus::AlmostSolved => SolveStatus::AlmostSolved,
            other => SolveStatus::Failed(SolveFailure::Clarabel(other)),
        };
        if status.is_solved() {
            qdot_v.copy_from_slice(&sol.x[..self.n]);
        }
        SolveResult {
            status,
            iterations: sol.iterations,
            hot_started: false,
            working_set: 0,
        }
    }
}
