//! The stated worst-case step (`spg check`'s "step bound") is what it says: never below what a
//! step of the scene costs over 10⁵ closed-loop steps of every shipped scene, on its simulated
//! robot with its contacts; and `spg drive --step-budget` refuses a budget below it, naming the
//! level, before it connects to a robot.
//!
//! A step's cost is taken from the thread's CPU clock, not wall time: on a shared machine a
//! preempted step's wall time says how long the system ran other work, which no bound of the
//! code can cover (that is what `spg drive --realtime` is for). The bound itself is measured the
//! way `spg check` measures it, in the same thread just before the run.

mod common;

use std::path::PathBuf;

use spg_ifc::{Controller, Flow, IfcRobot, RobotState};
use spg_workbench::realtime::thread_cpu_seconds;
use spg_workbench::scene::Scene;
use spg_workbench::step_bound;

use common::*;

/// Steps of each scene's run.
const STEPS: usize = 100_000;

/// Timings of every step: the closed-loop run's and this many replays'.
const REPLAYS: usize = 2;

/// A step's cost on the thread's CPU clock (s).
fn timed(step: impl FnOnce()) -> f64 {
    let before = thread_cpu_seconds().expect("a per-thread CPU clock (Linux)");
    step();
    thread_cpu_seconds().unwrap() - before
}

/// Steps the scene's own generator in the closed loop, keeping every step's input and cost.
struct Recorded {
    spg: spg_core::SetPointGenerator,
    dt: f64,
    step: usize,
    /// `q`, then `q̇`, of every step.
    inputs: Vec<f64>,
    costs: Vec<f64>,
}

impl Controller for Recorded {
    fn control(&mut self, state: &RobotState<'_>, q_v: &mut [f64]) -> Flow {
        if self.step == STEPS {
            return Flow::Finish;
        }
        let t = self.step as f64 * self.dt;
        self.inputs.extend_from_slice(state.q);
        self.inputs.extend_from_slice(state.qdot);
        let spg = &mut self.spg;
        self.costs.push(timed(|| {
            spg.step(t, state.q, Some(state.qdot));
        }));
        q_v.copy_from_slice(self.spg.q_v());
        self.step += 1;
        Flow::Continue
    }
}

/// Every scene file directly under `scenes/` and `scenes/fr3/` (the sweeps' folder holds sweep
/// files, not scenes).
fn shipped_scenes() -> Vec<PathBuf> {
    let mut scenes = Vec::new();
    for dir in ["scenes", "scenes/fr3"] {
        for entry in std::fs::read_dir(root().join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                scenes.push(path);
            }
        }
    }
    scenes.sort();
    scenes
}

/// One scene: its bound, then 10⁵ steps on its simulated robot, then the same steps again
/// (the generator is deterministic: the same inputs give the same steps, checked by the final
/// set-point) on fresh generators. A step's cost is the least of its timings: an interruption of
/// the machine (which on a virtual machine even the thread's CPU clock counts) does not strike
/// the same step every time, the step's own work does. Returns a line of the table and whether
/// the bound holds.
fn bound_against_run(path: &PathBuf) -> (String, bool) {
    let scene = Scene::load(path).unwrap();
    let bound = step_bound::measure(&scene).unwrap();
    let mut robot = scene.sim_robot().unwrap();
    let spg = scene.spg_generator().unwrap();
    let q_v0 = spg.q_v().to_vec();
    let n = q_v0.len();
    let mut run = Recorded {
        spg,
        dt: scene.spg.dt,
        step: 0,
        inputs: Vec::with_capacity(STEPS * 2 * n),
        costs: Vec::with_capacity(STEPS),
    };
    robot.run(scene.spg.dt, &q_v0, &mut run).unwrap();
    assert_eq!(run.step, STEPS, "{}", path.display());
    let first_max = run.costs.iter().copied().fold(0.0, f64::max);
    let mut costs = run.costs;
    for _ in 0..REPLAYS {
        let mut spg = scene.spg_generator().unwrap();
        for (i, input) in run.inputs.chunks_exact(2 * n).enumerate() {
            let (q, qdot) = input.split_at(n);
            let t = i as f64 * scene.spg.dt;
            let cost = timed(|| {
                spg.step(t, q, Some(qdot));
            });
            costs[i] = costs[i].min(cost);
        }
        assert_eq!(
            spg.q_v(),
            run.spg.q_v(),
            "{}: the replay is the run",
            path.display()
        );
    }
    let (at, max) =
        costs.iter().copied().enumerate().fold(
            (0, 0.0),
            |best, (i, c)| if c > best.1 { (i, c) } else { best },
        );
    let mean = costs.iter().sum::<f64>() / STEPS as f64;
    let holds = bound.seconds >= max;
    let line = format!(
        "{:<22} bound {:>6.1} µs  max {:>6.1} µs (step {:>6}; first timing's max {:>7.1} µs)  \
         mean {:>5.1} µs  bound/max {:>4.1}{}",
        scene.name,
        bound.seconds * 1e6,
        max * 1e6,
        at,
        first_max * 1e6,
        mean * 1e6,
        bound.seconds / max,
        if holds {
            ""
        } else {
            "  BELOW THE RUN'S MAXIMUM"
        }
    );
    (line, holds)
}

#[test]
fn the_bound_is_above_the_costliest_of_1e5_steps_of_every_shipped_scene() {
    let scenes = shipped_scenes();
    assert!(scenes.len() >= 10, "{scenes:?}");
    // Two threads, each with its own scenes: a step's CPU time is its thread's own.
    let (even, odd): (Vec<_>, Vec<_>) = scenes.iter().enumerate().partition(|(i, _)| i % 2 == 0);
    let run = |list: Vec<(usize, &PathBuf)>| {
        list.into_iter()
            .map(|(_, p)| bound_against_run(p))
            .collect::<Vec<_>>()
    };
    let lines: Vec<(String, bool)> = std::thread::scope(|s| {
        let a = s.spawn(|| run(even));
        let b = run(odd);
        let mut all = a.join().unwrap();
        all.extend(b);
        all
    });
    let table: Vec<&str> = lines.iter().map(|(l, _)| l.as_str()).collect();
    println!("{}", table.join("\n"));
    assert!(
        lines.iter().all(|(_, holds)| *holds),
        "{}",
        table.join("\n")
    );
}

#[test]
fn drive_refuses_a_step_budget_below_the_bound_naming_the_level_before_it_connects() {
    let scene = root().join("scenes/fr3/press_circle.toml");
    let scene = scene.to_str().unwrap();
    // Nothing listens on the port: a refusal that comes before connecting says so.
    let robot = format!("franka://127.0.0.1:{}", free_port());
    // `spg drive SCENE --robot ROBOT --dry-run --quiet --step-budget BUDGET`: its exit code and
    // what it said.
    let drive = |budget: &str| {
        let o = spg(&[
            "drive",
            scene,
            "--robot",
            &robot,
            "--dry-run",
            "--quiet",
            "--step-budget",
            budget,
        ]);
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let (code, err) = drive("1us");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("refused: the step's worst case")
            && err.contains("exceeds --step-budget (1 µs)")
            && err.contains("at level 0 'torque limits'"),
        "{err}"
    );
    assert!(!err.contains("cannot connect"), "{err}");
    // A budget the bound fits: the check passes, and only then does the connection fail.
    let (code, err) = drive("1s");
    assert_eq!(code, Some(1), "{err}");
    assert!(
        err.contains("cannot connect") && !err.contains("refused: the step's"),
        "{err}"
    );
    // A malformed budget is an argument error.
    let (code, err) = drive("0ms");
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("--step-budget") && err.contains("positive"),
        "{err}"
    );
}

#[test]
fn check_and_step_print_the_bound_next_to_the_period_and_the_cycle() {
    let scene = root().join("scenes/table1_c.toml");
    let scene = scene.to_str().unwrap();
    let check = spg(&["check", scene]);
    let said = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{said}");
    assert!(
        said.contains("step bound: ") && said.contains("SPG period 2000 µs"),
        "{said}"
    );
    let levels = Scene::load(scene).unwrap().file.levels.len();
    assert_eq!(
        said.matches("active set ≤ 43 iterations × ").count(),
        levels,
        "{said}"
    );
    let step = spg(&["step", scene, "--json"]);
    let json: serde_json::Value = serde_json::from_slice(&step.stdout).unwrap();
    let bound = &json["step_bound"];
    let seconds = bound["seconds"].as_f64().unwrap();
    let levels_sum: f64 = bound["levels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["seconds"].as_f64().unwrap())
        .sum();
    let outside = bound["outside_qp_seconds"].as_f64().unwrap();
    assert!(
        (seconds - levels_sum - outside).abs() <= 1e-12 * seconds,
        "{bound}"
    );
    assert!(
        bound["fallback_seconds"].as_f64().unwrap() > seconds,
        "{bound}"
    );
    assert_eq!(bound["spg_period"].as_f64(), Some(0.002), "{bound}");
    assert!(bound["robot_cycle"].as_f64().is_some(), "{bound}");
}
