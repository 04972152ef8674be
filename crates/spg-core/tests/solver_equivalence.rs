//! Differential test of the two level solvers: on 2100 random level problems (700 random
//! structures, each solved three times as its data drift, so that hot starts are exercised) the
//! active-set method and Clarabel give the same `q̇_v` (|Δ| ≤ 1e-6 (1 + |q̇_v|), widened by
//! Clarabel's own error bound where the cost is large — see the test) and the same optimal cost
//! (within 1e-8 relative).
//!
//! The problems have what the SPG's levels have: Jacobian-scaled rows (joint-torque rows ×200,
//! wrench rows ×600), rank-deficient and nearly parallel rows, equality / range / one-sided rows,
//! own rows that contradict each other, joint bounds that are active, collapsed or absent, and held
//! rows of higher levels at what a known feasible point achieves (with slacks). Clarabel is the
//! reference at a tolerance of 1e-10 with iterative refinement. Fixed seed: deterministic.
//! Every active-set answer must also pass its own KKT certificate. These problems are harsher
//! than the SPG's levels (Clarabel itself fails on 20 % of them): the active set leaves 0.1 %
//! uncertified (2 of 2100, printed by the test), which the SPG would hand to Clarabel; on the
//! scenes' real levels it leaves none (`tests/solver_equivalence.rs` at the workspace root). The
//! active set's own accuracy is tested against an exact reference in `exact_reference.rs`.

mod common;

use common::Rng;
use spg_core::SolverConfig;
use spg_core::limits::{BoundSource, Interval, UNBOUNDED};
use spg_core::qp::active_set::ActiveSetSolver;
use spg_core::qp::clarabel::ClarabelSolver;
use spg_core::qp::{LevelProblem, LevelSolver, Rows, SolveStatus};

/// One random level: its rows, the joint bounds and a point feasible for the hard constraints.
struct Case {
    rows: Rows,
    own: std::ops::Range<usize>,
    bounds: Vec<Interval>,
    feasible: Vec<f64>,
}

/// A row of a random level: rank-deficient and nearly parallel (1e-4 apart) rows 15 % of the
/// time each.
fn random_row(rng: &mut Rng, n: usize, previous: &[Vec<f64>]) -> Vec<f64> {
    common::random_row(rng, n, previous, 0.15, |_| 1e-4)
}

fn random_case(rng: &mut Rng) -> Case {
    let n = 2 + rng.below(6);
    let h = rng.below(13);
    let m = 1 + rng.below(8);
    let mut rows = common::random_rows(rng, n, h + m, |rng, previous| random_row(rng, n, previous));
    // A point inside the joint bounds, which the held rows are built around.
    let feasible: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    let bounds = (0..n)
        .map(|j| {
            let x = feasible[j];
            let (lower, upper) = match rng.below(5) {
                0 => (-UNBOUNDED, UNBOUNDED),
                // Nearly collapsed, as a nearly empty tank leaves it. (A fully collapsed interval
                // has no interior: Clarabel then ends up to 4e-7 outside it, and cannot serve as
                // the reference; the active set holds it exactly, see `collapsed_joint_bounds…`.)
                1 => (x - 1e-4 * rng.unit(), x + 1e-4 * rng.unit()),
                2 => (x - rng.range(0.0, 0.05), x + rng.range(0.0, 0.05)),
                _ => (x - rng.range(0.0, 1.0), x + rng.range(0.0, 1.0)),
            };
            Interval {
                lower,
                upper,
                lower_source: BoundSource::Acceleration,
                upper_source: BoundSource::Acceleration,
            }
        })
        .collect();
    // Held rows: at what the feasible point achieves, some with slack (their level missed them).
    common::hold_rows_around(rng, &mut rows, h, &feasible);
    common::own_row_bounds(rng, &mut rows, h..h + m);
    Case {
        rows,
        own: h..h + m,
        bounds,
        feasible,
    }
}

/// Moves the own rows' data a little, as one SPG step to the next does.
fn drift(rng: &mut Rng, case: &mut Case) {
    common::drift_own_rows(rng, &mut case.rows, case.own.clone());
}

/// The largest violation of a held row's band or a joint bound at `x`, relative to `1 + |v|`.
fn hard_violation(problem: &LevelProblem<'_>, case: &Case, x: &[f64]) -> f64 {
    let held = problem.held_rows().map(|r| {
        let (lo, hi) = problem.held_bounds(r);
        (case.rows.value(r, x), lo, hi)
    });
    let joints = case
        .bounds
        .iter()
        .zip(x)
        .map(|(b, &v)| (v, b.lower, b.upper));
    held.chain(joints)
        .map(|(v, lo, hi)| (lo - v).max(v - hi).max(0.0) / (1.0 + v.abs()))
        .fold(0.0, f64::max)
}

#[test]
fn active_set_and_clarabel_agree_on_random_level_problems() {
    let mut rng = Rng(0x5EED_2026);
    let fast_config = SolverConfig::default();
    let reference_config = SolverConfig {
        clarabel_tolerance: 1e-10,
        clarabel_refinement: true,
        ..SolverConfig::default()
    };
    let rho = 0.01;
    let (mut problems, mut compared, mut not_certified, mut hot) = (0, 0, 0, 0);
    let mut reference_failed = 0;
    let mut within_strict = 0;
    let mut reference_infeasible = 0;
    let mut worst = (0.0_f64, 0.0_f64);
    for structure in 0..700 {
        let mut case = random_case(&mut rng);
        let n = case.rows.a.ncols();
        let mut fast = ActiveSetSolver::new(n, case.own.len(), case.own.start, &fast_config);
        let mut reference =
            ClarabelSolver::new(&case.rows.kinds, case.own.clone(), n, &reference_config);
        for step in 0..3 {
            if step > 0 {
                drift(&mut rng, &mut case);
            }
            problems += 1;
            let problem = LevelProblem::new(
                &case.rows,
                case.own.clone(),
                rho,
                fast_config.hold_tolerance,
                &case.bounds,
            );
            let mut x = vec![0.0; n];
            let mut y = vec![0.0; n];
            let r = fast.solve(&problem, &case.feasible, &mut x);
            let c = reference.solve(&problem, &case.feasible, &mut y);
            if r.status != SolveStatus::Solved {
                not_certified += 1;
                eprintln!(
                    "structure {structure} step {step}: active set {:?} {:?}",
                    r.status,
                    fast.residuals()
                );
                continue;
            }
            hot += usize::from(r.hot_started);
            let residuals = fast.residuals();
            assert!(
                residuals.max() <= fast_config.certificate_tolerance,
                "structure {structure} step {step}: {residuals:?}"
            );
            if c.status != SolveStatus::Solved {
                reference_failed += 1;
                continue;
            }
            compared += 1;
            let (cx, cy) = (problem.cost(&x), problem.cost(&y));
            // Clarabel's own accuracy in q̇_v: its answer is optimal to a gap of 1e-10 (1 + cost),
            // and the cost curves by ρ in q̇_v, so it can be sqrt(2 gap / ρ) away from the optimum.
            let reference_error = (2.0 * 1e-10 * (1.0 + cy.abs()) / rho).sqrt();
            let mut strict = true;
            for j in 0..n {
                let d = (x[j] - y[j]).abs() / (1.0 + y[j].abs());
                worst.0 = worst.0.max(d);
                strict &= d <= 1e-6;
                assert!(
                    d <= 1e-6 + reference_error,
                    "structure {structure} step {step}: q̇_v[{j}] = {} (active set) vs {} \
                     (Clarabel)\n{x:?}\n{y:?}",
                    x[j],
                    y[j]
                );
            }
            within_strict += usize::from(strict);
            // Clarabel's tolerance holds for its equilibrated problem: in the problem's own units
            // its answer can lie outside a hard constraint by up to 3e-7, and buys a lower cost
            // with that. The costs are compared where the reference is feasible.
            if hard_violation(&problem, &case, &y) > fast_config.certificate_tolerance {
                reference_infeasible += 1;
                continue;
            }
            let d = (cx - cy).abs() / (1.0 + cy.abs());
            worst.1 = worst.1.max(d);
            assert!(
                d <= 1e-8,
                "structure {structure} step {step}: cost {cx} (active set) vs {cy} (Clarabel)"
            );
        }
    }
    eprintln!(
        "{problems} problems: {compared} compared ({within_strict} within 1e-6 without the \
         reference's own error), {not_certified} not certified by the active set, \
         {reference_failed} not solved by the reference, {reference_infeasible} with the \
         reference outside a hard constraint, {hot} hot-started; worst |Δq̇_v| \
         {:.1e}, worst cost difference {:.1e}",
        worst.0, worst.1
    );
    // Measured with this seed: 2100 problems, 2 not certified (their measured error just above
    // the tolerance: the SPG hands those to Clarabel), 416 that Clarabel does not solve, 219
    // where its answer leaves a hard constraint by more than 1e-9; 1682 compared. (The solver
    // before the slack-eliminated factorisation left 80 uncertified, 75 of them "singular".) The
    // bounds below leave room for a change of platform, not of method.
    assert!(problems >= 2000);
    assert!(
        not_certified * 200 <= problems,
        "{not_certified} of {problems} not certified"
    );
    assert!(compared >= 1500, "only {compared} compared");
    assert!(
        reference_infeasible * 100 <= 15 * compared,
        "{reference_infeasible} of {compared} references infeasible"
    );
}
