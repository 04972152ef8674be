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
        &["levels[4].tasks[0].weight", "unknown key `weight`"],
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
            "levels[4].tasks[0].axes",
            "`axes` is not a key of a `joint_position` task, which takes `joints`, `subspace`",
        ],
    );
    fails(
        "unknown_type",
        |s| s.edit("type = \"joint_position\"", "type = \"joint_velocity\""),
        &[
            "levels[4].tasks[0].type",
            "unknown variant `joint_velocity`",
        ],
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
        &[
            "levels[2].tasks[0].pseudoinverse",
            "unknown variant `khatib`",
        ],
    );
}

/// A scene whose last level holds one task of each type, each reached at `levels[4].tasks[K]`.
fn one_task_of_each_type(s: String) -> String {
    s.edit(
        "name = \"posture\"\ntype = \"joint_position\"",
        "name = \"torque_rows\"\ntype = \"joint_torque\"\nupper = [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]\n\n\
         [[levels.tasks]]\nname = \"pose\"\ntype = \"cartesian_pose\"\naxes = [\"x\"]\n\
         target = [0.5]\n\n\
         [[levels.tasks]]\nname = \"push\"\ntype = \"wrench\"\nupper = [20.0, 20.0, 20.0, 20.0, 20.0, 20.0]\n\n\
         [[levels.tasks]]\nname = \"clearance\"\ntype = \"distance\"\nframe = \"tool\"\nobstacle = \"obstacle\"\n\
         lower = [0.001]\n\n\
         [[levels.tasks]]\nname = \"posture\"\ntype = \"joint_position\"",
    )
}

#[test]
fn every_task_key_error_names_its_full_path() {
    // (task, its index in the last level, a key line added right after its `type`, the path the
    // error must name, a fragment of the reason). Per task type: a wrong type, a wrong length, an
    // unknown variant, an unknown key, a key of another task type.
    let cases: &[(&str, usize, &str, &str, &str)] = &[
        (
            "torque_rows",
            0,
            "joints = \"all\"",
            "levels[4].tasks[0].joints",
            "invalid type",
        ),
        (
            "torque_rows",
            0,
            "subspace = [1.0]",
            "levels[4].tasks[0].subspace",
            "invalid type",
        ),
        (
            "torque_rows",
            0,
            "frame = \"tool\"",
            "levels[4].tasks[0].frame",
            "not a key of a `joint_torque` task",
        ),
        (
            "pose",
            1,
            "task_frame_rpy_deg = [0.0, 90.0]",
            "levels[4].tasks[1].task_frame_rpy_deg",
            "invalid length 2",
        ),
        (
            "pose",
            1,
            "frame = 7",
            "levels[4].tasks[1].frame",
            "invalid type",
        ),
        (
            "pose",
            1,
            "orientation = [0.0, 0.0, 1.0]",
            "levels[4].tasks[1].orientation",
            "invalid length 3",
        ),
        (
            "pose",
            1,
            "orientation = [0.0, 0.0, 0.0, 1.0, 0.0]",
            "levels[4].tasks[1].orientation",
            "invalid length 5",
        ),
        (
            "pose",
            1,
            "colour = \"red\"",
            "levels[4].tasks[1].colour",
            "unknown key `colour`",
        ),
        (
            "pose",
            1,
            "pseudoinverse = \"moore_penrose\"",
            "levels[4].tasks[1].pseudoinverse",
            "not a key of a `cartesian_pose` task",
        ),
        (
            "push",
            2,
            "pseudoinverse = \"khatib\"",
            "levels[4].tasks[2].pseudoinverse",
            "unknown variant `khatib`",
        ),
        (
            "push",
            2,
            "task_frame_rpy_deg = [0.0, 90.0, 0.0, 1.0]",
            "levels[4].tasks[2].task_frame_rpy_deg",
            "invalid length 4",
        ),
        (
            "push",
            2,
            "axes = [\"w\"]",
            "levels[4].tasks[2].axes",
            "unknown variant `w`",
        ),
        (
            "push",
            2,
            "obstacle = \"table\"",
            "levels[4].tasks[2].obstacle",
            "not a key of a `wrench` task",
        ),
        (
            "clearance",
            3,
            "robot = \"both\"",
            "levels[4].tasks[3].robot",
            "unknown variant `both`",
        ),
        (
            "clearance",
            3,
            "robot = 7",
            "levels[4].tasks[3].robot",
            "wanted string",
        ),
        (
            "clearance",
            3,
            "axes = [\"x\"]",
            "levels[4].tasks[3].axes",
            "not a key of a `distance` task",
        ),
        (
            "posture",
            4,
            "joints = [0, 1.5]",
            "levels[4].tasks[4].joints",
            "invalid type",
        ),
        (
            "torque_rows",
            0,
            "gain = \"high\"",
            "levels[4].tasks[0].gain",
            "a number, or a list",
        ),
        (
            "posture",
            4,
            "feed_forward = 1",
            "levels[4].tasks[4].feed_forward",
            "invalid type",
        ),
        (
            "posture",
            4,
            "type2 = 1",
            "levels[4].tasks[4].type2",
            "unknown key `type2`",
        ),
    ];
    for &(task, _, line, path, reason) in cases {
        let name = format!("key_{}", path.replace(['[', ']', '.'], "_"));
        let type_line = match task {
            "torque_rows" => "type = \"joint_torque\"",
            "pose" => "type = \"cartesian_pose\"",
            "push" => "type = \"wrench\"",
            "clearance" => "type = \"distance\"",
            _ => "type = \"joint_position\"",
        };
        let anchor = format!("name = \"{task}\"\n{type_line}");
        fails(
            &name,
            |s| {
                let s = one_task_of_each_type(s);
                let with = anchor.replacen(type_line, &format!("{type_line}\n{line}"), 1);
                s.edit(&anchor, &with)
            },
            &[path, reason],
        );
    }
}

#[test]
fn every_bound_key_error_names_its_full_path() {
    // The circle of Table I c's position task (levels[3].tasks[0]).
    let circle = "u = [1.0, 0.0]";
    for (from, to, path, reason) in [
        (
            circle,
            "u = \"x\"",
            "levels[3].tasks[0].target.circle.u",
            "invalid type",
        ),
        (
            circle,
            "u = [1.0, 0.0], w = [1.0]",
            "levels[3].tasks[0].target.circle.w",
            "unknown field `w`",
        ),
        (
            "radius = 0.08",
            "radius = [0.08]",
            "levels[3].tasks[0].target.circle.radius",
            "invalid type",
        ),
        (
            "circle = {",
            "spiral = {",
            "levels[3].tasks[0].target.spiral",
            "unknown trajectory `spiral`",
        ),
        (
            "gain = 10.0\n\n# 5",
            "gain = [10.0, \"x\"]\n\n# 5",
            "levels[3].tasks[0].gain[1]",
            "invalid type",
        ),
    ] {
        let name = format!("bound_{}", path.replace(['[', ']', '.'], "_"));
        fails(&name, |s| s.edit(from, to), &[path, reason]);
    }
    // A ramp and waypoints on the torque limits' lower bound (levels[0].tasks[0]).
    let lower = "lower = [-50.0, -50.0, -50.0, -50.0, -50.0, -50.0, -50.0]";
    for (to, path, reason) in [
        (
            "lower = { ramp = { from = [0.0], to = [1.0], t0 = 0.0 } }",
            "levels[0].tasks[0].lower.ramp",
            "missing field `t1`",
        ),
        (
            "lower = { ramp = { from = \"a\", to = [1.0], t0 = 0.0, t1 = 1.0 } }",
            "levels[0].tasks[0].lower.ramp.from",
            "invalid type",
        ),
        (
            "lower = { waypoints = { times = [0.0], points = [[1.0], \"p\"] } }",
            "levels[0].tasks[0].lower.waypoints.points[1]",
            "invalid type",
        ),
        (
            "lower = \"start\"",
            "levels[0].tasks[0].lower",
            "unknown bound 'start'",
        ),
        (
            "lower = [-50.0, \"a\"]",
            "levels[0].tasks[0].lower[1]",
            "invalid type",
        ),
    ] {
        let name = format!("bound_{}", path.replace(['[', ']', '.'], "_"));
        fails(&name, |s| s.edit(lower, to), &[path, reason]);
    }
}

#[test]
fn robot_ifc_mistakes_name_their_key() {
    let preset = "preset = \"lbr\"";
    fails(
        "ifc_unknown_preset",
        |s| with_preset(&s, "kuka"),
        &["robot.ifc.preset", "no preset 'kuka'", "ideal, franka, lbr"],
    );
    // A preset file (what `spg identify` writes) that is not there, or that names a preset
    // itself instead of giving every key.
    fails(
        "ifc_missing_preset_file",
        |t| t.edit("preset = \"lbr\"", "preset = \"no_such_robot.toml\""),
        &[
            "robot.ifc.preset",
            "no_such_robot.toml: cannot read the preset file",
        ],
    );
    let dir = temp_dir("ifc-preset-file");
    let chained = dir.join("chained.toml");
    std::fs::write(&chained, "preset = \"lbr\"\ncoulomb = 0.5\n").unwrap();
    let chained = chained.display().to_string();
    fails(
        "ifc_chained_preset_file",
        |t| t.edit("preset = \"lbr\"", &format!("preset = \"{chained}\"")),
        &[
            "robot.ifc.preset",
            "chained.toml",
            "it names no preset ('lbr')",
        ],
    );
    std::fs::remove_dir_all(&dir).unwrap();
    fails(
        "ifc_unknown_key",
        |s| s.edit(preset, &format!("{preset}\nrotor_inertia = 0.1")),
        &["robot.ifc", "unknown field `rotor_inertia`"],
    );
    fails(
        "ifc_bad_law",
        |s| s.edit(preset, &format!("{preset}\nlaw = \"explicit\"")),
        &["robot.ifc.law", "unknown variant `explicit`"],
    );
    fails(
        "ifc_rate_not_whole_steps",
        |s| {
            with_physics_dt(
                &s.edit(preset, &format!("{preset}\nrate_hz = 700.0")),
                0.001,
            )
        },
        &["robot.ifc.rate_hz", "not a whole number of physics steps"],
    );
    fails(
        "ifc_negative_friction",
        |s| s.edit(preset, &format!("{preset}\ncoulomb = -0.1")),
        &["robot.ifc.coulomb[0]", "must be ≥ 0"],
    );
    fails(
        "ifc_armature_length",
        |s| s.edit(preset, &format!("{preset}\narmature = [0.1, 0.2]")),
        &["robot.ifc.armature", "expected 7 values"],
    );
    fails(
        "ifc_lost_probability",
        |s| s.edit(preset, &format!("{preset}\nlost_probability = 1.0")),
        &["robot.ifc.lost_probability", "must be in [0, 1)"],
    );
    fails(
        "ifc_discrete_without_rate",
        |s| s.edit(preset, "preset = \"ideal\"\nlaw = \"discrete\""),
        &["robot.ifc.rate_hz", "the discrete law needs its rate"],
    );
    fails(
        "ifc_negative_lowpass",
        |s| s.edit(preset, &format!("{preset}\nlowpass_hz = -5.0")),
        &["robot.ifc.lowpass_hz", "must be positive (0: none)"],
    );
}

#[test]
fn surface_mistakes_name_the_obstacle_and_key() {
    let table = "position = [0.5, -0.1, 0.1668]\nmaterial = \"table\"";
    let plain = "position = [0.5, -0.1, 0.1668]\nfriction = 0.3";
    for (name, keys, expected) in [
        (
            "zero_stiffness",
            "stiffness = 0.0",
            &["obstacles[0].stiffness", "'table'", "must be positive"][..],
        ),
        (
            "negative_stiffness",
            "stiffness = -5e4",
            &["obstacles[0].stiffness", "must be positive"],
        ),
        (
            "damping_ratio_out_of_range",
            "stiffness = 5e4\ndamping_ratio = 1.5",
            &["obstacles[0].damping_ratio", "'table'", "must be in [0, 1]"],
        ),
        (
            "both_dampings",
            "stiffness = 5e4\ndamping = 10.0\ndamping_ratio = 0.1",
            &["obstacles[0].damping_ratio", "not both"],
        ),
        (
            "negative_damping",
            "material = \"foam\"\ndamping = -1.0",
            &["obstacles[0].damping", "non-negative"],
        ),
        (
            "damping_without_surface",
            "damping = 10.0",
            &["obstacles[0].damping", "needs a surface"],
        ),
        (
            "unknown_material",
            "material = \"granite\"",
            &["obstacles[0].material", "no material 'granite'", "foam"],
        ),
        (
            "negative_touchdown_limit",
            "material = \"table\"\ntouchdown_limit = -5.0",
            &["obstacles[0].touchdown_limit", "'table'", "positive force"],
        ),
        (
            "nan_touchdown_limit",
            "material = \"table\"\ntouchdown_limit = nan",
            &["obstacles[0].touchdown_limit", "positive force"],
        ),
    ] {
        fails(
            name,
            |s| s.edit(table, &format!("{plain}\n{keys}")),
            expected,
        );
    }
}

#[test]
fn an_obstacle_move_needs_a_duration_or_a_speed() {
    let event = "[[events]]\nt = 1.0\nobstacle = \"table\"\nposition = [0.5, -0.1, 0.1718]\n";
    for (name, keys, expected) in [
        (
            "move_at_once",
            "",
            &["events[0]", "needs `duration` (s) or `speed`"][..],
        ),
        (
            "move_both",
            "duration = 0.1\nspeed = 0.1\n",
            &["events[0]", "not both"],
        ),
        (
            "move_zero_speed",
            "speed = 0.0\n",
            &["events[0].speed", "must be positive"],
        ),
        (
            "move_negative_duration",
            "duration = -1.0\n",
            &["events[0].duration", "must be positive"],
        ),
    ] {
        fails(
            name,
            |s| s.edit("[run]", &format!("{event}{keys}\n[run]")),
            expected,
        );
    }
}
