//! `spg identify` against a robot whose drives the test knows and the workbench does not: the
//! FR3 of the `franka` preset with its rotor inertia ×0.7 and its dry friction ×1.5 on joints 1,
//! 3, 5, 7 and ×0.6 on 2, 4, 6 (a preset file of the test's), run through the identification
//! motion (`scenes/fr3/identify.toml`) in simulation; identified from the stock `franka` preset.
//! On the same engine the fit recovers every perturbed number (measured: to 1e-4 relative) and
//! the replay of the run on the identified preset is exact where the stock preset's is 0.59 mrad
//! off (RMS). Over FCI against franka-sim, the other engine: `franka_sim.rs`.

mod common;

use std::path::Path;

use common::*;

/// The identification scene on the preset `preset` (a file path), written into `dir`.
fn scene_on(dir: &Path, name: &str, preset: &Path) -> String {
    let text = scene_text("fr3/identify.toml").edit(
        "preset = \"franka\"",
        &format!("preset = \"{}\"", preset.display()),
    );
    write_scene(dir, name, &text)
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn replay_rms(dir: &Path, rrd: &Path, scene: &str) -> f64 {
    let out = dir.join(format!(
        "replay-{}",
        Path::new(scene).file_stem().unwrap().to_string_lossy()
    ));
    replay_comparison(rrd, Some(scene), true, &out)["q_rms"]
        .as_f64()
        .unwrap()
}

/// Runs the identification scene on the preset file `preset` in simulation (`dir/<name>.toml`),
/// then `spg identify --self-check --params PARAMS` on its recording from the stock `franka`
/// preset, writing `dir/fitted.toml`. Returns the recording and what `spg identify` printed.
fn run_and_identify(
    dir: &Path,
    name: &str,
    preset: &Path,
    params: &str,
) -> (std::path::PathBuf, String) {
    let hidden = scene_on(dir, &format!("{name}.toml"), preset);
    let o = spg(&["run", &hidden, "--out", dir.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rrd = dir.join(format!("{name}.rrd"));
    let o = spg(&[
        "identify",
        rrd.to_str().unwrap(),
        "--self-check",
        "--scene",
        "scenes/fr3/identify.toml",
        "--params",
        params,
        "--out",
        dir.join("fitted.toml").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let printed = String::from_utf8_lossy(&o.stdout).into_owned();
    eprintln!("{printed}");
    (rrd, printed)
}

#[test]
fn the_hidden_robots_drives_are_recovered_and_its_replay_follows_it() {
    let dir = temp_dir("identify-hidden");
    let hidden = hidden_fr3_preset(&dir);
    let (rrd, printed) = run_and_identify(&dir, "hidden", &hidden, "armature,coulomb");
    let fitted = dir.join("fitted.toml");
    assert!(printed.contains("from the 'franka' preset"), "{printed}");
    // The preset file as a scene reads it.
    let identified = scene_on(&dir, "identified.toml", &fitted);
    let scene = spg_workbench::scene::Scene::load(&identified).unwrap();
    let ifc = &scene.sim.ifc;
    for j in 0..7 {
        let (a, c) = (ifc.armature[j], ifc.coulomb[j]);
        let (a_true, c_true) = (
            ARMATURE[j] * ARMATURE_FACTOR,
            COULOMB[j] * COULOMB_FACTOR[j],
        );
        assert!(
            (a - a_true).abs() <= 0.01 * a_true,
            "joint {}: armature {a} against {a_true}",
            j + 1
        );
        assert!(
            (c - c_true).abs() <= 0.01 * c_true,
            "joint {}: coulomb {c} against {c_true}",
            j + 1
        );
    }
    // What the preset file keeps of the base preset: its law and sensing.
    let text = std::fs::read_to_string(&fitted).unwrap();
    for key in [
        "law = \"discrete\"",
        "rate_hz = 1000.0",
        "delay_cycles = 1",
        "seed = ",
    ] {
        assert!(text.contains(key), "{key} not in\n{text}");
    }
    assert!(
        text.contains(rrd.to_str().unwrap()),
        "where it came from:\n{text}"
    );
    // The replay on the identified robot against the stock one: at least three times closer.
    let stock = replay_rms(
        &dir,
        &rrd,
        &root()
            .join("scenes/fr3/identify.toml")
            .display()
            .to_string(),
    );
    let ours = replay_rms(&dir, &rrd, &identified);
    eprintln!("replay q RMS: {stock:.6} rad on the stock preset, {ours:.6} rad identified");
    assert!(
        stock > 1e-4,
        "the perturbation shows in the replay: {stock}"
    );
    assert!(ours * 3.0 <= stock, "{ours} rad against {stock} rad");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_fit_that_does_not_converge_says_so_and_writes_nothing() {
    let dir = temp_dir("identify-refused");
    let hidden = scene_on(&dir, "hidden.toml", &hidden_fr3_preset(&dir));
    let o = spg(&[
        "run",
        &hidden,
        "--duration",
        "4",
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let rrd = dir.join("hidden.rrd");
    let rrd_arg = rrd.to_str().unwrap();
    let out = dir.join("mine.toml");
    std::fs::write(&out, "# an earlier preset\n").unwrap();
    let identify = |extra: &[&str]| {
        let mut args = vec!["identify", rrd_arg, "--scene", "scenes/fr3/identify.toml"];
        args.extend_from_slice(extra);
        args.extend(["--out", out.to_str().unwrap()]);
        spg(&args)
    };
    // One iteration does not settle the fit.
    let o = identify(&[
        "--self-check",
        "--max-iterations",
        "1",
        "--params",
        "armature",
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("did not converge") && e.contains("nothing is written"),
        "{e}"
    );
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "# an earlier preset\n"
    );
    // A run of the simulation is refused as a robot's; so are unknown parameters.
    let e = stderr(&identify(&[]));
    assert!(e.contains("a run of the simulation"), "{e}");
    let e = stderr(&identify(&["--self-check", "--params", "armature,payload"]));
    assert!(e.contains("params: no parameter 'payload'"), "{e}");
    // A latency on a robot without a controller of its own (the ideal robot's implicit law).
    let ideal = write_scene(
        &dir,
        "ideal.toml",
        &with_preset(&scene_text("fr3/identify.toml"), "ideal"),
    );
    let e = stderr(&spg(&[
        "identify",
        rrd_arg,
        "--self-check",
        "--scene",
        &ideal,
        "--params",
        "latency",
        "--out",
        out.to_str().unwrap(),
    ]));
    assert!(e.contains("latency:") && e.contains("implicit"), "{e}");
    // Recordings of other robots together.
    let o = spg(&[
        "run",
        "scenes/table1_c.toml",
        "--duration",
        "0.2",
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let lbr = dir.join("table1_c.rrd");
    let e = stderr(&spg(&[
        "identify",
        rrd_arg,
        lbr.to_str().unwrap(),
        "--self-check",
        "--scene",
        "scenes/fr3/identify.toml",
    ]));
    assert!(e.contains("table1_c.rrd") && e.contains("joints"), "{e}");
    assert_eq!(
        std::fs::read_to_string(&out).unwrap(),
        "# an earlier preset\n"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The controller's set-point latency, fitted by profile: a robot whose set-points reach its
/// controller 2 ms late (the `franka` preset otherwise), identified from the stock preset (no
/// latency). On the same engine the profile finds it exactly: the replay at 2 ms is the run, to
/// round-off.
#[test]
fn a_hidden_set_point_latency_is_found_by_its_profile() {
    let dir = temp_dir("identify-latency");
    let text = std::fs::read_to_string(root().join("assets/ifc/franka.toml")).unwrap();
    let late = dir.join("late_fr3.toml");
    std::fs::write(
        &late,
        text.edit("setpoint_latency = 0.0", "setpoint_latency = 0.002"),
    )
    .unwrap();
    let (rrd, printed) = run_and_identify(&dir, "late", &late, "latency");
    let fitted = dir.join("fitted.toml");
    assert!(printed.contains("set-point latency 2.0 ms"), "{printed}");
    let identified = scene_on(&dir, "identified.toml", &fitted);
    let scene = spg_workbench::scene::Scene::load(&identified).unwrap();
    match &scene.sim.ifc.law {
        spg_sim::Law::Discrete(l) => assert_eq!(l.setpoint_latency, 0.002),
        other => panic!("the identified law is {other:?}"),
    }
    let text = std::fs::read_to_string(&fitted).unwrap();
    assert!(text.contains("by profile"), "{text}");
    // Round-off only (measured 3e-17 rad).
    let rms = replay_rms(&dir, &rrd, &identified);
    assert!(rms < 1e-12, "{rms} rad");
    std::fs::remove_dir_all(&dir).unwrap();
}
