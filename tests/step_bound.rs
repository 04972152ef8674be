//! The stated worst-case step (`spg check`'s "step bound") assumes what the solver does: no level
//! spends more active-set iterations than its cap, the levels of a step together no more than
//! the step's budget, and no level is handed to Clarabel for either. Checked here, without timing
//! anything, over closed-loop runs of every shipped scene (an application's phases included); the
//! bound is computed for every level of every stack; and `spg drive --step-budget` refuses a
//! budget below it, naming the level, before it connects to a robot.
//!
//! Whether the bound is above what the steps cost is a measurement of the machine, not a test:
//! `cargo bench --bench step_bound` (the table in `benches/README.md`).

mod common;

use spg_core::qp::SolveFailure;
use spg_workbench::runner::{self, Observer, Sample};
use spg_workbench::scene::Scene;

use common::*;

/// A scene without phases runs this long at most (s): Table I's touchdown, press, slide and the
/// obstacle's onset (10.6 s), the whole of the shorter scenes. An application runs through all
/// its phases, to its end.
const RUN: f64 = 12.0;

/// Per step: each level's iterations against its cap, the step's against its budget.
struct Iterations {
    cap: u32,
    per_level: u32,
    /// The most iterations of any level, and of any step.
    most: (u32, u32),
    /// Levels the active set handed to Clarabel for a cap or the budget: (t, level, why).
    capped: Vec<(f64, usize, SolveFailure)>,
    steps: usize,
}

impl Observer for Iterations {
    fn observe(&mut self, s: &Sample<'_>) {
        let levels = &s.report.levels;
        let step: u32 = levels.iter().map(|l| l.iterations).sum();
        let level = levels.iter().map(|l| l.iterations).max().unwrap_or(0);
        self.most = (self.most.0.max(level), self.most.1.max(step));
        assert!(
            step <= self.per_level * levels.len() as u32,
            "t = {}: {step} iterations",
            s.t
        );
        for (k, l) in levels.iter().enumerate() {
            if let Some(why @ (SolveFailure::IterationLimit | SolveFailure::IterationBudget)) =
                l.active_set_failure
            {
                self.capped.push((s.t, k, why));
            }
        }
        self.steps += 1;
    }
}

/// One scene's run: the most iterations of a level and of a step, against the cap and the
/// budget the bound assumes.
fn iterations_within_the_bound(path: &std::path::Path) -> String {
    let scene = Scene::load(path).unwrap_or_else(|e| panic!("{e}"));
    let config = &scene.spg.solver;
    let mut watch = Iterations {
        cap: config.active_set_max_iterations,
        per_level: config.step_iterations_per_level,
        most: (0, 0),
        capped: Vec::new(),
        steps: 0,
    };
    let duration = match scene.application {
        Some(_) => scene.file.run.duration,
        None => scene.file.run.duration.min(RUN),
    };
    let stats = runner::run(&scene, Some(duration), &mut [&mut watch], |_, _| {})
        .unwrap_or_else(|e| panic!("{e}"));
    let name = path.display();
    assert!(watch.steps > 0 && watch.steps == stats.steps, "{name}");
    assert!(watch.capped.is_empty(), "{name}: {:?}", watch.capped);
    assert!(watch.most.0 <= watch.cap, "{name}: {:?}", watch.most);
    // The bound of every level of every stack: each a positive, finite time.
    let mut spg = scene.spg_generator().unwrap();
    let stacks: Vec<usize> = spg.stacks().iter().map(|s| s.levels.len()).collect();
    let bounds = spg.stack_bounds();
    assert_eq!(bounds.len(), stacks.len(), "{name}");
    for (bound, levels) in bounds.iter().zip(&stacks) {
        assert_eq!(bound.levels.len(), *levels, "{name}");
        assert_eq!(
            bound.iteration_budget,
            watch.per_level * *levels as u32,
            "{name}"
        );
        for l in &bound.levels {
            assert!(
                l.seconds > 0.0 && l.seconds.is_finite() && l.fallback_seconds > l.seconds,
                "{name}: {l:?}"
            );
        }
        assert!(
            bound.seconds().is_finite() && bound.seconds() > 0.0,
            "{name}"
        );
    }
    format!(
        "{}: {} steps, at most {} iterations in a level (cap {}), {} in a step",
        scene.name, watch.steps, watch.most.0, watch.cap, watch.most.1
    )
}

/// Every shipped scene whose index is `part` modulo `parts`: the scenes split over tests that
/// run in parallel.
fn check_part(part: usize, parts: usize) {
    let scenes = shipped_scenes();
    assert!(scenes.len() >= 18, "{scenes:?}");
    for path in scenes.iter().skip(part).step_by(parts) {
        println!("{}", iterations_within_the_bound(path));
    }
}

#[test]
fn no_level_of_the_shipped_scenes_passes_its_cap_or_the_steps_budget_first_half() {
    check_part(0, 2);
}

#[test]
fn no_level_of_the_shipped_scenes_passes_its_cap_or_the_steps_budget_second_half() {
    check_part(1, 2);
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
        said.matches(" + ≤ 40 iterations × ").count(),
        levels,
        "{said}"
    );
    assert!(said.contains("the levels' 80 iterations at most"), "{said}");
    let step = spg(&["step", scene, "--json"]);
    let json: serde_json::Value = serde_json::from_slice(&step.stdout).unwrap();
    let bound = &json["step_bound"];
    let seconds = bound["seconds"].as_f64().unwrap();
    // Between every level's fixed part and one iteration, and every level at its cap.
    let levels = bound["levels"].as_array().unwrap();
    let field = |l: &serde_json::Value, key: &str| l[key].as_f64().unwrap();
    let least: f64 = levels
        .iter()
        .map(|l| 2.0 * field(l, "fixed_seconds") + field(l, "iteration_seconds"))
        .sum();
    let most: f64 = levels.iter().map(|l| field(l, "seconds")).sum();
    let outside = bound["outside_qp_seconds"].as_f64().unwrap();
    assert!(
        outside + least < seconds && seconds <= (outside + most) * (1.0 + 1e-12),
        "{bound}"
    );
    assert_eq!(bound["iteration_budget"].as_u64(), Some(80), "{bound}");
    assert!(
        bound["fallback_seconds"].as_f64().unwrap() > seconds,
        "{bound}"
    );
    assert_eq!(bound["spg_period"].as_f64(), Some(0.002), "{bound}");
    assert!(bound["robot_cycle"].as_f64().is_some(), "{bound}");
}

#[test]
fn drive_states_the_bound_and_the_measured_steps_and_warns_only_of_steps_that_miss_the_cycle() {
    let scene = root().join("scenes/fr3/press_circle.toml");
    let robot = format!("franka://127.0.0.1:{}", free_port());
    let o = spg(&[
        "drive",
        scene.to_str().unwrap(),
        "--robot",
        &robot,
        "--dry-run",
    ]);
    let (out, err) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(err.contains("cannot connect"), "{err}");
    let dry = out
        .lines()
        .find(|l| l.contains("dry run: 2000 SPG steps of the scene"))
        .unwrap_or_else(|| panic!("{out}"));
    // `p99.9 N µs` (or `N ms`).
    let p999 = dry.split("p99.9 ").nth(1).unwrap();
    let (value, unit) = p999.split_once(' ').unwrap();
    let unit = &unit[..2];
    let seconds = value.parse::<f64>().unwrap() * if unit == "ms" { 1e-3 } else { 1e-6 };
    // The warning is the measured steps' word, the bound's never.
    assert_eq!(
        err.contains("warning: 1 in 1000 of the dry run's SPG steps took"),
        seconds > 1e-3,
        "{dry}\n{err}"
    );
    assert!(!err.contains("worst case"), "{err}");
    assert!(out.contains("step bound: "), "{out}");
}

#[test]
fn a_budget_the_stack_cannot_keep_hands_levels_to_clarabel_and_the_run_stays_right() {
    // Table I c's first 3 s (touchdown, pressing) with one iteration per level for the whole
    // step: every level past what its first solve certifies goes to Clarabel, named so, and
    // the run is the run with the default budget to Clarabel's accuracy.
    let run = |per_level: u32| {
        let mut scene = Scene::load(root().join("scenes/table1_c.toml")).unwrap();
        scene.spg.solver.step_iterations_per_level = per_level;
        spg_workbench::output::run_scene(
            &scene,
            Some(3.0),
            Vec::new(),
            &mut |_, _| {},
            &std::sync::atomic::AtomicBool::new(false),
        )
        .unwrap()
        .0
    };
    let default = run(16);
    let starved = run(1);
    assert_eq!(
        default.clarabel_fallbacks, 0,
        "{:?}",
        default.clarabel_fallback_reasons
    );
    assert!(starved.clarabel_fallbacks > 0);
    assert_eq!(
        starved.clarabel_fallback_reasons.keys().collect::<Vec<_>>(),
        ["IterationBudget"],
        "{:?}",
        starved.clarabel_fallback_reasons
    );
    assert_eq!((starved.fallbacks, starved.held), (0, 0));
    assert_eq!(starved.steps, default.steps);
    for (a, b) in starved.tasks.iter().zip(&default.tasks) {
        for (x, y) in a.rms_error.iter().zip(&b.rms_error) {
            assert!(
                (x - y).abs() <= 1e-4 + 0.02 * y.abs(),
                "{}: RMS error {x} with a starved budget, {y} without",
                a.name
            );
        }
    }
    println!(
        "starved budget: {} levels handed to Clarabel over {} steps",
        starved.clarabel_fallbacks, starved.steps
    );
}
