//! `spg run`: run scenes, print a summary table, write `<scene>.summary.json` (and the
//! recording) into the output folder.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, Result};
use spg_core::SolverKind;

use crate::record::RunRecorder;
use crate::runner::{self, Observer, Sample};
use crate::scene::Scene;
use crate::summary::{Summary, SummaryObserver};

/// Arguments of `spg run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scene files.
    #[arg(required = true)]
    pub scenes: Vec<PathBuf>,
    /// Output folder (default: the scene's `run.output`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Do not write a recording.
    #[arg(long)]
    pub no_record: bool,
    /// Simulate this long instead of the scene's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Also write the main signals of every SPG step as CSV (`<scene>.csv`).
    #[arg(long)]
    pub csv: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
    /// Also write a Fig. 5-like PNG (`<scene>.png`): torques, wrench and position panels.
    #[arg(long)]
    pub plot: bool,
    /// Scenes run at once (default: the number of cores); outputs are the same as one by one.
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Also stream the recording to a running rerun viewer (default address: rerun's own,
    /// `rerun+http://127.0.0.1:9876/proxy`); with `--no-record`, only to the viewer. The run never
    /// waits for the viewer: what it cannot take in time is dropped and reported.
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = spg_record::DEFAULT_URL)]
    pub connect: Option<String>,
    /// After the run, serve its recording in the browser (what `spg view` does; with several
    /// scenes, the first one's) until Ctrl-C.
    #[arg(long, conflicts_with = "no_record")]
    pub view: bool,
}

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

/// A scene's progress bar (hidden when `quiet`).
pub fn progress_bar(scene: &Scene, quiet: bool) -> indicatif::ProgressBar {
    if quiet {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(0);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{prefix:>12} [{bar:40}] {percent:>3}% {elapsed}/{duration}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_prefix(scene.name.clone());
    bar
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

/// A progress callback that drives `bar` (its length set at the first step).
pub fn bar_progress(bar: &indicatif::ProgressBar) -> impl FnMut(usize, usize) + '_ {
    move |done, total| {
        if done == 1 {
            bar.set_length(total as u64);
        }
        if done % 50 == 0 || done == total {
            bar.set_position(done as u64);
        }
    }
}

fn fmt_vec(v: &[f64], digits: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.digits$}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The summary as a table.
pub fn format_summary(s: &Summary) -> String {
    let mut out = String::new();
    let _ = std::fmt::Write::write_fmt(
        &mut out,
        format_args!(
            "scene {}: {:.1} s {} in {:.1} s ({:.1}x real time), {} SPG steps, {} fallbacks, {} held, {} relaxed\n",
            s.scene,
            s.duration,
            // A robot with a real-time cycle runs in its own (real) time.
            if s.cycle_p50.is_some() {
                "on the robot"
            } else {
                "simulated"
            },
            s.wall_seconds,
            s.real_time_factor,
            s.steps,
            s.fallbacks,
            s.held,
            s.relaxed
        ),
    );
    if !s.phases.is_empty() {
        let sequence: Vec<String> = s
            .phases
            .iter()
            .map(|p| {
                format!(
                    "{} ({:.2}–{:.2} s{})",
                    p.name,
                    p.start,
                    p.end,
                    p.outcome
                        .as_ref()
                        .map_or(", cut by the run's end".to_string(), |o| format!(": {o}"))
                )
            })
            .collect();
        out += &format!(
            "  phases: {}\n  outcome: {}\n",
            sequence.join(" → "),
            s.application_outcome
                .as_deref()
                .unwrap_or("none: the application had not ended")
        );
    }
    out += &format!(
        "  {:<14} {:<15} {:>5}  {:<34} {}\n",
        "task", "type", "level", "rms error per row", "max error per row"
    );
    for t in &s.tasks {
        out += &format!(
            "  {:<14} {:<15} {:>5}  {:<34} {}{}\n",
            t.name,
            t.kind,
            t.level + 1,
            fmt_vec(&t.rms_error, 4),
            fmt_vec(&t.max_error, 4),
            if t.crossed_steps > 0 {
                format!("  (bounds crossed on {} steps)", t.crossed_steps)
            } else {
                String::new()
            }
        );
    }
    out += &format!("  max |tau_s| (Nm)     {}\n", fmt_vec(&s.max_abs_tau_s, 2));
    out += &format!("  max |h_s| (N, Nm)    {}\n", fmt_vec(&s.max_abs_h_s, 2));
    if s.contact_measured {
        out += &format!(
            "  max |contact| (N,Nm) {}\n",
            fmt_vec(&s.max_abs_contact, 2)
        );
        out += &format!(
            "  peak contact         {:.2} N mean, {:.4} N·s over {:.0} ms ending at t = {:.3} s (step-size independent; the line above is per SPG period)\n",
            s.peak_contact_force,
            s.peak_contact_impulse,
            crate::summary::CONTACT_WINDOW * 1e3,
            s.peak_contact_time
        );
    } else {
        out +=
            "  contact              not measured by this robot (h_s above is the SPG's estimate)\n";
    }
    out += &format!(
        "  min tank energy (J)  {}\n",
        fmt_vec(&s.min_tank_energy, 3)
    );
    out += &format!(
        "  tank-limited steps   {}\n",
        s.tank_limited_steps
            .iter()
            .map(|k| k.to_string())
            .collect::<Vec<_>>()
            .join(" ")
    );
    out += &format!(
        "  tank < 1 % (s)       {}\n",
        fmt_vec(&s.tank_low_seconds, 2)
    );
    if !s.ifc_energy.is_empty() {
        out += &format!("  IFC energy (J)       {}\n", fmt_vec(&s.ifc_energy, 3));
    }
    out += &format!(
        "  start-up {:.1} ms (building the SPG, the robot's start), first SPG step {:.0} us\n",
        s.startup_seconds * 1e3,
        s.first_step * 1e6,
    );
    out += &format!(
        "  SPG step ({}) after the first: p50 {:.0} us, p99 {:.0} us, max {:.0} us; of it QP: p50 {:.0} us, p99 {:.0} us, max {:.0} us\n",
        s.solver,
        s.step_p50 * 1e6,
        s.step_p99 * 1e6,
        s.step_max * 1e6,
        s.qp_p50 * 1e6,
        s.qp_p99 * 1e6,
        s.qp_max * 1e6,
    );
    if s.solver == SolverKind::ActiveSet.name() {
        out += &format!(
            "  active set: {:.1} % of level solves hot-started, at most {} iterations, {} handed to Clarabel{}\n",
            100.0 * s.hot_start_fraction,
            s.active_set_max_iterations,
            s.clarabel_fallbacks,
            if s.clarabel_fallback_reasons.is_empty() {
                String::new()
            } else {
                format!(" ({:?})", s.clarabel_fallback_reasons)
            }
        );
    }
    out += &format!(
        "  max penetration {:.2} mm; output {} bytes\n",
        s.max_penetration * 1e3,
        s.output_bytes
    );
    if let (Some(held), Some(lost)) = (s.contact_held_steps, s.contact_lost_steps)
        && held > 0
    {
        out += &format!(
            "  contact chatter: the tool touched nothing on {lost} of the {held} physics steps \
             inside periods that began and ended in contact\n"
        );
    }
    if let Some(p) = &s.first_problem {
        out += &format!("  first problem: {p}\n");
    }
    if let (Some(p50), Some(p99), Some(max), Some(over)) =
        (s.cycle_p50, s.cycle_p99, s.cycle_max, s.cycle_overruns)
    {
        out += &format!(
            "  robot cycle ({}): p50 {:.0} us, p99 {:.0} us, max {:.0} us; {over} overruns\n",
            s.cycle_timed.as_deref().unwrap_or("controller + IFC law"),
            p50 * 1e6,
            p99 * 1e6,
            max * 1e6
        );
    }
    if let Some(stale) = s.stale_periods {
        out += &format!(
            "  periods without a fresh joint state: {stale} of {}\n",
            s.steps
        );
    }
    if let Some(rate) = s.command_success_rate {
        out += &format!("  command success rate {rate:.3}\n");
    }
    if s.dropped_samples > 0 {
        out += &format!(
            "  {} samples not observed (the recorder fell behind the robot)\n",
            s.dropped_samples
        );
    }
    if let Some(e) = &s.robot_error {
        out += &format!("  robot error: {e}\n");
    }
    out
}

/// The outputs of one run, written under temporary names in the output folder and renamed
/// into place only when the run has finished them: a failing or interrupted run never touches
/// the previous complete outputs. Dropped without [`Staged::commit`], it removes its files.
pub(crate) struct Staged {
    dir: PathBuf,
    scene: String,
    /// Extensions (`rrd`, `summary.json`, …) of the files written so far.
    written: Vec<&'static str>,
}

impl Staged {
    pub(crate) fn new(dir: &Path, scene: &str) -> Staged {
        Staged {
            dir: dir.to_path_buf(),
            scene: scene.to_string(),
            written: Vec::new(),
        }
    }

    /// The temporary path of the output with extension `ext`, now counted as written.
    pub(crate) fn temp(&mut self, ext: &'static str) -> PathBuf {
        self.written.push(ext);
        self.temp_path(ext)
    }

    fn temp_path(&self, ext: &str) -> PathBuf {
        // The extension stays last: writers (the PNG encoder) choose the format by it.
        self.dir.join(format!(".{}.partial.{ext}", self.scene))
    }

    /// Renames every written output into place.
    pub(crate) fn commit(mut self, interrupted: bool) -> Result<Vec<PathBuf>> {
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

/// Set by the first SIGINT / SIGTERM (once [`install_interrupt_handler`] ran): runs stop at
/// their next SPG step and write what they reached. A second signal exits at once.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// The exit code of an interrupted `spg run` (128 + SIGINT).
pub const INTERRUPTED_EXIT_CODE: i32 = 130;

/// What the first interrupt says (a command that serves rather than runs says so instead).
static ON_INTERRUPT: std::sync::Mutex<&str> = std::sync::Mutex::new(
    "interrupted: finishing the outputs of what was reached (again to quit at once)",
);

/// Installs the SIGINT / SIGTERM handler that sets [`STOP`].
pub fn install_interrupt_handler() {
    // Installing twice (a second `run` in one process) is refused by ctrlc: the first handler
    // stays, which is what is wanted.
    let _ = ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            std::process::exit(INTERRUPTED_EXIT_CODE);
        }
        let message = *ON_INTERRUPT.lock().unwrap_or_else(|e| e.into_inner());
        eprintln!("{message}");
    });
}

/// [`install_interrupt_handler`], the first interrupt saying `message`.
pub fn install_interrupt_handler_saying(message: &'static str) {
    *ON_INTERRUPT.lock().unwrap_or_else(|e| e.into_inner()) = message;
    install_interrupt_handler();
}

/// Runs `spg run`.
pub fn run(args: &RunArgs) -> Result<()> {
    // Check every scene before running any: a bad one stops everything, nothing is written.
    let scenes = args
        .scenes
        .iter()
        .map(Scene::load)
        .collect::<Result<Vec<_>, _>>()?;
    for scene in &scenes {
        for warning in scene.ifc_warnings() {
            eprintln!("{}: warning: {warning}", scene.path.display());
        }
    }
    if let Some(d) = args.duration {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--duration: must be positive, got {d}"
        );
    }
    if let Some(url) = &args.connect {
        spg_record::viewer_address(url).context("--connect")?;
    }
    install_interrupt_handler();
    let outs: Vec<PathBuf> = scenes
        .iter()
        .map(|scene| args.out.clone().unwrap_or_else(|| scene.output_dir()))
        .collect();
    for (k, (scene, out)) in scenes.iter().zip(&outs).enumerate() {
        if let Some(j) = (0..k).find(|&j| scenes[j].name == scene.name && outs[j] == *out) {
            anyhow::bail!(
                "{} and {} would write the same outputs in {}",
                args.scenes[j].display(),
                args.scenes[k].display(),
                out.display()
            );
        }
        std::fs::create_dir_all(out)
            .with_context(|| format!("{}: cannot create the output folder", out.display()))?;
    }
    let jobs = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .clamp(1, scenes.len().max(1));
    let bars = indicatif::MultiProgress::new();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failures = std::sync::Mutex::new(Vec::new());
    // Workers take the next scene until none is left (or an interrupt came); each scene's
    // report is printed whole when it is done.
    std::thread::scope(|threads| {
        for _ in 0..jobs {
            threads.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    if k >= scenes.len() || STOP.load(Ordering::SeqCst) {
                        break;
                    }
                    let bar = bars.add(progress_bar(&scenes[k], args.quiet));
                    match run_one(args, &scenes[k], &outs[k], bar) {
                        Ok(report) => {
                            let _ = bars.suspend(|| {
                                let mut stdout = std::io::stdout().lock();
                                stdout.write_all(report.as_bytes())
                            });
                        }
                        Err(e) => failures.lock().expect("no panics").push((k, e)),
                    }
                }
            });
        }
    });
    let mut failures = failures.into_inner().expect("no panics");
    failures.sort_by_key(|(k, _)| *k);
    if let Some((_, e)) = failures.into_iter().next() {
        return Err(e);
    }
    if STOP.load(Ordering::SeqCst) {
        std::process::exit(INTERRUPTED_EXIT_CODE);
    }
    if args.view {
        let rrd = final_path(&outs[0], &scenes[0].name, "rrd", false);
        let server = super::view::start(&super::view::ViewArgs::of_recording(rrd))?;
        super::view::serve_until_interrupted(&server, false);
    }
    Ok(())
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
        let end = r.finish()?;
        // Writing the recording's columns is part of the run's cost (waiting for a live
        // viewer to take the rest is not).
        summary.wall_seconds += start.elapsed().as_secs_f64();
        summary.real_time_factor = summary.duration / summary.wall_seconds.max(1e-9);
        live_report = end
            .live
            .map(|l| l.finish(crate::record::LIVE_TIMEOUT).to_string());
        if let Some(bytes) = end.bytes {
            summary.output_bytes = bytes;
            let rbl = staged.temp("rbl");
            spg_record::write_blueprint(&rbl, crate::record::APPLICATION, &scene.name)?;
        }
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
    let json = staged.temp("summary.json");
    std::fs::write(&json, serde_json::to_string_pretty(&summary)?)
        .with_context(|| format!("{}: cannot write", json.display()))?;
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

/// One scene of `spg run`: [`write_run`] with its progress on `bar`. Returns the report to print.
fn run_one(
    args: &RunArgs,
    scene: &Scene,
    out: &Path,
    bar: indicatif::ProgressBar,
) -> Result<String> {
    let options = RunOptions {
        out: out.to_path_buf(),
        duration: args.duration,
        record: !args.no_record,
        csv: args.csv,
        plot: args.plot,
        connect: args.connect.clone(),
    };
    let run = write_run(scene, &options, &mut bar_progress(&bar), &STOP)?;
    bar.finish_and_clear();
    let mut report = format_summary(&run.summary);
    if let Some(live) = &run.live {
        report += &format!("  {live}\n");
    }
    if run.interrupted {
        report += &format!(
            "  interrupted at t = {:.3} s: outputs written as <scene>.interrupted.*\n",
            run.summary.duration
        );
    }
    for path in &run.written {
        report += &format!("  wrote {}\n", path.display());
    }
    if options.record {
        report += &super::view::hint(&final_path(out, &scene.name, "rrd", run.interrupted));
    }
    Ok(report)
}

/// Where a run's output with extension `ext` ends up: `<scene>.<ext>`, or
/// `<scene>.interrupted.<ext>` for an interrupted run (the previous complete outputs stay).
pub(crate) fn final_path(dir: &Path, scene: &str, ext: &str, interrupted: bool) -> PathBuf {
    let infix = if interrupted { ".interrupted" } else { "" };
    dir.join(format!("{scene}{infix}.{ext}"))
}
