//! Helpers of the workspace-level tests: the `spg` binary and scene variants in temporary folders.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Runs the `spg` binary in the repository root.
pub fn spg(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_spg"))
        .args(args)
        .current_dir(root())
        .output()
        .expect("spg runs")
}

/// Starts the `spg` binary in the repository root, its output piped.
pub fn spawn_spg(args: &[&str]) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_spg"))
        .args(args)
        .current_dir(root())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spg starts")
}

/// Waits (at most a minute) until a run writing scene `name` into `out` has created its staged
/// recording: it is in its loop from then on.
pub fn wait_for_start(out: &Path, name: &str) {
    let partial = out.join(format!(".{name}.partial.rrd"));
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while !partial.exists() {
        assert!(
            std::time::Instant::now() < deadline,
            "the run never started"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

/// Waits for `child` to exit, killing it past `within` (a time-out: the test then fails saying
/// `what` did not end in time).
pub fn wait_within(
    mut child: std::process::Child,
    within: std::time::Duration,
    what: &str,
) -> Output {
    let deadline = std::time::Instant::now() + within;
    while child.try_wait().unwrap().is_none() {
        if std::time::Instant::now() > deadline {
            let _ = child.kill();
            panic!("{what} did not end within {within:?}");
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// A loopback port nobody listens on now.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A fresh temporary folder for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("spg-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The text of a scene in `scenes/`, its URDF path made absolute.
pub fn scene_text(name: &str) -> String {
    let text = std::fs::read_to_string(root().join("scenes").join(name)).unwrap();
    let lbr4 = root().join("assets/lbr4/lbr4.urdf");
    let fr3 = root().join("assets/fr3/fr3.urdf");
    text.replace(
        "urdf = \"../assets/lbr4/lbr4.urdf\"",
        &format!("urdf = \"{}\"", lbr4.display()),
    )
    .replace(
        "urdf = \"../../assets/fr3/fr3.urdf\"",
        &format!("urdf = \"{}\"", fr3.display()),
    )
    .replace(
        "urdf = \"../../assets/lbr4/lbr4.urdf\"",
        &format!("urdf = \"{}\"", lbr4.display()),
    )
}

/// Writes `text` as `dir/name` and returns the path as a string.
pub fn write_scene(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.display().to_string()
}

/// Edits of a scene's text that fail loudly: a scene variant can never silently stay unchanged
/// because the scene it starts from was edited.
pub trait SceneEdit {
    /// The text with `from` replaced by `to`; panics when `from` does not occur.
    fn edit(&self, from: &str, to: &str) -> String;
}

impl SceneEdit for str {
    fn edit(&self, from: &str, to: &str) -> String {
        assert!(self.contains(from), "the scene has no `{from}`");
        self.replace(from, to)
    }
}

/// `text` with its `[run]` physics step set to `seconds` (the shipped scenes leave it to its
/// default).
pub fn with_physics_dt(text: &str, seconds: f64) -> String {
    text.edit("[run]\n", &format!("[run]\nphysics_dt = {seconds:?}\n"))
}

/// `text` with its robot's IFC preset (`[robot.ifc] preset`) replaced by `preset`.
pub fn with_preset(text: &str, preset: &str) -> String {
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("preset ="))
        .expect("the scene names an IFC preset");
    text.replace(line, &format!("preset = \"{preset}\""))
}

/// `text` with its `[run]` duration set to `seconds`.
pub fn with_duration(text: &str, seconds: f64) -> String {
    let line = text
        .lines()
        .find(|l| l.trim_start().starts_with("duration ="))
        .expect("the scene has a run duration");
    text.replace(line, &format!("duration = {seconds:?}"))
}

/// The simulator's readout behind a sample of a simulated run.
pub fn readout<'a>(s: &'a spg_workbench::runner::Sample<'_>) -> &'a spg_sim::Readout {
    s.details().expect("a simulated robot reports its readout")
}

/// Mean and standard deviation of `values` at `times` inside `[from, to)`, and how many samples
/// fell there (panics on none: a window without samples is a test that measured nothing).
pub fn window_stats(times: &[f64], values: &[f64], from: f64, to: f64) -> (f64, f64, usize) {
    let inside: Vec<f64> = times
        .iter()
        .zip(values)
        .filter(|(t, _)| **t >= from && **t < to)
        .map(|(_, v)| *v)
        .collect();
    assert!(!inside.is_empty(), "no samples in [{from}, {to})");
    let n = inside.len() as f64;
    let mean = inside.iter().sum::<f64>() / n;
    let var = inside.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt(), inside.len())
}

/// The largest standard deviation of `values` over consecutive `width`-second windows from
/// `from` to `to`, and the start of the window it was in.
pub fn worst_window_std(
    times: &[f64],
    values: &[f64],
    from: f64,
    to: f64,
    width: f64,
) -> (f64, f64) {
    let mut worst = (0.0, from);
    let mut t = from;
    while t + width <= to + 1e-9 {
        let (_, std, _) = window_stats(times, values, t, t + width);
        if std > worst.0 {
            worst = (std, t);
        }
        t += width;
    }
    worst
}

/// The force the joints' dry friction can put between the static estimate `h_s = J⁺ᵀ K(q_v − q)`
/// and the true contact force: each joint's friction torque, up to its dry friction `c_j`, maps
/// to a force through its column of `J⁺ᵀ` (`pinv`, 6 × n, force rows first). `along`: a base
/// axis (0, 1, 2) for that component, `Σ_j |(J⁺ᵀ)_aj| c_j`; `None` for the force vector's norm,
/// `Σ_j ‖(J⁺ᵀ)_{0..3, j}‖ c_j`. Joints without a value have none.
pub fn friction_force_bound(
    pinv: &nalgebra::Matrix6xX<f64>,
    coulomb: &[f64],
    along: Option<usize>,
) -> f64 {
    (0..pinv.ncols())
        .map(|j| {
            let c = coulomb.get(j).copied().unwrap_or(0.0);
            match along {
                Some(axis) => c * pinv[(axis, j)].abs(),
                None => c * pinv.fixed_view::<3, 1>(0, j).norm(),
            }
        })
        .sum()
}

/// A simulated robot server's contact log (`time,fx,fy,fz`, a header line first): its times
/// and the force's base-z component.
pub fn contact_log_z(path: &Path) -> (Vec<f64>, Vec<f64>) {
    let csv = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let (mut times, mut fz) = (Vec::new(), Vec::new());
    for line in csv.lines().skip(1) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        times.push(v[0]);
        fz.push(v[3]);
    }
    (times, fz)
}

/// The first time `|value|` exceeds `level`.
pub fn onset(times: &[f64], values: &[f64], level: f64) -> f64 {
    times
        .iter()
        .zip(values)
        .find(|(_, v)| v.abs() > level)
        .map(|(t, _)| *t)
        .expect("the force reaches the level")
}

/// Mean of `values` at `times` inside `[from, to)`.
pub fn window_mean(times: &[f64], values: &[f64], from: f64, to: f64) -> f64 {
    window_stats(times, values, from, to).0
}

/// A force the SPG estimated against the true one a server logged on its own clock, in
/// half-second windows while pressing.
pub struct PressWindows {
    /// Per window: its start (the estimate's clock), the estimate's mean, the truth's mean.
    pub windows: Vec<(f64, f64, f64)>,
    /// The estimate's touchdown (its first |value| above 5 N) and the last window's end.
    pub touch: f64,
    pub end: f64,
    /// The true clock minus the estimate's (both aligned at their touchdowns).
    pub offset: f64,
}

/// The estimate `(times, values)` and the truth `(true_times, true_values)` in consecutive 0.5 s
/// windows from 1 s after the touchdown to 0.5 s before the estimate's end, the two clocks
/// aligned at their first value above 5 N (a server starts before the run it serves).
pub fn press_windows(
    times: &[f64],
    values: &[f64],
    true_times: &[f64],
    true_values: &[f64],
) -> PressWindows {
    let (touch, touch_true) = (
        onset(times, values, 5.0),
        onset(true_times, true_values, 5.0),
    );
    let offset = touch_true - touch;
    let end = times.last().unwrap() - 0.5;
    let mut windows = Vec::new();
    let mut t = touch + 1.0;
    while t + 0.5 <= end {
        let estimate = window_mean(times, values, t, t + 0.5);
        let truth = window_mean(true_times, true_values, t + offset, t + 0.5 + offset);
        windows.push((t, estimate, truth));
        t += 0.5;
    }
    PressWindows {
        windows,
        touch,
        end,
        offset,
    }
}

impl PressWindows {
    /// The slide on the true clock: from 1 s after the touchdown to the last window's end.
    pub fn true_slide(&self) -> (f64, f64) {
        (self.touch + 1.0 + self.offset, self.end + self.offset)
    }
}

/// Asserts the FR3 press's estimate against a simulated robot's true force, window by window:
/// the wrench task holds h_s's z component at −10 N within 1 N (measured within 0.3 N over FCI),
/// and h_s stays within 2.5 N plus what the joints' dry friction can hide at the pressing pose
/// of the true force — the static estimate leaves out the damper's torque and the arm's dynamics
/// (within 1.0 N of MuJoCo's force on the ideal FR3) and the residual friction of the scene's
/// preset, which the simulated robots' models have too.
pub fn assert_press_estimate(press: &PressWindows, scene: &str) {
    let (mut worst_gap, mut worst_hold): (f64, f64) = (0.0, 0.0);
    for &(t, estimate, truth) in &press.windows {
        assert!(
            (estimate + 10.0).abs() <= 1.0,
            "h_s_z = {estimate:.2} N over [{t:.1}, {:.1}) s",
            t + 0.5
        );
        worst_gap = worst_gap.max((estimate - truth).abs());
        worst_hold = worst_hold.max((estimate + 10.0).abs());
    }
    let friction = friction_force_bound_at_q0(scene);
    assert!(
        worst_gap <= 2.5 + friction,
        "h_s and the true contact force {worst_gap:.2} N apart"
    );
    eprintln!(
        "h_s at most {worst_hold:.2} N off 10 N and {worst_gap:.2} N from MuJoCo's contact \
         force (0.5 s means; the joints' friction can hide {friction:.2} N)"
    );
}

/// The bound on the true normal force's std inside every 0.5 s of the FR3 press's slide, on the
/// `franka` preset's robot in every engine: rapier's (tests/contact_chatter.rs) and MuJoCo's
/// (`assets/fr3/fr3_mjcf.py`, which franka-sim and the ROS 2 peer step, with the workbench's
/// table).
pub const SLIDE_STD_BOUND_N: f64 = 1.0;

/// Asserts the true normal force `(true_times, true_values)`'s std inside every 0.5 s of the
/// press's slide within [`SLIDE_STD_BOUND_N`], prints it and returns the slide (true clock).
pub fn assert_slide_std(
    press: &PressWindows,
    true_times: &[f64],
    true_values: &[f64],
) -> (f64, f64) {
    let slide = press.true_slide();
    let (worst_std, at) = worst_window_std(true_times, true_values, slide.0, slide.1, 0.5);
    eprintln!(
        "MuJoCo's normal force: std at most {worst_std:.3} N inside 0.5 s windows (at {at:.1} s)"
    );
    assert!(
        worst_std <= SLIDE_STD_BOUND_N,
        "the true normal force's std {worst_std:.2} N inside [{at:.1}, {:.1}) s",
        at + 0.5
    );
    slide
}

/// The largest normal force (base z) the scene robot's dry joint friction can put between the
/// static estimate and the true contact force at its q0: `Σ_j |(J⁺ᵀ)_zj| c_j`.
pub fn friction_force_bound_at_q0(scene: &str) -> f64 {
    let scene = spg_workbench::scene::Scene::load(root().join(scene)).unwrap();
    let model = &scene.model;
    let mut data = spg_robot::RobotData::new(model);
    spg_robot::forward_kinematics(model, &mut data, &scene.file.robot.q0).unwrap();
    let mut jacobian = spg_robot::Jacobian::zeros(model.dof());
    spg_robot::frame_jacobian(model, &data, model.tip_frame(), &mut jacobian).unwrap();
    let pinv = jacobian.transpose().pseudo_inverse(1e-9).unwrap();
    friction_force_bound(&pinv, &scene.sim.ifc.coulomb, Some(2))
}

/// Every TOML file under `scenes/`, in every folder, sorted: each shipped scene and sweep.
pub fn shipped_toml_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, found: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(&path, found);
            } else if path.extension().is_some_and(|e| e == "toml") {
                found.push(path);
            }
        }
    }
    let mut found = Vec::new();
    walk(&root().join("scenes"), &mut found);
    found.sort();
    found
}

/// Whether a shipped TOML file is a sweep (it names the scene it varies: `base = …`) rather
/// than a scene.
pub fn is_sweep(path: &Path) -> bool {
    let text = std::fs::read_to_string(path).unwrap();
    let table: toml::Table = text
        .parse()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    table.contains_key("base")
}

/// Every shipped scene (every folder of `scenes/`, the sweeps left out), sorted.
pub fn shipped_scenes() -> Vec<PathBuf> {
    shipped_toml_files()
        .into_iter()
        .filter(|p| !is_sweep(p))
        .collect()
}

/// The surface of `scenes/fr3/press_circle.toml`'s table (stiffness N/m, damping N s/m), which
/// the MuJoCo peers (franka-sim, the ROS 2 robot) give their table too; `None` for the engine
/// contact.
#[allow(dead_code)]
pub fn press_table_surface() -> Option<[f64; 2]> {
    let scene = spg_workbench::scene::Scene::load(root().join("scenes/fr3/press_circle.toml"))
        .expect("the press scene loads");
    scene.sim.obstacles[0]
        .surface
        .map(|s| [s.stiffness, s.damping])
}

/// The touchdown peak of a normal force sampled at `times`: the largest mean over the bins
/// `floor(t / width)` in the first second after |value| first exceeds 0.1 N — the fidelity
/// matrix's measure (benches/fidelity.py, 2 ms bins).
#[allow(dead_code)]
pub fn touchdown_peak(times: &[f64], values: &[f64], width: f64) -> f64 {
    let start = onset(times, values, 0.1);
    let mut bins: std::collections::BTreeMap<i64, (f64, usize)> = Default::default();
    for (&t, &v) in times.iter().zip(values) {
        if t >= start && t < start + 1.0 {
            let bin = bins.entry((t / width).floor() as i64).or_default();
            bin.0 += v.abs();
            bin.1 += 1;
        }
    }
    bins.values()
        .map(|(sum, n)| sum / *n as f64)
        .fold(0.0, f64::max)
}

/// The `franka` preset's rotor inertia per joint (kg m²), `assets/ifc/franka.toml`.
pub const ARMATURE: [f64; 7] = [
    0.605721456,
    0.605721456,
    0.462474144,
    0.462474144,
    0.205544064,
    0.205544064,
    0.205544064,
];
/// Its dry friction per joint (N m).
pub const COULOMB: [f64; 7] = [0.273, 0.436, 0.320, 0.640, 0.420, 0.152, 0.282];
/// The hidden FR3's dry friction against the preset's, per joint.
pub const COULOMB_FACTOR: [f64; 7] = [1.5, 0.6, 1.5, 0.6, 1.5, 0.6, 1.5];
/// The hidden FR3's rotor inertia against the preset's.
pub const ARMATURE_FACTOR: f64 = 0.7;

/// A preset file of an FR3 whose drives the tests know and the workbench does not: the `franka`
/// preset's keys, its rotor inertia ×0.7 and its dry friction ×1.5 on joints 1, 3, 5, 7 and ×0.6
/// on 2, 4, 6 (`hidden_fr3.toml` in `dir`).
pub fn hidden_fr3_preset(dir: &Path) -> std::path::PathBuf {
    let text = std::fs::read_to_string(root().join("assets/ifc/franka.toml")).unwrap();
    let list = |v: Vec<f64>| {
        let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        format!("[{}]", items.join(", "))
    };
    let armature = list(ARMATURE.iter().map(|a| a * ARMATURE_FACTOR).collect());
    let coulomb = list(
        COULOMB
            .iter()
            .zip(COULOMB_FACTOR)
            .map(|(c, f)| c * f)
            .collect(),
    );
    let text: String = text
        .lines()
        .map(|l| {
            if l.starts_with("armature =") {
                format!("armature = {armature}")
            } else if l.starts_with("coulomb =") {
                format!("coulomb = {coulomb}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let path = dir.join("hidden_fr3.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// What [`identify_hidden_fr3`] found.
pub struct HiddenFit {
    /// Per joint, the identified rotor inertia and the hidden FR3's (kg m²).
    pub armature: Vec<(f64, f64)>,
    /// Per joint, the identified dry friction and the hidden FR3's (N m).
    pub coulomb: Vec<(f64, f64)>,
    /// The identified preset's set-point latency (s).
    pub latency: f64,
    /// The replay's joint RMS on the stock preset (rad).
    pub stock_rms: f64,
    /// The same on the identified preset (rad).
    pub identified_rms: f64,
}

impl HiddenFit {
    /// Asserts every identified value within `relative` of the hidden one, plus `absolute` (kg m²
    /// for the rotor inertia, N m for the friction: the floor a small value is held to), and the
    /// replay on the identified preset at least three times closer to the robot than on the stock.
    pub fn assert_within(&self, armature: (f64, f64), coulomb: (f64, f64)) {
        for (name, values, (relative, absolute)) in [
            ("armature", &self.armature, armature),
            ("coulomb", &self.coulomb, coulomb),
        ] {
            for (j, (fitted, hidden)) in values.iter().enumerate() {
                assert!(
                    (fitted - hidden).abs() <= relative * hidden + absolute,
                    "joint {}: {name} {fitted} against {hidden}",
                    j + 1
                );
            }
        }
        assert!(
            self.identified_rms * 3.0 <= self.stock_rms,
            "replay {} rad identified against {} rad on the stock preset",
            self.identified_rms,
            self.stock_rms
        );
    }
}

/// `spg identify --params PARAMS` (`armature,coulomb`, and `latency` if asked) on `rrd`, a
/// robot's run of the identification motion on the hidden FR3 ([`hidden_fr3_preset`]), from the
/// preset of `scene` (the run's scene: the identification scene, or a variant of it naming
/// another law); then the run replayed on that preset and on the identified one. Prints what it
/// found.
pub fn identify_hidden_fr3(dir: &Path, rrd: &Path, scene: &str, params: &str) -> HiddenFit {
    let text = |o: &Output| {
        format!(
            "{}{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        )
    };
    let fitted = dir.join("fitted.toml");
    let o = spg(&[
        "identify",
        rrd.to_str().unwrap(),
        "--scene",
        scene,
        "--params",
        params,
        "--out",
        fitted.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    eprintln!("{}", String::from_utf8_lossy(&o.stdout));
    let stock = spg_workbench::scene::Scene::load(root().join(scene)).unwrap();
    let preset = stock.file.robot.ifc.preset.clone().unwrap();
    let identified = write_scene(
        dir,
        "identified.toml",
        &std::fs::read_to_string(root().join(scene))
            .unwrap()
            .edit(
                &format!("preset = \"{preset}\""),
                &format!("preset = \"{}\"", fitted.display()),
            )
            .replace(
                "urdf = \"../../assets/fr3/fr3.urdf\"",
                &format!(
                    "urdf = \"{}\"",
                    root().join("assets/fr3/fr3.urdf").display()
                ),
            ),
    );
    let ifc = spg_workbench::scene::Scene::load(&identified)
        .unwrap()
        .sim
        .ifc;
    let latency = match &ifc.law {
        spg_sim::Law::Discrete(l) => l.setpoint_latency,
        spg_sim::Law::Implicit => 0.0,
    };
    let pairs = |fitted: &[f64], hidden: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
        (0..7).map(|j| (fitted[j], hidden(j))).collect()
    };
    let armature = pairs(&ifc.armature, &|j| ARMATURE[j] * ARMATURE_FACTOR);
    let coulomb = pairs(&ifc.coulomb, &|j| COULOMB[j] * COULOMB_FACTOR[j]);
    for j in 0..7 {
        let ((a, a_true), (c, c_true)) = (armature[j], coulomb[j]);
        eprintln!(
            "joint {}: armature {a:.4} against {a_true:.4} ({:+.1} %), coulomb {c:.4} against \
             {c_true:.4} ({:+.1} %)",
            j + 1,
            100.0 * (a / a_true - 1.0),
            100.0 * (c / c_true - 1.0)
        );
    }
    let replay_rms = |scene: &str, folder: &str| {
        replay_comparison(rrd, Some(scene), false, &dir.join(folder))["q_rms"]
            .as_f64()
            .unwrap()
    };
    let fit = HiddenFit {
        armature,
        coulomb,
        latency,
        stock_rms: replay_rms(scene, "replay_stock"),
        identified_rms: replay_rms(&identified, "replay_identified"),
    };
    eprintln!(
        "replay q RMS {:.4} mrad on the stock preset, {:.4} mrad identified",
        1e3 * fit.stock_rms,
        1e3 * fit.identified_rms
    );
    fit
}

/// `spg replay RRD [--scene SCENE] [--self-check] --no-record --out OUT` (asserting that it
/// succeeds); returns the comparison it wrote (`<scene>.replay.json`, the scene the recording's
/// own without `scene`).
pub fn replay_comparison(
    rrd: &Path,
    scene: Option<&str>,
    self_check: bool,
    out: &Path,
) -> serde_json::Value {
    let mut args = vec!["replay", rrd.to_str().unwrap(), "--no-record"];
    args.extend(["--out", out.to_str().unwrap()]);
    if let Some(scene) = scene {
        args.extend(["--scene", scene]);
    }
    if self_check {
        args.push("--self-check");
    }
    let o = spg(&args);
    assert!(
        o.status.success(),
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let name = Path::new(scene.unwrap_or(rrd.to_str().unwrap()))
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    let path = out.join(format!("{name}.replay.json"));
    serde_json::from_str(&std::fs::read_to_string(&path).unwrap())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}
