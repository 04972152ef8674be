//! `spg drive` on a Franka over its real protocol: the workbench's FR3 served by franka-sim
//! (MuJoCo behind FCI; `tests/franka/sim_server.py`, one server per test on a free loopback
//! port, stopped by its PID), driven by the workbench's FCI backend (franka-rs).
//!
//! The server runs in wall-clock real time, not in lock-step with the client: the numbers vary
//! from run to run, and every bound below is several times what a run on the project's loaded
//! 2-core machine showed (each says so). The tests that replay a run start it in lockstep
//! (`--lockstep`: a physics step per state sent), so that its physics keeps to the clock it
//! reports on a loaded machine too; the client's answers still race the server's cycles. The tests take turns, so that one server and one client
//! share the machine at a time.
//!
//! Needs franka-sim 1.1.7 in the Python named by `SPG_FRANKA_SIM_PYTHON` (default `python3`),
//! which a machine with only the Rust toolchain lacks: the tests that start a server are ignored by
//! `cargo test --workspace --release` (which lists them as ignored, with that reason) and run by
//! `cargo test --release --test franka_sim -- --ignored`, which `.ci/run` runs after installing
//! franka-sim in a virtual environment. Run so without franka-sim, they fail and say so.

mod common;

use std::collections::BTreeMap;
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::*;

static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

/// The table of `scenes/fr3/press_circle.toml`: centre and size (m).
const TABLE: [f64; 6] = [0.45, 0.0, 0.4243, 0.6, 0.8, 0.1];

/// A franka-sim server of the workbench's FR3, stopped (SIGTERM, then waited for) when dropped.
struct Server {
    child: Child,
    port: u16,
    contacts: PathBuf,
}

impl Server {
    fn start(dir: &Path, table: bool) -> Server {
        let surface = press_table_surface();
        Server::with_table(dir, table.then_some(TABLE), surface.filter(|_| table))
    }

    /// A server whose scene has the table `table` (centre and size, m), if any, with the
    /// surface `surface` (stiffness N/m, damping N s/m; `None`: the engine contact).
    fn with_table(dir: &Path, table: Option<[f64; 6]>, surface: Option<[f64; 2]>) -> Server {
        Server::with_args(dir, table, surface, &[])
    }

    /// A server as [`Server::with_table`] gives it, with more of `sim_server.py`'s arguments.
    fn with_args(
        dir: &Path,
        table: Option<[f64; 6]>,
        surface: Option<[f64; 2]>,
        extra: &[&str],
    ) -> Server {
        let python = std::env::var("SPG_FRANKA_SIM_PYTHON").unwrap_or_else(|_| "python3".into());
        let port = free_port();
        let contacts = dir.join(format!("contacts-{port}.csv"));
        let mut cmd = Command::new(&python);
        cmd.arg(root().join("tests/franka/sim_server.py"))
            .args(["--port", &port.to_string(), "--contacts"])
            .arg(&contacts)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        if let Some(table) = table {
            cmd.arg("--table").args(table.map(|v| v.to_string()));
        }
        if let Some(surface) = surface {
            cmd.arg("--surface").args(surface.map(|v| v.to_string()));
        }
        let child = cmd.spawn().unwrap_or_else(|e| {
            panic!("cannot start `{python}` ({e}): these tests need franka-sim 1.1.7 (SPG_FRANKA_SIM_PYTHON)")
        });
        let mut server = Server {
            child,
            port,
            contacts,
        };
        let deadline = Instant::now() + Duration::from_secs(90);
        while TcpStream::connect(("127.0.0.1", port)).is_err() {
            if let Ok(Some(status)) = server.child.try_wait() {
                panic!(
                    "the franka-sim server exited ({status}) before listening: is franka-sim 1.1.7 \
                     installed in `{python}` (SPG_FRANKA_SIM_PYTHON)?"
                );
            }
            assert!(
                Instant::now() < deadline,
                "the franka-sim server never listened"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
        server
    }

    fn url(&self) -> String {
        format!("franka://127.0.0.1:{}", self.port)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        let deadline = Instant::now() + Duration::from_secs(10);
        while self.child.try_wait().ok().flatten().is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn drive(args: &[&str]) -> Output {
    spg(&[&["drive"], args].concat())
}

fn summary(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// The SPG periods a run's summary covers: the steps taken and the periods stepped over after
/// late states (the SPG's time is the robot's).
fn periods(s: &serde_json::Value) -> u64 {
    s["steps"].as_u64().unwrap() + s["stale_periods"].as_u64().unwrap_or(0)
}

/// The outputs of a waypoints run cut short in `out`: kept under the `.interrupted.*` names
/// (summary, recording of as many steps as the summary says, layout), none under a complete
/// run's name. Returns the summary.
fn kept_interrupted_waypoints(out: &Path) -> serde_json::Value {
    let s = summary(&out.join("waypoints.interrupted.summary.json"));
    let series = spg_record::read_series(&out.join("waypoints.interrupted.rrd")).unwrap();
    let steps = s["steps"].as_u64().unwrap() as usize;
    assert_eq!(series["/plots/tau_s"].rows.len(), steps, "{s}");
    assert!(out.join("waypoints.interrupted.rbl").exists());
    assert!(
        !out.join("waypoints.rrd").exists(),
        "a complete run's name was used"
    );
    s
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// RMS of `|q_v − q|` over every joint and step, from the recorded `τ_s = K(q_v − q)`.
fn tracking_rms(series: &BTreeMap<String, spg_record::Series>, stiffness: f64) -> f64 {
    let tau = &series["/plots/tau_s"];
    let (mut sum, mut count) = (0.0, 0);
    for row in &tau.rows {
        for t in row {
            sum += (t / stiffness).powi(2);
            count += 1;
        }
    }
    (sum / count as f64).sqrt()
}

#[test]
#[ignore = "needs franka-sim 1.1.7 (SPG_FRANKA_SIM_PYTHON): cargo test --release --test franka_sim -- --ignored"]
fn a_free_space_scene_runs_over_fci() {
    let _turn = one_at_a_time();
    let dir = temp_dir("franka-free");
    // In lockstep: the replay below compares the physics with the run's clock.
    let server = Server::with_args(&dir, None, None, &["--lockstep"]);
    let out = dir.join("out");
    let o = drive(&[
        "scenes/fr3/waypoints.toml",
        "--robot",
        &server.url(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&out.join("waypoints.summary.json"));
    // Measured 1.000 on the loaded machine; the robot itself aborts below 0.9-ish.
    let rate = s["command_success_rate"].as_f64().unwrap();
    assert!(rate >= 0.95, "command success rate {rate}");
    assert_eq!(s["fallbacks"], 0, "{s}");
    assert_eq!(s["held"], 0, "{s}");
    assert_eq!(periods(&s), 5000, "{s}");
    assert!(s["robot"].as_str().unwrap().starts_with("franka://"), "{s}");
    assert!(s["cycle_p50"].as_f64().unwrap() > 0.0, "{s}");
    // The tool's path: measured RMS 0.2-0.9 mm per axis, max 2 mm (rapier: 0.8 mm, 1.6 mm).
    let position = s["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "position")
        .unwrap();
    for (rms, max) in position["rms_error"]
        .as_array()
        .unwrap()
        .iter()
        .zip(position["max_error"].as_array().unwrap())
    {
        assert!(rms.as_f64().unwrap() < 0.003, "position RMS error {rms} m");
        assert!(max.as_f64().unwrap() < 0.01, "position max error {max} m");
    }
    // The recording reads back, robots and series there; joint tracking measured 2.6 mrad RMS.
    let rrd = out.join("waypoints.rrd");
    let contents = spg_record::read_contents(&rrd).unwrap();
    for e in [
        "/world/robot/physical/link7",
        "/world/robot/virtual/link7",
        "/plots/tau_s",
        "/plots/tank",
    ] {
        assert!(contents.contains_key(e), "the recording lacks {e}");
    }
    // The robot measures no contact wrench: none is recorded (not a series of zeros).
    for e in ["/plots/contact_force", "/world/wrench/contact"] {
        assert!(
            !contents.keys().any(|k| k.starts_with(e)),
            "the recording has {e}"
        );
    }
    let series = spg_record::read_series(&rrd).unwrap();
    assert_eq!(
        series["/plots/tau_s"].rows.len() as u64,
        s["steps"].as_u64().unwrap()
    );
    let tracking = tracking_rms(&series, 400.0);
    assert!(tracking < 0.01, "|q_v − q| RMS {tracking} rad");
    eprintln!("success rate {rate}, |q_v − q| RMS {tracking:.5} rad");
    drop(server);

    // The run replayed open loop on the workbench's FR3: with the scene's `franka` preset (the
    // drives franka-sim's model has) the joints follow the robot's within 0.13 mrad RMS
    // (measured), with the ideal robot (no rotor inertia, no friction) 2.3 mrad: the replay sees
    // the drives.
    let replay_rms = |scene: Option<&str>, folder: &str| {
        let c = replay_comparison(&rrd, scene, false, &dir.join(folder));
        assert_eq!(c["steps"], s["steps"], "every step compared: {c}");
        c["q_rms"].as_f64().unwrap()
    };
    let own = replay_rms(None, "replay");
    let ideal_scene = write_scene(
        &dir,
        "waypoints_ideal.toml",
        &with_preset(&scene_text("fr3/waypoints.toml"), "ideal"),
    );
    let ideal = replay_rms(Some(&ideal_scene), "replay_ideal");
    eprintln!(
        "replayed: q RMS {own:.5} rad on the franka preset, {ideal:.5} rad on the ideal robot"
    );
    assert!(own < 1e-3, "q RMS {own} rad on the scene's preset");
    assert!(
        own < ideal / 3.0,
        "{own} rad against {ideal} rad on the ideal robot"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs franka-sim 1.1.7 (SPG_FRANKA_SIM_PYTHON): cargo test --release --test franka_sim -- --ignored"]
fn pressing_on_the_table_over_fci_the_estimate_matches_mujocos_contact_force() {
    let _turn = one_at_a_time();
    let dir = temp_dir("franka-press");
    let server = Server::start(&dir, true);
    let out = dir.join("out");
    let o = drive(&[
        "scenes/fr3/press_circle.toml",
        "--robot",
        &server.url(),
        "--out",
        out.to_str().unwrap(),
        "--duration",
        "12",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    // The stack's worst case is information, never a warning (one comes only from steps that
    // miss the cycle, `tests/step_bound.rs`).
    assert!(
        !String::from_utf8_lossy(&o.stderr).contains("worst case"),
        "{}",
        text(&o)
    );
    let contacts = server.contacts.clone();
    drop(server);
    let s = summary(&out.join("press_circle.summary.json"));
    assert_eq!(s["fallbacks"], 0, "{s}");
    // h_s, base axes, as the SPG estimated it: the tool presses down (−z) on the table.
    let series = spg_record::read_series(&out.join("press_circle.rrd")).unwrap();
    let h = &series["/plots/h_s_base"];
    let h_z: Vec<f64> = h.rows.iter().map(|r| r[2]).collect();
    // MuJoCo's contact force of the robot on the table, on the server's clock (the two clocks
    // differ: the server started first), aligned with h_s at the touchdown.
    let (t_true, f_true) = contact_log_z(&contacts);
    let press = press_windows(&h.times, &h_z, &t_true, &f_true);
    assert_press_estimate(&press, "scenes/fr3/press_circle.toml");
    // The true normal force while sliding, inside every half second, within the 1 N the
    // workbench's rapier FR3 holds (tests/contact_chatter.rs). Read 0.62-0.83 N over six runs
    // (one beside two busy loops), in contact on every physics step. Before MuJoCo's table
    // force set in continuously (`assets/ifc_preset.py`, `CONTACT_ONSET_DEPTH_M`) the sliding
    // tool's micrometre hops cleared the surface on about 2 % of the steps, each a step without
    // contact force: 1.8-2.1 N; on MuJoCo's default table 3.8-5.4 N.
    let slide = assert_slide_std(&press, &t_true, &f_true);
    // The touchdown on the table's surface, as the fidelity matrix measures it (the largest
    // 2 ms mean in the first second of contact): franka-sim's within 20 % of the workbench's
    // rapier FR3 on the same surface (17.4 and 17.7 N in the matrix; on the engines' own
    // contacts 9.2 and 58.0 N).
    let rapier = {
        let out = dir.join("rapier");
        let o = spg(&[
            "run",
            "scenes/fr3/press_circle.toml",
            "--duration",
            "3",
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", text(&o));
        let series = spg_record::read_series(&out.join("press_circle.rrd")).unwrap();
        let f = &series["/plots/contact_force"];
        let f_z: Vec<f64> = f.rows.iter().map(|r| r[2]).collect();
        touchdown_peak(&f.times, &f_z, 0.002)
    };
    let franka_sim = touchdown_peak(&t_true, &f_true, 0.002);
    eprintln!("touchdown peak: franka-sim {franka_sim:.2} N, rapier {rapier:.2} N");
    assert!(
        (franka_sim - rapier).abs() <= 0.2 * rapier.min(franka_sim),
        "touchdown peak: franka-sim {franka_sim:.1} N, rapier {rapier:.1} N"
    );
    let out_of_contact = t_true
        .iter()
        .zip(&f_true)
        .filter(|(t, f)| **t >= slide.0 && **t < slide.1 && f.abs() < 0.01)
        .count() as f64
        / t_true
            .iter()
            .filter(|t| **t >= slide.0 && **t < slide.1)
            .count() as f64;
    eprintln!(
        "out of contact on {:.1} % of the physics steps while sliding",
        100.0 * out_of_contact
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs franka-sim 1.1.7 (SPG_FRANKA_SIM_PYTHON): cargo test --release --test franka_sim -- --ignored"]
fn the_wipe_runs_its_phases_over_fci_sequenced_by_the_estimate() {
    let _turn = one_at_a_time();
    let dir = temp_dir("franka-wipe");
    // The table of `scenes/skills/fr3_wipe.toml`: its top 5 cm below the tool at q0.
    let server = Server::with_table(&dir, Some([0.45, 0.0, 0.3753, 0.6, 0.8, 0.1]), None);
    let out = dir.join("out");
    let o = drive(&[
        "scenes/skills/fr3_wipe.toml",
        "--robot",
        &server.url(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    drop(server);
    let s = summary(&out.join("fr3_wipe.summary.json"));
    // The monitors ran in the robot's callback; the switches reached the observers' thread.
    let phases: Vec<(&str, &str)> = s["phases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["name"].as_str().unwrap(),
                p["outcome"].as_str().unwrap_or("-"),
            )
        })
        .collect();
    assert_eq!(
        phases,
        [
            ("approach", "touched"),
            ("press", "pressing"),
            ("wipe", "wiped"),
            ("retract", "done")
        ],
        "{s}"
    );
    assert_eq!(s["application_outcome"], "done");
    assert_eq!(s["dropped_samples"], 0, "{s}");
    // The touch was detected on MuJoCo's table, 5 cm below: after about 2.5 s of the 2 cm/s
    // approach (the estimate's 5 N threshold, friction-compensated, and the lag add a few tenths).
    let touched = s["phases"][0]["end"].as_f64().unwrap();
    assert!((2.4..3.5).contains(&touched), "touched at {touched} s");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs franka-sim 1.1.7 (SPG_FRANKA_SIM_PYTHON): cargo test --release --test franka_sim -- --ignored"]
fn a_stalled_client_is_stopped_by_the_robot_and_what_was_recorded_is_kept() {
    let _turn = one_at_a_time();
    let dir = temp_dir("franka-stall");
    let server = Server::start(&dir, false);
    let out = dir.join("out");
    // One callback sleeps 60 ms at 1.5 s into the run (cycle 1500).
    let o = drive(&[
        "scenes/fr3/waypoints.toml",
        "--robot",
        &server.url(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--test-stall",
        "1500:60",
    ]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(1), "{all}");
    assert!(all.contains("communication_constraints_violation"), "{all}");
    // The recording up to the stall reads back, as long as the summary says.
    let s = kept_interrupted_waypoints(&out);
    assert!(
        s["robot_error"]
            .as_str()
            .unwrap()
            .contains("communication_constraints_violation"),
        "{s}"
    );
    let reached = s["duration"].as_f64().unwrap();
    assert!((1.4..2.0).contains(&reached), "stopped at {reached} s");
    drop(server);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs franka-sim 1.1.7 (SPG_FRANKA_SIM_PYTHON): cargo test --release --test franka_sim -- --ignored"]
fn a_robot_that_vanishes_mid_run_is_reported_lost_and_what_was_recorded_is_kept() {
    let _turn = one_at_a_time();
    let dir = temp_dir("franka-lost");
    let mut server = Server::start(&dir, false);
    let out = dir.join("out");
    let url = server.url();
    let run = spawn_spg(&[
        "drive",
        "scenes/fr3/waypoints.toml",
        "--robot",
        &url,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    wait_for_start(&out, "waypoints");
    std::thread::sleep(Duration::from_millis(500));
    // The robot's controller dies without a word (SIGKILL: no socket is closed politely).
    server.child.kill().unwrap();
    server.child.wait().unwrap();
    let o = run.wait_with_output().unwrap();
    let all = text(&o);
    assert_eq!(o.status.code(), Some(1), "{all}");
    assert!(all.contains("robot lost at t = "), "{all}");
    assert!(!all.contains("cannot connect"), "{all}");
    let s = kept_interrupted_waypoints(&out);
    let error = s["robot_error"].as_str().unwrap();
    assert!(error.contains("robot lost at t = "), "{s}");
    // The time it names is robot time into the motion, before the run's end (10 s).
    let at: f64 = error
        .split("robot lost at t = ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no time in {error:?}"));
    assert!(at > 0.0 && at < 10.0, "lost at {at} s");
    drop(server);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs franka-sim 1.1.7 (SPG_FRANKA_SIM_PYTHON): cargo test --release --test franka_sim -- --ignored"]
fn realtime_prepares_the_loop_thread_and_says_what_the_system_refused() {
    let _turn = one_at_a_time();
    let dir = temp_dir("franka-realtime");
    let server = Server::start(&dir, false);
    let out = dir.join("out");
    let o = drive(&[
        "scenes/fr3/waypoints.toml",
        "--robot",
        &server.url(),
        "--out",
        out.to_str().unwrap(),
        "--duration",
        "1",
        "--realtime",
        "--cpu",
        "0",
    ]);
    let all = text(&o);
    assert!(o.status.success(), "{all}");
    assert!(all.contains("realtime: stack pre-faulted"), "{all}");
    assert!(
        all.contains("realtime: loop thread pinned to CPU 0"),
        "{all}"
    );
    // Each of these is done or refused with a warning, whichever this machine allows.
    for (done, refused) in [
        (
            "realtime: memory locked",
            "warning: realtime: memory not locked",
        ),
        (
            "realtime: loop thread on SCHED_FIFO",
            "warning: realtime: loop thread not on SCHED_FIFO",
        ),
        (
            "realtime: PREEMPT_RT kernel",
            "warning: realtime: the kernel is not PREEMPT_RT",
        ),
    ] {
        assert!(
            all.contains(done) != all.contains(refused),
            "{done:?} or {refused:?}: {all}"
        );
    }
    let s = summary(&out.join("waypoints.summary.json"));
    assert_eq!(periods(&s), 500, "{s}");
    drop(server);
    std::fs::remove_dir_all(&dir).unwrap();
}

// Needs no server: it runs with the workspace's tests.
#[test]
fn no_robot_or_the_wrong_robot_is_a_clear_error_and_nothing_is_written() {
    let _turn = one_at_a_time();
    let dir = temp_dir("franka-none");
    let out = dir.join("out");
    // Nobody listens.
    let started = Instant::now();
    let o = drive(&[
        "scenes/fr3/waypoints.toml",
        "--robot",
        &format!("franka://127.0.0.1:{}", free_port()),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "{:?}",
        started.elapsed()
    );
    assert!(text(&o).contains("cannot connect"), "{}", text(&o));
    assert!(!out.exists(), "outputs written");
    // A scene whose robot has six joints: refused before connecting.
    let six = root().join("assets/fr3/fr3.urdf");
    let urdf = std::fs::read_to_string(&six).unwrap().edit(
        r#"<joint name="joint7" type="revolute">"#,
        r#"<joint name="joint7" type="fixed">"#,
    );
    let urdf_path = dir.join("fr3_six.urdf");
    std::fs::write(&urdf_path, urdf).unwrap();
    let scene = write_scene(
        &dir,
        "six.toml",
        &format!(
            r#"description = "six joints"
[robot]
urdf = "{}"
base = "base"
tip = "tool_tip"
stiffness = 400.0
q0 = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796]
acceleration_limit = 10.0
[spg]
dt = 0.002
rho = 0.01
[[levels]]
name = "posture"
[[levels.tasks]]
name = "posture"
type = "joint_position"
target = [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796]
[run]
duration = 1.0
"#,
            urdf_path.display()
        ),
    );
    let started = Instant::now();
    let o = drive(&[
        &scene,
        "--robot",
        "franka://127.0.0.1:1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(started.elapsed() < Duration::from_secs(5));
    assert!(
        text(&o).contains("joints: the scene says 6"),
        "{}",
        text(&o)
    );
    assert!(!out.exists(), "outputs written");
    // Bad arguments are refused before anything is reached.
    for (flag, value, says) in [
        ("--mode", "velocity", "expected torque or position"),
        ("--move-velocity", "0", "must be positive"),
        ("--duration", "0", "must be positive"),
    ] {
        let o = drive(&[
            "scenes/fr3/waypoints.toml",
            "--robot",
            "franka://127.0.0.1:1",
            flag,
            value,
        ]);
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        assert!(text(&o).contains(says), "{flag} {value}: {}", text(&o));
    }
    let o = drive(&[
        "scenes/fr3/waypoints.toml",
        "--robot",
        "franka://127.0.0.1:1",
        "--cpu",
        "0",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--realtime"), "{}", text(&o));
    let o = drive(&["scenes/fr3/waypoints.toml", "--robot", "http://127.0.0.1:1"]);
    assert!(
        text(&o).contains("expected franka://HOST[:PORT]"),
        "{}",
        text(&o)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs franka-sim 1.1.7 (SPG_FRANKA_SIM_PYTHON): cargo test --release --test franka_sim -- --ignored"]
fn ctrl_c_ends_the_motion_keeps_the_outputs_and_exits_130() {
    let _turn = one_at_a_time();
    let dir = temp_dir("franka-interrupt");
    let server = Server::start(&dir, false);
    let out = dir.join("out");
    let url = server.url();
    let out_arg = out.to_str().unwrap();
    let mut run = spawn_spg(&[
        "drive",
        "scenes/fr3/waypoints.toml",
        "--robot",
        &url,
        "--out",
        out_arg,
        "--quiet",
    ]);
    // Once the run is in its loop (its staged recording exists), and a second into it.
    wait_for_start(&out, "waypoints");
    std::thread::sleep(Duration::from_secs(1));
    Command::new("kill")
        .args(["-INT", &run.id().to_string()])
        .status()
        .unwrap();
    let started = Instant::now();
    let status = run.wait().unwrap();
    assert!(
        started.elapsed() < Duration::from_secs(5),
        "{:?}",
        started.elapsed()
    );
    assert_eq!(status.code(), Some(130));
    let s = kept_interrupted_waypoints(&out);
    assert_eq!(s["interrupted"], true, "{s}");
    assert!(s["robot_error"].is_null(), "{s}");
    // A second of a 1 kHz loop is 1000 cycles when the server keeps real time; on CI's loaded
    // 2-core machine it kept about a quarter of that (274 cycles in that second), so the lower
    // bound asks only that the run drove the robot for a while (50 cycles, a fifth of that).
    let steps = s["steps"].as_u64().unwrap() as usize;
    assert!(steps > 50 && steps < 5000, "{steps} steps");
    // The robot is left idle: the next run connects and drives it.
    let o = drive(&[
        "scenes/fr3/waypoints.toml",
        "--robot",
        &server.url(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--duration",
        "1",
    ]);
    assert!(o.status.success(), "{}", text(&o));
    drop(server);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The identification over FCI, against the other engine: franka-sim's FR3 written with drives
/// the workbench does not know (`hidden_fr3_preset`: rotor inertia ×0.7, dry friction ×1.5 and
/// ×0.6 on alternate joints), driven through the identification motion and identified from the
/// stock `franka` preset. The server runs in lockstep (`sim_server.py --lockstep`: one physics
/// step per state sent), the time franka-sim reports being then its physics' own, as a robot's
/// is. The motion excites every joint at three speeds each way, so each joint's rotor inertia
/// (the starts and stops) and dry friction (the lag at constant speed) are identifiable; the
/// fit runs on the workbench's engine, whose joint friction and integrator are not MuJoCo's, so
/// the bounds are the engines' difference, not the fit's round-off (the same engine recovers
/// every number to 1e-4: `identify.rs`).
/// The identification over FCI, against the other engine: franka-sim's FR3 written with drives
/// the workbench does not know (`hidden_fr3_preset`: rotor inertia ×0.7, dry friction ×1.5 and
/// ×0.6 on alternate joints), driven through the identification motion and identified from the
/// stock `franka` preset. The server runs in lockstep (`sim_server.py --lockstep`: one physics
/// step per state sent), the time franka-sim reports being then its physics' own, as a robot's
/// is. The motion excites every joint at three speeds each way, so each joint's rotor inertia
/// (the starts and stops) and dry friction (the lag at constant speed) are identifiable; the
/// fit runs on the workbench's engine, whose joint friction and integrator are not MuJoCo's, so
/// the bounds are the engines' difference, not the fit's round-off (the same engine recovers
/// every number to 1e-4: `identify.rs`).
#[test]
#[ignore = "needs franka-sim 1.1.7 (SPG_FRANKA_SIM_PYTHON): cargo test --release --test franka_sim -- --ignored"]
fn identify_recovers_a_hidden_fr3s_drives_over_fci() {
    let _turn = one_at_a_time();
    let dir = temp_dir("franka-identify");
    let hidden = hidden_fr3_preset(&dir);
    let server = Server::with_args(
        &dir,
        None,
        None,
        &["--preset", hidden.to_str().unwrap(), "--lockstep"],
    );
    let out = dir.join("out");
    let o = drive(&[
        "scenes/fr3/identify.toml",
        "--robot",
        &server.url(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    drop(server);
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&out.join("identify.summary.json"));
    assert_eq!(s["fallbacks"], 0, "{s}");
    // Measured in two runs: rotor inertia within 7.6-7.8 % (joint 7, the lightest drive; the
    // others within 2 %), dry friction within 1.4 %; the replay's joint RMS 0.58 mrad on the
    // stock preset, 0.054-0.061 mrad identified (9.4-10.8× less).
    let rrd = out.join("identify.rrd");
    identify_hidden_fr3(&dir, &rrd, "scenes/fr3/identify.toml", "armature,coulomb")
        .assert_within((0.15, 0.0), (0.05, 0.0));
    std::fs::remove_dir_all(&dir).unwrap();
}
