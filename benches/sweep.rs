//! `sweep/16_points_jobs_{1,2}`: a sweep of 16 short points (Table I c, 1 s each, a 4 × 4 grid
//! over stiffness and friction) on one local worker and on two, in one bench binary. Points per
//! second = 16 / median; the speed-up is the ratio of the two medians.

use std::sync::atomic::AtomicBool;

use criterion::{Criterion, criterion_group, criterion_main};
use spg_workbench::sweep::Sweep;
use spg_workbench::sweep::run::{Options, RecordMode};

fn sweep(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("spg-bench-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/table1_c.toml");
    let file = dir.join("sweep.toml");
    std::fs::write(
        &file,
        format!(
            "base = \"{scene}\"\nmetrics = [\"fallbacks\"]\n\
             [[axes]]\nkey = \"robot.stiffness\"\nvalues = [150.0, 200.0, 250.0, 300.0]\n\
             [[axes]]\nkey = \"obstacles.table.friction\"\nvalues = [0.1, 0.2, 0.3, 0.4]\n\
             [[axes]]\nkey = \"run.duration\"\nvalues = [1.0]\n"
        ),
    )
    .unwrap();
    let sweep = Sweep::load(&file).unwrap();
    assert_eq!(sweep.points.len(), 16);
    let stop = AtomicBool::new(false);
    let mut group = c.benchmark_group("sweep");
    group.sample_size(10);
    group.measurement_time(std::time::Duration::from_secs(30));
    for jobs in [1, 2] {
        group.bench_function(format!("16_points_jobs_{jobs}"), |b| {
            b.iter_custom(|iters| {
                let mut total = std::time::Duration::ZERO;
                for k in 0..iters {
                    // A fresh folder each time: a sweep skips points already in its table.
                    let out = dir.join(format!("jobs{jobs}-{k}"));
                    let options = Options {
                        out: out.clone(),
                        jobs,
                        shard: (0, 1),
                        record: RecordMode::None,
                    };
                    let start = std::time::Instant::now();
                    let report =
                        spg_workbench::sweep::run::run(&sweep, &options, &stop, &|_, _| {})
                            .unwrap();
                    total += start.elapsed();
                    assert_eq!(report.finished, 16);
                    std::fs::remove_dir_all(&out).unwrap();
                }
                total
            })
        });
    }
    group.finish();
    std::fs::remove_dir_all(&dir).unwrap();
}

criterion_group!(benches, sweep);
criterion_main!(benches);
