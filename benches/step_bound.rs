//! The stated worst-case step (`spg check`'s "step bound") against the costliest of the steps of
//! every shipped scene: `cargo bench --bench step_bound` prints one line per scene — the bound,
//! the costliest step measured, their ratio, and each level's most iterations against the cap the
//! bound assumes. The table is in `benches/README.md`.
//!
//! Each scene runs closed loop on its simulated robot (an application's phases switching as
//! they do in `spg run`) for 10⁵ SPG steps or to the application's end; its inputs (`q`, `q̇`)
//! and its phase switches are kept, and the same steps are then replayed on fresh generators,
//! each step timed on the thread's CPU clock (a preempted step's wall time says how long the
//! machine ran other work). A step's cost is the least of its timings over the replays: an
//! interruption of the machine does not strike the same step every time, the step's own work
//! does. The replays are checked to end at the run's set-point (the generator is deterministic).
//! The bound is measured before the run and before every replay, and the least is taken (the
//! first one printed beside it).
//!
//! The bound and the steps are measured on one CPU, the thread pinned to it: the cores of a
//! shared virtual machine need not be equally fast (on this project's machine one runs the same
//! solves about 1.7 times slower than the other), and a bound measured on one core says nothing
//! of steps run on another.
//!
//! Options after `--`: `--steps N` (default 100 000), `--replays N` (default 3), `--cpu N` (the
//! CPU to pin to; default the last one), and scene files to measure instead of every shipped
//! one.

#[path = "../tests/common/mod.rs"]
mod common;

use std::path::{Path, PathBuf};

use spg_workbench::realtime::{self, thread_cpu_seconds};
use spg_workbench::runner::{self, Observer, Sample};
use spg_workbench::scene::Scene;
use spg_workbench::step_bound;

/// Keeps what a replay needs of every step, and each level's most iterations.
#[derive(Default)]
struct Inputs {
    /// `q`, then `q̇`, of every step.
    states: Vec<f64>,
    /// (step, next stack, the next phase's start time) of every phase switch.
    switches: Vec<(usize, usize, f64)>,
    /// Per stack, per level: the most iterations of any step.
    iterations: Vec<Vec<u32>>,
    /// The most iterations of all levels together in one step.
    step_iterations: u32,
    dt: f64,
}

impl Observer for Inputs {
    fn observe(&mut self, s: &Sample<'_>) {
        self.states.extend_from_slice(s.state.q);
        self.states.extend_from_slice(s.state.qdot);
        let most = &mut self.iterations[s.phase];
        for (m, l) in most.iter_mut().zip(&s.report.levels) {
            *m = (*m).max(l.iterations);
        }
        let total = s.report.levels.iter().map(|l| l.iterations).sum();
        self.step_iterations = self.step_iterations.max(total);
        if let Some(next) = s.transition.as_ref().and_then(|t| t.transition.to) {
            self.switches.push((s.step, next, s.t + self.dt));
        }
    }
}

/// One scene's line of the table.
fn measure(path: &Path, steps: usize, replays: usize) -> String {
    let scene = Scene::load(path).unwrap_or_else(|e| panic!("{e}"));
    // The bound as `spg check` states it, measured again before every replay: like a step's
    // cost, the least of its measurements is the code's on this machine, the rest the machine's
    // state at the moment (a shared machine runs the same solves up to twice as slowly for
    // minutes at a time).
    let mut bound = step_bound::measure(&scene).unwrap();
    let first_bound = bound.seconds;
    let dt = scene.spg.dt;
    // One count per level of each stack (an application's phases).
    let iterations = scene
        .spg_generator()
        .unwrap()
        .stacks()
        .iter()
        .map(|stack| vec![0; stack.levels.len()])
        .collect();
    let mut inputs = Inputs {
        iterations,
        dt,
        ..Inputs::default()
    };
    let stats = runner::run(
        &scene,
        Some(steps as f64 * dt),
        &mut [&mut inputs],
        |_, _| {},
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let n = scene.model.dof();
    let taken = inputs.states.len() / (2 * n);
    assert_eq!(taken, stats.steps, "{}", path.display());
    let mut costs = vec![f64::INFINITY; taken];
    let mut q_v_end = None;
    for _ in 0..replays {
        let again = step_bound::measure(&scene).unwrap();
        if again.seconds < bound.seconds {
            bound = again;
        }
        let mut spg = scene.spg_generator().unwrap();
        let mut switches = inputs.switches.iter().peekable();
        for (i, state) in inputs.states.chunks_exact(2 * n).enumerate() {
            let (q, qdot) = state.split_at(n);
            let before = thread_cpu_seconds().expect("a per-thread CPU clock (Linux)");
            spg.step(i as f64 * dt, q, Some(qdot));
            let cost = thread_cpu_seconds().unwrap() - before;
            costs[i] = costs[i].min(cost);
            while let Some(&&(at, next, t)) = switches.peek() {
                if at != i {
                    break;
                }
                spg.switch_stack(next, t).unwrap();
                switches.next();
            }
        }
        let end = spg.q_v().to_vec();
        if let Some(previous) = &q_v_end {
            assert_eq!(&end, previous, "{}: the replays differ", path.display());
        }
        q_v_end = Some(end);
    }
    let (at, max) = costs
        .iter()
        .copied()
        .enumerate()
        .fold((0, 0.0), |b, (i, c)| if c > b.1 { (i, c) } else { b });
    let mean = costs.iter().sum::<f64>() / taken as f64;
    let caps: Vec<String> = bound
        .levels
        .iter()
        .zip(&inputs.iterations[bound.stack])
        .map(|(l, most)| format!("{most}/{}", l.iteration_cap))
        .collect();
    format!(
        "{:<24} {:>7} steps  bound {:>6.1} µs (first {:>6.1} µs)  max {:>6.1} µs (step {:>6})  mean {:>5.1} µs  \
         bound/max {:>4.2}  step iterations {:>3}  iterations/cap of the bound's stack: {}",
        scene.name,
        taken,
        bound.seconds * 1e6,
        first_bound * 1e6,
        max * 1e6,
        at,
        mean * 1e6,
        bound.seconds / max,
        inputs.step_iterations,
        caps.join(" ")
    )
}

fn main() {
    let mut steps = 100_000;
    let mut replays = 3;
    let mut cpu = std::thread::available_parallelism().map_or(0, |n| n.get() - 1);
    let mut scenes: Vec<PathBuf> = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--steps" => steps = args.next().and_then(|s| s.parse().ok()).expect("--steps N"),
            "--replays" => {
                replays = args
                    .next()
                    .and_then(|s| s.parse().ok())
                    .expect("--replays N")
            }
            "--cpu" => cpu = args.next().and_then(|s| s.parse().ok()).expect("--cpu N"),
            // What cargo bench passes to every bench binary.
            "--bench" => {}
            other if other.ends_with(".toml") => scenes.push(other.into()),
            _ => {}
        }
    }
    if scenes.is_empty() {
        scenes = common::shipped_scenes();
    }
    match realtime::pin_current_thread(cpu) {
        realtime::Step::Done(what) => println!("{what}"),
        realtime::Step::Refused(why) => println!("{why}: bound and steps may run on other cores"),
    }
    println!(
        "step bound against {steps} closed-loop steps per scene, the least of {replays} timings each"
    );
    for path in &scenes {
        println!("{}", measure(path, steps, replays));
    }
}
