//! `spg replay`: a run replayed on the scene's simulated robot. A run of the simulator replays
//! to no difference at all, open loop and closed loop (the engine is deterministic); what is not
//! a robot's run, or no longer matches its scene, is refused naming the file, field and reason,
//! and writes nothing. (Replays of real robots' runs: `franka_sim.rs`, over FCI.)

mod common;

use std::path::Path;

use common::*;

/// `spg run` of the FR3 press (its `franka` robot: delays, drives, friction, sensing) for
/// `seconds`, into `dir`; returns the recording.
fn run_press(dir: &Path, seconds: f64) -> std::path::PathBuf {
    let o = spg(&[
        "run",
        "scenes/fr3/press_circle.toml",
        "--duration",
        &seconds.to_string(),
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    dir.join("press_circle.rrd")
}

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The largest of a comparison's differences (q, q̇, h_s; RMS and largest).
fn largest_difference(c: &serde_json::Value) -> f64 {
    let mut largest = 0.0f64;
    for signal in ["q", "qdot", "h_s"] {
        for what in ["rms", "max"] {
            for v in c[signal][what].as_array().unwrap() {
                largest = largest.max(v.as_f64().unwrap());
            }
        }
    }
    largest
}

#[test]
fn a_simulated_run_replays_to_no_difference_open_and_closed_loop() {
    let dir = temp_dir("replay-self");
    let rrd = run_press(&dir, 1.5);
    let summary = json(&dir.join("press_circle.summary.json"));
    assert_eq!(summary["simulated"], true);
    assert_eq!(summary["joints"].as_array().unwrap().len(), 7);
    for (mode, stem) in [("open", "replay"), ("closed", "replay_closed")] {
        let o = spg(&[
            "replay",
            rrd.to_str().unwrap(),
            "--self-check",
            "--mode",
            mode,
            "--plot",
        ]);
        assert!(o.status.success(), "{mode}: {}", stderr(&o));
        let c = json(&dir.join(format!("press_circle.{stem}.json")));
        // Every step compared (one per SPG period of the run), and the tool touched the table:
        // the replay reproduced the contact too.
        assert_eq!(
            c["steps"].as_u64().unwrap(),
            summary["steps"].as_u64().unwrap(),
            "{mode}"
        );
        assert!(
            c["simulation_max_contact_force"].as_f64().unwrap() > 5.0,
            "{mode}: {c}"
        );
        assert_eq!(largest_difference(&c), 0.0, "{mode}: {c}");
        for ext in ["rrd", "rbl", "png"] {
            let f = dir.join(format!("press_circle.{stem}.{ext}"));
            assert!(f.metadata().unwrap().len() > 0, "{}", f.display());
        }
        let series =
            spg_record::read_series(&dir.join(format!("press_circle.{stem}.rrd"))).unwrap();
        assert_eq!(
            series["/replay/q/j4"].rows.len() as u64,
            c["steps"].as_u64().unwrap()
        );
        assert_eq!(
            series["/replay/q/j4"].rows[0].len(),
            2,
            "robot and simulation"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn what_is_no_robots_run_or_no_longer_its_scene_is_refused_and_nothing_is_written() {
    let dir = temp_dir("replay-refused");
    let rrd = run_press(&dir, 0.2);
    let rrd_arg = rrd.to_str().unwrap();
    let replays = |dir: &Path| {
        std::fs::read_dir(dir)
            .unwrap()
            .filter(|e| {
                let name = e.as_ref().unwrap().file_name();
                name.to_string_lossy().contains("replay")
            })
            .count()
    };
    // A run of the simulation is not a robot's.
    let o = spg(&["replay", rrd_arg]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("press_circle.summary.json") && e.contains("a run of the simulation"),
        "{e}"
    );
    assert!(e.contains("--self-check"), "{e}");
    assert_eq!(replays(&dir), 0);

    // The same run as a robot's (its summary saying so), against a scene of another robot.
    let summary_path = dir.join("press_circle.summary.json");
    let mut summary = json(&summary_path);
    summary["simulated"] = serde_json::Value::Bool(false);
    summary["robot"] = "franka://192.0.2.1".into();
    std::fs::write(&summary_path, summary.to_string()).unwrap();
    let o = spg(&["replay", rrd_arg, "--scene", "scenes/table1_c.toml"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("table1_c.toml") && e.contains("joints differs") && e.contains("joint1"),
        "{e}"
    );
    // Its own scene with another SPG period.
    let text = scene_text("fr3/press_circle.toml");
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("dt ="))
        .expect("the scene sets spg.dt");
    let other_dt = write_scene(&dir, "other_dt.toml", &text.replacen(line, "dt = 0.004", 1));
    let o = spg(&["replay", rrd_arg, "--scene", &other_dt]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("spg.dt differs") && e.contains("0.004"), "{e}");
    assert_eq!(replays(&dir), 0);
    // As a robot's run it replays on its own scene (the simulator's own data: no difference).
    let o = spg(&["replay", rrd_arg, "--no-record"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("franka://192.0.2.1"));
    assert_eq!(
        largest_difference(&json(&dir.join("press_circle.replay.json"))),
        0.0
    );

    // A summary of a run recorded before runs logged their joints.
    let mut old = summary.clone();
    old.as_object_mut().unwrap().remove("joints");
    std::fs::write(&summary_path, old.to_string()).unwrap();
    let e = stderr(&spg(&["replay", rrd_arg]));
    assert!(
        e.contains("press_circle.summary.json: joints: missing"),
        "{e}"
    );
    // A summary that is not one; a file that is neither; a recording without its summary.
    std::fs::write(&summary_path, "{ not json").unwrap();
    let e = stderr(&spg(&["replay", summary_path.to_str().unwrap()]));
    assert!(
        e.contains("press_circle.summary.json: not a run's summary"),
        "{e}"
    );
    let e = stderr(&spg(&["replay", "scenes/fr3/press_circle.toml"]));
    assert!(e.contains("give a run's recording"), "{e}");
    std::fs::remove_file(&summary_path).unwrap();
    let e = stderr(&spg(&["replay", rrd_arg]));
    assert!(e.contains("the run's summary is not there"), "{e}");
    // The replay's earlier output is untouched by the failures.
    assert_eq!(replays(&dir), 1, "only the successful replay's comparison");
    std::fs::remove_dir_all(&dir).unwrap();
}
