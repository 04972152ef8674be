//! The approach before the run: the touchdown the surface's law predicts from how the arm comes
//! (`spg_workbench::touchdown`), beside the one measured, in `spg check` and the summary; a
//! scene's `touchdown_limit` refused by the check, flagged by the run.

mod common;

use common::*;
use spg_workbench::scene::Scene;
use spg_workbench::touchdown::Forecast;

/// How far the one-line model may be from rapier's touchdown. Measured: FR3 press on the table
/// 19.9 N predicted against 17.8 N (+12 %: the model's set-point is held, the SPG's is not, and
/// the FR3's friction holds the arm before the model's full dry friction does), on the foam pad
/// 8.1 against 7.7 N, Table I c 20.9 against 22.1 N.
const PREDICTION_TOLERANCE: f64 = 0.15;

#[test]
fn the_predicted_touchdown_is_the_measured_one_within_fifteen_percent() {
    for scene in [
        "fr3/press_circle.toml",
        "fr3/press_foam.toml",
        "table1_c.toml",
    ] {
        let scene = Scene::load(root().join("scenes").join(scene)).unwrap();
        let forecast = Forecast::of(&scene).unwrap();
        let d = forecast
            .touchdowns
            .iter()
            .find(|d| d.predicted_peak.is_some())
            .unwrap_or_else(|| panic!("{}: a touch of a surface", scene.name));
        let predicted = d.predicted_peak.unwrap();
        println!(
            "{}: {} (simulated to {:.2} s)",
            scene.name,
            d.describe(),
            forecast.simulated
        );
        assert!(
            d.approach.speed > 0.005 && d.approach.mass > 1.0 && d.approach.push > 0.0,
            "{}: the arm comes down pressing: {:?}",
            scene.name,
            d.approach
        );
        assert!(
            (predicted - d.measured_peak).abs() <= PREDICTION_TOLERANCE * d.measured_peak,
            "{}: {predicted} N predicted, {} N measured",
            scene.name,
            d.measured_peak
        );
        // The check stops the simulation once the touches are known.
        assert!(
            forecast.simulated < scene.file.run.duration,
            "{}: simulated {} s",
            scene.name,
            forecast.simulated
        );
    }
}

#[test]
fn a_touchdown_limit_is_enforced_by_the_check_and_flagged_by_the_run() {
    let dir = temp_dir("touchdown_limit");
    let text = scene_text("fr3/press_circle.toml");
    let limited = |limit: f64| {
        text.edit(
            "material = \"table\"",
            &format!("material = \"table\"\ntouchdown_limit = {limit}"),
        )
    };
    // 19.9 N predicted, 17.8 N measured: a limit of 15 N is passed.
    let strict = write_scene(&dir, "strict.toml", &limited(15.0));
    let out = spg(&["check", &strict]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "the check refuses: {err}");
    for expected in [
        strict.as_str(),
        "obstacles[0].touchdown_limit",
        "'table'",
        "passes the limit of 15.0 N",
        "predicted",
    ] {
        assert!(err.contains(expected), "`{expected}` not in: {err}");
    }
    let ample = write_scene(&dir, "ample.toml", &limited(30.0));
    let out = spg(&["check", &ample]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{said}");
    assert!(
        said.contains("touchdown on 'table'") && said.contains("limit 30.0 N"),
        "{said}"
    );
    // The run measures and flags it in its summary.
    let short = write_scene(&dir, "short.toml", &with_duration(&limited(15.0), 1.5));
    let outdir = dir.join("out");
    let out = spg(&["run", &short, "--out", outdir.to_str().unwrap()]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{said}");
    assert!(said.contains("OVER its limit of 15.0 N"), "{said}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(outdir.join("short.summary.json")).unwrap())
            .unwrap();
    let touchdown = &summary["touchdowns"][0];
    assert_eq!(touchdown["obstacle"], "table");
    assert_eq!(touchdown["limit"], 15.0);
    assert!(
        touchdown["measured_peak"].as_f64().unwrap() > 15.0,
        "{touchdown}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
