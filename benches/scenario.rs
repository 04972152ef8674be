//! `scenario/table1_c`: the first 30 s (one circle and the obstacle) of `scenes/table1_c.toml`
//! (SPG and simulated robot in closed loop), without recording. The real-time factor is 30 s
//! over the median.

use criterion::{Criterion, criterion_group, criterion_main};
use spg_workbench::runner;
use spg_workbench::scene::Scene;

/// Simulated time per iteration (s).
const DURATION: f64 = 30.0;

fn scenario(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/table1_c.toml");
    let scene = Scene::load(path).unwrap();
    let mut group = c.benchmark_group("scenario");
    group.sample_size(10);
    group.measurement_time(std::time::Duration::from_secs(60));
    group.bench_function("table1_c", |b| {
        b.iter(|| {
            let stats = runner::run(&scene, Some(DURATION), &mut [], |_, _| {}).unwrap();
            assert_eq!(stats.fallbacks, 0);
            stats
        })
    });
    group.finish();
}

criterion_group!(benches, scenario);
criterion_main!(benches);
