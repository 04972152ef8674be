//! The stated worst case of one step: what [`crate::SetPointGenerator::step`] costs at most on
//! this machine when every level's active set certifies its answer within its iteration cap,
//! and what the levels handed to Clarabel can add — so that a user can say before the robot
//! moves whether a stack fits the robot's cycle.
//!
//! A step is the stages outside the QPs (input check, kinematics, tasks, bounds, integration,
//! report), whose code has no loop that depends on the data but the distance tasks' closest
//! points, and one QP per level, where the data decide how long it takes. The active set of a
//! level ([`crate::qp::active_set`]) spends at most `active_set_max_iterations` working-set
//! solves (the cap, [`crate::SolverConfig`]) before the level is handed to Clarabel, so per level
//!
//! ```text
//! bound = (cap + 3) · c_it
//! ```
//!
//! with `c_it` the cost of the level's most expensive iteration: the cap's iterations, the hot
//! start's working-set solve the cap lets through, and the data's load and the certificates of a
//! hot run and its cold retry, each of which costs no more than a whole one-iteration solve.
//! `c_it` is measured for the level's sizes (its joints, its own rows with their kinds, the held
//! rows of the levels above): synthetic problems of those sizes, from loose joint bounds (one
//! iteration) to bounds so tight that the working set fills up, each solved cold several times;
//! per problem the least of its timings (the code's cost without the machine's interruptions)
//! over its iterations, and `c_it` the largest of these over the problems. A level handed to
//! Clarabel costs at most `clarabel_max_iterations` of Clarabel's iterations, measured the same
//! way, and a level with held rows may try both again with the hold band widened
//! ([`crate::qp::RELAXED_HOLD_FACTOR`]): [`LevelBound::fallback_seconds`].
//!
//! The bound is of the code, on the machine that measured it: a thread the operating system
//! interrupts takes longer, which no bound of the code covers — that is what a real-time loop's
//! preparation (a pinned core, a real-time scheduler) is for.

use std::time::Instant;

use crate::config::{SolverConfig, SolverKind};
use crate::limits::Interval;
use crate::qp::active_set::ActiveSetSolver;
use crate::qp::clarabel::ClarabelSolver;
use crate::qp::{LevelProblem, LevelShape, LevelSolver, RELAXED_HOLD_FACTOR, Rows};
use crate::task::RowKind;

/// Timings per synthetic problem: the least of them is taken.
const REPEATS: usize = 5;

/// Synthetic problems per level, from loose to tight joint bounds.
const PROBLEMS: usize = 12;

/// The worst case of one level's QP.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelBound {
    /// The level's name.
    pub name: String,
    /// Its sizes.
    pub shape: LevelShape,
    /// The solver the level is solved with first (the configured one).
    pub solver: SolverKind,
    /// The active set's iteration cap (`active_set_max_iterations`).
    pub iteration_cap: u32,
    /// The most expensive active-set iteration measured for the level's sizes (s).
    pub iteration_seconds: f64,
    /// Clarabel's iteration cap (`clarabel_max_iterations`).
    pub clarabel_iteration_cap: u32,
    /// The most expensive Clarabel iteration measured for the level's sizes (s).
    pub clarabel_iteration_seconds: f64,
    /// The level's bound when its first solver answers: `(cap + 3) · c_it` for the active set,
    /// Clarabel's cap times its iteration where Clarabel solves every level (s).
    pub seconds: f64,
    /// The level's bound when every attempt runs to its cap: the first solver, Clarabel, and —
    /// for a level with held rows — both again with the hold band widened (s).
    pub fallback_seconds: f64,
}

/// The worst case of one step.
#[derive(Clone, Debug, PartialEq)]
pub struct StepBound {
    /// The stages outside the QPs, measured at the generator's set-point (the least of repeated
    /// timings) (s).
    pub outside_qp_seconds: f64,
    /// Every level's bound, highest priority first.
    pub levels: Vec<LevelBound>,
    /// The stack it is of (of several, the costliest: an application's phases).
    pub stack: usize,
}

impl StepBound {
    /// The step's bound when every level's first solver answers: the stages outside the QPs and
    /// every level's [`LevelBound::seconds`] (s).
    pub fn seconds(&self) -> f64 {
        self.outside_qp_seconds + self.levels.iter().map(|l| l.seconds).sum::<f64>()
    }

    /// The step's bound when every level runs through all its attempts (s).
    pub fn fallback_seconds(&self) -> f64 {
        self.outside_qp_seconds + self.levels.iter().map(|l| l.fallback_seconds).sum::<f64>()
    }

    /// The level with the largest bound (the first of equals), if there are levels.
    pub fn costliest_level(&self) -> Option<(usize, &LevelBound)> {
        self.levels
            .iter()
            .enumerate()
            .rev()
            .max_by(|a, b| a.1.seconds.total_cmp(&b.1.seconds))
    }

    /// The levels, highest first, with their share of a step budget: each level's bound added
    /// to the ones above it and the stages outside the QPs. The first whose running total
    /// exceeds `budget` is where the step can overrun it (`None` if the whole bound fits).
    pub fn first_level_over(&self, budget: f64) -> Option<(usize, &LevelBound, f64)> {
        let mut total = self.outside_qp_seconds;
        for (k, level) in self.levels.iter().enumerate() {
            total += level.seconds;
            if total > budget {
                return Some((k, level, total));
            }
        }
        None
    }
}

/// Measures the bound of the level `name`, whose own rows are `kinds[own]` under the rows before
/// them, on synthetic problems of its sizes with the regularisation `rho` (eq. 10).
pub(crate) fn measure_level(
    name: &str,
    kinds: &[RowKind],
    own: std::ops::Range<usize>,
    n: usize,
    rho: f64,
    config: &SolverConfig,
) -> LevelBound {
    let shape = LevelShape {
        joints: n,
        own_rows: own.len(),
        held_rows: own.start,
    };
    let kinds = &kinds[..own.end];
    let mut active_set = ActiveSetSolver::new(n, own.len(), own.start, config);
    let mut clarabel = ClarabelSolver::new(kinds, own.clone(), n, config);
    let start = vec![0.0; n];
    let mut qdot_v = vec![0.0; n];
    let mut iteration = 0.0_f64;
    let mut clarabel_iteration = 0.0_f64;
    for p in 0..PROBLEMS {
        let (rows, joints) = synthetic(kinds, own.start, n, p);
        let problem = LevelProblem::new(&rows, own.clone(), rho, config.hold_tolerance, &joints);
        iteration = iteration.max(per_iteration(|| {
            active_set.start_cold();
            active_set.solve(&problem, &start, &mut qdot_v).iterations
        }));
        clarabel.prepare(&problem);
        clarabel_iteration = clarabel_iteration.max(per_iteration(|| {
            clarabel.solve(&problem, &start, &mut qdot_v).iterations
        }));
    }
    let active_set_seconds = f64::from(config.active_set_max_iterations + 3) * iteration;
    let clarabel_seconds = f64::from(config.clarabel_max_iterations) * clarabel_iteration;
    let (seconds, attempt) = match config.kind {
        SolverKind::ActiveSet => (active_set_seconds, active_set_seconds + clarabel_seconds),
        SolverKind::Clarabel => (clarabel_seconds, clarabel_seconds),
    };
    let attempts = if own.start > 0 { 2.0 } else { 1.0 };
    LevelBound {
        name: name.to_string(),
        shape,
        solver: config.kind,
        iteration_cap: config.active_set_max_iterations,
        iteration_seconds: iteration,
        clarabel_iteration_cap: config.clarabel_max_iterations,
        clarabel_iteration_seconds: clarabel_iteration,
        seconds,
        fallback_seconds: attempts * attempt,
    }
}

/// The least of [`REPEATS`] timings of `solve` (which returns its iterations), over its
/// iterations (at least one).
fn per_iteration(mut solve: impl FnMut() -> u32) -> f64 {
    let mut best = f64::INFINITY;
    let mut iterations = 1;
    for _ in 0..REPEATS {
        let clock = Instant::now();
        iterations = solve().max(1);
        best = best.min(clock.elapsed().as_secs_f64());
    }
    best / f64::from(iterations)
}

/// Synthetic data of the given row kinds (the first `held` of them held, the rest the level's
/// own rows) and n joints:
/// rows of coefficients in [−1, 1] with targets the joint bounds keep out of reach, held rows
/// whose bands contain 0 (so that 0 is feasible, as the level above's answer is), and joint
/// bounds from loose (problem 0: one iteration) to tight (the working set fills up). The held
/// rows' hold band is widened by [`RELAXED_HOLD_FACTOR`] on odd problems, as on a retry.
fn synthetic(kinds: &[RowKind], held: usize, n: usize, problem: usize) -> (Rows, Vec<Interval>) {
    let mut random = SplitMix(0x5eed_0000 + problem as u64);
    let mut rows = Rows::new(kinds.to_vec(), n);
    for (r, &kind) in kinds.iter().enumerate() {
        for j in 0..n {
            rows.a[(r, j)] = random.uniform();
        }
        let centre = 2.0 * random.uniform();
        let (lower, upper) = match kind {
            RowKind::Equality => (centre, centre),
            RowKind::Range => (centre - 0.1, centre + 0.1),
            RowKind::LowerOnly => (centre, f64::INFINITY),
            RowKind::UpperOnly => (f64::NEG_INFINITY, centre),
        };
        rows.lower[r] = lower;
        rows.upper[r] = upper;
    }
    // Held rows: what their level achieved is 0 (their slack brings the bounds to it).
    for r in 0..held {
        let (lo, hi) = (rows.lower[r], rows.upper[r]);
        rows.slack[r] = if lo > 0.0 {
            -lo
        } else if hi < 0.0 {
            -hi
        } else {
            0.0
        };
        if problem % 2 == 1 {
            rows.hold[r] = RELAXED_HOLD_FACTOR * 1e-6;
        }
    }
    let width = 10.0 * 0.5_f64.powi(problem as i32);
    let joints = (0..n)
        .map(|_| {
            let mut b = Interval::unbounded();
            b.lower = -width * (0.5 + 0.5 * random.uniform().abs());
            b.upper = width * (0.5 + 0.5 * random.uniform().abs());
            b
        })
        .collect();
    (rows, joints)
}

/// A small deterministic generator (SplitMix64), so that the synthetic problems are the same on
/// every machine.
struct SplitMix(u64);

impl SplitMix {
    /// A number in [−1, 1).
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level(name: &str, seconds: f64) -> LevelBound {
        LevelBound {
            name: name.into(),
            shape: LevelShape {
                joints: 2,
                own_rows: 1,
                held_rows: 0,
            },
            solver: SolverKind::ActiveSet,
            iteration_cap: 40,
            iteration_seconds: seconds / 43.0,
            clarabel_iteration_cap: 100,
            clarabel_iteration_seconds: 1e-5,
            seconds,
            fallback_seconds: 10.0 * seconds,
        }
    }

    #[test]
    fn the_step_bound_adds_the_levels_to_the_stages_outside_them_and_names_where_a_budget_breaks() {
        let bound = StepBound {
            outside_qp_seconds: 10e-6,
            levels: vec![level("a", 100e-6), level("b", 200e-6), level("c", 50e-6)],
            stack: 0,
        };
        assert!((bound.seconds() - 360e-6).abs() < 1e-15);
        assert!((bound.fallback_seconds() - 3510e-6).abs() < 1e-15);
        assert_eq!(bound.costliest_level().map(|(k, _)| k), Some(1));
        let (k, l, total) = bound.first_level_over(300e-6).unwrap();
        assert_eq!((k, l.name.as_str()), (1, "b"));
        assert!((total - 310e-6).abs() < 1e-15);
        // A budget below the stages outside the QPs breaks at the first level already.
        assert_eq!(bound.first_level_over(5e-6).map(|(k, _, _)| k), Some(0));
        assert!(bound.first_level_over(360e-6).is_none());
    }

    #[test]
    fn a_levels_bound_is_its_caps_times_its_measured_iterations_and_the_retry_doubles_the_fallback()
    {
        let config = SolverConfig::default();
        let kinds = [
            RowKind::Equality,
            RowKind::Range,
            RowKind::LowerOnly,
            RowKind::UpperOnly,
        ];
        let top = measure_level("top", &kinds, 0..2, 3, 1e-6, &config);
        let below = measure_level("below", &kinds, 2..4, 3, 1e-6, &config);
        for (l, attempts) in [(&top, 1.0), (&below, 2.0)] {
            assert!(
                l.iteration_seconds > 0.0 && l.iteration_seconds.is_finite(),
                "{l:?}"
            );
            assert!(l.clarabel_iteration_seconds > 0.0, "{l:?}");
            assert_eq!(l.seconds, 43.0 * l.iteration_seconds, "{l:?}");
            let clarabel = 100.0 * l.clarabel_iteration_seconds;
            assert_eq!(
                l.fallback_seconds,
                attempts * (l.seconds + clarabel),
                "{l:?}"
            );
        }
        assert_eq!(below.shape.held_rows, 2);
        // Where Clarabel solves every level, its cap is the bound.
        let clarabel = SolverConfig {
            kind: SolverKind::Clarabel,
            ..config
        };
        let l = measure_level("top", &kinds, 0..2, 3, 1e-6, &clarabel);
        assert_eq!(l.seconds, 100.0 * l.clarabel_iteration_seconds);
    }

    #[test]
    fn the_synthetic_problems_start_feasible_and_tighten_from_loose_to_collapsed() {
        let kinds = [
            RowKind::Equality,
            RowKind::Range,
            RowKind::LowerOnly,
            RowKind::UpperOnly,
        ];
        let mut widths = Vec::new();
        for p in 0..PROBLEMS {
            let (rows, joints) = synthetic(&kinds, 4, 3, p);
            let problem = LevelProblem::new(&rows, 4..4, 1e-6, 1e-6, &joints);
            for r in problem.held_rows() {
                let (lo, hi) = problem.held_bounds(r);
                assert!(lo <= 0.0 && 0.0 <= hi, "problem {p}, row {r}: [{lo}, {hi}]");
            }
            for b in &joints {
                assert!(b.lower < 0.0 && 0.0 < b.upper, "problem {p}: {b:?}");
            }
            widths.push(joints.iter().map(|b| b.upper - b.lower).fold(0.0, f64::max));
        }
        assert!(widths.windows(2).all(|w| w[1] < w[0]), "{widths:?}");
        assert!(widths[0] > 5.0 && widths[PROBLEMS - 1] < 0.01, "{widths:?}");
    }
}
