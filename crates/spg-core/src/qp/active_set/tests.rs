//! The certificate and the factorisations on hand-made data: what the module's doc says each
//! measure is, computed by hand for known points.

use super::*;
use crate::limits::{BoundSource, Interval};
use crate::qp::Rows;
use crate::qp::dense::{
    reflect_column, reflector, solve_upper, solve_upper_transposed, triangular_condition,
};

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
