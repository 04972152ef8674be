//! Sweeps: expansion of grids, zips, ranges and seeded draws; bad sweep files; shards that
//! partition the points; a sweep interrupted midway resumes without losing or repeating a
//! point; merged shards equal an unsharded run row for row.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use common::*;
use spg_workbench::scene::format::PerJoint;
use spg_workbench::sweep::results::{self, Table, WALL};
use spg_workbench::sweep::{Sweep, value_text};

/// A base scene (Table I c, `seconds` long) in `dir`, and the path of a sweep file written
/// beside it with `text` after `base = "base.toml"`.
fn sweep_file(dir: &Path, seconds: f64, text: &str) -> PathBuf {
    write_scene(
        dir,
        "base.toml",
        &with_duration(&scene_text("table1_c.toml"), seconds),
    );
    let path = dir.join("sweep.toml");
    std::fs::write(&path, format!("base = \"base.toml\"\n{text}")).unwrap();
    path
}

/// `spg sweep SWEEP --out OUT --quiet [extra …]`.
fn sweep_cmd(sweep: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "sweep",
        sweep.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ];
    args.extend_from_slice(extra);
    spg(&args)
}

fn values(sweep: &Sweep) -> Vec<Vec<String>> {
    sweep
        .points
        .iter()
        .map(|p| p.values.iter().map(|(_, v)| value_text(v)).collect())
        .collect()
}

#[test]
fn grids_zips_ranges_and_seeded_draws_expand_as_specified() {
    let dir = temp_dir("sweep-expand");
    let grid = sweep_file(
        &dir,
        1.0,
        "metrics = [\"fallbacks\"]\n\
         [[axes]]\nkey = \"robot.stiffness\"\nvalues = [100.0, 200.0]\n\
         [[axes]]\nkey = \"obstacles.table.friction\"\nrange = { from = 0.1, to = 0.5, steps = 3 }\n",
    );
    let sweep = Sweep::load(&grid).unwrap();
    // The first axis slowest; the range's ends and middle exact.
    assert_eq!(
        values(&sweep),
        [
            ["100.0", "0.1"],
            ["100.0", "0.3"],
            ["100.0", "0.5"],
            ["200.0", "0.1"],
            ["200.0", "0.3"],
            ["200.0", "0.5"]
        ]
    );
    // Each point is the base scene with those keys set, and its own hash.
    let p = &sweep.points[4];
    let scene = sweep.scene(p).unwrap();
    assert!(matches!(scene.file.robot.stiffness, PerJoint::All(k) if k == 200.0));
    assert_eq!(scene.file.obstacles[0].friction, Some(0.3));
    let hashes: std::collections::BTreeSet<_> = sweep.points.iter().map(|p| &p.hash).collect();
    assert_eq!(hashes.len(), 6);

    let zip = sweep_file(
        &dir,
        1.0,
        "combine = \"zip\"\nmetrics = [\"fallbacks\"]\n\
         [[axes]]\nkey = \"robot.stiffness\"\nvalues = [100.0, 200.0]\n\
         [[axes]]\nkey = \"levels.wrench.tasks.wrench.lower.0\"\nvalues = [5.0, 8.0]\n",
    );
    let sweep = Sweep::load(&zip).unwrap();
    assert_eq!(values(&sweep), [["100.0", "5.0"], ["200.0", "8.0"]]);
    let text = &sweep.points[1].scene_text;
    assert!(text.contains("lower = [8.0, -10.0, -10.0]"), "{text}");

    let random = |seed: u64| {
        let path = sweep_file(
            &dir,
            1.0,
            &format!(
                "metrics = [\"fallbacks\"]\n[[axes]]\nkey = \"obstacles.obstacle.position\"\n\
                 random = {{ min = [0.40, -0.20, 0.2568], max = [0.56, -0.08, 0.2568], count = 5, seed = {seed} }}\n"
            ),
        );
        Sweep::load(&path).unwrap()
    };
    let (a, b, c) = (random(7), random(7), random(8));
    assert_eq!(
        values(&a),
        values(&b),
        "the same seed draws the same points"
    );
    assert_ne!(values(&a), values(&c));
    for p in &a.points {
        let v = p.values[0].1.as_array().unwrap();
        let x: Vec<f64> = v.iter().map(|x| x.as_float().unwrap()).collect();
        assert!(
            (0.40..0.56).contains(&x[0]) && (-0.20..-0.08).contains(&x[1]),
            "{x:?}"
        );
        assert_eq!(x[2], 0.2568);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_sweep_files_are_refused_naming_file_key_and_reason() {
    let dir = temp_dir("sweep-bad");
    let axis = "[[axes]]\nkey = \"robot.stiffness\"\nvalues = [100.0]\n";
    let cases = [
        (format!("metrics = [\"fallbacks\"]\ncolour = 1\n{axis}"), "colour", "unknown field"),
        (
            format!("metrics = [\"no_such\"]\n{axis}"),
            "metrics[0]",
            "not a summary field",
        ),
        (
            "metrics = [\"fallbacks\"]\n[[axes]]\nkey = \"obstacles.wall.friction\"\nvalues = [0.1]\n".into(),
            "axes[0].key",
            "no entry named `wall`",
        ),
        (
            "metrics = [\"fallbacks\"]\n[[axes]]\nkey = \"robot.stiffness\"\nvalues = [1.0]\nrange = { from = 1.0, to = 2.0, steps = 2 }\n".into(),
            "axes[0]",
            "exactly one of",
        ),
        (
            "combine = \"zip\"\nmetrics = [\"fallbacks\"]\n[[axes]]\nkey = \"robot.stiffness\"\nvalues = [1.0, 2.0]\n[[axes]]\nkey = \"spg.rho\"\nvalues = [0.1]\n".into(),
            "combine",
            "axis 1 has 1",
        ),
        (
            // A point that is not a valid scene is reported before anything runs.
            "metrics = [\"fallbacks\"]\n[[axes]]\nkey = \"robot.stiffness\"\nvalues = [200.0, -5.0]\n".into(),
            "axes",
            "point 1 (robot.stiffness = -5.0)",
        ),
    ];
    for (text, key, reason) in cases {
        let path = sweep_file(&dir, 1.0, &text);
        let e = Sweep::load(&path).unwrap_err();
        let message = e.to_string();
        assert_eq!(e.key, key, "{message}");
        assert!(message.contains(reason), "{message}");
        assert!(message.contains("sweep.toml"), "{message}");
    }
    // The command says the same and writes nothing.
    let path = sweep_file(
        &dir,
        1.0,
        "metrics = [\"fallbacks\"]\n[[axes]]\nkey = \"robot.stiffness\"\nvalues = [-5.0]\n",
    );
    let out = dir.join("out");
    let o = sweep_cmd(&path, &out, &[]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("point 0"));
    assert!(!out.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn shards_partition_the_points() {
    let dir = temp_dir("sweep-shards");
    let path = sweep_file(
        &dir,
        1.0,
        "metrics = [\"fallbacks\"]\n[[axes]]\nkey = \"robot.stiffness\"\nrange = { from = 100.0, to = 300.0, steps = 11 }\n",
    );
    let sweep = Sweep::load(&path).unwrap();
    for n in [1, 2, 3, 4, 11, 12] {
        let mut seen = Vec::new();
        for i in 0..n {
            seen.extend(sweep.shard(i, n).map(|p| p.index));
        }
        seen.sort();
        assert_eq!(seen, (0..11).collect::<Vec<_>>(), "{n} shards");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The table without its wall-time column (the one thing that differs between runs).
fn without_wall(table: &Table) -> Vec<Vec<String>> {
    let w = table.column(WALL).unwrap();
    table
        .rows
        .iter()
        .map(|r| {
            r.iter()
                .enumerate()
                .filter(|(k, _)| *k != w)
                .map(|(_, v)| v.clone())
                .collect()
        })
        .collect()
}

const SIX_POINTS: &str = "metrics = [\"fallbacks\", \"estimate_error_rms\", \"tasks.wrench.rms_error.0\", \"max_abs_contact\"]\n\
     [[axes]]\nkey = \"robot.stiffness\"\nvalues = [150.0, 200.0, 250.0]\n\
     [[axes]]\nkey = \"obstacles.table.friction\"\nvalues = [0.2, 0.4]\n";

#[test]
fn merged_shards_equal_an_unsharded_run_row_for_row() {
    let dir = temp_dir("sweep-merge");
    let path = sweep_file(&dir, 1.0, SIX_POINTS);
    let sweep = path.to_str().unwrap();
    let whole = dir.join("whole");
    let o = sweep_cmd(
        Path::new(sweep),
        &whole,
        &["--jobs", "2", "--record", "all"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (s0, s1) = (dir.join("s0"), dir.join("s1"));
    for (k, d) in [&s0, &s1].iter().enumerate() {
        let shard = format!("{k}/2");
        let o = sweep_cmd(Path::new(sweep), d, &["--shard", &shard]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(
            Table::read(&d.join(results::RESULTS)).unwrap().rows.len(),
            3
        );
    }
    // One shard alone: three points missing, and said so.
    let merged = dir.join("merged");
    let o = spg(&[
        "sweep",
        "merge",
        s0.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success()
            && stdout.contains("merged 3 of 6")
            && stdout.contains("missing points: 1 3 5"),
        "{stdout}"
    );
    let o = spg(&[
        "sweep",
        "merge",
        s1.to_str().unwrap(),
        s0.to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let a = Table::read(&whole.join(results::RESULTS)).unwrap();
    let mut a_sorted = a.clone();
    a_sorted
        .rows
        .sort_by_key(|r| r[0].parse::<usize>().unwrap());
    let b = Table::read(&merged.join(results::RESULTS)).unwrap();
    assert_eq!(a.header, b.header);
    assert_eq!(without_wall(&a_sorted), without_wall(&b));
    assert!(b.rows.iter().all(|r| r[r.len() - 2] == "ok"), "{b:?}");
    // Every point kept its outputs.
    for r in &b.rows {
        let folder = whole.join("points").join(format!("{}-{}", r[0], r[1]));
        assert!(folder.join("summary.json").exists() && folder.join("scene.toml").exists());
        // `--record all`: the point's recording and layout, named after the base scene.
        let rrd = spg_record::read_series(&folder.join("base.rrd")).unwrap();
        assert_eq!(rrd["/plots/tank"].rows.len(), 500);
        assert!(folder.join("base.rbl").exists());
    }
    // A plot of the table.
    let o = spg(&[
        "sweep",
        "plot",
        merged.to_str().unwrap(),
        "--x",
        "robot.stiffness",
        "--y",
        "estimate_error_rms",
        "--hue",
        "obstacles.table.friction",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png = std::fs::read(merged.join("estimate_error_rms_vs_robot_stiffness.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG") && png.len() > 5_000);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_interrupted_sweep_resumes_losing_no_finished_point_and_repeating_none() {
    let dir = temp_dir("sweep-resume");
    let path = sweep_file(&dir, 4.0, SIX_POINTS);
    let out = dir.join("out");
    let table = out.join(results::RESULTS);
    let mut child = spawn_spg(&[
        "sweep",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--jobs",
        "1",
    ]);
    // Interrupt once two points are in the table.
    let deadline = Instant::now() + Duration::from_secs(120);
    while Table::read(&table).map(|t| t.rows.len()).unwrap_or(0) < 2 {
        assert!(Instant::now() < deadline, "no two points finished");
        assert!(
            child.try_wait().unwrap().is_none(),
            "the sweep ended before it was interrupted"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    Command::new("sh")
        .args(["-c", &format!("kill -INT {}", child.id())])
        .status()
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(130),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let before = Table::read(&table).unwrap();
    assert!(
        (2..6).contains(&before.rows.len()),
        "{} rows",
        before.rows.len()
    );
    // No staged point folder is left behind.
    let staged: Vec<_> = std::fs::read_dir(out.join("points"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".partial"))
        .collect();
    assert!(staged.is_empty(), "{staged:?}");

    let o = sweep_cmd(&path, &out, &[]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{stdout}");
    assert!(
        stdout.contains(&format!("{} already done", before.rows.len())),
        "{stdout}"
    );
    let after = Table::read(&table).unwrap();
    assert_eq!(
        after.rows[..before.rows.len()],
        before.rows[..],
        "finished points kept as they were"
    );
    let mut points: Vec<usize> = after.rows.iter().map(|r| r[0].parse().unwrap()).collect();
    points.sort();
    assert_eq!(points, [0, 1, 2, 3, 4, 5], "every point exactly once");
    // A third run has nothing to do.
    let o = sweep_cmd(&path, &out, &[]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("6 already done, 0 run"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_slurm_scripts_run_every_shard_and_merge_after_them() {
    let dir = temp_dir("sweep-slurm");
    let path = sweep_file(&dir, 1.0, SIX_POINTS);
    let out = dir.join("out");
    let o = spg(&[
        "sweep",
        "slurm",
        path.to_str().unwrap(),
        "--shards",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(stdout.contains("6 points in 3 shards"), "{stdout}");
    let array = std::fs::read_to_string(out.join("slurm/array.sbatch")).unwrap();
    assert!(array.contains("#SBATCH --array=0-2"), "{array}");
    assert!(
        array.contains("--shard \"$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT\""),
        "{array}"
    );
    let merge = std::fs::read_to_string(out.join("slurm/merge.sbatch")).unwrap();
    assert!(
        merge.contains("shard_2") && merge.contains("sweep merge"),
        "{merge}"
    );
    let submit = std::fs::read_to_string(out.join("slurm/submit.sh")).unwrap();
    assert!(submit.contains("--dependency=afterok:"), "{submit}");
    // Without a cluster, run the array's tasks the way Slurm would (its variables set), then
    // the merge: the same table as a local run. (`tests/slurm.sh` does this on a real Slurm.)
    for id in 0..3 {
        let o = Command::new("bash")
            .arg(out.join("slurm/array.sbatch"))
            .env("SLURM_ARRAY_TASK_ID", id.to_string())
            .env("SLURM_ARRAY_TASK_COUNT", "3")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let o = Command::new("bash")
        .arg(out.join("slurm/merge.sbatch"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let local = dir.join("local");
    let o = sweep_cmd(&path, &local, &["--record", "failures"]);
    assert!(o.status.success());
    // Every point ok: `--record failures` kept no recording.
    for entry in std::fs::read_dir(local.join("points")).unwrap() {
        let folder = entry.unwrap().path();
        assert!(folder.join("summary.json").exists());
        assert!(!folder.join("base.rrd").exists(), "{}", folder.display());
    }
    let mut a = Table::read(&local.join(results::RESULTS)).unwrap();
    a.rows.sort_by_key(|r| r[0].parse::<usize>().unwrap());
    let b = Table::read(&out.join("merged").join(results::RESULTS)).unwrap();
    assert_eq!(without_wall(&a), without_wall(&b));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_phase_parameter_is_an_axis_and_phase_results_are_metrics() {
    // The shipped sweep: the wipe's approach threshold on h_s, four values.
    let out = temp_dir("sweep-phases");
    let sweep = root().join("scenes/sweeps/wipe_touch_threshold.toml");
    let o = sweep_cmd(&sweep, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let table = Table::read(&out.join("results.csv")).unwrap();
    let column = |name: &str| table.header.iter().position(|h| h == name).unwrap();
    let (threshold, done, touched) = (
        column("phases.approach.exits.0.when.h_s.below"),
        column("application_outcome"),
        column("phases.approach.end"),
    );
    assert_eq!(table.rows.len(), 4);
    let mut rows: Vec<(f64, f64)> = table
        .rows
        .iter()
        .map(|r| {
            assert_eq!(r[done], "done", "{r:?}");
            (r[threshold].parse().unwrap(), r[touched].parse().unwrap())
        })
        .collect();
    // The deeper the threshold, the later the touch is called (the press builds up the force).
    rows.sort_by(|a, b| b.0.total_cmp(&a.0));
    assert!(rows.windows(2).all(|w| w[1].1 > w[0].1), "{rows:?}");
    std::fs::remove_dir_all(&out).unwrap();
}
