//! `spg drive --robot ros2://…`: the workbench's FR3 as a simulated ROS 2 robot written against
//! an independent DDS implementation — `tests/ros2/robot.py`, MuJoCo behind Eclipse Cyclone DDS
//! (`cyclonedds` from PyPI), publishing `sensor_msgs/JointState` and applying the
//! `std_msgs/Float64MultiArray` set-points it receives through its joint impedance — driven by
//! the workbench's ROS 2 backend (ros2-client, RustDDS). Each test has a DDS domain of its own,
//! so that tests and anything else on the machine never hear one another.
//!
//! The peer runs in wall-clock real time, not in lock-step with the SPG: the numbers vary from
//! run to run, and each bound below says what a run on the project's loaded 2-core machine
//! showed. The tests take turns, so that one peer and one `spg` share the machine at a time.
//!
//! Needs `cyclonedds` 11.0.1, mujoco and numpy in the Python named by `SPG_ROS2_PYTHON`
//! (default `python3`), which a machine with only the Rust toolchain lacks: the tests that start
//! a peer are ignored by `cargo test --workspace --release` and run by `cargo test --release
//! --test ros2 -- --ignored`, which `.ci/run` runs after installing them in a virtual
//! environment. Run so without them, they fail and say so.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::*;
use spg_ros2::msg::{
    Float64MultiArray, Header, JointState, MultiArrayDimension, MultiArrayLayout, StringMsg, Time,
    Vector3, Wrench, WrenchStamped,
};

static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner())
}

const IGNORED: &str = "needs cyclonedds, mujoco (SPG_ROS2_PYTHON)";

fn python() -> String {
    std::env::var("SPG_ROS2_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// The table of `scenes/fr3/press_circle.toml`: centre and size (m).
const TABLE: [f64; 6] = [0.45, 0.0, 0.4243, 0.6, 0.8, 0.1];

/// The FR3 scenes' q0 (the waypoints scene's; the press scene starts there too).
fn q0() -> Vec<f64> {
    spg_workbench::scene::Scene::load(root().join("scenes/fr3/waypoints.toml"))
        .unwrap()
        .file
        .robot
        .q0
}

fn q_string(q: &[f64]) -> String {
    q.iter()
        .map(|v| v.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

/// A simulated ROS 2 robot, stopped (SIGTERM, then waited for) when dropped.
struct Peer {
    child: Child,
    domain: u16,
    contacts: PathBuf,
    commands: PathBuf,
    view: PathBuf,
}

impl Peer {
    /// A peer whose arm starts 0.1 rad from the scenes' q0 on joints 2 and 4 (without the
    /// table: with it, that start pushes the tool into it), or at q0 (with the table).
    fn start(dir: &Path, domain: u16, table: bool, extra: &[&str]) -> Peer {
        let contacts = dir.join(format!("contacts-{domain}.csv"));
        let commands = dir.join(format!("commands-{domain}.csv"));
        let view = dir.join(format!("view-{domain}.csv"));
        let mut start = q0();
        if !table {
            start[1] += 0.1;
            start[3] -= 0.1;
        }
        let mut cmd = Command::new(python());
        cmd.arg(root().join("tests/ros2/robot.py"))
            .args(["--domain", &domain.to_string(), "--q0", &q_string(&start)])
            .arg("--contacts")
            .arg(&contacts)
            .arg("--commands")
            .arg(&commands)
            .arg("--view-log")
            .arg(&view)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::null());
        if table {
            cmd.arg("--table").args(TABLE.map(|v| v.to_string()));
            if let Some(surface) = press_table_surface() {
                cmd.arg("--surface").args(surface.map(|v| v.to_string()));
            }
        }
        let child = cmd
            .spawn()
            .unwrap_or_else(|e| panic!("{}: cannot start the ROS 2 peer: {e}", python()));
        Peer {
            child,
            domain,
            contacts,
            commands,
            view,
        }
    }

    /// The address `spg drive` is given: the peer's domain, its gains topic, a generous wait for
    /// its first state (the peer imports MuJoCo and writes its model first).
    fn url(&self, extra: &str) -> String {
        format!(
            "ros2://{}?gains=spg_impedance/gains&wait=60{extra}",
            self.domain
        )
    }

    /// Stops the peer and returns the lines of one of its logs (without the header).
    fn lines(path: &Path) -> Vec<String> {
        std::fs::read_to_string(path)
            .unwrap_or_default()
            .lines()
            .skip(1)
            .map(str::to_string)
            .collect()
    }
}

impl Drop for Peer {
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

/// `spg drive SCENE --robot URL --out OUT EXTRA…`.
fn drive_peer(scene: &str, url: &str, out: &Path, extra: &[&str]) -> Output {
    let out = out.to_str().unwrap();
    drive(&[&[scene, "--robot", url, "--out", out], extra].concat())
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn summary(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

/// How long the set-points the peer logged in `commands` span on its clock (s).
fn command_span(commands: &Path) -> f64 {
    let times: Vec<f64> = Peer::lines(commands)
        .iter()
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    times.last().unwrap() - times.first().unwrap()
}

/// The SPG periods a run's summary covers: the steps taken and the periods stepped over after
/// late states (the SPG's time is the robot's).
fn periods(s: &serde_json::Value) -> u64 {
    s["steps"].as_u64().unwrap() + s["stale_periods"].as_u64().unwrap_or(0)
}

fn files_in(dir: &Path) -> Vec<String> {
    match std::fs::read_dir(dir) {
        Ok(entries) => entries
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect(),
        Err(_) => Vec::new(),
    }
}

/// After a refused run: the peer (stopped here, half a second on) received no set-point, and
/// nothing was written into `out`.
fn assert_nothing_sent_or_written(peer: Peer, out: &Path) {
    std::thread::sleep(Duration::from_millis(500));
    let commands = peer.commands.clone();
    drop(peer);
    assert_eq!(
        Peer::lines(&commands),
        Vec::<String>::new(),
        "a set-point was sent"
    );
    assert_eq!(files_in(out), Vec::<String>::new(), "something was written");
}

/// The position task's RMS and max error per axis, from a summary.
fn position_errors(s: &serde_json::Value) -> Vec<(f64, f64)> {
    let task = s["tasks"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["name"] == "position")
        .unwrap();
    task["rms_error"]
        .as_array()
        .unwrap()
        .iter()
        .zip(task["max_error"].as_array().unwrap())
        .map(|(r, m)| (r.as_f64().unwrap(), m.as_f64().unwrap()))
        .collect()
}

// ---------------------------------------------------------------------------------------------
// The messages, field by field against Cyclone DDS's decoding.

/// Whether two JSON values are equal, numbers to 1e-12 relative (a float's text may differ in
/// its last digit).
fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    use serde_json::Value::*;
    match (a, b) {
        (Number(x), Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() <= 1e-12 * x.abs().max(1.0)
        }
        (Array(x), Array(y)) => x.len() == y.len() && x.iter().zip(y).all(|(x, y)| same(x, y)),
        (Object(x), Object(y)) => {
            x.len() == y.len() && x.iter().all(|(k, v)| y.get(k).is_some_and(|w| same(v, w)))
        }
        _ => a == b,
    }
}

/// Sends `message` to the echo peer on `spg_echo/in/<T>` until its echo comes back on
/// `spg_echo/out/<T>`; returns the echo.
fn round_trip<M>(node: &mut spg_ros2::Ros2Node, name: &str, message: &M) -> M
where
    M: spg_ros2::msg::TypeName
        + serde::Serialize
        + serde::de::DeserializeOwned
        + Clone
        + std::fmt::Debug
        + 'static,
{
    let reliable = spg_ros2::qos(
        spg_ros2::Reliability::Reliable,
        10,
        spg_ros2::Durability::Volatile,
    );
    let publisher = node
        .publisher::<M>(&format!("/spg_echo/in/{name}"), reliable.clone())
        .unwrap();
    let subscription = node
        .subscription::<M>(&format!("/spg_echo/out/{name}"), reliable)
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        assert!(Instant::now() < deadline, "{name}: no echo within 30 s");
        publisher.publish(message.clone()).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        if let Ok(Some((echo, _))) = subscription.take() {
            return echo;
        }
    }
}

#[test]
#[ignore = "needs cyclonedds, mujoco (SPG_ROS2_PYTHON): cargo test --release --test ros2 -- --ignored"]
fn every_message_type_round_trips_through_cyclone_dds_field_by_field() {
    let _turn = one_at_a_time();
    let domain = 11;
    let echo = Command::new(python())
        .arg(root().join("tests/ros2/echo.py"))
        .args(["--domain", &domain.to_string(), "--seconds", "120"])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e} ({IGNORED})", python()));
    let options = spg_ros2::Ros2Options::parse(&format!("ros2://{domain}")).unwrap();
    let mut node = spg_ros2::Ros2Node::join(&options).unwrap();
    let header = Header {
        stamp: Time {
            sec: 12,
            nanosec: 345_678_901,
        },
        frame_id: "fr3_link0".into(),
    };
    let joint_state = JointState {
        header: header.clone(),
        name: vec![
            "joint1".into(),
            "a_much_longer_joint_name_2".into(),
            "j3".into(),
        ],
        position: vec![0.5, -1.25e-3, std::f64::consts::PI],
        velocity: vec![],
        effort: vec![87.0, -12.5],
    };
    let array = Float64MultiArray {
        layout: MultiArrayLayout {
            dim: vec![
                MultiArrayDimension {
                    label: "stiffness_damping".into(),
                    size: 2,
                    stride: 6,
                },
                MultiArrayDimension {
                    label: "joint".into(),
                    size: 3,
                    stride: 3,
                },
            ],
            data_offset: 1,
        },
        data: vec![200.0, 300.0, 400.0, 1.5, -2.25, 1e-300],
    };
    let wrench = WrenchStamped {
        header,
        wrench: Wrench {
            force: Vector3 {
                x: 1.0,
                y: -2.0,
                z: -10.125,
            },
            torque: Vector3 {
                x: 0.001,
                y: 0.0,
                z: -7.5,
            },
        },
    };
    let string = StringMsg {
        data: "press".into(),
    };
    assert_eq!(
        round_trip(&mut node, "JointState", &joint_state),
        joint_state
    );
    assert_eq!(round_trip(&mut node, "Float64MultiArray", &array), array);
    assert_eq!(round_trip(&mut node, "WrenchStamped", &wrench), wrench);
    assert_eq!(round_trip(&mut node, "String", &string), string);
    let _ = Command::new("kill")
        .args(["-TERM", &echo.id().to_string()])
        .status();
    let out = echo.wait_with_output().unwrap();
    // What Cyclone DDS decoded, field by field: the first of each type it printed.
    let mut decoded: BTreeMap<String, serde_json::Value> = BTreeMap::new();
    for line in String::from_utf8_lossy(&out.stdout).lines().skip(1) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        decoded
            .entry(v["type"].as_str().unwrap().to_string())
            .or_insert(v["message"].clone());
    }
    for (name, sent) in [
        ("JointState", serde_json::to_value(&joint_state).unwrap()),
        ("Float64MultiArray", serde_json::to_value(&array).unwrap()),
        ("WrenchStamped", serde_json::to_value(&wrench).unwrap()),
        ("String", serde_json::to_value(&string).unwrap()),
    ] {
        let got = decoded
            .get(name)
            .unwrap_or_else(|| panic!("Cyclone DDS decoded no {name}"));
        assert!(
            same(&sent, got),
            "{name}: sent {sent}, Cyclone DDS read {got}"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// Driving the simulated robot.

#[test]
#[ignore = "needs cyclonedds, mujoco (SPG_ROS2_PYTHON): cargo test --release --test ros2 -- --ignored"]
fn a_free_space_scene_runs_over_ros2_and_the_view_is_published() {
    let _turn = one_at_a_time();
    let dir = temp_dir("ros2-free");
    let peer = Peer::start(&dir, 12, false, &[]);
    let out = dir.join("out");
    let o = drive_peer(
        "scenes/fr3/waypoints.toml",
        &peer.url(""),
        &out,
        &["--quiet"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let (commands, view) = (peer.commands.clone(), peer.view.clone());
    drop(peer);
    let s = summary(&out.join("waypoints.summary.json"));
    assert_eq!(periods(&s), 5000, "{s}");
    assert_eq!(s["fallbacks"], 0, "{s}");
    assert_eq!(s["held"], 0, "{s}");
    assert!(s["robot"].as_str().unwrap().starts_with("ros2://12"), "{s}");
    assert!(s["cycle_p50"].as_f64().unwrap() > 0.0, "{s}");
    // The peer publishes a state every 2 ms, the SPG's period; some come late when the peer
    // (Python, real time) or the machine stalls. Measured 0.1-2 % here; bounded at 10 %.
    let stale = s["stale_periods"].as_u64().unwrap();
    assert!(stale <= 500, "{stale} periods without a fresh joint state");
    // The tool's path, as over FCI (tests/franka_sim.rs: RMS 3 mm, max 10 mm).
    for (rms, max) in position_errors(&s) {
        assert!(rms < 0.003, "position RMS error {rms} m");
        assert!(max < 0.01, "position max error {max} m");
    }
    // The robot received the move to q0 and then a set-point per period.
    let received = Peer::lines(&commands).len();
    assert!(received >= 4500, "the peer received {received} set-points");
    // The recording reads back.
    let series = spg_record::read_series(&out.join("waypoints.rrd")).unwrap();
    assert_eq!(
        series["/plots/tau_s"].rows.len() as u64,
        s["steps"].as_u64().unwrap()
    );
    // The SPG's view arrived at the peer: h_s in the base frame, the task errors labelled with
    // the stack's tasks, the tank's levels, the set-point, and the phase (the scene's name).
    let view = Peer::lines(&view);
    let count = |topic: &str| view.iter().filter(|l| l.starts_with(topic)).count();
    for topic in [
        "h_s,",
        "h_s_band,",
        "task_errors,",
        "tank_energy,",
        "set_point,",
    ] {
        // Best effort, read every 10 ms by the peer: measured 4900-5000 of 5000.
        assert!(count(topic) >= 2500, "{topic} {} messages", count(topic));
    }
    assert!(view.iter().any(|l| l.starts_with("h_s,base,")), "h_s frame");
    // h_s's band: the franka preset's friction through J⁺ᵀ, never negative, some of it along
    // every force axis.
    let bands: Vec<Vec<f64>> = view
        .iter()
        .filter_map(|l| l.strip_prefix("h_s_band,base,"))
        .map(|l| l.split(',').skip(1).map(|v| v.parse().unwrap()).collect())
        .collect();
    assert!(
        bands
            .iter()
            .all(|b| b.len() == 6 && b.iter().all(|v| *v >= 0.0)),
        "bands: {:?}",
        bands.first()
    );
    assert!(
        bands.iter().any(|b| b[..3].iter().all(|v| *v > 0.1)),
        "a band: {:?}",
        bands.first()
    );
    assert!(
        view.iter()
            .any(|l| l.starts_with("task_errors,tasks: torque; orientation; position; posture,")),
        "task labels: {:?}",
        view.iter().find(|l| l.starts_with("task_errors"))
    );
    assert!(view.iter().any(|l| l == "phase,waypoints"), "phase");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs cyclonedds, mujoco (SPG_ROS2_PYTHON): cargo test --release --test ros2 -- --ignored"]
fn pressing_and_sliding_over_ros2_the_estimate_matches_the_peers_contact_force() {
    let _turn = one_at_a_time();
    let dir = temp_dir("ros2-press");
    let peer = Peer::start(&dir, 13, true, &[]);
    let out = dir.join("out");
    let o = drive_peer(
        "scenes/fr3/press_circle.toml",
        &peer.url(""),
        &out,
        &["--duration", "12", "--quiet"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let contacts = peer.contacts.clone();
    drop(peer);
    let s = summary(&out.join("press_circle.summary.json"));
    assert_eq!(s["fallbacks"], 0, "{s}");
    let series = spg_record::read_series(&out.join("press_circle.rrd")).unwrap();
    let h = &series["/plots/h_s_base"];
    let h_z: Vec<f64> = h.rows.iter().map(|r| r[2]).collect();
    // MuJoCo's contact force of the robot on the table, on the peer's clock (the peer started
    // first), aligned with h_s at the touchdown.
    let (t_true, f_true) = contact_log_z(&contacts);
    let press = press_windows(&h.times, &h_z, &t_true, &f_true);
    // As over FCI: h_s held at 10 N, and as close to the true force (the peer's model has the
    // franka preset's joint friction too).
    assert_press_estimate(&press, "scenes/fr3/press_circle.toml");
    // The true normal force while sliding, inside every half second: the peer's FR3 is
    // franka-sim's (the same MJCF, the workbench's table), so the FCI test's bound
    // (tests/franka_sim.rs). Read 0.81-0.88 N over six runs (one beside two busy loops;
    // before the table's force set in continuously, 2.56-2.63 N).
    assert_slide_std(&press, &t_true, &f_true);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs cyclonedds, mujoco (SPG_ROS2_PYTHON): cargo test --release --test ros2 -- --ignored"]
fn joint_states_in_another_order_and_without_velocities_are_mapped_by_name() {
    let _turn = one_at_a_time();
    let dir = temp_dir("ros2-order");
    // Reversed: read by index, joint 1's value would be joint 7's (0.785 rad where the scene
    // starts at 0) and the move to q0 and the path would go elsewhere.
    let peer = Peer::start(&dir, 14, false, &["--order", "reversed", "--no-velocity"]);
    let out = dir.join("out");
    let o = drive_peer(
        "scenes/fr3/waypoints.toml",
        &peer.url(""),
        &out,
        &["--duration", "4", "--quiet"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let commands = peer.commands.clone();
    drop(peer);
    let s = summary(&out.join("waypoints.summary.json"));
    assert_eq!(periods(&s), 2000, "{s}");
    assert_eq!(s["fallbacks"], 0, "{s}");
    for (rms, max) in position_errors(&s) {
        assert!(rms < 0.003, "position RMS error {rms} m");
        assert!(max < 0.01, "position max error {max} m");
    }
    // The set-points the peer received are in the scene's (the URDF's) order: the last one is
    // near the scene's q0 joint by joint, not reversed.
    let last = Peer::lines(&commands).pop().expect("set-points received");
    let q_v: Vec<f64> = last
        .split(',')
        .skip(1)
        .map(|v| v.parse().unwrap())
        .collect();
    for (j, (v, q0)) in q_v.iter().zip(q0()).enumerate() {
        assert!((v - q0).abs() < 0.3, "joint {}: q_v {v}, q0 {q0}", j + 1);
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs cyclonedds, mujoco (SPG_ROS2_PYTHON): cargo test --release --test ros2 -- --ignored"]
fn joint_names_that_differ_from_the_urdfs_are_refused_and_nothing_moves() {
    let _turn = one_at_a_time();
    let dir = temp_dir("ros2-names");
    let peer = Peer::start(&dir, 15, false, &["--rename", "joint4=elbow"]);
    let out = dir.join("out");
    let o = drive_peer(
        "scenes/fr3/waypoints.toml",
        &peer.url(""),
        &out,
        &["--quiet"],
    );
    let all = text(&o);
    assert_eq!(o.status.code(), Some(1), "{all}");
    assert!(all.contains("joint names"), "{all}");
    assert!(all.contains("no joint4"), "{all}");
    assert!(all.contains("elbow"), "{all}");
    assert_nothing_sent_or_written(peer, &out);
    // With the address naming the robot's joint as the robot does, the scene runs.
    let peer = Peer::start(&dir, 15, false, &["--rename", "joint4=elbow"]);
    let o = drive_peer(
        "scenes/fr3/waypoints.toml",
        &peer.url("&joint_names=joint4:elbow"),
        &out,
        &["--duration", "2", "--quiet"],
    );
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&out.join("waypoints.summary.json"));
    assert_eq!(periods(&s), 1000, "{s}");
    drop(peer);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn no_robot_on_the_domain_is_a_clear_error_within_the_wait_and_nothing_is_written() {
    let _turn = one_at_a_time();
    let dir = temp_dir("ros2-none");
    let out = dir.join("out");
    let started = Instant::now();
    let o = drive(&[
        "scenes/fr3/waypoints.toml",
        "--robot",
        "ros2://16/nobody?wait=2",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let took = started.elapsed().as_secs_f64();
    let all = text(&o);
    assert_eq!(o.status.code(), Some(1), "{all}");
    assert!(
        all.contains(
            "no sensor_msgs/JointState on joint_states (DDS topic rt/nobody/joint_states) \
             within 2.0 s on domain 16"
        ),
        "{all}"
    );
    // The wait, after the step bound's measurement (about a second here).
    assert!((2.0..20.0).contains(&took), "took {took:.1} s");
    assert_eq!(
        files_in(&out),
        Vec::<String>::new(),
        "something was written"
    );
    // A malformed address is refused before anything.
    let o = drive(&["scenes/fr3/waypoints.toml", "--robot", "ros2://0?depht=3"]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(1), "{all}");
    assert!(all.contains("unknown key 'depht'"), "{all}");
    // So is a Franka's option.
    let o = drive(&[
        "scenes/fr3/waypoints.toml",
        "--robot",
        "ros2://0",
        "--mode",
        "position",
    ]);
    let all = text(&o);
    assert_eq!(o.status.code(), Some(1), "{all}");
    assert!(all.contains("--mode: a franka:// option"), "{all}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs cyclonedds, mujoco (SPG_ROS2_PYTHON): cargo test --release --test ros2 -- --ignored"]
fn a_robot_that_falls_silent_mid_run_is_reported_lost_within_the_bound_and_the_record_is_kept() {
    let _turn = one_at_a_time();
    let dir = temp_dir("ros2-lost");
    let mark = dir.join("silent");
    // Silent 6 s into the peer's time: after the move to q0 (under a second), in the run.
    let peer = Peer::start(
        &dir,
        17,
        false,
        &[
            "--silent-after",
            "6",
            "--silent-mark",
            mark.to_str().unwrap(),
        ],
    );
    let out = dir.join("out");
    let mut run = spawn_spg(&[
        "drive",
        "scenes/fr3/waypoints.toml",
        "--robot",
        &peer.url("&timeout=0.25"),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let deadline = Instant::now() + Duration::from_secs(120);
    while !mark.exists() {
        assert!(Instant::now() < deadline, "the peer never fell silent");
        std::thread::sleep(Duration::from_millis(5));
    }
    let silent = Instant::now();
    let code = loop {
        if let Some(status) = run.try_wait().unwrap() {
            break status.code();
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let stopped = silent.elapsed().as_secs_f64();
    let o = run.wait_with_output().unwrap();
    let all = text(&o);
    assert_eq!(code, Some(1), "{all}");
    // The bound (0.25 s) and the second the issue allows for the rest (writing the outputs);
    // measured 0.3 s here.
    eprintln!("stopped {stopped:.3} s after the last joint state");
    assert!(
        stopped <= 1.25,
        "stopped {stopped:.2} s after the last joint state"
    );
    assert!(all.contains("robot lost at t = "), "{all}");
    let s = summary(&out.join("waypoints.interrupted.summary.json"));
    let steps = s["steps"].as_u64().unwrap() as usize;
    assert!(steps > 100 && steps < 5000, "{steps} steps");
    let series = spg_record::read_series(&out.join("waypoints.interrupted.rrd")).unwrap();
    assert_eq!(series["/plots/tau_s"].rows.len(), steps, "{s}");
    assert!(
        !out.join("waypoints.rrd").exists(),
        "a complete run's name was used"
    );
    assert!(
        s["robot_error"]
            .as_str()
            .unwrap()
            .contains("robot lost at t = "),
        "{s}"
    );
    drop(peer);
    // States that keep coming with a clock that stopped: lost too, naming the stamps.
    let peer = Peer::start(&dir, 17, false, &["--frozen-after", "6"]);
    let o = drive_peer(
        "scenes/fr3/waypoints.toml",
        &peer.url("&timeout=0.25"),
        &out,
        &["--quiet"],
    );
    let all = text(&o);
    assert_eq!(o.status.code(), Some(1), "{all}");
    assert!(all.contains("robot lost at t = "), "{all}");
    assert!(all.contains("their stamps have not advanced"), "{all}");
    drop(peer);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs cyclonedds, mujoco (SPG_ROS2_PYTHON): cargo test --release --test ros2 -- --ignored"]
fn ctrl_c_ends_the_run_the_robot_holds_the_last_set_point_and_the_record_is_kept() {
    let _turn = one_at_a_time();
    let dir = temp_dir("ros2-interrupt");
    let peer = Peer::start(&dir, 18, false, &[]);
    let out = dir.join("out");
    let mut run = spawn_spg(&[
        "drive",
        "scenes/fr3/waypoints.toml",
        "--robot",
        &peer.url(""),
        "--out",
        out.to_str().unwrap(),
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
    let s = summary(&out.join("waypoints.interrupted.summary.json"));
    assert_eq!(s["interrupted"], true, "{s}");
    assert!(s["robot_error"].is_null(), "{s}");
    let steps = s["steps"].as_u64().unwrap() as usize;
    assert!(steps > 50 && steps < 5000, "{steps} steps");
    assert!(
        !out.join("waypoints.rrd").exists(),
        "a complete run's name was used"
    );
    // Nothing is sent after the run: the robot's controller holds the last set-point.
    std::thread::sleep(Duration::from_millis(500));
    let before = Peer::lines(&peer.commands).len();
    std::thread::sleep(Duration::from_secs(1));
    assert_eq!(
        Peer::lines(&peer.commands).len(),
        before,
        "set-points after the run"
    );
    drop(peer);
    std::fs::remove_dir_all(&dir).unwrap();
}

// ---------------------------------------------------------------------------------------------
// The robot's clock against the SPG's.

#[test]
#[ignore = "needs cyclonedds, mujoco (SPG_ROS2_PYTHON): cargo test --release --test ros2 -- --ignored"]
fn a_robot_slower_than_the_spg_is_refused_before_it_moves_or_runs_at_its_own_rate_when_asked() {
    let _turn = one_at_a_time();
    let dir = temp_dir("ros2-rate");
    // Joint states at 100 Hz against the scene's SPG at 500 Hz (spg.dt = 2 ms).
    let peer = Peer::start(&dir, 19, false, &["--rate", "100"]);
    let out = dir.join("out");
    let o = drive_peer(
        "scenes/fr3/waypoints.toml",
        &peer.url(""),
        &out,
        &["--quiet"],
    );
    let all = text(&o);
    assert_eq!(o.status.code(), Some(1), "{all}");
    for said in [
        "refused",
        "(100 Hz)",
        "(500 Hz)",
        "spg.dt",
        "--at-robot-rate",
    ] {
        assert!(all.contains(said), "{said}: {all}");
    }
    assert_nothing_sent_or_written(peer, &out);

    // Asked to, the SPG steps on the robot's period: the scene's 4 s take 4 s of the robot's
    // clock (the peer's simulated time, which runs in real time), not the five times as long
    // one SPG period per state would take.
    let peer = Peer::start(&dir, 19, false, &["--rate", "100"]);
    let o = drive_peer(
        "scenes/fr3/waypoints.toml",
        &peer.url(""),
        &out,
        &["--duration", "4", "--at-robot-rate"],
    );
    let all = text(&o);
    assert!(o.status.success(), "{all}");
    assert!(
        all.contains("--at-robot-rate: the SPG steps every"),
        "{all}"
    );
    let s = summary(&out.join("waypoints.summary.json"));
    assert_eq!(s["at_robot_rate"], true, "{s}");
    let period = s["robot_state_period"].as_f64().unwrap();
    assert!((period - 0.01).abs() < 0.001, "{s}");
    assert_eq!(s["fallbacks"], 0, "{s}");
    let steps = periods(&s) as f64;
    assert!(
        (steps * period - 4.0).abs() <= period,
        "{steps} periods of {period} s"
    );
    // On time: the SPG's time is the robot's (above), and at the robot's rate the waypoints are
    // tracked within the bounds of the run at the SPG's own 500 Hz.
    for (rms, max) in position_errors(&s) {
        assert!(
            rms < 0.003,
            "position RMS error {rms} m at the robot's rate"
        );
        assert!(max < 0.01, "position max error {max} m at the robot's rate");
    }
    std::thread::sleep(Duration::from_millis(300));
    let commands = peer.commands.clone();
    drop(peer);
    // The set-points on the peer's clock: the move to q0 (half a second here), then the run.
    let span = command_span(&commands);
    assert!(
        (4.0..6.0).contains(&span),
        "the set-points span {span:.3} s of the robot's clock for the scene's 4 s"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
#[ignore = "needs cyclonedds, mujoco (SPG_ROS2_PYTHON): cargo test --release --test ros2 -- --ignored"]
fn late_joint_states_are_counted_and_too_many_in_a_row_stop_the_run_keeping_the_record() {
    let _turn = one_at_a_time();
    let dir = temp_dir("ros2-late");
    // At the SPG's rate, every tenth state 30 ms late: one late state in ten periods, each
    // letting 15 periods pass, over which the SPG steps (its time the stamps'): the scene's 4 s
    // take 4 s of the robot's clock, not the 10 s that one SPG period per state would take.
    let peer = Peer::start(&dir, 20, false, &["--late-every", "10"]);
    let out = dir.join("out");
    let o = drive_peer(
        "scenes/fr3/waypoints.toml",
        &peer.url(""),
        &out,
        &["--duration", "4", "--quiet"],
    );
    assert!(o.status.success(), "{}", text(&o));
    std::thread::sleep(Duration::from_millis(300));
    let commands = peer.commands.clone();
    drop(peer);
    let s = summary(&out.join("waypoints.summary.json"));
    let late = s["late_states"].as_u64().unwrap();
    let stale = s["stale_periods"].as_u64().unwrap();
    let steps = s["steps"].as_u64().unwrap();
    // The scene's periods: the steps taken and those stepped over.
    let periods = steps + stale;
    assert!(
        (periods as f64 * 0.002 - 4.0).abs() <= 0.002 + 0.030,
        "{steps} steps and {stale} periods stepped over for the scene's 4 s: {s}"
    );
    assert_eq!(s["duration"].as_f64().unwrap(), 4.0, "{s}");
    // On the peer's clock: the move to q0 (half a second), then the scene's 4 s, to within the
    // last late state's 30 ms and the peer's start-up.
    let span = command_span(&commands);
    assert!(
        (4.0..5.0).contains(&span),
        "the set-points span {span:.3} s of the robot's clock for the scene's 4 s"
    );
    // Every injected late state is counted (at least a tenth of the steps, less a fiftieth for
    // the run's first and last); a peer on a loaded machine is also late by itself now and then
    // (278 of 2000 with a build running beside it), so the count may exceed the injected ones,
    // but not double them: counting stale periods as late states would give ten times as many.
    assert!(
        late + steps / 50 >= steps / 10 && late <= steps / 5,
        "{late} late states in {steps} steps: {s}"
    );
    assert!(
        stale >= 10 * late,
        "{stale} stale periods for {late} late states"
    );
    // From 2 s of the robot's clock on, every state late: the run stops after 50 in a row,
    // saying so, and keeps what it recorded.
    let peer = Peer::start(&dir, 20, false, &["--late-every", "1", "--late-after", "2"]);
    let o = drive_peer(
        "scenes/fr3/waypoints.toml",
        &peer.url(""),
        &out,
        &["--quiet"],
    );
    let all = text(&o);
    assert_eq!(o.status.code(), Some(1), "{all}");
    assert!(all.contains("came late for 50 periods in a row"), "{all}");
    drop(peer);
    assert!(
        out.join("waypoints.interrupted.summary.json").exists(),
        "{:?}",
        files_in(&out)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The identification over ROS 2: the peer's FR3 written with drives the workbench does not know
/// (`hidden_fr3_preset`, as over FCI in `franka_sim.rs`), driven through the identification
/// motion and identified from the `franka` preset's drives, the set-point latency with them. The
/// peer's clock is its physics' (its states are stamped with its simulated time), and its
/// controller is not the FCI's: it computes its law at every 1 ms physics step from that step's
/// state and the last set-point received (no delay, no torque rate limit), as the scene's
/// preset says (`delay_cycles = 0`, `torque_rate_limit = 0`, as a user's scene for their robot
/// would); a set-point reaches it after the DDS round trip and its loop's next step, a latency
/// the scene does not know (`setpoint_latency = 0`) and the fit finds by its profile. The
/// latency varies from one set-point to the next: the bounds are that, not the fit's.
#[test]
#[ignore = "needs cyclonedds, mujoco (SPG_ROS2_PYTHON): cargo test --release --test ros2 -- --ignored"]
fn identify_recovers_a_hidden_fr3s_drives_over_ros2() {
    let _turn = one_at_a_time();
    let dir = temp_dir("ros2-identify");
    let hidden = hidden_fr3_preset(&dir);
    let law = std::fs::read_to_string(root().join("assets/ifc/franka.toml"))
        .unwrap()
        .lines()
        .map(|l| match l.split(" =").next().unwrap() {
            "delay_cycles" => "delay_cycles = 0".to_string(),
            "torque_rate_limit" => "torque_rate_limit = 0.0".to_string(),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    let preset = dir.join("ros2_peer.toml");
    std::fs::write(&preset, law).unwrap();
    let scene = write_scene(
        &dir,
        "identify.toml",
        &scene_text("fr3/identify.toml").edit(
            "preset = \"franka\"",
            &format!("preset = \"{}\"", preset.display()),
        ),
    );
    let peer = Peer::start(&dir, 21, false, &["--preset", hidden.to_str().unwrap()]);
    let out = dir.join("out");
    let o = drive_peer(&scene, &peer.url(""), &out, &["--quiet"]);
    drop(peer);
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&out.join("identify.summary.json"));
    assert_eq!(s["fallbacks"], 0, "{s}");
    // Measured in two runs: latency 1 ms in both (the profiles 0.28, 0.11, 0.16, 0.36, 0.59
    // mrad and 0.22, 0.058, 0.20, 0.42, 0.65 mrad at 0-4 ms); rotor inertia within 8.9 % and
    // 7.3 %, dry friction within 8.9 % but for joint 6's, the smallest, in the run on the more
    // loaded machine (+0.028 N m, 31 %), and within 5.8 %; the replay 6.6× and 11.6× closer.
    let fit = identify_hidden_fr3(
        &dir,
        &out.join("identify.rrd"),
        &scene,
        "armature,coulomb,latency",
    );
    assert!(
        (0.001..=0.002).contains(&fit.latency),
        "set-point latency {} s",
        fit.latency
    );
    fit.assert_within((0.2, 0.0), (0.2, 0.05));
    std::fs::remove_dir_all(&dir).unwrap();
}
