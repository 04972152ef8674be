//! `spg run`: run scenes, print a summary table, write `<scene>.summary.json` (and the
//! recording) into the output folder.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

use anyhow::{Context, Result};
use spg_core::SolverKind;

use crate::interrupt::{INTERRUPTED_EXIT_CODE, STOP, install_interrupt_handler};
use spg_workbench::output::{RunOptions, final_path, write_run};
use spg_workbench::scene::Scene;
use spg_workbench::summary::Summary;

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
    if s.max_h_s_band.iter().any(|b| *b > 0.0) {
        out += &format!(
            "  h_s friction band    {}  (the robot's joint friction through J⁺ᵀ, largest)\n",
            fmt_vec(&s.max_h_s_band, 2)
        );
    }
    if s.contact_measured {
        out += &format!(
            "  max |contact| (N,Nm) {}\n",
            fmt_vec(&s.max_abs_contact, 2)
        );
        out += &format!(
            "  peak contact         {:.2} N mean, {:.4} N·s over {:.0} ms ending at t = {:.3} s (step-size independent; the line above is per SPG period)\n",
            s.peak_contact_force,
            s.peak_contact_impulse,
            spg_workbench::summary::CONTACT_WINDOW * 1e3,
            s.peak_contact_time
        );
        for d in &s.touchdowns {
            out += &format!("  {}\n", d.describe());
        }
        if s.contact_seconds > 0.0 {
            out += &format!(
                "  estimate vs contact  {:.2} N RMS; beyond its friction band by at most {} N (fx fy fz; ≤ 0: within)\n",
                s.estimate_error_rms,
                fmt_vec(&s.estimate_beyond_band_max, 2)
            );
        }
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
    if let Some(period) = s.robot_state_period {
        out += &format!(
            "  robot's joint states every {:.2} ms{}\n",
            period * 1e3,
            if s.at_robot_rate {
                ": the SPG ran at that period (--at-robot-rate)"
            } else {
                ""
            }
        );
    }
    if let Some(stale) = s.stale_periods {
        out += &format!(
            "  periods without a fresh joint state: {stale} of {}",
            s.steps as u64 + stale
        );
        if let Some(late) = s.late_states {
            out += &format!(
                " ({late} late joint states; the SPG stepped over the periods they let pass, its \
                 time the robot's)"
            );
        }
        out += "\n";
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
