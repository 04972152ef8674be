//! `identify/fr3_60s_armature_coulomb`: `spg identify`'s fit of the FR3's rotor inertia and dry
//! friction (14 parameters) to a 60 s recording, on every core the machine has. The recording is
//! the identification motion (`scenes/fr3/identify.toml`) slowed to 60 s, run in simulation on
//! an FR3 whose drives differ from the `franka` preset (rotor inertia ×0.7, dry friction ×1.5
//! and ×0.6 on alternate joints, as the tests' hidden FR3); the fit starts from the stock
//! preset. One sample is one whole identification (every replay of its Jacobians and steps);
//! the target is under 2 minutes on 2 cores.

use std::path::Path;
use std::sync::atomic::AtomicBool;

use criterion::{Criterion, criterion_group, criterion_main};
use spg_identify::{Options, Parameter, identify};
use spg_workbench::output::{RunOptions, write_run};
use spg_workbench::replay::RobotRecord;
use spg_workbench::scene::Scene;

/// The recording's length (s).
const DURATION: f64 = 60.0;

/// The identification scene slowed so that it lasts [`DURATION`], on the preset `preset`.
fn slowed_scene(preset: &str) -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenes/fr3/identify.toml"
    );
    let text = std::fs::read_to_string(path).unwrap();
    let mut doc: toml::Table = toml::from_str(&text).unwrap();
    let scene_duration = doc["run"]["duration"].as_float().unwrap();
    let factor = DURATION / scene_duration;
    let task = &mut doc["levels"].as_array_mut().unwrap()[1]["tasks"]
        .as_array_mut()
        .unwrap()[0];
    let times = task["target"]["waypoints"]["times"].as_array_mut().unwrap();
    for t in times.iter_mut() {
        *t = toml::Value::Float(t.as_float().unwrap() * factor);
    }
    doc["run"]["duration"] = toml::Value::Float(DURATION);
    doc["robot"]["ifc"]["preset"] = toml::Value::String(preset.into());
    let fr3 = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/fr3/fr3.urdf");
    doc["robot"]["urdf"] = toml::Value::String(fr3.into());
    toml::to_string(&doc).unwrap()
}

/// The hidden FR3's preset file in `dir`: the `franka` preset with its drives perturbed.
fn hidden_preset(dir: &Path) -> String {
    let stock = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/ifc/franka.toml");
    let mut preset: toml::Table = toml::from_str(&std::fs::read_to_string(stock).unwrap()).unwrap();
    let scaled = |key: &str, factor: &dyn Fn(usize) -> f64| {
        let values = preset[key].as_array().unwrap();
        toml::Value::Array(
            values
                .iter()
                .enumerate()
                .map(|(j, v)| toml::Value::Float(v.as_float().unwrap() * factor(j)))
                .collect(),
        )
    };
    let armature = scaled("armature", &|_| 0.7);
    let coulomb = scaled("coulomb", &|j| if j % 2 == 0 { 1.5 } else { 0.6 });
    preset.insert("armature".into(), armature);
    preset.insert("coulomb".into(), coulomb);
    let path = dir.join("hidden_fr3.toml");
    std::fs::write(&path, toml::to_string(&preset).unwrap()).unwrap();
    path.display().to_string()
}

fn bench(c: &mut Criterion) {
    let dir = std::env::temp_dir().join(format!("spg-bench-identify-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let hidden =
        Scene::from_text(dir.join("hidden.toml"), &slowed_scene(&hidden_preset(&dir))).unwrap();
    let options = RunOptions {
        out: dir.clone(),
        record: true,
        ..RunOptions::default()
    };
    write_run(&hidden, &options, &mut |_, _| {}, &AtomicBool::new(false)).unwrap();
    let records = [RobotRecord::load(&dir.join("hidden.rrd"), true).unwrap()];
    let span = records[0].times.last().unwrap() - records[0].times[0];
    assert!(span >= DURATION - 0.1, "the recording spans {span} s");
    let stock = Scene::from_text(dir.join("stock.toml"), &slowed_scene("franka")).unwrap();
    let options = Options {
        params: vec![Parameter::Armature, Parameter::Coulomb],
        ..Options::default()
    };

    let mut group = c.benchmark_group("identify");
    group.sample_size(10);
    group.measurement_time(std::time::Duration::from_secs(300));
    group.bench_function("fr3_60s_armature_coulomb", |b| {
        b.iter(|| {
            let id = identify(&stock, &records, &options).unwrap();
            assert!(id.improvement() > 3.0, "{}", id.describe());
            id
        })
    });
    group.finish();
    std::fs::remove_dir_all(&dir).unwrap();
}

criterion_group!(benches, bench);
criterion_main!(benches);
