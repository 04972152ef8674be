//! Running a sweep's points on local workers: one results row per finished point, appended as
//! it finishes; each point's outputs moved into place whole; points already in the table
//! skipped (a rerun resumes), points in flight at an interrupt left for the next run.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use anyhow::{Context, Result};

use super::results::{self, Manifest};
use super::{Point, Sweep};
use crate::record::RunRecorder;
use crate::runner::Observer;

/// Which points keep a recording.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum RecordMode {
    /// None.
    #[default]
    None,
    /// Points whose outcome is not `ok`.
    Failures,
    /// Every point.
    All,
}

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct Options {
    /// Output folder: `results.csv`, `sweep.json`, `points/<index>-<hash>/`.
    pub out: PathBuf,
    /// Points run at once.
    pub jobs: usize,
    /// This shard `(i, n)`: every n-th point from i.
    pub shard: (usize, usize),
    /// Which points keep a recording.
    pub record: RecordMode,
}

/// What a sweep run did.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Report {
    /// Points of this shard.
    pub shard_points: usize,
    /// Points already in the table, skipped.
    pub skipped: usize,
    /// Points run to the end and appended.
    pub finished: usize,
    /// Of those, points whose outcome is not `ok`.
    pub not_ok: usize,
    /// Whether an interrupt stopped the sweep (points in flight were not appended).
    pub interrupted: bool,
}

/// A point's outcome: `ok` when the run reached its end without a fallback.
fn outcome(summary: &crate::summary::Summary) -> String {
    if let Some(e) = &summary.robot_error {
        // A CSV field: no commas or line breaks.
        return format!("robot stopped: {}", e.replace([',', '\n'], ";"));
    }
    match summary.fallbacks {
        0 => "ok".into(),
        n => format!("{n} fallbacks"),
    }
}

/// Runs the shard's points not yet in `out/results.csv` until done or `stop`, calling
/// `progress(finished, to_run)` before the first point and after each one appended.
pub fn run(
    sweep: &Sweep,
    options: &Options,
    stop: &AtomicBool,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Report> {
    let (i, n) = options.shard;
    anyhow::ensure!(n >= 1 && i < n, "--shard {i}/{n}: needs 0 ≤ I < N");
    std::fs::create_dir_all(options.out.join("points"))
        .with_context(|| format!("{}: cannot create the output folder", options.out.display()))?;
    Manifest::of(sweep, i, n).write_or_check(&options.out)?;
    let table_path = options.out.join(results::RESULTS);
    let done = results::open(&table_path, &results::header(sweep))?.hashes();
    let todo: Vec<&Point> = sweep
        .shard(i, n)
        .filter(|p| !done.contains(&p.hash))
        .collect();
    let mut report = Report {
        shard_points: sweep.shard(i, n).count(),
        ..Report::default()
    };
    report.skipped = report.shard_points - todo.len();
    progress(0, todo.len());
    let next = AtomicUsize::new(0);
    // Held while a row is appended: one writer at a time, and the counts of what was appended.
    let counts = Mutex::new((0usize, 0usize));
    let failure = Mutex::new(None);
    std::thread::scope(|threads| {
        for _ in 0..options.jobs.clamp(1, todo.len().max(1)) {
            threads.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    if k >= todo.len()
                        || stop.load(Ordering::SeqCst)
                        || failure.lock().expect("no panics").is_some()
                    {
                        break;
                    }
                    match run_point(sweep, todo[k], options, stop) {
                        Ok(Some((row, ok))) => {
                            let mut c = counts.lock().expect("no panics");
                            if let Err(e) = results::append(&table_path, &row) {
                                failure.lock().expect("no panics").get_or_insert(e);
                                break;
                            }
                            c.0 += 1;
                            c.1 += usize::from(!ok);
                            progress(c.0, todo.len());
                        }
                        Ok(None) => {} // interrupted in flight: left for the next run
                        Err(e) => {
                            failure.lock().expect("no panics").get_or_insert(e);
                        }
                    }
                }
            });
        }
    });
    if let Some(e) = failure.into_inner().expect("no panics") {
        return Err(e);
    }
    let (finished, not_ok) = counts.into_inner().expect("no panics");
    report.finished = finished;
    report.not_ok = not_ok;
    report.interrupted = stop.load(Ordering::SeqCst);
    Ok(report)
}

/// The folder of a point's outputs.
pub fn point_dir(out: &Path, point: &Point) -> PathBuf {
    out.join("points")
        .join(format!("{}-{}", point.index, point.hash))
}

/// Runs one point; its outputs go to a staged folder moved into place when complete. Returns
/// its results row and whether its outcome is `ok`, or `None` when an interrupt stopped it.
fn run_point(
    sweep: &Sweep,
    point: &Point,
    options: &Options,
    stop: &AtomicBool,
) -> Result<Option<(Vec<String>, bool)>> {
    let scene = sweep
        .scene(point)
        .with_context(|| format!("point {} ({})", point.index, point.describe()))?;
    let final_dir = point_dir(&options.out, point);
    let staged = options
        .out
        .join("points")
        .join(format!(".{}-{}.partial", point.index, point.hash));
    let _ = std::fs::remove_dir_all(&staged);
    std::fs::create_dir_all(&staged)
        .with_context(|| format!("{}: cannot create", staged.display()))?;
    let result = (|| -> Result<Option<(Vec<String>, bool)>> {
        let rrd = staged.join(format!("{}.rrd", scene.name));
        let mut recorder = match options.record {
            RecordMode::None => None,
            _ => Some(RunRecorder::create(Some(&rrd), None, &scene)?),
        };
        let mut extra: Vec<&mut dyn Observer> = Vec::new();
        if let Some(r) = recorder.as_mut() {
            extra.push(r);
        }
        let (mut summary, stats) =
            crate::output::run_scene(&scene, None, extra, &mut |_, _| {}, stop)?;
        if stats.interrupted {
            return Ok(None);
        }
        let outcome = outcome(&summary);
        if let Some(r) = recorder {
            summary.output_bytes = r.finish()?.bytes.unwrap_or(0);
            if options.record == RecordMode::Failures && outcome == "ok" {
                std::fs::remove_file(&rrd)?;
                summary.output_bytes = 0;
            } else {
                spg_record::write_blueprint(
                    &staged.join(format!("{}.rbl", scene.name)),
                    crate::record::APPLICATION,
                    &scene.name,
                )?;
            }
        }
        let json = serde_json::to_value(&summary)?;
        std::fs::write(
            staged.join("summary.json"),
            serde_json::to_string_pretty(&json)?,
        )?;
        std::fs::write(staged.join("scene.toml"), &point.scene_text)?;
        let metrics: Vec<String> = sweep
            .file
            .metrics
            .iter()
            .map(|m| results::metric(&json, m).unwrap_or_else(|| "missing".into()))
            .collect();
        let row = results::row(point, &metrics, &outcome, summary.wall_seconds);
        Ok(Some((row, outcome == "ok")))
    })();
    match &result {
        Ok(Some(_)) => {
            let _ = std::fs::remove_dir_all(&final_dir);
            std::fs::rename(&staged, &final_dir)
                .with_context(|| format!("{}: cannot move into place", final_dir.display()))?;
        }
        _ => {
            let _ = std::fs::remove_dir_all(&staged);
        }
    }
    result
}
