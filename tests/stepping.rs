//! Contact forces that do not depend on the physics step: Table I c's touchdown, pressing and
//! sliding at 1 ms and at 0.5 ms physics steps (the scenes' stepping otherwise, the same 2 ms SPG
//! steps); and the stepping the scenes use (spring-driven joints, 1 substep of 4 contact-solver
//! iterations) against the one before it (motor-driven joints, 4 substeps of 1 iteration).
//!
//! An impact is read as an impulse: the simulator accumulates the tool's contact impulse over
//! every physics step (`Readout::tool_wrench_impulse`), and the summary reports the largest impulse
//! over 10 ms (`peak_contact_impulse`, and its mean force `peak_contact_force`). The per-step
//! force of the touchdown (one physics step's impulse over its `dt`) is not compared: it grows
//! as `dt` shrinks, and the SPG's 2 ms samples do not even see the step that carries it.
//!
//! The scenes run here on the ideal robot (`[robot.ifc] preset = "ideal"`): these tests are
//! about how the engine applies the implicit law.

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

/// The stepping before spring drives, as scene keys (the scenes' `substeps = 1` replaced).
const OLD_STEPPING: &str = "substeps = 4\nsolver_iterations = 1\njoint_drive = \"motor\"";

/// A shipped scene on the ideal robot: the engine's implicit spring-damper, whose stepping these
/// tests are about.
fn ideal_scene(name: &str) -> String {
    with_preset(&scene_text(name), "ideal")
}

fn run(physics_dt: f64) -> (Summary, f64, [f64; 2]) {
    let text = with_physics_dt(
        &with_duration(&ideal_scene("table1_c.toml"), 4.0),
        physics_dt,
    );
    run_text(&format!("stepping-{physics_dt}"), &text)
}

/// Runs a scene text; its summary and the mean pressing and sliding forces of Table I c.
fn run_text(name: &str, text: &str) -> (Summary, f64, [f64; 2]) {
    let dir = temp_dir(name);
    let path = write_scene(&dir, "stepping.toml", text);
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
    within_as(what, ("at 1 ms", "at 0.5 ms"), a, b, relative);
}

fn within_as(what: &str, pair: (&str, &str), a: f64, b: f64, relative: f64) {
    within_or(what, pair, a, b, relative, 0.0);
}

/// `a` within `relative` of `b`, or within `absolute` of it.
fn within_or(
    what: &str,
    (first, second): (&str, &str),
    a: f64,
    b: f64,
    relative: f64,
    absolute: f64,
) {
    let e = (a - b).abs() / b.abs().max(1e-12);
    println!(
        "{what}: {a:.6} {first}, {b:.6} {second} ({:.3} %)",
        100.0 * e
    );
    assert!(
        e <= relative || (a - b).abs() <= absolute,
        "{what}: {a} {first} vs {b} {second}"
    );
}

/// The RMS errors of a task's rows.
fn rms(s: &Summary, task: &str) -> Vec<f64> {
    s.tasks
        .iter()
        .find(|t| t.name == task)
        .unwrap()
        .rms_error
        .clone()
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
    // The y component is the small one (1 N of the 3 N the tool slides with): within 2 % or
    // 0.03 N, 1 % of the friction (measured 0.026 N apart on the table's surface).
    within_or(
        "friction along y while sliding (N)",
        ("at 1 ms", "at 0.5 ms"),
        slide_1[1],
        slide_2[1],
        0.02,
        0.03,
    );
    // The Table I criteria: the wrench and position tasks' errors, within 2 % — or, for the
    // position, 0.05 mm: over these 4 s the tool tracks its circle on the table's surface to a
    // tenth of a millimetre (RMS), and the two steps' errors lie 0.03 mm apart (the surface's
    // plate weighs k h²/3, a quarter at half the step; crates/spg-sim's docs, "Surfaces").
    for (task, absolute) in [("wrench", 0.0), ("position", 0.05e-3)] {
        let (a, b) = (rms(&coarse, task), rms(&fine, task));
        for (row, (x, y)) in a.iter().zip(&b).enumerate() {
            if *y > 1e-9 {
                within_or(
                    &format!("{task} row {row} RMS error"),
                    ("at 1 ms", "at 0.5 ms"),
                    *x,
                    *y,
                    0.02,
                    absolute,
                );
            }
        }
    }
    assert_eq!(coarse.fallbacks + fine.fallbacks, 0);
}

#[test]
fn the_stepping_keeps_the_results_of_the_one_before() {
    let pair = ("new stepping", "old stepping");
    // Table I c's first 4 s: touchdown, pressing 10 N, sliding.
    let text = with_duration(&ideal_scene("table1_c.toml"), 4.0);
    let (new, press_new, slide_new) = run_text("stepping-new", &text);
    let old_text = text.edit("substeps = 1", OLD_STEPPING);
    let (old, press_old, slide_old) = run_text("stepping-old", &old_text);
    within_as(
        "touchdown impulse over 10 ms (N·s)",
        pair,
        new.peak_contact_impulse,
        old.peak_contact_impulse,
        0.02,
    );
    within_as(
        "normal force while pressing (N)",
        pair,
        press_new,
        press_old,
        0.01,
    );
    for (axis, k) in [("x", 0), ("y", 1)] {
        within_as(
            &format!("friction along {axis} while sliding (N)"),
            pair,
            slide_new[k],
            slide_old[k],
            0.02,
        );
    }
}

/// Table I's criteria over its first circle (25 s; the whole 55 s before, whose second circle
/// repeats the first): the wrench task's errors, the position task's errors, the largest τ_s,
/// the largest true tangential contact force along each axis, and the largest 10 ms mean contact
/// force (the normal one's largest per-step value is the touchdown, one step's impulse over dt:
/// at 1 substep it lands on an SPG sample, at 4 it did not) — the touchdown, the slide, the
/// obstacle (10.6–23 s) and the release from it.
fn keeps_table1s_criteria(name: &str) {
    let pair = ("new stepping", "old stepping");
    {
        let text = with_duration(&ideal_scene(&format!("{name}.toml")), 25.0);
        let (new, _, _) = run_text(&format!("stepping-{name}-new"), &text);
        let (old, _, _) = run_text(
            &format!("stepping-{name}-old"),
            &text.edit("substeps = 1", OLD_STEPPING),
        );
        // Within 5 %, or for the bounds' small excursions within 0.05 N (0.5 % of the 10 N
        // limits) and 0.1 mm.
        for (task, absolute) in [("wrench", 0.05), ("position", 1e-4)] {
            for (row, (x, y)) in rms(&new, task).iter().zip(&rms(&old, task)).enumerate() {
                let what = format!("{name}: {task} row {row} RMS error");
                within_or(&what, pair, *x, *y, 0.05, absolute);
            }
        }
        let largest = |v: &[f64]| v.iter().fold(0.0, |m: f64, x| m.max(x.abs()));
        within_as(
            &format!("{name}: max |τ_s| (Nm)"),
            pair,
            largest(&new.max_abs_tau_s),
            largest(&old.max_abs_tau_s),
            0.05,
        );
        within_as(
            &format!("{name}: largest 10 ms mean contact force (N)"),
            pair,
            new.peak_contact_force,
            old.peak_contact_force,
            0.05,
        );
        // The largest true tangential force is a transient of a few steps as the tool turns on
        // the circle: within 10 % or 2.5 N (Table I c allows it 14 N, `tests/table1.rs`).
        for k in 0..2 {
            within_or(
                &format!("{name}: max |contact force| along base axis {k} (N)"),
                pair,
                new.max_abs_contact[k],
                old.max_abs_contact[k],
                0.10,
                2.5,
            );
            within_as(
                &format!("{name}: max |h_s| along base axis {k} (N)"),
                pair,
                new.max_abs_h_s[k],
                old.max_abs_h_s[k],
                0.05,
            );
        }
        assert_eq!(new.fallbacks + old.fallbacks, 0, "{name}: fallbacks");
    }
}

#[test]
fn the_stepping_keeps_table1_a_over_its_first_circle() {
    keeps_table1s_criteria("table1_a");
}

#[test]
fn the_stepping_keeps_table1_c_over_its_first_circle() {
    keeps_table1s_criteria("table1_c");
}
