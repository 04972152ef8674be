//! `franka_callback/*`: the work of one cycle of `spg drive`'s 1 kHz torque callback on the FR3
//! press scene (`scenes/fr3/press_circle.toml`, five levels, in contact): the SPG step, which runs
//! every other cycle at `spg.dt` = 2 ms, then the IFC law `τ = K(q_v − q) − D q̇`; and the copy of
//! the step's report that hands it to the observers' thread (`spg_workbench::deferred`).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use spg_franka::{JOINTS, ifc_torque};
use spg_workbench::scene::Scene;

fn callback(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/fr3/press_circle.toml"
    );
    let scene = Scene::load(path).unwrap();
    let mut spg = scene.spg_generator().unwrap();
    let k: [f64; JOINTS] = scene.sim.stiffness.clone().try_into().unwrap();
    let d: [f64; JOINTS] = scene.sim.damping.clone().try_into().unwrap();
    let limit = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0];
    // Held 2 mrad behind the set-point, as a robot pressing on a table is.
    let q0: [f64; JOINTS] = scene.file.robot.q0.clone().try_into().unwrap();
    let mut q = q0;
    let dq = [0.0; JOINTS];
    let mut t = 0.0;
    let mut step = |spg: &mut spg_core::SetPointGenerator, q: &mut [f64; JOINTS]| {
        spg.step(t, q, Some(&dq));
        t += 0.002;
        let mut q_v = [0.0; JOINTS];
        q_v.copy_from_slice(spg.q_v());
        for i in 0..JOINTS {
            q[i] = q_v[i] - 0.002;
        }
        ifc_torque(&k, &d, &limit, &q_v, q, &dq)
    };
    for _ in 0..1000 {
        step(&mut spg, &mut q);
    }
    c.bench_function("franka_callback/spg_step_and_ifc_law", |b| {
        b.iter(|| black_box(step(&mut spg, &mut q)))
    });
    let mut copy = spg.report().clone();
    c.bench_function("franka_callback/report_copy_for_observers", |b| {
        b.iter(|| copy.clone_from(black_box(spg.report())))
    });
}

criterion_group!(benches, callback);
criterion_main!(benches);
