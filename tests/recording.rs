//! `spg run` writes a recording with the documented entities, byte-identical from run to run.

mod common;

use common::*;
use spg_workbench::record::RunRecorder;
use spg_workbench::runner::{self, Observer, Sample};
use spg_workbench::scene::Scene;

#[test]
fn a_run_writes_the_documented_entities_reproducibly() {
    let dir = temp_dir("recording");
    let scene = write_scene(
        &dir,
        "short.toml",
        &with_duration(&scene_text("table1_c.toml"), 1.0),
    );
    let (out_a, out_b) = (dir.join("a"), dir.join("b"));
    for out in [&out_a, &out_b] {
        let o = spg(&[
            "run",
            &scene,
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--plot",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let rrd = out_a.join("short.rrd");
    let a = std::fs::read(&rrd).unwrap();
    assert!(
        a == std::fs::read(out_b.join("short.rrd")).unwrap(),
        "the same scene writes the same bytes"
    );

    let contents = spg_record::read_contents(&rrd).unwrap();
    let rows = |e: &str| contents.get(e).map_or(0, |c| c.rows);
    let series = spg_record::read_series(&rrd).unwrap();
    // 1 s at ΔT = 2 ms: 500 SPG steps, one row each, as many values per row as lines; poses,
    // paths, arrows and bounds every 5th step.
    let width = |e: &str, n: usize, w: usize| {
        let s = series.get(e).unwrap_or_else(|| panic!("no series {e}"));
        assert_eq!(s.rows.len(), n, "{e}: rows");
        assert!(
            s.rows.iter().all(|r| r.len() == w),
            "{e}: {w} values per row"
        );
    };
    width("/plots/tau_s", 500, 7);
    width("/plots/tank", 500, 7);
    width("/plots/slack", 500, 5);
    width("/plots/position", 500, 9);
    width("/plots/contact_force", 500, 3);
    width("/plots/h_s_base", 500, 3);
    width("/plots/h_s/wrench", 500, 3);
    width("/plots/task/orientation", 500, 3);
    width("/plots/task/posture", 500, 7);
    width("/plots/qp_iterations", 500, 1);
    // The position task is in plots/position (base axes), not again under plots/task.
    assert!(!series.contains_key("/plots/task/position"));
    // Constant bounds: their two ends (t = 0 and the last pose step) draw the same line.
    let upper = &series["/plots/tau_s/upper"];
    assert_eq!(upper.times, [0.0, 0.99]);
    assert_eq!(upper.rows, [[50.0; 7], [50.0; 7]]);
    // The wrench task's bounds (rows 1, 2 from -10 to 10 N, row 0 at 10 N).
    assert_eq!(
        series["/plots/h_s/wrench/lower"].rows[0],
        [10.0, -10.0, -10.0]
    );
    for robot in ["physical", "virtual"] {
        for link in ["link_1", "link_4", "link_7", "tool"] {
            let e = format!("/world/robot/{robot}/{link}");
            // 100 poses plus nothing static on the link itself; its shapes are children.
            assert_eq!(rows(&e), 100, "{e}");
        }
        // The fixed base: one pose (a pose holds until the next).
        assert_eq!(rows(&format!("/world/robot/{robot}/base_link")), 1);
        assert!(contents[&format!("/world/robot/{robot}/link_4/cylinders")].has_static);
        assert!(contents[&format!("/world/robot/{robot}/tool/spheres")].has_static);
    }
    for o in ["table", "obstacle"] {
        // Its pose at t = 0 (no events in this scene) and its shape in its own frame.
        assert_eq!(rows(&format!("/world/obstacles/{o}")), 1, "{o}");
        assert_eq!(rows(&format!("/world/obstacles/{o}/shape")), 1, "{o}");
    }
    for e in [
        "/world/path/virtual/0",
        "/world/path/physical/0",
        "/world/path/desired/0",
    ] {
        assert!(contents[e].has_static, "{e}");
    }
    for arrow in ["/world/wrench/h_s", "/world/wrench/contact"] {
        assert_eq!(
            rows(arrow),
            101,
            "{arrow}: 100 arrows and their static colour"
        );
    }
    assert!(!contents.contains_key("/events"), "no fallback, no event");

    // The Fig. 5-like plot.
    let png = std::fs::read(out_a.join("short.png")).unwrap();
    assert!(
        png.starts_with(b"\x89PNG") && png.len() > 10_000,
        "a PNG of {} bytes",
        png.len()
    );

    // The viewer layout, in its own file.
    let blueprint = spg_record::read_contents(&out_a.join("short.rbl")).unwrap();
    assert!(
        blueprint.keys().any(|k| k.contains("container")),
        "{blueprint:?}"
    );
    assert!(
        blueprint.keys().filter(|k| k.contains("view")).count() >= 4,
        "{blueprint:?}"
    );

    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_a.join("short.summary.json")).unwrap()).unwrap();
    for key in [
        "tasks",
        "max_abs_tau_s",
        "max_abs_h_s",
        "max_abs_contact",
        "min_tank_energy",
        "startup_seconds",
        "first_step",
        "qp_p50",
        "qp_p99",
        "qp_max",
        "fallbacks",
        "real_time_factor",
        "output_bytes",
    ] {
        assert!(summary.get(key).is_some(), "summary.json has {key}");
    }
    assert_eq!(summary["output_bytes"].as_u64().unwrap(), a.len() as u64);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Feeds a run to a recorder and keeps the most it ever buffered; at `copy_at` (s) copies the
/// file as it is then.
struct Watched {
    inner: RunRecorder,
    peak: usize,
    copy_at: f64,
    copy: Option<(std::path::PathBuf, std::path::PathBuf)>,
}

impl Observer for Watched {
    fn observe(&mut self, s: &Sample<'_>) {
        self.inner.observe(s);
        self.peak = self.peak.max(self.inner.buffered());
        if s.t >= self.copy_at
            && let Some((from, to)) = self.copy.take()
        {
            std::fs::copy(from, to).unwrap();
        }
    }
}

#[test]
fn the_recorder_streams_with_memory_bounded_independently_of_the_duration() {
    let dir = temp_dir("streaming");
    let path = write_scene(&dir, "stream.toml", &scene_text("table1_c.toml"));
    let scene = Scene::load(&path).unwrap();
    let mut peaks = Vec::new();
    // Just past one flush interval (10 s), and four times as long.
    for seconds in [11.0, 44.0] {
        let rrd = dir.join(format!("stream_{seconds}.rrd"));
        let partial = dir.join(format!("partial_{seconds}.rrd"));
        let mut w = Watched {
            inner: RunRecorder::create(Some(&rrd), None, &scene).unwrap(),
            peak: 0,
            copy_at: 12.0,
            copy: Some((rrd.clone(), partial.clone())),
        };
        runner::run(&scene, Some(seconds), &mut [&mut w], |_, _| {}).unwrap();
        peaks.push(w.peak);
        w.inner.finish().unwrap();
        let whole = spg_record::read_series(&rrd).unwrap();
        assert_eq!(whole["/plots/tank"].rows.len(), (seconds * 500.0) as usize);
        if seconds > 12.0 {
            // Mid-run the file already held what was flushed at 10 s (after the step at that
            // time: 0 … 10 s inclusive) and read as a recording.
            let contents = spg_record::read_contents(&partial).unwrap();
            let series = spg_record::read_series(&partial).unwrap();
            assert_eq!(series["/plots/tank"].rows.len(), 5001);
            assert!(contents.contains_key("/world/path/virtual/0"));
            assert!(!contents.contains_key("/world/path/virtual/1"));
        }
    }
    let (short, long) = (peaks[0] as f64, peaks[1] as f64);
    assert!(short > 0.0);
    assert!(
        (long - short).abs() <= 0.1 * short,
        "a 4× longer run buffered {long} samples at most, the short one {short}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn moved_and_removed_obstacles_are_recorded_at_their_event_times() {
    let dir = temp_dir("events");
    let text = with_duration(&scene_text("table1_c.toml"), 1.0).edit(
        "[run]",
        "[[events]]\nt = 0.5\nobstacle = \"table\"\nposition = [0.5, -0.1, 0.1718]\nspeed = 0.1\n\n\
         [[events]]\nt = 0.7\nobstacle = \"obstacle\"\nremove = true\n\n[run]",
    );
    let scene = write_scene(&dir, "events.toml", &text);
    let out = dir.join("out");
    let o = spg(&["run", &scene, "--out", out.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let contents = spg_record::read_contents(&out.join("events.rrd")).unwrap();
    // The table: its pose at t = 0 and along its 5 mm move at 0.1 m/s from 0.5 s, every 10 ms
    // (5 poses); the obstacle: its pose, then a recursive clear at 0.7 s (the 3D view no
    // longer shows it).
    assert_eq!(contents["/world/obstacles/table"].rows, 1 + 5);
    assert_eq!(contents["/world/obstacles/obstacle"].rows, 2);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn scenes_run_in_parallel_write_what_they_write_one_by_one() {
    let dir = temp_dir("jobs");
    let scenes: Vec<String> = ["table1_a.toml", "table1_c.toml", "press_release.toml"]
        .iter()
        .map(|name| write_scene(&dir, name, &with_duration(&scene_text(name), 1.0)))
        .collect();
    let mut outputs = Vec::new();
    for jobs in ["1", "3"] {
        let out = dir.join(format!("jobs_{jobs}"));
        let mut args = vec![
            "run",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
            "--jobs",
            jobs,
        ];
        args.extend(scenes.iter().map(String::as_str));
        let o = spg(&args);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        // Each scene's report is printed whole.
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert_eq!(stdout.matches("scene ").count(), 3, "{stdout}");
        outputs.push(out);
    }
    for name in ["table1_a", "table1_c", "press_release"] {
        let one = std::fs::read(outputs[0].join(format!("{name}.rrd"))).unwrap();
        let par = std::fs::read(outputs[1].join(format!("{name}.rrd"))).unwrap();
        assert!(one == par, "{name}: the parallel recording differs");
    }
    // Two scenes that would write the same files are refused before anything runs.
    let o = spg(&[
        "run",
        "--quiet",
        "--out",
        dir.to_str().unwrap(),
        &scenes[0],
        &scenes[0],
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("would write the same outputs"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// What the run did, step by step, as the simulator and the SPG's inputs had it.
#[derive(Default)]
struct Truth {
    t: Vec<f64>,
    q: Vec<Vec<f64>>,
    q_v_start: Vec<Vec<f64>>,
    tank: Vec<Vec<f64>>,
    /// The simulator's time and accumulated wrench impulse on the tool (force part) at each
    /// sample: the recorded contact force is their mean over each SPG period.
    sim_time: Vec<f64>,
    tool_impulse: Vec<[f64; 3]>,
}

struct Both {
    recorder: RunRecorder,
    truth: Truth,
}

impl Observer for Both {
    fn observe(&mut self, s: &Sample<'_>) {
        self.recorder.observe(s);
        let i = readout(s).tool_wrench_impulse;
        self.truth.t.push(s.t);
        self.truth.q.push(readout(s).q.clone());
        self.truth.q_v_start.push(s.report.q_v_start.clone());
        self.truth.tank.push(s.report.tank_energy.clone());
        self.truth.sim_time.push(readout(s).time);
        self.truth.tool_impulse.push([i[0], i[1], i[2]]);
    }
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * (1.0 + b.abs())
}

#[test]
fn recorded_values_match_independent_computations() {
    let dir = temp_dir("recording-values");
    let path = write_scene(
        &dir,
        "values.toml",
        &with_duration(&scene_text("table1_c.toml"), 1.0),
    );
    let scene = Scene::load(&path).unwrap();
    let rrd = dir.join("values.rrd");
    let mut both = Both {
        recorder: RunRecorder::create(Some(&rrd), None, &scene).unwrap(),
        truth: Truth::default(),
    };
    runner::run(&scene, None, &mut [&mut both], |_, _| {}).unwrap();
    let Both { recorder, truth } = both;
    recorder.finish().unwrap();
    let series = spg_record::read_series(&rrd).unwrap();
    let poses = spg_record::read_poses(&rrd).unwrap();
    let n = truth.t.len();
    assert_eq!(n, 500);

    // The robot model, independently of the SPG: forward kinematics and the tip Jacobian.
    let model = &scene.model;
    let mut data = spg_robot::RobotData::new(model);
    let mut jacobian = spg_robot::Jacobian::zeros(model.dof());
    let k = &scene.spg.stiffness;
    let mut contact_steps = 0;
    for step in 0..n {
        let t = truth.t[step];
        let row = |e: &str| {
            let s = &series[e];
            assert_eq!(s.times[step], (t * 1e9).round() / 1e9, "{e} at step {step}");
            s.rows[step].clone()
        };
        // Tank and τ_s = K (q_v − q), q_v the set-point the step started from.
        assert_eq!(row("/plots/tank"), truth.tank[step]);
        let tau: Vec<f64> = (0..7)
            .map(|i| k[i] * (truth.q_v_start[step][i] - truth.q[step][i]))
            .collect();
        for (a, b) in row("/plots/tau_s").iter().zip(&tau) {
            assert!(close(*a, *b, 1e-9), "τ_s at step {step}: {a} vs {b}");
        }
        // h_s (base axes) = (Jᵀ)⁺ τ_s at the measured q: the least-squares solution of Jᵀh = τ.
        spg_robot::forward_kinematics(model, &mut data, &truth.q[step]).unwrap();
        spg_robot::frame_jacobian(model, &data, model.tip_frame(), &mut jacobian).unwrap();
        let h = jacobian.transpose().pseudo_inverse(1e-12).unwrap()
            * nalgebra::DVector::from_column_slice(&tau);
        let recorded = row("/plots/h_s_base");
        for i in 0..3 {
            assert!(
                close(recorded[i], h[i], 1e-6),
                "h_s[{i}] at step {step}: {} vs {}",
                recorded[i],
                h[i]
            );
        }
        // Physical tip = FK(q) (the recorder takes the engine's tip, which agrees with the
        // model to 1e-5 m: `spg-sim`'s physics tests), virtual tip = FK(q_v at the step's start).
        let physical = data.frame_pose(model.tip_frame()).translation.vector;
        let position = row("/plots/position");
        for i in 0..3 {
            assert!(
                (position[3 + i] - physical[i]).abs() < 2e-5,
                "physical tip at {step}: {} vs {}",
                position[3 + i],
                physical[i]
            );
        }
        let physical_link7 = *data.frame_pose(model.frame_id("link_7").unwrap());
        spg_robot::forward_kinematics(model, &mut data, &truth.q_v_start[step]).unwrap();
        let virtual_tip = data.frame_pose(model.tip_frame()).translation.vector;
        for i in 0..3 {
            assert!(
                close(position[i], virtual_tip[i], 1e-12),
                "virtual tip at {step}"
            );
        }
        // The contact force the tool exerts = minus the simulator's wrench on the tool, its mean
        // over the SPG period before the sample: the impulse's change over the period's time.
        let contact = row("/plots/contact_force");
        let expected: [f64; 3] = if step == 0 {
            [0.0; 3]
        } else {
            let period = truth.sim_time[step] - truth.sim_time[step - 1];
            std::array::from_fn(|i| {
                -(truth.tool_impulse[step][i] - truth.tool_impulse[step - 1][i]) / period
            })
        };
        for (recorded, mean) in contact.iter().zip(expected) {
            assert!(
                close(*recorded, mean, 1e-12),
                "contact at step {step}: {recorded} vs {mean}"
            );
        }
        contact_steps += usize::from(expected[2].abs() > 1.0);
        // Link poses at the pose rate, both robots.
        if step % spg_workbench::record::POSE_EVERY == 0 {
            let k = step / spg_workbench::record::POSE_EVERY;
            let virtual_link7 = *data.frame_pose(model.frame_id("link_7").unwrap());
            for (robot, pose) in [("physical", physical_link7), ("virtual", virtual_link7)] {
                let p = &poses[&format!("/world/robot/{robot}/link_7")];
                assert_eq!(p.times[k], (t * 1e9).round() / 1e9);
                let tr = pose.translation.vector;
                for i in 0..3 {
                    assert!(
                        (f64::from(p.translations[k][i]) - tr[i]).abs() < 1e-6,
                        "{robot} link 7 at {step}"
                    );
                }
                let q = pose.rotation;
                let r = p.quaternions[k];
                let dot = f64::from(r[0]) * q.i
                    + f64::from(r[1]) * q.j
                    + f64::from(r[2]) * q.k
                    + f64::from(r[3]) * q.w;
                assert!(dot.abs() > 1.0 - 1e-6, "{robot} link 7 rotation at {step}");
            }
        }
    }
    // The run pressed on the table for most of it: the contact check compared real forces.
    assert!(contact_steps > 400, "{contact_steps} steps in contact");
    // The physical and virtual robots differ (the springs are loaded): swapping them fails.
    let p = &series["/plots/position"].rows[n - 1];
    assert!(
        (p[2] - p[5]).abs() > 1e-4,
        "virtual and physical tips coincide: {p:?}"
    );

    // Summary values recomputed from the recorded series.
    let summary = {
        let mut observer =
            spg_workbench::summary::SummaryObserver::new(scene.spg.dt, &scene.spg.tank.initial);
        let stats = runner::run(&scene, None, &mut [&mut observer], |_, _| {}).unwrap();
        observer.finish(&scene.name, scene.spg.solver.kind, &stats, 0)
    };
    let max_abs = |e: &str, i: usize| {
        series[e]
            .rows
            .iter()
            .map(|r| r[i].abs())
            .fold(0.0, f64::max)
    };
    for i in 0..7 {
        assert_eq!(summary.max_abs_tau_s[i], max_abs("/plots/tau_s", i));
        let min_tank = series["/plots/tank"]
            .rows
            .iter()
            .map(|r| r[i])
            .fold(f64::INFINITY, f64::min);
        assert_eq!(summary.min_tank_energy[i], min_tank);
    }
    for i in 0..3 {
        assert_eq!(
            summary.max_abs_contact[i],
            max_abs("/plots/contact_force", i)
        );
        assert_eq!(summary.max_abs_h_s[i], max_abs("/plots/h_s_base", i));
    }
    // The contact metrics, from the recorded contact force and h_s: the run starts above the
    // table (an approach out of contact), so taking every step instead of the steps in contact
    // changes them.
    let contact_series = &series["/plots/contact_force"].rows;
    let h_series = &series["/plots/h_s_base"].rows;
    let in_contact: Vec<usize> = (0..n)
        .filter(|&k| {
            let f = &contact_series[k];
            (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() > spg_workbench::summary::CONTACT_FORCE
        })
        .collect();
    assert!(
        in_contact.len() < n - 20 && in_contact.len() > n / 2,
        "an approach, then contact: {} of {n} steps in contact",
        in_contact.len()
    );
    let dt = scene.spg.dt;
    assert!(close(
        summary.contact_seconds,
        in_contact.len() as f64 * dt,
        1e-12
    ));
    let squares: f64 = in_contact
        .iter()
        .map(|&k| {
            (0..3)
                .map(|i| (h_series[k][i] - contact_series[k][i]).powi(2))
                .sum::<f64>()
        })
        .sum();
    let rms = (squares / in_contact.len() as f64).sqrt();
    assert!(
        close(summary.estimate_error_rms, rms, 1e-9),
        "estimate error {} vs {rms} recomputed over the steps in contact",
        summary.estimate_error_rms
    );
    // The wrench task's RMS bound violation, from its recorded values and bounds (constant
    // here: 10 N on row 0, ±10 N on rows 1 and 2).
    let wrench = &series["/plots/h_s/wrench"];
    let lower = &series["/plots/h_s/wrench/lower"].rows[0];
    let upper = &series["/plots/h_s/wrench/upper"].rows[0];
    let task = summary.tasks.iter().find(|t| t.name == "wrench").unwrap();
    for i in 0..3 {
        let sum: f64 = wrench
            .rows
            .iter()
            .map(|r| spg_workbench::summary::violation(r[i], lower[i], upper[i]).powi(2))
            .sum();
        let rms = (sum / n as f64).sqrt();
        assert!(
            close(task.rms_error[i], rms, 1e-12),
            "wrench row {i}: {} vs {rms}",
            task.rms_error[i]
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn capsule_links_are_drawn() {
    // The FR3's upper arm, forearm and wrist are capsules: each robot's link carries them.
    let dir = temp_dir("recording-capsules");
    let path = write_scene(
        &dir,
        "fr3.toml",
        &with_duration(&scene_text("fr3/press_circle.toml"), 0.1),
    );
    let o = spg(&["run", &path, "--out", dir.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let contents = spg_record::read_contents(&dir.join("fr3.rrd")).unwrap();
    for robot in ["physical", "virtual"] {
        for link in ["link2", "link4", "link5", "link6"] {
            let e = format!("/world/robot/{robot}/{link}/capsules");
            assert!(
                contents.get(&e).is_some_and(|c| c.has_static),
                "no {e} in {:?}",
                contents.keys().collect::<Vec<_>>()
            );
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
