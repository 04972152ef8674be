//! One level's QP through the public solver interface: the problem's size and its cost (eq. 10)
//! in closed form, the data either solver refuses and why, hot starts after a bound has gone,
//! and the policy of [`LevelQp`] — which level may be retried with a relaxed hold band, and
//! how far that band reaches (eq. 12).

use spg_core::limits::{BoundSource, Interval};
use spg_core::qp::active_set::{ActiveSetSolver, KktResiduals};
use spg_core::qp::clarabel::ClarabelSolver;
use spg_core::qp::{
    LevelProblem, LevelQp, LevelSolver, RELAXED_HOLD_FACTOR, Rows, SolveFailure, SolveStatus,
};
use spg_core::task::RowKind;
use spg_core::{SolverConfig, SolverKind};

fn interval(lower: f64, upper: f64) -> Interval {
    Interval {
        lower,
        upper,
        lower_source: BoundSource::Unbounded,
        upper_source: BoundSource::Unbounded,
    }
}

/// Rows of the given kinds with `A`'s rows and `[β_m, β_M]`.
fn rows(kinds: &[RowKind], a: &[&[f64]], bounds: &[(f64, f64)]) -> Rows {
    let n = a[0].len();
    let mut rows = Rows::new(kinds.to_vec(), n);
    for (r, (row, &(lo, hi))) in a.iter().zip(bounds).enumerate() {
        for (j, v) in row.iter().enumerate() {
            rows.a[(r, j)] = *v;
        }
        rows.lower[r] = lo;
        rows.upper[r] = hi;
    }
    rows
}

#[test]
fn a_level_problem_has_the_size_of_its_rows_and_the_cost_of_eq_10() {
    let inf = f64::INFINITY;
    // A held row, then two own rows: a range [1, 2] and a lower side 0.
    let rows = rows(
        &[RowKind::Equality, RowKind::Range, RowKind::LowerOnly],
        &[&[5.0, 5.0, 5.0], &[1.0, 0.0, 0.0], &[0.0, 1.0, 1.0]],
        &[(0.0, 0.0), (1.0, 2.0), (0.0, inf)],
    );
    let bounds = vec![interval(-1.0, 1.0); 3];
    let p = LevelProblem::new(&rows, 1..3, 0.1, 1e-6, &bounds);
    assert_eq!((p.n(), p.held_rows(), p.own_rows()), (3, 0..1, 1..3));
    // At q̇_v = (3, 0.5, −1): |q̇_v|² = 10.25; the range row at 3 is 1 above its interval, the
    // lower row at −0.5 is 0.5 below; the held row costs nothing.
    let cost = 0.5 * 0.1 * 10.25 + 0.5 * (1.0 + 0.25);
    assert!((p.cost(&[3.0, 0.5, -1.0]) - cost).abs() < 1e-15);
    // Inside every interval only the regularisation is left.
    assert!((p.cost(&[1.5, 0.5, 0.0]) - 0.5 * 0.1 * 2.5).abs() < 1e-15);
}

#[test]
fn the_largest_kkt_residual_is_the_certificates_measure() {
    let mut r = KktResiduals::default();
    assert_eq!(r.max(), 0.0);
    for (k, field) in [
        "stationarity",
        "primal",
        "dual",
        "complementarity",
        "conditioning",
    ]
    .iter()
    .enumerate()
    {
        r = KktResiduals {
            stationarity: 1e-12,
            primal: 2e-12,
            dual: 3e-12,
            complementarity: 4e-12,
            conditioning: 5e-12,
        };
        let worst = 1e-6;
        match k {
            0 => r.stationarity = worst,
            1 => r.primal = worst,
            2 => r.dual = worst,
            3 => r.complementarity = worst,
            _ => r.conditioning = worst,
        }
        assert_eq!(r.max(), worst, "{field}");
    }
}

/// A level of two joints: one held row `q̇₀ + q̇₁ ∈ [−1, 1]`, one own range row
/// `q̇₀ − q̇₁ ∈ [0.5, 0.7]`, joints within ±2.
fn two_joint_level() -> (Rows, Vec<Interval>) {
    let rows = rows(
        &[RowKind::Range, RowKind::Range],
        &[&[1.0, 1.0], &[1.0, -1.0]],
        &[(-1.0, 1.0), (0.5, 0.7)],
    );
    (rows, vec![interval(-2.0, 2.0); 2])
}

/// The active set on [`two_joint_level`] after `edit` (of the rows, the joint bounds, ρ = 0.01).
fn solve_two_joint_level(
    edit: impl Fn(&mut Rows, &mut Vec<Interval>, &mut f64),
) -> (SolveStatus, Vec<f64>) {
    let (mut rows, mut bounds) = two_joint_level();
    let mut rho = 0.01;
    edit(&mut rows, &mut bounds, &mut rho);
    let config = SolverConfig::default();
    let p = LevelProblem::new(&rows, 1..2, rho, config.hold_tolerance, &bounds);
    let mut x = vec![0.0; 2];
    let r = ActiveSetSolver::new(2, 1, 1, &config).solve(&p, &[0.0; 2], &mut x);
    (r.status, x)
}

#[test]
fn the_active_set_method_names_non_finite_data_and_crossed_bounds() {
    use SolveFailure::{CrossedBounds, NonFinite};
    const NAN: f64 = f64::NAN;
    const INF: f64 = f64::INFINITY;
    type Edit = fn(&mut Rows, &mut Vec<Interval>, &mut f64);
    let cases: [(&str, Edit, SolveFailure); 12] = [
        ("an own row's A", |r, _, _| r.a[(1, 0)] = NAN, NonFinite),
        ("a held row's A", |r, _, _| r.a[(0, 1)] = INF, NonFinite),
        ("β_m NaN", |r, _, _| r.lower[1] = NAN, NonFinite),
        ("β_M NaN", |r, _, _| r.upper[1] = NAN, NonFinite),
        ("β_m = +∞", |r, _, _| r.lower[1] = INF, NonFinite),
        ("β_M = −∞", |r, _, _| r.upper[1] = -INF, NonFinite),
        ("a held row's slack", |r, _, _| r.slack[0] = NAN, NonFinite),
        ("a joint bound", |_, b, _| b[1].upper = NAN, NonFinite),
        ("ρ = 0", |_, _, rho| *rho = 0.0, NonFinite),
        ("ρ NaN", |_, _, rho| *rho = NAN, NonFinite),
        ("ρ = ∞", |_, _, rho| *rho = INF, NonFinite),
        ("β_m > β_M", |r, _, _| r.lower[1] = 0.8, CrossedBounds),
    ];
    for (what, edit, expected) in cases {
        let (status, x) = solve_two_joint_level(edit);
        assert_eq!(status, SolveStatus::Failed(expected), "{what}: q̇_v = {x:?}");
    }
    // Unspoiled, the level solves.
    let (status, x) = solve_two_joint_level(|_, _, _| {});
    assert_eq!(status, SolveStatus::Solved);
    // The range row's lower side binds softly: q̇ = (t, −t) with the least ½(2t − 0.5)² + ½ρ·2t²,
    // t = 1/(4 + 2ρ).
    let t = 1.0 / (4.0 + 2.0 * 0.01);
    assert!(
        (x[0] - t).abs() < 1e-12 && (x[1] + t).abs() < 1e-12,
        "{x:?}"
    );
}

#[test]
fn clarabel_refuses_what_the_active_set_refuses() {
    let config = SolverConfig::default();
    for spoil in 0..3 {
        let (mut rows, bounds) = two_joint_level();
        let expected = match spoil {
            0 => {
                rows.a[(1, 1)] = f64::NAN;
                SolveFailure::NonFinite
            }
            1 => {
                rows.lower[1] = f64::INFINITY;
                SolveFailure::NonFinite
            }
            _ => {
                (rows.lower[1], rows.upper[1]) = (1.0, 0.5);
                SolveFailure::CrossedBounds
            }
        };
        let p = LevelProblem::new(&rows, 1..2, 0.01, config.hold_tolerance, &bounds);
        let mut x = vec![0.0; 2];
        let r = ClarabelSolver::new(&rows.kinds, 1..2, 2, &config).solve(&p, &[0.0; 2], &mut x);
        assert_eq!(r.status, SolveStatus::Failed(expected), "case {spoil}");
        let r = ActiveSetSolver::new(2, 1, 1, &config).solve(&p, &[0.0; 2], &mut x);
        assert_eq!(r.status, SolveStatus::Failed(expected), "case {spoil}");
    }
}

#[test]
fn clarabel_accepts_what_the_active_set_accepts_and_agrees_with_it() {
    // Infinite sides (a held range row without its upper side, a joint without its lower one)
    // and collapsed intervals (an own range row, a joint), one at a time and all together, on
    // one Clarabel solver object whose cones never change: both solvers solve, within
    // Clarabel's accuracy of each other.
    let config = SolverConfig {
        clarabel_tolerance: 1e-9,
        clarabel_refinement: true,
        ..SolverConfig::default()
    };
    let (rows0, _) = two_joint_level();
    let mut clarabel = ClarabelSolver::new(&rows0.kinds, 1..2, 2, &config);
    for case in 0..6 {
        let (mut rows, mut bounds) = two_joint_level();
        if case == 1 || case == 5 {
            rows.upper[0] = f64::INFINITY;
        }
        if case == 2 || case == 5 {
            bounds[1].lower = f64::NEG_INFINITY;
        }
        if case == 3 || case == 5 {
            (rows.lower[1], rows.upper[1]) = (0.6, 0.6);
        }
        if case == 4 || case == 5 {
            bounds[0] = interval(0.25, 0.25);
        }
        let p = LevelProblem::new(&rows, 1..2, 0.01, config.hold_tolerance, &bounds);
        let (mut x, mut y) = (vec![0.0; 2], vec![0.0; 2]);
        let a = ActiveSetSolver::new(2, 1, 1, &config).solve(&p, &[0.0; 2], &mut x);
        let c = clarabel.solve(&p, &[0.0; 2], &mut y);
        assert_eq!(a.status, SolveStatus::Solved, "case {case}");
        assert!(c.status.is_solved(), "case {case}: {c:?}");
        for j in 0..2 {
            assert!((x[j] - y[j]).abs() < 1e-6, "case {case}: {x:?} vs {y:?}");
        }
        if case >= 4 {
            assert_eq!(x[0], 0.25, "the collapsed joint, case {case}");
        }
    }
}

/// A one-joint level with one own range row `q̇ ∈ [lower, upper]` solved twice: the second
/// solve with `second` as the row's bounds. Returns the second solve's `q̇` and whether it
/// was hot-started.
fn resolved(first: (f64, f64), second: (f64, f64)) -> (f64, bool) {
    let config = SolverConfig::default();
    let bounds = [interval(-10.0, 10.0)];
    let mut solver = ActiveSetSolver::new(1, 1, 0, &config);
    let mut x = [0.0];
    for (lo, hi) in [first, second] {
        let rows = rows(&[RowKind::Range], &[&[1.0]], &[(lo, hi)]);
        let p = LevelProblem::new(&rows, 0..1, 0.01, config.hold_tolerance, &bounds);
        let r = solver.solve(&p, &[0.0], &mut x);
        assert_eq!(r.status, SolveStatus::Solved, "bounds [{lo}, {hi}]");
        if (lo, hi) == second {
            return (x[0], r.hot_started);
        }
    }
    unreachable!()
}

#[test]
fn a_hot_start_drops_a_side_whose_bound_has_gone_to_infinity() {
    // First the row's lower side binds (q̇ = 1 − s with the least ½s² + ½ρq̇²: q̇ = 1/(1+ρ)),
    // then that side is gone: q̇ = 0 from the same working set without the row.
    let (x, hot) = resolved((1.0, 2.0), (f64::NEG_INFINITY, 2.0));
    assert!(x.abs() < 1e-15 && hot, "q̇ = {x}, hot start {hot}");
    let (x, hot) = resolved((-2.0, -1.0), (-2.0, f64::INFINITY));
    assert!(x.abs() < 1e-15 && hot, "q̇ = {x}, hot start {hot}");
    // And a side that stays binds again, hot-started.
    let (x, hot) = resolved((1.0, 2.0), (1.5, 2.0));
    assert!(
        (x - 1.5 / 1.01).abs() < 1e-12 && hot,
        "q̇ = {x}, hot start {hot}"
    );
}

#[test]
fn a_first_level_that_fails_is_not_retried_with_a_relaxed_band() {
    let mut rows = rows(&[RowKind::Equality], &[&[f64::NAN, 1.0]], &[(1.0, 1.0)]);
    let bounds = vec![interval(-1.0, 1.0); 2];
    let mut level = LevelQp::new(&rows, 0..1, &SolverConfig::default());
    let outcome = level.solve(&mut rows, 0.01, &bounds, &[0.0; 2], u32::MAX);
    assert_eq!(outcome.status, SolveStatus::Failed(SolveFailure::NonFinite));
    assert_eq!(outcome.active_set_failure, Some(SolveFailure::NonFinite));
    assert_eq!(outcome.solver, SolverKind::Clarabel);
    assert!(
        !outcome.relaxed,
        "a level without held rows has no band to relax"
    );
}

#[test]
fn a_relaxed_retry_holds_the_levels_above_within_the_wider_band() {
    let config = SolverConfig::default();
    let band = config.hold_tolerance; // × (1 + |A q̇*|) = 1: the level above achieved 0
    // One joint. The level above held q̇ = 0; this step the joint bound asks q̇ ≥ 2·band, so the
    // held row cannot be kept within its band: no solver can solve the level. Within the relaxed
    // band it can, and the own row (q̇ = 1) pulls q̇ to the band's edge.
    let mut rows = rows(
        &[RowKind::Equality, RowKind::Equality],
        &[&[1.0], &[1.0]],
        &[(0.0, 0.0), (1.0, 1.0)],
    );
    let bounds = [interval(2.0 * band, 10.0)];
    let mut level = LevelQp::new(&rows, 1..2, &config);
    let outcome = level.solve(&mut rows, 0.01, &bounds, &[0.0], u32::MAX);
    assert!(outcome.status.is_solved(), "{outcome:?}");
    assert!(
        outcome.relaxed && outcome.active_set_failure.is_some(),
        "{outcome:?}"
    );
    // The active set is tried on the relaxed problem before Clarabel, and solves it exactly.
    assert_eq!(outcome.solver, SolverKind::ActiveSet);
    let edge = RELAXED_HOLD_FACTOR * band;
    let x = level.solution[0];
    assert!(
        (x - edge).abs() <= 1e-12 * edge,
        "q̇ = {x}, the relaxed band ends at {edge}"
    );
    // The own row's slack is written back for the levels below: what q̇ achieved, minus 1.
    assert!((rows.slack[1] - (x - 1.0)).abs() < 1e-15);
    // The levels below hold the row above with the band this level was solved with, so that
    // this level's answer is a feasible start for them.
    assert_eq!(rows.hold[0], edge);
    assert_eq!(rows.hold[1], 0.0);
    let below = LevelProblem::new(&rows, 2..2, 0.01, band, &bounds);
    let (lo, hi) = below.held_bounds(0);
    assert!(lo <= x && x <= hi, "{x} outside [{lo}, {hi}]");
}

#[test]
fn a_relaxed_level_passes_its_band_to_the_levels_below() {
    // Three one-joint levels: the first holds q̇ = 0, the second (q̇ = 1) can only be solved
    // with the relaxed band (its joint bound asks q̇ ≥ 2·band), the third (q̇ = 1 again) starts
    // from the second's answer. Before, it held the first level's row at the normal band, found
    // its start infeasible and went through every solver; now it solves at once, hot or cold.
    let config = SolverConfig::default();
    let band = config.hold_tolerance;
    let mut rows = rows(
        &[RowKind::Equality, RowKind::Equality, RowKind::Equality],
        &[&[1.0], &[1.0], &[1.0]],
        &[(0.0, 0.0), (1.0, 1.0), (1.0, 1.0)],
    );
    let bounds = [interval(2.0 * band, 10.0)];
    let mut second = LevelQp::new(&rows, 1..2, &config);
    let mut third = LevelQp::new(&rows, 2..3, &config);
    for step in 0..3 {
        // The first level's own solve (q̇ = 0, not repeated here) resets its row's band.
        rows.hold[0] = 0.0;
        let outcome = second.solve(&mut rows, 0.01, &bounds, &[0.0], u32::MAX);
        assert!(outcome.relaxed, "step {step}: {outcome:?}");
        let start = second.solution.clone();
        let outcome = third.solve(&mut rows, 0.01, &bounds, &start, u32::MAX);
        assert_eq!(
            outcome.status,
            SolveStatus::Solved,
            "step {step}: {outcome:?}"
        );
        assert_eq!(outcome.solver, SolverKind::ActiveSet, "step {step}");
        assert_eq!(outcome.active_set_failure, None, "step {step}");
        assert!(!outcome.relaxed, "step {step}");
        assert!((third.solution[0] - start[0]).abs() <= 1e-15, "step {step}");
    }
}

#[test]
fn a_cold_start_begins_with_the_rows_active_at_the_level_aboves_point() {
    // From q̇ = 0: row 0 (q̇₀ ∈ [1, 2]) lies below its interval, row 1 (q̇₁ ∈ [−2, −1]) above,
    // row 2 (q̇₀ + q̇₁ ∈ [−5, 5]) inside. With rows 0 and 1 at those sides the working set is
    // already optimal (q̇ = (1, −1)/(1 + ρ)): one linear solve.
    let rows = rows(
        &[RowKind::Range, RowKind::Range, RowKind::Range],
        &[&[1.0, 0.0], &[0.0, 1.0], &[1.0, 1.0]],
        &[(1.0, 2.0), (-2.0, -1.0), (-5.0, 5.0)],
    );
    let bounds = vec![interval(-10.0, 10.0); 2];
    let config = SolverConfig::default();
    let p = LevelProblem::new(&rows, 0..3, 0.01, config.hold_tolerance, &bounds);
    let mut x = vec![0.0; 2];
    let r = ActiveSetSolver::new(2, 3, 0, &config).solve(&p, &[0.0; 2], &mut x);
    assert_eq!(r.status, SolveStatus::Solved);
    assert_eq!(
        (r.iterations, r.hot_started, r.working_set),
        (1, false, 2),
        "{r:?}"
    );
    let q = 1.0 / 1.01;
    assert!(
        (x[0] - q).abs() < 1e-12 && (x[1] + q).abs() < 1e-12,
        "{x:?}"
    );
}

#[test]
fn clarabel_follows_a_change_of_rho() {
    // The same level at ρ = 0.01 and then ρ = 1: the answer at ρ = 1 is a fresh solver's.
    let kinds = [RowKind::Equality];
    let rows = rows(&kinds, &[&[1.0, 2.0]], &[(1.0, 1.0)]);
    let bounds = vec![interval(-10.0, 10.0); 2];
    let config = SolverConfig::default();
    let solve = |solver: &mut ClarabelSolver, rho: f64| {
        let p = LevelProblem::new(&rows, 0..1, rho, config.hold_tolerance, &bounds);
        let mut x = vec![0.0; 2];
        assert!(solver.solve(&p, &[0.0; 2], &mut x).status.is_solved());
        x
    };
    let mut reused = ClarabelSolver::new(&kinds, 0..1, 2, &config);
    let before = solve(&mut reused, 0.01);
    let after = solve(&mut reused, 1.0);
    let fresh = solve(&mut ClarabelSolver::new(&kinds, 0..1, 2, &config), 1.0);
    // Closed form: q̇ = a/(|a|² + ρ) for a = (1, 2).
    for (x, rho) in [(&before, 0.01), (&after, 1.0), (&fresh, 1.0)] {
        for (j, a) in [1.0, 2.0].iter().enumerate() {
            let expected = a / (5.0 + rho);
            assert!(
                (x[j] - expected).abs() < 1e-6,
                "ρ = {rho}: q̇ = {x:?}, expected {expected} at {j}"
            );
        }
    }
}

#[test]
fn a_level_past_what_the_steps_budget_leaves_goes_to_clarabel_and_spends_only_its_own_share() {
    // Two joints pulled to (3, 5) by their own rows, both bounded at ±1: the cold start at 0
    // meets one bound, then the other — several working-set solves.
    let solve = |budget: u32| {
        let mut r = rows(
            &[RowKind::Equality, RowKind::Equality],
            &[&[1.0, 0.0], &[0.0, 1.0]],
            &[(3.0, 3.0), (5.0, 5.0)],
        );
        let bounds = vec![interval(-1.0, 1.0); 2];
        let mut level = LevelQp::new(&r, 0..2, &SolverConfig::default());
        let outcome = level.solve(&mut r, 0.01, &bounds, &[0.0; 2], budget);
        (outcome, level.solution.clone())
    };
    let (free, x) = solve(u32::MAX);
    assert_eq!(free.solver, SolverKind::ActiveSet, "{free:?}");
    assert!(free.iterations >= 2, "{free:?}");
    assert_eq!(free.active_set_iterations, free.iterations);
    for v in &x {
        assert!((v - 1.0).abs() < 1e-12, "{x:?}");
    }
    let (cut, y) = solve(1);
    assert_eq!(
        cut.active_set_failure,
        Some(SolveFailure::IterationBudget),
        "{cut:?}"
    );
    assert_eq!(cut.solver, SolverKind::Clarabel, "{cut:?}");
    assert!(cut.status.is_solved(), "{cut:?}");
    // What the level spent of the budget is the active set's one solve, not Clarabel's.
    assert_eq!(cut.active_set_iterations, 1, "{cut:?}");
    assert!(cut.iterations > cut.active_set_iterations, "{cut:?}");
    for (a, b) in x.iter().zip(&y) {
        assert!((a - b).abs() < 1e-6, "{x:?} vs {y:?}");
    }
}
