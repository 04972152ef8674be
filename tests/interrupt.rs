//! `spg run` interrupted: SIGINT stops the loop at the next SPG step, the run writes what it
//! reached as `<scene>.interrupted.*` and exits with 130; the previous complete outputs are left
//! as they were; a second SIGINT exits at once.

mod common;

use std::path::Path;
use std::process::{Child, Command};
use std::time::Duration;

use common::*;

fn start(scene: &str, out: &Path) -> Child {
    spawn_spg(&["run", scene, "--out", out.to_str().unwrap(), "--quiet"])
}

/// SIGINT to the child, through the shell's own `kill` (no procps needed). False when the
/// child is gone already.
fn signal(child: &Child) -> bool {
    Command::new("sh")
        .args(["-c", &format!("kill -INT {} 2>/dev/null", child.id())])
        .status()
        .unwrap()
        .success()
}

#[test]
fn an_interrupted_run_keeps_the_previous_outputs_and_writes_what_it_reached() {
    let dir = temp_dir("interrupt");
    let out = dir.join("out");
    let name = "long";
    let scene = write_scene(&dir, "long.toml", &scene_text("table1_c.toml"));
    // A complete (short) run first: the outputs a user already has.
    let o = spg(&[
        "run",
        &scene,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--duration",
        "0.5",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let previous: Vec<(String, Vec<u8>)> = ["rrd", "rbl", "summary.json"]
        .iter()
        .map(|ext| {
            let p = out.join(format!("{name}.{ext}"));
            (p.display().to_string(), std::fs::read(&p).unwrap())
        })
        .collect();

    // The full 55 s run, interrupted about a second into its loop.
    let child = start(&scene, &out);
    wait_for_start(&out, name);
    std::thread::sleep(Duration::from_millis(1000));
    assert!(signal(&child), "the run was still going");
    let o = wait_within(child, Duration::from_secs(120), "the interrupted run");
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    for (path, bytes) in &previous {
        assert!(
            std::fs::read(path).unwrap() == *bytes,
            "{path} was changed by the interrupted run"
        );
    }
    let summary: serde_json::Value = serde_json::from_slice(
        &std::fs::read(out.join(format!("{name}.interrupted.summary.json"))).unwrap(),
    )
    .unwrap();
    assert_eq!(summary["interrupted"], true);
    let reached = summary["duration"].as_f64().unwrap();
    let steps = summary["steps"].as_u64().unwrap() as usize;
    assert!(reached > 0.0 && reached < 55.0, "reached {reached} s");
    let series = spg_record::read_series(&out.join(format!("{name}.interrupted.rrd"))).unwrap();
    assert_eq!(
        series["/plots/tank"].rows.len(),
        steps,
        "the partial recording holds every step up to the time reached"
    );
    assert!(out.join(format!("{name}.interrupted.rbl")).exists());
    let leftovers: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".partial."))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    // Two interrupts: out at once (should the first have finished the outputs already, the
    // second finds nobody; the exit code is 130 either way).
    let child = start(&scene, &out);
    wait_for_start(&out, name);
    assert!(signal(&child));
    std::thread::sleep(Duration::from_millis(20));
    signal(&child);
    let o = wait_within(child, Duration::from_secs(30), "the interrupted run");
    assert_eq!(o.status.code(), Some(130));
    for (path, bytes) in &previous {
        assert!(std::fs::read(path).unwrap() == *bytes, "{path} changed");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
