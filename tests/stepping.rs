//! Contact forces that do not depend on the physics step: Table I c's touchdown, pressing and
//! sliding at 1 ms and at 0.5 ms physics steps (4 substeps each, the same 2 ms SPG steps).
//!
//! An impact is read as an impulse: the simulator accumulates the tool's contact impulse over
//! every physics step (`Readout::tool_impulse`), and the summary reports the largest impulse
//! over 10 ms (`peak_contact_impulse`, and its mean force `peak_contact_force`). The per-step
//! force of the touchdown (one physics step's impulse over its `dt`) is not compared: it grows
//! as `dt` shrinks, and the SPG's 2 ms samples do not even see the step that carries it.

mod common;

use common::*;
use spg_workbench::runner::{self, Observer, Sample};
use spg_workbench::scene::Scene;
use spg_workbench::summary::{Summary, SummaryObserver};

/// Means of the contact force the tool exerts over time windows.
#[derive(Default)]
struct Means {
    pressing: (f64, usize),
    sliding: ([f64; 2], usize),
}

impl Observer for Means {
    fn observe(&mut self, s: &Sample<'_>) {
        if (1.0..2.0).contains(&s.t) {
            self.pressing.0 += s.contact[2];
            self.pressing.1 += 1;
        }
        if (2.5..4.0).contains(&s.t) {
            self.sliding.0[0] += s.contact[0];
            self.sliding.0[1] += s.contact[1];
            self.sliding.1 += 1;
        }
    }
}

fn run(physics_dt: f64) -> (Summary, f64, [f64; 2]) {
    let dir = temp_dir(&format!("stepping-{physics_dt}"));
    let text = with_duration(&scene_text("table1_c.toml"), 4.0)
        .edit("physics_dt = 0.001", &format!("physics_dt = {physics_dt}"));
    let path = write_scene(&dir, "stepping.toml", &text);
    let scene = Scene::load(&path).unwrap();
    let mut summary = SummaryObserver::new(scene.spg.dt, &scene.spg.tank.initial);
    let mut means = Means::default();
    let stats = runner::run(&scene, None, &mut [&mut summary, &mut means], |_, _| {}).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(means.pressing.1, 500, "samples while pressing");
    assert_eq!(means.sliding.1, 750, "samples while sliding");
    let n = means.sliding.1 as f64;
    (
        summary.finish(&scene.name, scene.spg.solver.kind, &stats, 0),
        means.pressing.0 / means.pressing.1 as f64,
        [means.sliding.0[0] / n, means.sliding.0[1] / n],
    )
}

fn within(what: &str, a: f64, b: f64, relative: f64) {
    let e = (a - b).abs() / b.abs().max(1e-12);
    println!(
        "{what}: {a:.6} at 1 ms, {b:.6} at 0.5 ms ({:.3} %)",
        100.0 * e
    );
    assert!(e <= relative, "{what}: {a} at 1 ms vs {b} at 0.5 ms");
}

#[test]
fn contact_forces_converge_as_the_physics_step_halves() {
    let (coarse, press_1, slide_1) = run(0.001);
    let (fine, press_2, slide_2) = run(0.0005);
    // The touchdown (the tip starts 1 mm above the table) is an impact inside one physics step.
    assert!(
        (0.05..0.2).contains(&coarse.peak_contact_time),
        "the largest impulse is the touchdown: {} s",
        coarse.peak_contact_time
    );
    assert!(
        coarse.peak_contact_force > 2.0 * coarse.max_abs_contact[2],
        "an impact the 2 ms samples miss: {} N over 10 ms, {} N sampled",
        coarse.peak_contact_force,
        coarse.max_abs_contact[2]
    );
    within(
        "touchdown impulse over 10 ms (N·s)",
        coarse.peak_contact_impulse,
        fine.peak_contact_impulse,
        0.02,
    );
    // Sustained contact: pressing 10 N, then sliding with Coulomb friction.
    within("normal force while pressing (N)", press_1, press_2, 0.02);
    within(
        "friction along x while sliding (N)",
        slide_1[0],
        slide_2[0],
        0.02,
    );
    within(
        "friction along y while sliding (N)",
        slide_1[1],
        slide_2[1],
        0.02,
    );
    // The Table I criteria: the wrench and position tasks' errors.
    for task in ["wrench", "position"] {
        let find = |s: &Summary| {
            s.tasks
                .iter()
                .find(|t| t.name == task)
                .unwrap()
                .rms_error
                .clone()
        };
        let (a, b) = (find(&coarse), find(&fine));
        for (row, (x, y)) in a.iter().zip(&b).enumerate() {
            if *y > 1e-9 {
                within(&format!("{task} row {row} RMS error"), *x, *y, 0.02);
            }
        }
    }
    assert_eq!(coarse.fallbacks + fine.fallbacks, 0);
}
