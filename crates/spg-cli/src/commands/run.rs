//! `spg run`: run scenes, print a summary table, write `<scene>.summary.json` (and the
//! recording) into the output folder.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

use anyhow::{Context, Result};

use crate::interrupt::{INTERRUPTED_EXIT_CODE, STOP, install_interrupt_handler};
use crate::summary_table::format_summary;
use spg_workbench::output::{RunOptions, final_path, write_run};
use spg_workbench::scene::Scene;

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
