//! The static estimate's friction band holds: on the FR3's press and wipe with the `franka`
//! preset (its joints' dry friction), on every SPG period in contact but the first half second of
//! a touchdown or of a phase (`summary::BAND_SETTLE`: an impact, and the change of motion a new
//! phase makes, are the arm's inertia), the estimate's normal
//! force (base z, the table's normal: what touch and guard thresholds read) is off the true one
//! by at most its band (the preset's friction through J⁺ᵀ at the pose,
//! `StepReport::tip_wrench_band`) plus what the band does not count — the arm's dynamics and the
//! damper, which on the ideal robot (no friction) part h_s from the true force by up to 0.94 N
//! (the fidelity matrix, benches/README.md): the tolerance here is 1 N.
//!
//! The wipe (`scenes/skills/fr3_wipe.toml`) runs as it ships, with `spg.friction_compensation`:
//! its normal estimate leaves the band by 0.36 N at most. Without the compensation it leaves it by
//! 1.9 N: its zig-zag moves the joints faster, and the damper's `D q̇`, which the band does not
//! count and the compensation takes out, is then in the estimate. Along the wipe the tangential
//! estimate is off by up to 2.9 N on the ideal robot too (no friction, no band): the tool's
//! inertia at each reversal of the zig-zag, which no static estimate sees. On the press the
//! tangential component along the slide leaves its band by 4.0 N: the IFC's damper `D q̇` again
//! (the franka preset has no viscous friction) — with `spg.friction_compensation`, which takes
//! it out, 1.8 N. With the compensation every axis is held (the last test): to its band plus
//! what the ideal robot's estimate misses on that axis (the arm's dynamics; measured there,
//! press fx 1.13 N, wipe fy 2.93 N) and 1 N.

mod common;

use common::*;
use spg_workbench::runner;
use spg_workbench::scene::Scene;
use spg_workbench::summary::{Summary, SummaryObserver};

/// What the band does not count (N): the ideal robot's largest gap, rounded up.
const DYNAMICS_TOLERANCE_N: f64 = 1.0;

fn run(scene_file: &str, duration: Option<f64>, friction_known: bool) -> Summary {
    let scene = Scene::load(root().join("scenes").join(scene_file)).unwrap();
    run_scene(scene, duration, friction_known)
}

fn run_scene(mut scene: Scene, duration: Option<f64>, friction_known: bool) -> Summary {
    if let Some(d) = duration {
        scene.file.run.duration = d;
    }
    if !friction_known {
        scene.spg.friction = Default::default();
    }
    let mut summary = SummaryObserver::new(scene.spg.dt, &scene.spg.tank.initial);
    let stats = runner::run(&scene, None, &mut [&mut summary], |_, _| {}).unwrap();
    summary.finish(&scene.name, scene.spg.solver.kind, &stats, 0)
}

#[test]
fn the_band_contains_the_true_force_on_every_period_in_contact() {
    for (scene, duration) in [
        ("fr3/press_circle.toml", Some(12.0)),
        ("skills/fr3_wipe.toml", None),
    ] {
        let s = run(scene, duration, true);
        assert!(
            s.contact_seconds > 3.0,
            "{scene}: {} s in contact",
            s.contact_seconds
        );
        assert!(
            s.max_h_s_band[2] > 1.0,
            "{scene}: the franka preset's friction makes a band: {:?}",
            s.max_h_s_band
        );
        println!(
            "{scene}: band up to {:.2} N along the table's normal, the estimate beyond it by {:?} N \
             at most (fx fy fz)",
            s.max_h_s_band[2], s.estimate_beyond_band_max
        );
        assert!(
            s.estimate_beyond_band_max[2] <= DYNAMICS_TOLERANCE_N,
            "{scene}: h_s off the true normal force by {:.3} N beyond its band",
            s.estimate_beyond_band_max[2]
        );
        // Without the friction the band is zero, and the estimate's gap (the joints' friction
        // in it, 2.9 N on the FR3's press) is far beyond what the dynamics explain: the check
        // above sees a band that leaves the friction out.
        let blind = run(scene, duration, false);
        assert!(
            blind.max_h_s_band.iter().all(|b| *b == 0.0),
            "{:?}",
            blind.max_h_s_band
        );
        assert!(
            blind.estimate_beyond_band_max[2] > DYNAMICS_TOLERANCE_N,
            "{scene}: without the friction, {:.3} N",
            blind.estimate_beyond_band_max[2]
        );
    }
}

/// With `spg.friction_compensation` (the FR3 skill scenes turn it on) the estimate reads under
/// 1 N in free space while the arm moves down to the table (0.50 N at most measured from 0.5 s
/// on, 0.1 N once the arm moves steadily; the start's transient, the arm accelerating, 3.7 N),
/// and up to 6.0 N without (4.4 N on average): the joints' friction and the damper that hold q
/// behind q_v.
#[test]
fn with_compensation_the_free_space_estimate_reads_under_a_newton() {
    use spg_workbench::runner::{Observer, Sample};
    /// The largest |h_s| (force) from 0.5 s until the tool first touches anything.
    struct FreeSpace {
        touched: bool,
        largest: f64,
    }
    impl Observer for FreeSpace {
        fn observe(&mut self, s: &Sample<'_>) {
            self.touched |= s.contact.fixed_rows::<3>(0).norm() > 0.1;
            if !self.touched && s.t >= 0.5 {
                self.largest = self.largest.max(s.h_s.fixed_rows::<3>(0).norm());
            }
        }
    }
    let free_space = |compensate: bool| {
        let mut scene = Scene::load(root().join("scenes/skills/fr3_wipe.toml")).unwrap();
        assert!(
            scene.spg.friction.compensate_above.is_some(),
            "the scene compensates"
        );
        if !compensate {
            scene.spg.friction.compensate_above = None;
        }
        scene.file.run.duration = 3.0;
        let mut o = FreeSpace {
            touched: false,
            largest: 0.0,
        };
        runner::run(&scene, None, &mut [&mut o], |_, _| {}).unwrap();
        assert!(o.touched, "the tool reaches the table within 3 s");
        o.largest
    };
    let (with, without) = (free_space(true), free_space(false));
    println!("free-space estimate: {with:.3} N with compensation, {without:.3} N without");
    assert!(with <= 1.0, "{with} N");
    assert!(without > 3.0, "{without} N");
}

/// Every axis, the tangential ones too, with `spg.friction_compensation` (which takes the IFC's
/// damper `D q̇` out of the estimate; without it the paper's estimate carries the damper, which
/// no friction band counts): on the press and the wipe each axis of h_s is off the true force by
/// at most its band plus what the same scene on the ideal robot misses on that axis — the arm's
/// dynamics as the tool starts, turns and stops, which no static estimate sees, measured here on
/// the frictionless robot (no friction, so no band) — and [`DYNAMICS_TOLERANCE_N`] more for the
/// franka's drives (their rotor inertia, which the ideal robot lacks). With the band computed
/// without the friction, some axis leaves that bound.
#[test]
fn with_compensation_every_axis_keeps_to_its_band_and_the_arms_dynamics() {
    const THRESHOLD: f64 = 0.005;
    // The scene on `preset` (its own without), compensating; `friction_known = false`: the
    // damper still taken out, the friction neither compensated nor in the band.
    let load = |scene_file: &str, preset: Option<&str>, friction_known: bool| {
        let path = root().join("scenes").join(scene_file);
        let text = std::fs::read_to_string(&path).unwrap();
        let text = preset.map_or(text.clone(), |p| with_preset(&text, p));
        let mut scene = Scene::from_text(&path, &text).unwrap();
        if !friction_known {
            scene.spg.friction = Default::default();
        }
        scene.spg.friction.compensate_above = Some(THRESHOLD);
        scene
    };
    for (scene, duration) in [
        ("fr3/press_circle.toml", Some(12.0)),
        ("skills/fr3_wipe.toml", None),
    ] {
        let ideal = run_scene(load(scene, Some("ideal"), true), duration, true);
        assert!(
            ideal.max_h_s_band.iter().all(|b| *b == 0.0),
            "{scene}: the ideal robot has no friction: {:?}",
            ideal.max_h_s_band
        );
        let franka = run_scene(load(scene, None, true), duration, true);
        let blind = run_scene(load(scene, None, false), duration, true);
        println!(
            "{scene}, compensated: beyond the band (fx fy fz) {:?} N; the ideal robot's gap {:?} N; \
             without the friction in the band {:?} N",
            franka.estimate_beyond_band_max,
            ideal.estimate_beyond_band_max,
            blind.estimate_beyond_band_max
        );
        let bound = |axis: usize| ideal.estimate_beyond_band_max[axis] + DYNAMICS_TOLERANCE_N;
        for (axis, name) in ["fx", "fy", "fz"].iter().enumerate() {
            assert!(
                franka.estimate_beyond_band_max[axis] <= bound(axis),
                "{scene}: {name} beyond its band by {:.3} N, the ideal robot's gap {:.3} N",
                franka.estimate_beyond_band_max[axis],
                ideal.estimate_beyond_band_max[axis]
            );
        }
        assert!(
            (0..3).any(|axis| blind.estimate_beyond_band_max[axis] > bound(axis)),
            "{scene}: without the friction in the band the bound still holds: {:?}",
            blind.estimate_beyond_band_max
        );
    }
}
