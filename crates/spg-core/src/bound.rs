//! The stated worst case of one step: what [`crate::SetPointGenerator::step`] costs at most on
//! this machine when every level's active set certifies its answer within its iteration cap,
//! and what the levels handed to Clarabel can add — so that a user can say before the robot
//! moves whether a stack fits the robot's cycle.
//!
//! A step is the stages outside the QPs (input check, kinematics, tasks, bounds, integration,
//! report), whose code has no loop that depends on the data but the distance tasks' closest
//! points, and one QP per level, where the data decide how long it takes. A level's active-set
//! solve ([`crate::qp::active_set`]) is a fixed part — loading the data, the start, the
//! certificate — and one working-set solve per iteration, so it costs at most
//!
//! ```text
//! 2 f + k b        (k iterations; a hot run that fails its certificate is run once more, cold)
//! ```
//!
//! with `f` the fixed part and `b` one iteration, both measured for the level's sizes (its
//! joints, its own rows with their kinds, the held rows of the levels above) on synthetic
//! problems of those sizes, from loose joint bounds (one iteration) to bounds so tight that the
//! working set fills up, each solved cold several times; per problem the least of its timings
//! (the code's cost without the machine's interruptions). `b` is the slope of the time from the
//! problem with the fewest iterations to the one with the most, and `f` the largest time any
//! problem takes beyond its iterations' `b`: every measured solve lies on or under the line.
//!
//! The iterations `k` are capped twice: each level by `active_set_max_iterations`, and all the
//! levels of a step together by the step's budget, `step_iterations_per_level` per level
//! ([`crate::SolverConfig`]); a level that reaches either goes to Clarabel. So the step's bound
//! is the stages outside the QPs, every level's fixed part and first iteration, and the budget
//! spent where it costs most: on the levels with the costliest iterations, each up to its cap
//! ([`StepBound::seconds`]). A level handed to Clarabel costs at most `clarabel_max_iterations`
//! of Clarabel's iterations, measured the same way, and a level with held rows may try both
//! again with the hold band widened ([`crate::qp::RELAXED_HOLD_FACTOR`]):
//! [`LevelBound::fallback_seconds`], [`StepBound::fallback_seconds`].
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
    /// The active set's fixed part of a solve for the level's sizes, `f` (s).
    pub fixed_seconds: f64,
    /// One active-set iteration for the level's sizes, `b` (s).
    pub iteration_seconds: f64,
    /// Clarabel's iteration cap (`clarabel_max_iterations`).
    pub clarabel_iteration_cap: u32,
    /// The most expensive Clarabel iteration measured for the level's sizes (s).
    pub clarabel_iteration_seconds: f64,
    /// The level's bound alone, when its first solver answers: `2f + cap · b` for the active
    /// set, Clarabel's cap times its iteration where Clarabel solves every level (s).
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
    /// The active set's iterations of all levels of a step together
    /// ([`crate::SolverConfig::step_iteration_budget`]).
    pub iteration_budget: u32,
}

impl StepBound {
    /// The step's bound when every level's first solver answers: the stages outside the QPs
    /// and [`StepBound::levels_seconds`] of every level (s).
    pub fn seconds(&self) -> f64 {
        self.outside_qp_seconds + self.levels_seconds(self.levels.len())
    }

    /// The step's bound when every level runs through all its attempts (s).
    pub fn fallback_seconds(&self) -> f64 {
        self.outside_qp_seconds + self.levels.iter().map(|l| l.fallback_seconds).sum::<f64>()
    }

    /// The worst case of the first `count` levels' QPs when each answers with its first
    /// solver: where Clarabel solves them, their caps; for the active set, every level's fixed
    /// part and first iteration, and the rest of the step's budget spent on the costliest
    /// iterations, each level up to its cap (s).
    pub fn levels_seconds(&self, count: usize) -> f64 {
        let levels = &self.levels[..count.min(self.levels.len())];
        let mut seconds = 0.0;
        let mut iterations: Vec<(f64, u32)> = Vec::with_capacity(levels.len());
        for l in levels {
            match l.solver {
                SolverKind::Clarabel => seconds += l.seconds,
                SolverKind::ActiveSet => {
                    seconds += 2.0 * l.fixed_seconds + l.iteration_seconds;
                    iterations.push((l.iteration_seconds, l.iteration_cap.saturating_sub(1)));
                }
            }
        }
        iterations.sort_by(|a, b| b.0.total_cmp(&a.0));
        let mut left = self.iteration_budget;
        for (b, more) in iterations {
            let k = more.min(left);
            seconds += f64::from(k) * b;
            left -= k;
        }
        seconds
    }

    /// The level with the largest bound of its own (the first of equals), if there are levels.
    pub fn costliest_level(&self) -> Option<(usize, &LevelBound)> {
        self.levels
            .iter()
            .enumerate()
            .rev()
            .max_by(|a, b| a.1.seconds.total_cmp(&b.1.seconds))
    }

    /// The levels, highest first, with their share of a step budget: the stages outside the QPs
    /// and the worst case of the levels up to each ([`StepBound::levels_seconds`]). The first
    /// whose running total exceeds `budget` is where the step can overrun it (`None` if the
    /// whole bound fits).
    pub fn first_level_over(&self, budget: f64) -> Option<(usize, &LevelBound, f64)> {
        for (k, level) in self.levels.iter().enumerate() {
            let total = self.outside_qp_seconds + self.levels_seconds(k + 1);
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
    // Per problem: its least time and its iterations.
    let mut solves = Vec::with_capacity(PROBLEMS);
    let mut clarabel_iteration = 0.0_f64;
    for p in 0..PROBLEMS {
        let (rows, joints) = synthetic(kinds, own.start, n, p);
        let problem = LevelProblem::new(&rows, own.clone(), rho, config.hold_tolerance, &joints);
        solves.push(least_time(|| {
            active_set.start_cold();
            active_set.solve(&problem, &start, &mut qdot_v).iterations
        }));
        clarabel.prepare(&problem);
        let (seconds, iterations) =
            least_time(|| clarabel.solve(&problem, &start, &mut qdot_v).iterations);
        clarabel_iteration = clarabel_iteration.max(seconds / f64::from(iterations));
    }
    let (fixed, iteration) = fixed_and_per_iteration(&solves);
    let cap = config.active_set_max_iterations;
    let active_set_seconds = 2.0 * fixed + f64::from(cap) * iteration;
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
        iteration_cap: cap,
        fixed_seconds: fixed,
        iteration_seconds: iteration,
        clarabel_iteration_cap: config.clarabel_max_iterations,
        clarabel_iteration_seconds: clarabel_iteration,
        seconds,
        fallback_seconds: attempts * attempt,
    }
}

/// The line `f + k b` on or over every solve `(seconds, iterations k)`: `b` the slope from the
/// solve with the fewest iterations to the one with the most (that solve's own time per
/// iteration where every solve took as many), `f` the most any solve takes beyond its `k b`. A
/// solve whose timing the machine disturbed raises `f` by the disturbance, not `b` by it over a
/// few iterations.
fn fixed_and_per_iteration(solves: &[(f64, u32)]) -> (f64, f64) {
    let (Some(&(t0, k0)), Some(&(t1, k1))) = (
        solves.iter().min_by_key(|s| s.1),
        solves.iter().rev().max_by_key(|s| s.1),
    ) else {
        return (0.0, 0.0);
    };
    let per_iteration = if k1 > k0 {
        ((t1 - t0) / f64::from(k1 - k0)).max(0.0)
    } else {
        t0 / f64::from(k0.max(1))
    };
    let fixed = solves
        .iter()
        .map(|&(t, k)| t - f64::from(k) * per_iteration)
        .fold(0.0, f64::max);
    (fixed, per_iteration)
}

/// The least of [`REPEATS`] timings of `solve` (which returns its iterations), with its
/// iterations (at least one).
fn least_time(mut solve: impl FnMut() -> u32) -> (f64, u32) {
    let mut best = f64::INFINITY;
    let mut iterations = 1;
    for _ in 0..REPEATS {
        let clock = Instant::now();
        iterations = solve().max(1);
        best = best.min(clock.elapsed().as_secs_f64());
    }
    (best, iterations)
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

    /// A level whose fixed part is `fixed` and whose iterations cost `iteration` (s), with the
    /// cap `cap`.
    fn level(name: &str, fixed: f64, iteration: f64, cap: u32) -> LevelBound {
        LevelBound {
            name: name.into(),
            shape: LevelShape {
                joints: 2,
                own_rows: 1,
                held_rows: 0,
            },
            solver: SolverKind::ActiveSet,
            iteration_cap: cap,
            fixed_seconds: fixed,
            iteration_seconds: iteration,
            clarabel_iteration_cap: 100,
            clarabel_iteration_seconds: 1e-5,
            seconds: 2.0 * fixed + f64::from(cap) * iteration,
            fallback_seconds: 1e-3,
        }
    }

    #[test]
    fn the_step_bound_spends_the_budget_on_the_costliest_iterations_and_names_where_a_budget_breaks()
     {
        // Fixed parts 1, 2, 3 µs; iterations of 1, 3 and 2 µs; caps of 10.
        let mut bound = StepBound {
            outside_qp_seconds: 10e-6,
            levels: vec![
                level("a", 1e-6, 1e-6, 10),
                level("b", 2e-6, 3e-6, 10),
                level("c", 3e-6, 2e-6, 10),
            ],
            stack: 0,
            iteration_budget: 15,
        };
        // Every level's fixed part twice and one iteration: 12 + 6 µs; the 15 more iterations go
        // to b (9 at 3 µs), then c (6 at 2 µs): 27 + 12 µs.
        let within = |a: f64, b: f64| (a - b).abs() < 1e-15;
        assert!(
            within(bound.seconds(), 10e-6 + 18e-6 + 39e-6),
            "{}",
            bound.seconds()
        );
        assert!(within(bound.fallback_seconds(), 10e-6 + 3e-3));
        assert_eq!(bound.costliest_level().map(|(k, _)| k), Some(1));
        // Level a alone: 2 + 1 µs and its 9 more iterations; a and b: 3 + 7 µs, b's 9 more at
        // 3 µs and a's 6 more at 1 µs.
        assert!(within(bound.levels_seconds(1), 3e-6 + 9e-6));
        assert!(within(bound.levels_seconds(2), 10e-6 + 27e-6 + 6e-6));
        let (k, l, total) = bound.first_level_over(40e-6).unwrap();
        assert_eq!((k, l.name.as_str()), (1, "b"));
        assert!(within(total, 53e-6), "{total}");
        // A budget below the stages outside the QPs breaks at the first level already.
        assert_eq!(bound.first_level_over(5e-6).map(|(k, _, _)| k), Some(0));
        assert!(bound.first_level_over(bound.seconds()).is_none());
        // A budget past every cap: each level at its cap, the sum of the levels' own bounds.
        bound.iteration_budget = 1000;
        let own: f64 = bound.levels.iter().map(|l| l.seconds).sum();
        assert!(within(bound.seconds(), 10e-6 + own));
        // A budget of nothing: the fixed parts and one iteration each.
        bound.iteration_budget = 0;
        assert!(within(bound.seconds(), 10e-6 + 18e-6));
    }

    #[test]
    fn the_cost_line_lies_on_or_over_every_solve() {
        // Exactly on a line: 5 µs fixed, 2 µs per iteration.
        let line: Vec<(f64, u32)> = [1, 4, 9]
            .iter()
            .map(|&k| (5e-6 + 2e-6 * f64::from(k), k))
            .collect();
        let (f, b) = fixed_and_per_iteration(&line);
        assert!(
            (f - 5e-6).abs() < 1e-15 && (b - 2e-6).abs() < 1e-15,
            "{f} {b}"
        );
        // Scattered: every solve under the line, one on it.
        let scattered = [(7e-6, 1), (20e-6, 5), (14e-6, 6), (30e-6, 12)];
        let (f, b) = fixed_and_per_iteration(&scattered);
        for &(t, k) in &scattered {
            assert!(t <= f + f64::from(k) * b + 1e-18, "{t} at {k}: {f} + k {b}");
        }
        // The slope from the fewest iterations to the most: 23 µs over 11.
        assert!((b - 23e-6 / 11.0).abs() < 1e-15, "{b}");
        // Every solve one iteration: the line passes over the slowest.
        let (f, b) = fixed_and_per_iteration(&[(3e-6, 1), (4e-6, 1)]);
        assert!((f + b - 4e-6).abs() < 1e-18, "{f} {b}");
        assert_eq!(fixed_and_per_iteration(&[]), (0.0, 0.0));
    }

    #[test]
    fn a_levels_bound_is_its_fixed_part_and_its_cap_of_iterations_and_the_retry_doubles_the_fallback()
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
            assert!(
                l.fixed_seconds >= 0.0 && l.fixed_seconds.is_finite(),
                "{l:?}"
            );
            assert_eq!(
                l.seconds,
                2.0 * l.fixed_seconds + 40.0 * l.iteration_seconds,
                "{l:?}"
            );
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
