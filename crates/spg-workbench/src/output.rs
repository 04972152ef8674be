//! A run's outputs: a scene run closed loop on its simulated robot with the summary and the
//! observers a caller adds ([`run_scene`]), and its files — recording and viewer layout, summary,
//! CSV, plot — written under temporary names and moved into place once complete ([`write_run`],
//! [`Staged`]), so that a run that fails or is interrupted never touches the earlier outputs.
//! What `spg run`, `spg drive`, the sweeps and the Python package all write through.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use anyhow::{Context, Result};

use crate::record::RunRecorder;
use crate::runner::{self, Observer, Sample};
use crate::scene::Scene;
use crate::summary::{Summary, SummaryObserver};

/// The main signals, one row per SPG step.
#[derive(Default)]
pub struct CsvTrace {
    rows: Vec<String>,
}

impl CsvTrace {
    /// The header line for `n` joints (one tank column per joint, `tank_j1` …).
    pub fn header(n: usize) -> String {
        let tanks: String = (1..=n).map(|i| format!(",tank_j{i}")).collect();
        format!(
            "t,contact_fx,contact_fy,contact_fz,h_s_fx,h_s_fy,h_s_fz,tip_x,tip_y,tip_z,virtual_x,virtual_y,virtual_z,max_abs_tau_s,min_tank,qp_ms,outcome{tanks}"
        )
    }
}

impl Observer for CsvTrace {
    fn observe(&mut self, s: &Sample<'_>) {
        let p = s.tip_physical.translation.vector;
        let v = s.tip_virtual.translation.vector;
        let tau = s.report.tau_s.iter().fold(0.0f64, |m, t| m.max(t.abs()));
        let tank = s
            .report
            .tank_energy
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let outcome = match &s.report.outcome {
            spg_core::StepOutcome::Solved => "ok".to_string(),
            other => format!("{other:?}").replace(',', ";"),
        };
        self.rows.push(format!(
            "{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.4},{:.5},{:.4},{}",
            s.t, s.contact[0], s.contact[1], s.contact[2], s.h_s[0], s.h_s[1], s.h_s[2], p.x, p.y, p.z, v.x, v.y, v.z, tau, tank,
            s.report.qp_seconds() * 1e3, outcome
        ));
        let row = self.rows.last_mut().expect("just pushed");
        for e in &s.report.tank_energy {
            let _ = std::fmt::Write::write_fmt(row, format_args!(",{e:.5}"));
        }
    }
}

/// Runs one scene with the summary (and optional CSV) observers, until its end or `stop`,
/// telling `progress` the steps done and the steps in all after every step.
pub fn run_scene(
    scene: &Scene,
    duration: Option<f64>,
    extra: Vec<&mut dyn Observer>,
    progress: &mut dyn FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<(Summary, crate::runner::RunStats)> {
    let mut summary = SummaryObserver::for_scene(scene);
    let stats = {
        let mut observers: Vec<&mut dyn Observer> = vec![&mut summary];
        observers.extend(extra.into_iter().map(|o| o as &mut dyn Observer));
        let mut robot = scene.sim_robot()?;
        runner::run_robot(&mut robot, scene, duration, &mut observers, progress, stop)?
    };
    Ok((
        summary.finish(&scene.name, scene.spg.solver.kind, &stats, 0),
        stats,
    ))
}

/// The outputs of one run, written under temporary names in the output folder and renamed
/// into place only when the run has finished them: a failing or interrupted run never touches
/// the previous complete outputs. Dropped without [`Staged::commit`], it removes its files.
pub struct Staged {
    dir: PathBuf,
    scene: String,
    /// Extensions (`rrd`, `summary.json`, …) of the files written so far.
    written: Vec<&'static str>,
}

impl Staged {
    /// Nothing written yet, for scene `scene`'s outputs in `dir`.
    pub fn new(dir: &Path, scene: &str) -> Staged {
        Staged {
            dir: dir.to_path_buf(),
            scene: scene.to_string(),
            written: Vec::new(),
        }
    }

    /// The temporary path of the output with extension `ext`, now counted as written.
    pub fn temp(&mut self, ext: &'static str) -> PathBuf {
        self.written.push(ext);
        self.temp_path(ext)
    }

    fn temp_path(&self, ext: &str) -> PathBuf {
        // The extension stays last: writers (the PNG encoder) choose the format by it.
        self.dir.join(format!(".{}.partial.{ext}", self.scene))
    }

    /// Renames every written output into place.
    pub fn commit(mut self, interrupted: bool) -> Result<Vec<PathBuf>> {
        let mut done = Vec::new();
        for ext in std::mem::take(&mut self.written) {
            let from = self.temp_path(ext);
            let to = final_path(&self.dir, &self.scene, ext, interrupted);
            std::fs::rename(&from, &to)
                .with_context(|| format!("{}: cannot move into place", to.display()))?;
            done.push(to);
        }
        Ok(done)
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for ext in &self.written {
            let _ = std::fs::remove_file(self.temp_path(ext));
        }
    }
}

/// What a run writes, and how long it runs.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// The output folder (it must exist).
    pub out: PathBuf,
    /// Simulate this long instead of the scene's duration (s).
    pub duration: Option<f64>,
    /// Write the recording (`<scene>.rrd` and its layout `<scene>.rbl`).
    pub record: bool,
    /// Write the main signals of every SPG step (`<scene>.csv`).
    pub csv: bool,
    /// Write the Fig. 5-like plot (`<scene>.png`).
    pub plot: bool,
    /// Also stream the recording to the viewer at this address.
    pub connect: Option<String>,
}

/// What a run wrote.
pub struct RunOutputs {
    /// The run's summary (also written as `<scene>.summary.json`).
    pub summary: Summary,
    /// Whether `stop` ended the run early: the outputs are `<scene>.interrupted.*`.
    pub interrupted: bool,
    /// The files written, in their final places.
    pub written: Vec<PathBuf>,
    /// How the live stream fared, when there was one.
    pub live: Option<String>,
}

/// Runs one scene to its end (or `stop`), then writes every output under a temporary name and
/// moves them into place: a failing run leaves the folder's earlier outputs as they were.
pub fn write_run(
    scene: &Scene,
    options: &RunOptions,
    progress: &mut dyn FnMut(usize, usize),
    stop: &AtomicBool,
) -> Result<RunOutputs> {
    let out = options.out.as_path();
    let mut staged = Staged::new(out, &scene.name);
    let mut csv = options.csv.then(CsvTrace::default);
    let rrd = options.record.then(|| staged.temp("rrd"));
    let live = match &options.connect {
        Some(url) => Some(spg_record::LiveStream::connect(url).context("--connect")?),
        None => None,
    };
    let mut recorder = match (&rrd, live) {
        (None, None) => None,
        (rrd, live) => Some(RunRecorder::create(rrd.as_deref(), live, scene)?),
    };
    let mut extra: Vec<&mut dyn Observer> = Vec::new();
    if let Some(c) = csv.as_mut() {
        extra.push(c);
    }
    if let Some(r) = recorder.as_mut() {
        extra.push(r);
    }
    let mut plot = options.plot.then(|| crate::plot::PlotObserver::new(scene));
    if let Some(p) = plot.as_mut() {
        extra.push(p);
    }
    let (mut summary, stats) = run_scene(scene, options.duration, extra, progress, stop)?;
    let mut live_report = None;
    if let Some(r) = recorder {
        let start = std::time::Instant::now();
        let live = finish_recording(r, &mut staged, scene, &mut summary)?;
        // Writing the recording's columns is part of the run's cost (waiting for a live
        // viewer to take the rest is not).
        summary.wall_seconds += start.elapsed().as_secs_f64();
        summary.real_time_factor = summary.duration / summary.wall_seconds.max(1e-9);
        live_report = live.map(|l| l.finish(crate::record::LIVE_TIMEOUT).to_string());
    }
    if let Some(p) = &plot {
        let png = staged.temp("png");
        p.write(&png, &format!("{}: {}", scene.name, scene.file.description))?;
    }
    if let Some(csv) = csv {
        let path = staged.temp("csv");
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&path)
                .with_context(|| format!("{}: cannot write", path.display()))?,
        );
        writeln!(f, "{}", CsvTrace::header(scene.model.dof()))?;
        for row in &csv.rows {
            writeln!(f, "{row}")?;
        }
        f.flush()?;
    }
    write_summary(&mut staged, &summary)?;
    // A run the robot stopped (a runaway joint, lost packets) keeps what it recorded, beside
    // the earlier complete outputs.
    let cut_short = stats.interrupted || stats.robot_error.is_some();
    let written = staged.commit(cut_short)?;
    if let Some(e) = stats.robot_error {
        return Err(anyhow::Error::new(e).context(format!(
            "{}: the robot stopped at t = {:.3} s; what the run recorded is kept ({})",
            scene.name,
            summary.duration,
            written
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )));
    }
    Ok(RunOutputs {
        summary,
        interrupted: stats.interrupted,
        written,
        live: live_report,
    })
}

/// Finishes a run's recording: its file written to its end, the summary told its size, and
/// the viewer layout staged beside it. Returns the live stream, if the recording has one, with
/// its last messages on their way.
pub fn finish_recording(
    recorder: RunRecorder,
    staged: &mut Staged,
    scene: &Scene,
    summary: &mut Summary,
) -> Result<Option<spg_record::LiveStream>> {
    let end = recorder.finish()?;
    if let Some(bytes) = end.bytes {
        summary.output_bytes = bytes;
        let rbl = staged.temp("rbl");
        spg_record::write_blueprint(&rbl, crate::record::APPLICATION, &scene.name)?;
    }
    Ok(end.live)
}

/// Stages `<scene>.summary.json`.
pub fn write_summary(staged: &mut Staged, summary: &Summary) -> Result<()> {
    let json = staged.temp("summary.json");
    std::fs::write(&json, serde_json::to_string_pretty(summary)?)
        .with_context(|| format!("{}: cannot write", json.display()))
}

/// Where a run's output with extension `ext` ends up: `<scene>.<ext>`, or
/// `<scene>.interrupted.<ext>` for an interrupted run (the previous complete outputs stay).
pub fn final_path(dir: &Path, scene: &str, ext: &str, interrupted: bool) -> PathBuf {
    let infix = if interrupted { ".interrupted" } else { "" };
    dir.join(format!("{scene}{infix}.{ext}"))
}
