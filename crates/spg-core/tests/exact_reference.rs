//! The active-set level solver against an exact reference, on 20 000 small adversarial level
//! problems (n ≤ 4 joints, up to 4 own rows, 3 held rows and n joint bounds).
//!
//! **The reference.** A strictly convex QP has one point that satisfies its KKT conditions, and
//! it is the optimum. The reference enumerates working sets — each own row inside its interval
//! or held at one side (always, for a collapsed interval), each hard constraint off or at one
//! side, at most n of them — solves each one's KKT system in floating point, keeps the ones that
//! nearly satisfy every condition, and then solves those again in exact rational arithmetic
//! (every `f64` of the problem is a rational number) until one satisfies every condition
//! *exactly*: that one is the optimum of the problem the solver was given, to the last bit. No
//! allowance is borrowed from another solver's accuracy.
//!
//! **The problems** have what makes the SPG's levels hard, and more: Jacobian-scaled rows (×1,
//! ×200, ×600), duplicated own rows with contradicting targets, nearly parallel and linearly
//! dependent rows, equality, range, one-sided and collapsed rows, joint bounds that are
//! collapsed, one-sided, tight or absent, held rows with slack, and ρ from 1e-8 to 10
//! (log-uniform). Each structure is solved as a sequence of five steps whose data drift a little,
//! by one solver object (hot starts), and every problem also by a fresh solver (cold start).
//!
//! **Asserted:** no certified answer is farther than `1e-9 (1 + |q̇*|_∞)` from the reference (in
//! any component, hot or cold); hot and cold starts agree to the same bound wherever both are
//! certified; of the *well-posed* problems — those where a plain pivoted LU solve of the
//! reference's own KKT system in `f64` lands within 1e-10 of the exact point, so that the data
//! determine the answer to that accuracy — at most 0.5 % are left uncertified (the SPG would
//! hand them to Clarabel). Fixed seeds: deterministic.

mod common;

use common::Rng;
use num_rational::BigRational;
use num_traits::{Signed, ToPrimitive, Zero};
use spg_core::SolverConfig;
use spg_core::limits::{BoundSource, Interval};
use spg_core::qp::active_set::ActiveSetSolver;
use spg_core::qp::{LevelProblem, LevelSolver, Rows, SolveStatus};
use spg_core::task::RowKind;

/// The bound every certified answer is held to: `1e-9 (1 + |q̇*|_∞)`.
const ACCURACY: f64 = 1e-9;

/// A level problem as plain data: the slack-eliminated form the reference works on.
struct Plain {
    n: usize,
    rho: f64,
    /// Own rows: `a`, `β_m`, `β_M`.
    own: Vec<(Vec<f64>, f64, f64)>,
    /// Hard constraints (held rows within their band, then the joints): `c`, `l`, `u`.
    hard: Vec<(Vec<f64>, f64, f64)>,
}

impl Plain {
    fn of(problem: &LevelProblem<'_>) -> Plain {
        let n = problem.n();
        let row = |r: usize| (0..n).map(|j| problem.a(r, j)).collect::<Vec<_>>();
        let own = problem
            .own_rows()
            .map(|r| {
                let (lo, hi) = problem.own_bounds(r);
                // The solver holds an equality row at β_m.
                let hi = if problem.kind(r) == RowKind::Equality {
                    lo
                } else {
                    hi
                };
                (row(r), lo, hi)
            })
            .collect();
        let mut hard: Vec<_> = problem
            .held_rows()
            .map(|r| {
                let (lo, hi) = problem.held_bounds(r);
                (row(r), lo, hi)
            })
            .collect();
        for (j, b) in problem.joint_bounds().iter().enumerate() {
            let mut e = vec![0.0; n];
            e[j] = 1.0;
            hard.push((e, b.lower, b.upper));
        }
        Plain {
            n,
            rho: problem.rho(),
            own,
            hard,
        }
    }
}

/// Where a row stands in a working set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum State {
    /// Own row inside its interval, or hard constraint off.
    Free,
    /// At (or, for an own row, beyond) its lower side.
    Lower,
    /// At (or beyond) its upper side.
    Upper,
    /// A collapsed interval, held (multiplier of either sign).
    Fixed,
}

fn states(lo: f64, hi: f64, own: bool) -> Vec<State> {
    if lo == hi {
        // An own row always contributes; a hard one may be held or merely satisfied.
        return if own {
            vec![State::Fixed]
        } else {
            vec![State::Fixed, State::Free]
        };
    }
    let mut s = vec![State::Free];
    if lo.is_finite() {
        s.push(State::Lower);
    }
    if hi.is_finite() {
        s.push(State::Upper);
    }
    s
}

fn target(state: State, lo: f64, hi: f64) -> f64 {
    if state == State::Upper { hi } else { lo }
}

/// The arithmetic a KKT system is built in: `f64`, or exact rationals.
trait Field: Clone {
    fn lift(v: f64) -> Self;
    fn nothing() -> Self;
    fn plus(&self, other: &Self) -> Self;
    fn times(&self, other: &Self) -> Self;
}

impl Field for f64 {
    fn lift(v: f64) -> f64 {
        v
    }
    fn nothing() -> f64 {
        0.0
    }
    fn plus(&self, other: &f64) -> f64 {
        self + other
    }
    fn times(&self, other: &f64) -> f64 {
        self * other
    }
}

impl Field for BigRational {
    fn lift(v: f64) -> BigRational {
        exact(v)
    }
    fn nothing() -> BigRational {
        <BigRational as Zero>::zero()
    }
    fn plus(&self, other: &BigRational) -> BigRational {
        self + other
    }
    fn times(&self, other: &BigRational) -> BigRational {
        self * other
    }
}

/// The KKT system of a working set: `(ρI + Σ a aᵀ) x − C_Wᵀ λ = Σ a t`, `C_W x = b`, as a dense
/// augmented matrix (row-major, `size × (size + 1)`).
fn kkt<T: Field>(
    p: &Plain,
    own: &[State],
    hard: &[usize],
    hard_states: &[State],
) -> (usize, Vec<T>) {
    let n = p.n;
    let size = n + hard.len();
    let width = size + 1;
    let mut m = vec![T::nothing(); size * width];
    let rho = T::lift(p.rho);
    for j in 0..n {
        m[j * width + j] = rho.clone();
    }
    for (i, (a, lo, hi)) in p.own.iter().enumerate() {
        if own[i] == State::Free {
            continue;
        }
        let t = T::lift(target(own[i], *lo, *hi));
        let a: Vec<T> = a.iter().map(|&v| T::lift(v)).collect();
        for j in 0..n {
            for k in 0..n {
                m[j * width + k] = m[j * width + k].plus(&a[j].times(&a[k]));
            }
            m[j * width + size] = m[j * width + size].plus(&a[j].times(&t));
        }
    }
    for (col, &c) in hard.iter().enumerate() {
        let (normal, lo, hi) = &p.hard[c];
        for j in 0..n {
            m[(n + col) * width + j] = T::lift(normal[j]);
            m[j * width + n + col] = T::lift(-normal[j]);
        }
        m[(n + col) * width + size] = T::lift(target(hard_states[c], *lo, *hi));
    }
    (size, m)
}

/// Gaussian elimination with partial pivoting in `f64`; `None` when a pivot vanishes. (A nearly
/// singular system gives a point that the KKT check or the exact solve then rejects: these
/// systems are badly scaled — `|H|` of 10⁵ next to constraint rows of 0.2 — so no relative pivot
/// threshold would tell singular from merely small.)
fn solve_f64(size: usize, mut m: Vec<f64>) -> Option<Vec<f64>> {
    let width = size + 1;
    for col in 0..size {
        let pivot = (col..size).max_by(|&a, &b| {
            m[a * width + col]
                .abs()
                .partial_cmp(&m[b * width + col].abs())
                .unwrap()
        })?;
        if m[pivot * width + col] == 0.0 {
            return None;
        }
        for k in 0..width {
            m.swap(col * width + k, pivot * width + k);
        }
        for r in col + 1..size {
            let f = m[r * width + col] / m[col * width + col];
            if f != 0.0 {
                for k in col..width {
                    m[r * width + k] -= f * m[col * width + k];
                }
            }
        }
    }
    let mut x = vec![0.0; size];
    for r in (0..size).rev() {
        let mut v = m[r * width + size];
        for k in r + 1..size {
            v -= m[r * width + k] * x[k];
        }
        x[r] = v / m[r * width + r];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// Fraction-free elimination is not needed at these sizes: rational Gaussian elimination, exact.
fn solve_exact(size: usize, mut m: Vec<BigRational>) -> Option<Vec<BigRational>> {
    let width = size + 1;
    for col in 0..size {
        let pivot = (col..size).find(|&r| !m[r * width + col].is_zero())?;
        for k in 0..width {
            m.swap(col * width + k, pivot * width + k);
        }
        let p = m[col * width + col].clone();
        for r in col + 1..size {
            if m[r * width + col].is_zero() {
                continue;
            }
            let f = &m[r * width + col] / &p;
            for k in col..width {
                let v = &f * &m[col * width + k];
                m[r * width + k] -= v;
            }
        }
    }
    let mut x = vec![BigRational::zero(); size];
    for r in (0..size).rev() {
        let mut v = m[r * width + size].clone();
        for k in r + 1..size {
            v -= &m[r * width + k] * &x[k];
        }
        x[r] = v / &m[r * width + r];
    }
    Some(x)
}

fn exact(v: f64) -> BigRational {
    BigRational::from_float(v).expect("finite data")
}

/// How far a working set's solution `(x, λ)` is from satisfying every KKT condition, each
/// relative to `1 + |value|` (0: all hold).
fn kkt_violation(p: &Plain, own: &[State], hard: &[usize], states: &[State], s: &[f64]) -> f64 {
    let n = p.n;
    let x = &s[..n];
    let mut worst = 0.0_f64;
    let dot = |a: &[f64]| a.iter().zip(x).map(|(a, b)| a * b).sum::<f64>();
    for (i, (a, lo, hi)) in p.own.iter().enumerate() {
        let v = dot(a);
        let scale = 1.0 + v.abs();
        let wrong = match own[i] {
            State::Free => (lo - v).max(v - hi),
            State::Lower => v - lo,
            State::Upper => hi - v,
            State::Fixed => 0.0,
        };
        worst = worst.max(wrong / scale);
    }
    for (normal, lo, hi) in &p.hard {
        let v = dot(normal);
        worst = worst.max((lo - v).max(v - hi) / (1.0 + v.abs()));
    }
    for (col, &c) in hard.iter().enumerate() {
        let l = s[n + col];
        let wrong = match states[c] {
            State::Lower => -l,
            State::Upper => l,
            _ => 0.0,
        };
        worst = worst.max(wrong / (1.0 + l.abs()));
    }
    worst
}

/// Whether the exact solution satisfies every KKT condition exactly.
fn exactly_optimal(
    p: &Plain,
    own: &[State],
    hard: &[usize],
    states: &[State],
    s: &[BigRational],
) -> bool {
    let n = p.n;
    let value = |a: &[f64]| {
        a.iter()
            .zip(&s[..n])
            .filter(|(a, _)| **a != 0.0)
            .fold(BigRational::zero(), |acc, (a, x)| acc + exact(*a) * x)
    };
    for (i, (a, lo, hi)) in p.own.iter().enumerate() {
        let v = value(a);
        let ok = match own[i] {
            State::Free => {
                (!lo.is_finite() || v >= exact(*lo)) && (!hi.is_finite() || v <= exact(*hi))
            }
            State::Lower => v <= exact(*lo),
            State::Upper => v >= exact(*hi),
            State::Fixed => true,
        };
        if !ok {
            return false;
        }
    }
    for (normal, lo, hi) in &p.hard {
        let v = value(normal);
        if (lo.is_finite() && v < exact(*lo)) || (hi.is_finite() && v > exact(*hi)) {
            return false;
        }
    }
    hard.iter().enumerate().all(|(col, &c)| {
        let l = &s[n + col];
        match states[c] {
            State::Lower => !l.is_negative(),
            State::Upper => !l.is_positive(),
            _ => true,
        }
    })
}

/// The exact optimum (rounded to `f64`) and whether the problem is well posed (module doc).
struct Reference {
    x: Vec<f64>,
    well_posed: bool,
}

/// Every working set with at most n hard constraints held, as (own states, hard held, states).
fn working_sets(p: &Plain) -> Vec<(Vec<State>, Vec<usize>, Vec<State>)> {
    let own_choices: Vec<Vec<State>> = p
        .own
        .iter()
        .map(|(_, lo, hi)| states(*lo, *hi, true))
        .collect();
    let hard_choices: Vec<Vec<State>> = p
        .hard
        .iter()
        .map(|(_, lo, hi)| states(*lo, *hi, false))
        .collect();
    let mut own_sets = vec![Vec::new()];
    for choices in &own_choices {
        own_sets = own_sets
            .iter()
            .flat_map(|set: &Vec<State>| {
                choices.iter().map(move |&c| {
                    let mut s = set.clone();
                    s.push(c);
                    s
                })
            })
            .collect();
    }
    let mut hard_sets: Vec<Vec<State>> = vec![Vec::new()];
    for choices in &hard_choices {
        hard_sets = hard_sets
            .iter()
            .flat_map(|set: &Vec<State>| {
                choices.iter().map(move |&c| {
                    let mut s = set.clone();
                    s.push(c);
                    s
                })
            })
            .filter(|s| s.iter().filter(|&&c| c != State::Free).count() <= p.n)
            .collect();
    }
    let mut out = Vec::new();
    for h in &hard_sets {
        let held: Vec<usize> = (0..h.len()).filter(|&c| h[c] != State::Free).collect();
        for o in &own_sets {
            out.push((o.clone(), held.clone(), h.clone()));
        }
    }
    out
}

fn reference(p: &Plain) -> Option<Reference> {
    let mut candidates = Vec::new();
    for (own, hard, states) in working_sets(p) {
        let (size, m) = kkt::<f64>(p, &own, &hard, &states);
        let Some(s) = solve_f64(size, m) else {
            continue;
        };
        let v = kkt_violation(p, &own, &hard, &states, &s);
        if v <= 1e-4 {
            candidates.push((v, own, hard, states, s));
        }
    }
    candidates.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
    for (_, own, hard, states, approximate) in candidates {
        let (size, m) = kkt::<BigRational>(p, &own, &hard, &states);
        let Some(s) = solve_exact(size, m) else {
            continue;
        };
        if exactly_optimal(p, &own, &hard, &states, &s) {
            let x: Vec<f64> = s[..p.n].iter().map(|v| v.to_f64().unwrap()).collect();
            let scale = 1.0 + x.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
            let well_posed = x
                .iter()
                .zip(&approximate)
                .all(|(a, b)| (a - b).abs() <= 1e-10 * scale);
            return Some(Reference { x, well_posed });
        }
    }
    None
}

/// One random level problem: rows, joint bounds and a point feasible for the hard constraints.
struct Case {
    rows: Rows,
    own: std::ops::Range<usize>,
    bounds: Vec<Interval>,
    feasible: Vec<f64>,
    rho: f64,
}

/// A row of a random level: linearly dependent and nearly parallel (1e-6 … 1e-3 apart) rows
/// 12 % of the time each.
fn random_row(rng: &mut Rng, n: usize, previous: &[Vec<f64>]) -> Vec<f64> {
    common::random_row(rng, n, previous, 0.12, |rng| {
        10f64.powf(rng.range(-6.0, -3.0))
    })
}

fn interval(lower: f64, upper: f64) -> Interval {
    Interval {
        lower,
        upper,
        lower_source: BoundSource::Acceleration,
        upper_source: BoundSource::Acceleration,
    }
}

fn random_case(rng: &mut Rng) -> Case {
    let n = 1 + rng.below(4);
    let h = rng.below(4);
    let m = 1 + rng.below(4);
    let mut rows = common::random_rows(rng, n, h + m, |rng, previous| random_row(rng, n, previous));
    let feasible: Vec<f64> = (0..n).map(|_| rng.range(-1.0, 1.0)).collect();
    let bounds = feasible
        .iter()
        .map(|&x| match rng.below(7) {
            0 => interval(f64::NEG_INFINITY, f64::INFINITY),
            1 => interval(x, x),
            2 => interval(f64::NEG_INFINITY, x + rng.range(0.0, 0.5)),
            3 => interval(x - rng.range(0.0, 0.5), f64::INFINITY),
            4 => interval(x - 1e-4 * rng.unit(), x + 1e-4 * rng.unit()),
            _ => interval(x - rng.range(0.0, 1.0), x + rng.range(0.0, 1.0)),
        })
        .collect();
    common::hold_rows_around(rng, &mut rows, h, &feasible);
    common::own_row_bounds(rng, &mut rows, h..h + m);
    Case {
        rows,
        own: h..h + m,
        bounds,
        feasible,
        rho: 10f64.powf(rng.range(-8.0, 1.0)),
    }
}

/// Moves the own rows' data a little, as one SPG step to the next does.
fn drift(rng: &mut Rng, case: &mut Case) {
    common::drift_own_rows(rng, &mut case.rows, case.own.clone());
}

#[derive(Default, Debug)]
struct Tally {
    problems: usize,
    certified: usize,
    far: usize,
    hot_cold_differ: usize,
    well_posed: usize,
    well_posed_uncertified: usize,
    unresolved: usize,
    hot_started: usize,
}

impl Tally {
    /// Both tallies together.
    fn add(mut self, o: Tally) -> Tally {
        self.problems += o.problems;
        self.certified += o.certified;
        self.far += o.far;
        self.hot_cold_differ += o.hot_cold_differ;
        self.well_posed += o.well_posed;
        self.well_posed_uncertified += o.well_posed_uncertified;
        self.unresolved += o.unresolved;
        self.hot_started += o.hot_started;
        self
    }
}

fn far(x: &[f64], reference: &[f64]) -> f64 {
    let scale = 1.0 + reference.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
    x.iter()
        .zip(reference)
        .map(|(a, b)| (a - b).abs() / scale)
        .fold(0.0, f64::max)
}

fn run(seed: u64, structures: usize) -> Tally {
    let mut rng = Rng(seed);
    let config = SolverConfig::default();
    let mut t = Tally::default();
    for structure in 0..structures {
        let mut case = random_case(&mut rng);
        let n = case.rows.a.ncols();
        let mut hot = ActiveSetSolver::new(n, case.own.len(), case.own.start, &config);
        for step in 0..5 {
            if step > 0 {
                drift(&mut rng, &mut case);
            }
            t.problems += 1;
            let problem = LevelProblem::new(
                &case.rows,
                case.own.clone(),
                case.rho,
                config.hold_tolerance,
                &case.bounds,
            );
            let Some(exact) = reference(&Plain::of(&problem)) else {
                t.unresolved += 1;
                eprintln!("seed {seed:#x} structure {structure} step {step}: no exact optimum");
                continue;
            };
            t.well_posed += usize::from(exact.well_posed);
            let mut cold = ActiveSetSolver::new(n, case.own.len(), case.own.start, &config);
            let (mut x_hot, mut x_cold) = (vec![0.0; n], vec![0.0; n]);
            let r_hot = hot.solve(&problem, &case.feasible, &mut x_hot);
            let r_cold = cold.solve(&problem, &case.feasible, &mut x_cold);
            t.hot_started += usize::from(r_hot.hot_started);
            for (result, x, how) in [(r_hot, &x_hot, "hot"), (r_cold, &x_cold, "cold")] {
                if result.status != SolveStatus::Solved {
                    if exact.well_posed {
                        t.well_posed_uncertified += 1;
                        eprintln!(
                            "seed {seed:#x} structure {structure} step {step} ({how}, ρ = {:.1e}): \
                             well posed, {:?}",
                            case.rho, result.status
                        );
                    }
                    continue;
                }
                t.certified += 1;
                let d = far(x, &exact.x);
                if d > ACCURACY {
                    t.far += 1;
                    eprintln!(
                        "seed {seed:#x} structure {structure} step {step} ({how}, ρ = {:.1e}): \
                         certified {x:?}, exact {:?} ({d:.1e} away)",
                        case.rho, exact.x
                    );
                }
            }
            if r_hot.status == SolveStatus::Solved
                && r_cold.status == SolveStatus::Solved
                && far(&x_hot, &x_cold) > ACCURACY
            {
                t.hot_cold_differ += 1;
            }
        }
    }
    eprintln!("seed {seed:#x}: {t:?}");
    t
}

fn check(t: &Tally, structures: usize) {
    assert!(t.problems >= 5 * structures);
    assert_eq!(t.unresolved, 0, "problems without an exact optimum: {t:?}");
    assert_eq!(
        t.far, 0,
        "certified answers away from the exact optimum: {t:?}"
    );
    assert_eq!(t.hot_cold_differ, 0, "hot and cold starts differ: {t:?}");
    // Two solves (hot and cold) of every well-posed problem.
    assert!(
        t.well_posed_uncertified * 200 <= 2 * t.well_posed,
        "{} of {} well-posed solves uncertified: {t:?}",
        t.well_posed_uncertified,
        2 * t.well_posed
    );
    assert!(t.hot_started > 0);
}

/// The four seeds, each a sequence of structures run on a thread of its own.
const SEEDS: [u64; 4] = [0xE4AC_7001, 0xE4AC_7002, 0xE4AC_7003, 0xE4AC_7004];

/// The four seeds' `structures` each, in parallel, tallied together: the share of well-posed
/// solves left uncertified is a rate over all of them (one seed's few hundred structures hold
/// too few such problems for a rate of their own).
fn run_seeds(structures: usize) -> Tally {
    std::thread::scope(|s| {
        let runs: Vec<_> = SEEDS
            .iter()
            .map(|&seed| s.spawn(move || run(seed, structures)))
            .collect();
        runs.into_iter()
            .map(|r| r.join().unwrap())
            .fold(Tally::default(), Tally::add)
    })
}

/// Structures per seed in the test command: 4 × 250 structures × 5 steps, 5 000 problems
/// (10 000 solves, hot and cold), every kind of row, bound and scaling the generator draws many
/// times over.
const STRUCTURES: usize = 250;

/// Structures per seed of the full run: 20 000 problems, the figures of `tests/README.md`.
const FULL_STRUCTURES: usize = 1000;

#[test]
fn certified_answers_are_the_exact_optimum_on_5000_problems() {
    check(&run_seeds(STRUCTURES), SEEDS.len() * STRUCTURES);
}

#[test]
#[ignore = "20 000 problems, about a minute on two cores: run by .ci/run"]
fn certified_answers_are_the_exact_optimum_on_20000_problems() {
    check(&run_seeds(FULL_STRUCTURES), SEEDS.len() * FULL_STRUCTURES);
}
