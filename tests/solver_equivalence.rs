//! Whole closed-loop runs with the active-set solver (the default) and with Clarabel on every
//! level give the same summaries: per-task RMS bound errors within 1 % or 1e-5 absolute, the
//! same held steps, no more fallbacks, and no level handed from the active set to Clarabel.
//!
//! Clarabel runs here as a reference, at a gap/feasibility tolerance of 1e-10 with iterative
//! refinement instead of the default 1e-7 without: a run integrates thousands of solutions, and
//! the lowest level (a posture task that can never be met) drifts in the null space of everything
//! above it, so a 1e-7 solver error moves its RMS error by 2 % over 30 s.
//!
//! The absolute floor of 1e-5 is set by the runs themselves, not by the solvers: the orientation
//! error of Table I b is a 9e-5 rad RMS of contact transients at the obstacle, and Clarabel alone,
//! at tolerances 1e-7 … 1e-10, gives 7.97e-5 … 9.53e-5 rad for it (the tip paths of the two
//! solvers stay within 1e-5 m of each other for the first 14 s and within 1 mm throughout).

use spg_core::SolverKind;
use spg_workbench::commands::run::run_scene;
use spg_workbench::scene::Scene;
use spg_workbench::summary::Summary;

fn run(name: &str, kind: SolverKind) -> Summary {
    let mut scene = Scene::load(format!(
        "{}/../../scenes/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    scene.spg.solver.kind = kind;
    scene.spg.solver.clarabel_tolerance = 1e-10;
    scene.spg.solver.clarabel_refinement = true;
    run_scene(
        &scene,
        None,
        Vec::new(),
        indicatif::ProgressBar::hidden(),
        &std::sync::atomic::AtomicBool::new(false),
    )
    .unwrap()
    .0
}

fn compare(name: &str) {
    let fast = run(name, SolverKind::ActiveSet);
    let reference = run(name, SolverKind::Clarabel);
    assert_eq!(fast.steps, reference.steps);
    assert!(
        fast.fallbacks <= reference.fallbacks,
        "{name}: {} fallbacks with the active set, {} with Clarabel",
        fast.fallbacks,
        reference.fallbacks
    );
    assert_eq!(fast.held, reference.held, "{name}: held steps");
    for (a, b) in fast.tasks.iter().zip(&reference.tasks) {
        assert_eq!(a.name, b.name);
        for (row, (x, y)) in a.rms_error.iter().zip(&b.rms_error).enumerate() {
            let diff = (x - y).abs();
            assert!(
                diff <= 1e-5 || diff <= 0.01 * y.abs(),
                "{name}: task {} row {row}: RMS error {x} (active set) vs {y} (Clarabel)",
                a.name
            );
        }
    }
    assert_eq!(
        fast.clarabel_fallbacks, 0,
        "{name}: the active set handed levels to Clarabel: {:?}",
        fast.clarabel_fallback_reasons
    );
    eprintln!(
        "{name}: SPG step p50 {:.1} us (active set) vs {:.1} us (Clarabel)",
        fast.step_p50 * 1e6,
        reference.step_p50 * 1e6
    );
}

#[test]
fn table1_a() {
    compare("table1_a");
}

#[test]
fn table1_b() {
    compare("table1_b");
}

#[test]
fn table1_c() {
    compare("table1_c");
}

#[test]
fn posture_change() {
    compare("posture_change");
}

#[test]
fn press_release() {
    compare("press_release");
}

#[test]
fn obstacle_collision() {
    compare("obstacle_collision");
}

#[test]
fn joint_limit_approach() {
    compare("joint_limit_approach");
}
