//! `spg model` through the real binary.

use std::process::Command;

fn spg(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_spg"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
        .output()
        .expect("spg runs")
}

#[test]
fn json_report_has_the_documented_keys_and_values() {
    let out = spg(&["model", "--json", "--q", "0,0,0,0,0,0,0"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["joints"].as_array().unwrap().len(), 7);
    assert_eq!(v["joints"][3]["name"], "a4");
    let z = v["tip_position"][2].as_f64().unwrap();
    assert!((z - 1.2785).abs() < 1e-12, "{z}");
    assert_eq!(v["tip_quaternion_xyzw"][3].as_f64().unwrap(), 1.0);
    let jac = v["jacobian"].as_array().unwrap();
    assert_eq!(jac.len(), 6);
    assert!(jac.iter().all(|row| row.as_array().unwrap().len() == 7));
    // At the stretched pose A2 moves the tip along +x (axis +y, lever arm +z).
    let d = jac[0][1].as_f64().unwrap();
    assert!((d - (1.2785 - 0.3105)).abs() < 1e-12, "{d}");
}

#[test]
fn text_report_prints_chain_pose_and_jacobian() {
    let out = spg(&["model", "--q=-0.5,0.2,0,1,0,0,0"]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("chain base_link -> tool_tip, 7 joints"),
        "{text}"
    );
    assert!(text.contains("tip quaternion"));
    assert_eq!(
        text.lines()
            .filter(|l| l.trim_start().starts_with('w'))
            .count(),
        3
    );
}

#[test]
fn other_chains_of_the_same_urdf() {
    let out = spg(&[
        "model",
        "assets/lbr4/lbr4.urdf",
        "--tip",
        "link_4",
        "--json",
        "--q",
        "0,0,0,0",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["joints"].as_array().unwrap().len(), 4);
    assert!((v["tip_position"][2].as_f64().unwrap() - 0.7105).abs() < 1e-12);
}

#[test]
fn bad_joint_vectors_and_files_fail_with_a_message() {
    for (args, message) in [
        (
            vec!["model", "--q", "0,0,0"],
            "--q: expected 7 joint values, got 3",
        ),
        (
            vec!["model", "--q", "0,0,0,zero,0,0,0"],
            "--q: value 4 ('zero') is not a number",
        ),
        (
            vec!["model", "--q", "0,0,0,NaN,0,0,0"],
            "--q: value 4 ('NaN') is not finite",
        ),
        (
            vec!["model", "missing.urdf"],
            "missing.urdf: cannot read URDF",
        ),
        (vec!["model", "--tip", "hand"], "no link named 'hand'"),
    ] {
        let out = spg(&args);
        assert!(!out.status.success(), "{args:?} must fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(message), "{args:?}: {err}");
        assert!(out.stdout.is_empty());
    }
}

/// The numbers after `label` on the first line that starts with it (brackets, commas and
/// parentheses read as separators).
fn numbers_after(text: &str, label: &str) -> Vec<f64> {
    let line = text
        .lines()
        .map(str::trim_start)
        .find(|l| l.starts_with(label))
        .unwrap_or_else(|| panic!("no line `{label}` in:\n{text}"));
    line[label.len()..]
        .split(|c: char| c.is_whitespace() || "[](),".contains(c))
        .filter_map(|w| w.parse::<f64>().ok())
        .collect()
}

#[test]
fn the_text_report_prints_the_numbers_of_the_json_report() {
    let q = "--q=0.1,0.2,0.3,-0.4,0.5,0.6,0.7";
    let text = String::from_utf8(spg(&["model", q]).stdout).unwrap();
    let v: serde_json::Value =
        serde_json::from_slice(&spg(&["model", q, "--json"]).stdout).unwrap();
    let json = |key: &str| -> Vec<f64> {
        v[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let close = |a: &[f64], b: &[f64], digits: i32, what: &str| {
        assert_eq!(a.len(), b.len(), "{what}: {a:?} vs {b:?}");
        let tol = 0.5 * 10f64.powi(-digits) + 1e-12;
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= tol, "{what}: text {a:?}, JSON {b:?}");
        }
    };
    close(
        &numbers_after(&text, "tip position"),
        &json("tip_position"),
        6,
        "tip position",
    );
    close(
        &numbers_after(&text, "tip quaternion"),
        &json("tip_quaternion_xyzw"),
        6,
        "tip quaternion",
    );
    for (r, label) in ["vx", "vy", "vz", "wx", "wy", "wz"].iter().enumerate() {
        let row: Vec<f64> = v["jacobian"][r]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        close(&numbers_after(&text, &format!("{label} ")), &row, 4, label);
    }
    // The joint table: the q column is the given joint vector.
    let q_text: Vec<f64> = (1..=7)
        .map(|i| *numbers_after(&text, &format!("a{i} ")).last().unwrap())
        .collect();
    close(
        &q_text,
        &[0.1, 0.2, 0.3, -0.4, 0.5, 0.6, 0.7],
        4,
        "q column",
    );
}
