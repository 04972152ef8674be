//! The simulated robot as real IFC robots are (`[robot.ifc]`): the shipped scenes run their
//! robot's preset; a preset on the wrong arm, and a law the check finds unstable, are said before
//! anything runs; an unstable run stops cleanly and keeps its record; the estimate `h_s` against
//! the true force on each preset.

mod common;

use common::*;
use spg_sim::Law;
use spg_workbench::scene::Scene;

fn load(name: &str, text: &str) -> (Scene, std::path::PathBuf) {
    let dir = temp_dir(name);
    let path = write_scene(&dir, "scene.toml", text);
    (Scene::load(&path).unwrap(), dir)
}

#[test]
fn the_shipped_scenes_run_their_robots_preset() {
    let (lbr, dir) = load("ifc-lbr", &scene_text("table1_c.toml"));
    let Law::Discrete(law) = &lbr.sim.ifc.law else {
        panic!("the LBR-IV scenes name the lbr preset's discrete law");
    };
    assert_eq!((law.rate_hz, law.delay_cycles), (3000.0, 1));
    assert_eq!(law.setpoint_latency, 0.001);
    assert!(
        (lbr.sim.dt - 1.0 / 3000.0).abs() < 1e-15,
        "physics at the controller's cycle"
    );
    assert_eq!(lbr.sim.ifc.armature.len(), 7);
    std::fs::remove_dir_all(dir).unwrap();

    let (fr3, dir) = load("ifc-fr3", &scene_text("fr3/press_circle.toml"));
    let Law::Discrete(law) = &fr3.sim.ifc.law else {
        panic!("the FR3 scenes name the franka preset's discrete law");
    };
    assert_eq!((law.rate_hz, law.delay_cycles), (1000.0, 1));
    assert_eq!(law.torque_rate_limit, Some(1000.0));
    assert_eq!(fr3.sim.dt, 0.001);
    // The preset file is the one source (the MuJoCo models read it too).
    let file = std::fs::read_to_string(root().join("assets/ifc/franka.toml")).unwrap();
    assert!(file.contains("0.605721456"));
    assert_eq!(fr3.sim.ifc.armature[0], 0.605721456);
    assert_eq!(fr3.sim.ifc.sensing.max_lost_cycles, 20);
    // Both robots' laws are stable with the scenes' gains, with margin.
    for scene in [&lbr, &fr3] {
        assert!(
            scene.ifc_warnings().is_empty(),
            "{:?}",
            scene.ifc_warnings()
        );
    }
    std::fs::remove_dir_all(dir).unwrap();

    // A scene that names no preset gets the ideal robot.
    let text = scene_text("table1_c.toml");
    let line = text.lines().find(|l| l.starts_with("preset =")).unwrap();
    let (ideal, dir) = load("ifc-none", &text.replace(line, ""));
    assert_eq!(ideal.sim.ifc.law, Law::Implicit);
    assert!(ideal.sim.ifc.armature.iter().all(|a| *a == 0.0));
    assert_eq!(ideal.sim.dt, 0.001);
    assert!(
        ideal.ifc_stability().is_none(),
        "the implicit law needs no check"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

/// The number `NAME = value` of a Python file (a module constant).
fn python_constant(text: &str, name: &str) -> f64 {
    let line = text
        .lines()
        .find(|l| l.starts_with(&format!("{name} = ")))
        .unwrap_or_else(|| panic!("no `{name} = …` line"));
    line[name.len() + 3..].trim().parse().unwrap()
}

#[test]
fn the_mujoco_models_tables_yield_as_the_simulated_ones() {
    // The MuJoCo models' obstacles (`assets/ifc_preset.py`, `obstacle_contact`) take the time
    // constant over which the workbench's rapier contact pulls a penetration out, from rapier's
    // softness numbers written there: the same numbers as the simulation's, so the time constant
    // the models compute is the simulation's, at both robots' physics steps.
    let text = std::fs::read_to_string(root().join("assets/ifc_preset.py")).unwrap();
    let hz = python_constant(&text, "RAPIER_STATIC_CONTACT_HZ");
    let zeta = python_constant(&text, "RAPIER_STATIC_CONTACT_DAMPING_RATIO");
    for (scene, expected_ms) in [("fr3/press_circle.toml", 54.05), ("table1_c.toml", 53.4)] {
        let (scene, dir) = load("ifc-contact", &scene_text(scene));
        let h = scene.sim.dt / scene.sim.substeps as f64;
        let w = 2.0 * std::f64::consts::PI * hz;
        let python = (h * w + 2.0 * zeta) / w;
        let simulated = scene.sim.obstacle_contact_time_constant();
        assert!(
            (python - simulated).abs() < 1e-6 * simulated,
            "assets/ifc_preset.py: {python} s, the simulation: {simulated} s"
        );
        assert!(
            (simulated * 1e3 - expected_ms).abs() < 0.05,
            "{simulated} s"
        );
        std::fs::remove_dir_all(dir).unwrap();
    }
}

#[test]
fn a_preset_on_an_arm_of_another_joint_count_is_refused_naming_it() {
    // A six-joint arm: the FR3 with its last joint fixed.
    let dir = temp_dir("ifc-six");
    let urdf = std::fs::read_to_string(root().join("assets/fr3/fr3.urdf")).unwrap();
    let at = urdf
        .find("<joint name=\"joint7\" type=\"revolute\">")
        .unwrap();
    let six = format!(
        "{}<joint name=\"joint7\" type=\"fixed\">{}",
        &urdf[..at],
        &urdf[at + "<joint name=\"joint7\" type=\"revolute\">".len()..]
    );
    std::fs::write(dir.join("six.urdf"), six).unwrap();
    let text = scene_text("fr3/press_circle.toml")
        .edit(
            &format!(
                "urdf = \"{}\"",
                root().join("assets/fr3/fr3.urdf").display()
            ),
            "urdf = \"six.urdf\"",
        )
        .edit(
            "q0 = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]",
            "q0 = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796]",
        );
    let path = write_scene(&dir, "six.toml", &text);
    let err = Scene::load(&path).err().expect("refused").to_string();
    assert!(err.contains("robot.ifc.armature"), "{err}");
    assert!(err.contains("'franka' preset"), "{err}");
    assert!(err.contains("expected 6 values"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// Table I c on the ideal light arm with a 1 kHz law one cycle late (no rotor inertia).
fn late_light_arm() -> String {
    with_duration(&scene_text("table1_c.toml"), 3.0).edit(
        "preset = \"lbr\"",
        "preset = \"ideal\"\nlaw = \"discrete\"\nrate_hz = 1000.0\ndelay_cycles = 1",
    )
}

#[test]
fn the_check_flags_the_light_arm_one_cycle_late_and_its_run_stops_cleanly() {
    let (scene, dir) = load("ifc-late", &late_light_arm());
    let warnings = scene.ifc_warnings();
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("is unstable") && w.contains("joint '")),
        "{warnings:?}"
    );
    let path = scene.path.display().to_string();
    let check = spg(&["check", &path]);
    let said = String::from_utf8_lossy(&check.stdout);
    assert!(
        check.status.success() && said.contains("warning:") && said.contains("unstable"),
        "{said}"
    );
    // The run: the robot stops itself, the error names it, what was recorded is kept, nothing
    // non-finite in the outputs.
    let out = dir.join("out");
    let run = spg(&["run", &path, "--out", out.to_str().unwrap(), "--quiet"]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{err}");
    assert!(err.contains("joint_velocity_violation"), "{err}");
    assert!(err.contains("what the run recorded is kept"), "{err}");
    let summary = std::fs::read_to_string(out.join("scene.interrupted.summary.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&summary).unwrap();
    assert!(
        json["robot_error"]
            .as_str()
            .unwrap()
            .contains("joint_velocity_violation")
    );
    // serde writes a non-finite number as null: every number of the run's results is one.
    for key in [
        "max_abs_tau_s",
        "max_abs_h_s",
        "max_abs_contact",
        "min_tank_energy",
        "ifc_energy",
    ] {
        let values = json[key].as_array().unwrap();
        assert!(
            values
                .iter()
                .all(|v| v.as_f64().is_some_and(f64::is_finite)),
            "{key}: {values:?}"
        );
    }
    spg_record::read_contents(&out.join("scene.interrupted.rrd")).unwrap();
    assert!(
        !out.join("scene.rrd").exists(),
        "no complete outputs claimed"
    );
    std::fs::remove_dir_all(dir).unwrap();
}

#[test]
fn with_the_presets_rotor_inertia_the_late_law_runs() {
    let text = late_light_arm().edit(
        "delay_cycles = 1",
        "delay_cycles = 1\narmature = [0.6, 0.6, 0.46, 0.46, 0.21, 0.21, 0.21]",
    );
    let (scene, dir) = load("ifc-late-armature", &text);
    assert!(
        scene.ifc_warnings().is_empty(),
        "{:?}",
        scene.ifc_warnings()
    );
    let stats =
        spg_workbench::runner::run(&scene, None, &mut [], |_, _| {}).expect("it runs to its end");
    assert_eq!(stats.fallbacks, 0);
    std::fs::remove_dir_all(dir).unwrap();
}
