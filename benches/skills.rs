//! `skills/wipe_step` against `skills/wipe_step_with_monitors`: one SPG step of the FR3 wipe's
//! `wipe` phase (`scenes/skills/fr3_wipe.toml`: five levels, the wrench task pressing, the
//! zig-zag) alone, and followed by what the closed loop then does for an application — the
//! guards' and the phase's monitors tried on the step's report (`Sequencer::observe`). Target:
//! the monitors add at most 10 % to a step. `skills/switch_step`: a step right after a switch
//! of the generator's stack (to the `press` phase and back, alternately) against the steady
//! step.
//!
//! Before measuring, it prints the medians of 4000 steps of each kind, interleaved, and their
//! ratios, and the allocations of 200 switches and their steps.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use spg_alloc_count::{Counting, allocations_during};
use spg_core::SetPointGenerator;
use spg_workbench::scene::Scene;
use spg_workbench::skill::Sequencer;

#[global_allocator]
static GLOBAL: Counting = Counting;

/// One step with the robot following the set-point 2 mrad behind; its wall time (s).
fn follow(spg: &mut SetPointGenerator, t: f64, q: &mut [f64], qdot: &[f64]) -> f64 {
    let seconds = spg.step(t, q, Some(qdot)).seconds;
    for (q, v) in q.iter_mut().zip(spg.q_v()) {
        *q = v - 0.002;
    }
    seconds
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn skills(c: &mut Criterion) {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/skills/fr3_wipe.toml"
    );
    let scene = Scene::load(file).unwrap();
    let app = scene.application.as_ref().unwrap();
    let (wipe, press) = (app.phase("wipe").unwrap(), app.phase("press").unwrap());
    let mut spg = scene.spg_generator().unwrap();
    spg.switch_stack(wipe, 0.0).unwrap();
    let mut q = scene.file.robot.q0.clone();
    let zeros = vec![0.0; q.len()];
    let dt = scene.spg.dt;
    let mut t = 0.0;
    for _ in 0..500 {
        t += dt;
        follow(&mut spg, t, &mut q, &zeros);
    }
    // The monitors at a fixed time and tip, so that none fires: every step tries them all.
    let mut sequencer = Sequencer::starting_in(app, wipe, 0.0);
    let tip = Vector3::new(0.3, 0.0, 0.45);
    let (mut alone, mut watched, mut monitors) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..8000 {
        t += dt;
        if k % 2 == 0 {
            let clock = std::time::Instant::now();
            follow(&mut spg, t, &mut q, &zeros);
            alone.push(clock.elapsed().as_secs_f64());
        } else {
            let clock = std::time::Instant::now();
            follow(&mut spg, t, &mut q, &zeros);
            let stepped = clock.elapsed().as_secs_f64();
            assert!(sequencer.observe(0.0, dt, spg.report(), &tip).is_none());
            let total = clock.elapsed().as_secs_f64();
            watched.push(total);
            monitors.push(total - stepped);
        }
    }
    let (alone, watched, monitors) = (median(alone), median(watched), median(monitors));
    let (mut switched, mut switch_allocations) = (Vec::new(), 0);
    let mut phase = wipe;
    for _ in 0..200 {
        t += dt;
        phase = if phase == wipe { press } else { wipe };
        let (seconds, a) = allocations_during(|| {
            spg.switch_stack(phase, t).unwrap();
            follow(&mut spg, t, &mut q, &zeros)
        });
        switched.push(seconds);
        switch_allocations += a;
    }
    spg.switch_stack(wipe, t).unwrap();
    let switched = median(switched);
    eprintln!(
        "skills/fr3_wipe: step median {:.2} µs alone, {:.2} µs with the monitors (their own \
         median {:.3} µs: {:.1} % of a step); a step after a switch {:.2} µs ({:.2}× the steady \
         step), {switch_allocations} allocations in 200 switches and their steps",
        alone * 1e6,
        watched * 1e6,
        monitors * 1e6,
        100.0 * monitors / alone,
        switched * 1e6,
        switched / alone
    );
    let mut group = c.benchmark_group("skills");
    group.bench_function("wipe_step", |b| {
        b.iter(|| {
            t += dt;
            black_box(follow(&mut spg, t, &mut q, &zeros))
        })
    });
    group.bench_function("wipe_step_with_monitors", |b| {
        b.iter(|| {
            t += dt;
            follow(&mut spg, t, &mut q, &zeros);
            black_box(sequencer.observe(0.0, dt, spg.report(), &tip))
        })
    });
    group.bench_function("switch_step", |b| {
        b.iter(|| {
            t += dt;
            phase = if phase == wipe { press } else { wipe };
            spg.switch_stack(phase, t).unwrap();
            black_box(follow(&mut spg, t, &mut q, &zeros))
        })
    });
    group.finish();
}

criterion_group!(benches, skills);
criterion_main!(benches);
