//! Bad scenes fail with the file, the key (and line) and the reason, and write nothing.

mod common;

use common::*;

/// Runs `spg run` on a variant of table1_c and expects a failure mentioning `expected`.
fn fails(name: &str, edit: impl Fn(String) -> String, expected: &[&str]) {
    let dir = temp_dir(name);
    let scene = write_scene(
        &dir,
        &format!("{name}.toml"),
        &edit(scene_text("table1_c.toml")),
    );
    let out = dir.join("out");
    for command in ["run", "check"] {
        let mut args = vec![command, scene.as_str()];
        if command == "run" {
            args.extend(["--out", out.to_str().unwrap(), "--quiet"]);
        }
        let o = spg(&args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{name}: `spg {command}` must fail");
        assert!(
            err.contains(&scene),
            "{name}: the message names the file: {err}"
        );
        for e in expected {
            assert!(err.contains(e), "{name}: `{e}` not in: {err}");
        }
    }
    assert!(!out.exists(), "{name}: nothing written");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn malformed_toml_names_the_line() {
    let text = scene_text("table1_c.toml");
    let line = text
        .lines()
        .position(|l| l.starts_with("rho = 0.01"))
        .unwrap()
        + 1;
    let at = format!(".toml:{line}: ");
    fails(
        "malformed",
        |s| s.edit("rho = 0.01", "rho = = 0.01"),
        &[&at],
    );
}

#[test]
fn unknown_keys_are_refused() {
    fails(
        "unknown_key",
        |s| s.edit("rho = 0.01", "rho = 0.01\nrhoo = 0.02"),
        &["spg", "unknown field `rhoo`"],
    );
    fails(
        "unknown_task_key",
        |s| s.edit("gain = 0.5", "gain = 0.5\nweight = 2"),
        &["levels[4].tasks[0]", "unknown field `weight`"],
    );
}

#[test]
fn wrong_lengths_name_the_key() {
    fails(
        "short_q0",
        |s| {
            s.edit(
                "q0 = [0.0, 0.45, 0.0, -1.85, 0.0, 0.8416, 0.0]",
                "q0 = [0.0, 0.45, 0.0]",
            )
        },
        &["robot.q0", "expected 7 values, got 3"],
    );
    fails(
        "short_bounds",
        |s| s.edit("lower = [10.0, -10.0, -10.0]", "lower = [10.0, -10.0]"),
        &[
            "levels[2].tasks[0]",
            "bounds have 2 values, the task has 3 rows",
        ],
    );
}

#[test]
fn inconsistent_bounds_are_refused() {
    fails(
        "crossed",
        |s| s.edit("upper = [10.0, 10.0, 10.0]", "upper = [10.0, -20.0, 10.0]"),
        &[
            "levels[2].tasks[0]",
            "lower bound -10 exceeds upper bound -20 in row 1",
        ],
    );
}

#[test]
fn unknown_frames_and_links_are_named() {
    fails(
        "frame",
        |s| {
            s.edit(
                "name = \"wrench\"\ntype = \"wrench\"",
                "name = \"wrench\"\ntype = \"wrench\"\nframe = \"hand\"",
            )
        },
        &["levels[2].tasks[0].frame", "no frame 'hand'"],
    );
    fails(
        "tip",
        |s| s.edit("tip = \"tool_tip\"", "tip = \"gripper\""),
        &["robot.urdf", "no link named 'gripper'"],
    );
}

#[test]
fn missing_or_broken_urdfs_are_named() {
    fails(
        "missing_urdf",
        |s| s.edit("lbr4.urdf\"", "nothere.urdf\""),
        &["robot.urdf", "nothere.urdf: cannot read URDF"],
    );
    let dir = temp_dir("broken_urdf_file");
    let broken = dir.join("broken.urdf");
    std::fs::write(&broken, "<robot name='x'><link name='a'>").unwrap();
    let b = broken.display().to_string();
    fails(
        "broken_urdf",
        move |s| {
            let start = s.find("urdf = \"").unwrap();
            let end = s[start..].find('\n').unwrap() + start;
            format!("{}urdf = \"{b}\"{}", &s[..start], &s[end..])
        },
        &["robot.urdf", "broken.urdf: cannot read URDF"],
    );
}

#[test]
fn non_positive_settings_are_refused() {
    fails(
        "stiffness",
        |s| s.edit("stiffness = 200.0", "stiffness = 0.0"),
        &["robot.stiffness[0]", "must be positive"],
    );
    fails(
        "dt",
        |s| s.edit("dt = 0.002", "dt = -0.002"),
        &["spg.dt", "must be positive"],
    );
    fails(
        "nan",
        |s| s.edit("rho = 0.01", "rho = nan"),
        &["spg.rho", "must be positive and finite, got NaN"],
    );
    fails(
        "solver_iterations",
        |s| s.edit("substeps = 1", "substeps = 1\nsolver_iterations = 0"),
        &["run.solver_iterations", "must be at least 1"],
    );
    fails(
        "joint_drive",
        |s| s.edit("substeps = 1", "substeps = 1\njoint_drive = \"springs\""),
        &["run", "unknown variant `springs`", "spring", "motor"],
    );
}

#[test]
fn task_parameters_belong_to_their_type() {
    fails(
        "joint_axes",
        |s| {
            s.edit(
                "type = \"joint_position\"",
                "type = \"joint_position\"\naxes = [\"x\"]",
            )
        },
        &[
            "levels[4].tasks[0]",
            "unknown field `axes`, expected `joints` or `subspace`",
        ],
    );
    fails(
        "unknown_type",
        |s| s.edit("type = \"joint_position\"", "type = \"joint_velocity\""),
        &["levels[4].tasks[0]", "unknown variant `joint_velocity`"],
    );
    fails(
        "unknown_obstacle",
        |s| {
            s.edit(
                "type = \"joint_position\"\ntarget = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]",
                "type = \"distance\"\nframe = \"tool\"\nobstacle = \"wall\"\nlower = [0.01]",
            )
        },
        &["levels[4].tasks[0].obstacle", "no obstacle named 'wall'"],
    );
    fails(
        "bad_pseudoinverse",
        |s| {
            s.edit(
                "type = \"wrench\"",
                "type = \"wrench\"\npseudoinverse = \"khatib\"",
            )
        },
        &["levels[2].tasks[0]", "unknown variant `khatib`"],
    );
}
