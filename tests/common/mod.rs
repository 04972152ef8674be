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
