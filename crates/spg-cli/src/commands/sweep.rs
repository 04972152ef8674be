//! `spg sweep`: run a sweep's points (all, or one shard), merge shards' results, plot a
//! results table, write a Slurm job array for a cluster.

use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

use anyhow::{Context, Result, bail};

use spg_workbench::sweep::Sweep;
use spg_workbench::sweep::results::{self, Table};
use spg_workbench::sweep::run::{Options, RecordMode};

/// Arguments of `spg sweep`.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SweepArgs {
    /// Merge, plot, or write a Slurm array instead of running.
    #[command(subcommand)]
    pub action: Option<SweepAction>,
    /// Running the points.
    #[command(flatten)]
    pub run: SweepRunArgs,
}

/// Arguments of `spg sweep SWEEP.toml`.
#[derive(Debug, clap::Args)]
pub struct SweepRunArgs {
    /// The sweep file.
    #[arg(required = true)]
    pub sweep: Option<PathBuf>,
    /// Points run at once (default: the number of cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run only shard I of N (`I/N`): every N-th point from I, for job arrays.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Output folder (default: `sweeps/<sweep name>`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Which points keep a recording.
    #[arg(long, value_enum, default_value_t = RecordArg::None)]
    pub record: RecordArg,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// `--record`: the library's [`RecordMode`] as the command line spells it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RecordArg {
    /// None.
    None,
    /// Points whose outcome is not `ok`.
    Failures,
    /// Every point.
    All,
}

impl From<RecordArg> for RecordMode {
    fn from(r: RecordArg) -> RecordMode {
        match r {
            RecordArg::None => RecordMode::None,
            RecordArg::Failures => RecordMode::Failures,
            RecordArg::All => RecordMode::All,
        }
    }
}

/// `spg sweep merge | plot | slurm`.
#[derive(Debug, clap::Subcommand)]
pub enum SweepAction {
    /// Merge shards' results into one table and say which points are missing.
    Merge {
        /// Shard output folders (each with `sweep.json` and `results.csv`).
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Folder of the merged table.
        #[arg(long)]
        out: PathBuf,
    },
    /// Plot a metric against an axis (PNG beside the table).
    Plot {
        /// A sweep output folder (or a merged one).
        dir: PathBuf,
        /// The column on the horizontal axis (an axis key).
        #[arg(long)]
        x: String,
        /// The column on the vertical axis (a metric).
        #[arg(long)]
        y: String,
        /// One line per value of this column.
        #[arg(long)]
        hue: Option<String>,
    },
    /// Write a Slurm job array (one shard per task) and a dependent merge job.
    Slurm {
        /// The sweep file.
        sweep: PathBuf,
        /// Number of shards (array tasks).
        #[arg(long)]
        shards: usize,
        /// Output folder of the shards and the merge (default: `sweeps/<sweep name>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The `spg` program the jobs run (default: this one).
        #[arg(long)]
        spg: Option<PathBuf>,
    },
}

fn default_out(sweep: &Path) -> PathBuf {
    let stem = sweep
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sweep".into());
    PathBuf::from("sweeps").join(stem)
}

/// Parses `I/N`.
pub fn parse_shard(text: &str) -> Result<(usize, usize)> {
    let parsed = text
        .split_once('/')
        .and_then(|(i, n)| Some((i.trim().parse().ok()?, n.trim().parse().ok()?)));
    match parsed {
        Some((i, n)) if n >= 1 && i < n => Ok((i, n)),
        _ => bail!("--shard {text}: expected I/N with 0 ≤ I < N"),
    }
}

/// Runs `spg sweep`.
pub fn run(args: &SweepArgs) -> Result<()> {
    match &args.action {
        Some(SweepAction::Merge { dirs, out }) => merge(dirs, out),
        Some(SweepAction::Plot { dir, x, y, hue }) => plot(dir, x, y, hue.as_deref()),
        Some(SweepAction::Slurm {
            sweep,
            shards,
            out,
            spg,
        }) => slurm(sweep, *shards, out.as_deref(), spg.as_deref()),
        None => run_points(&args.run),
    }
}

fn run_points(args: &SweepRunArgs) -> Result<()> {
    let path = args.sweep.as_ref().context("name a sweep file")?;
    let sweep = Sweep::load(path)?;
    let shard = match &args.shard {
        Some(s) => parse_shard(s)?,
        None => (0, 1),
    };
    let options = Options {
        out: args.out.clone().unwrap_or_else(|| default_out(path)),
        jobs: args
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .max(1),
        shard,
        record: args.record.into(),
    };
    crate::interrupt::install_interrupt_handler();
    let bar = match args.quiet {
        true => indicatif::ProgressBar::hidden(),
        false => indicatif::ProgressBar::new(0).with_style(
            indicatif::ProgressStyle::with_template(
                "{prefix:>12} [{bar:40}] {pos}/{len} points {elapsed}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        ),
    };
    bar.set_prefix(
        sweep
            .path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default(),
    );
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let report =
        spg_workbench::sweep::run::run(&sweep, &options, &crate::interrupt::STOP, &progress)?;
    bar.finish_and_clear();
    println!(
        "sweep {}: {} points in shard {}/{}, {} already done, {} run ({} not ok); results in {}",
        sweep.path.display(),
        report.shard_points,
        shard.0,
        shard.1,
        report.skipped,
        report.finished,
        report.not_ok,
        options.out.join(results::RESULTS).display()
    );
    if options.record != RecordMode::None {
        println!(
            "  recordings kept beside their points' summaries; look at one in the browser: spg \
             view {}",
            options
                .out
                .join("points")
                .join("<point>")
                .join("<scene>.rrd")
                .display()
        );
    }
    if report.interrupted || crate::interrupt::STOP.load(Ordering::SeqCst) {
        println!(
            "  interrupted: the points in flight were not kept; run the same command again to resume"
        );
        std::process::exit(crate::interrupt::INTERRUPTED_EXIT_CODE);
    }
    Ok(())
}

fn merge(dirs: &[PathBuf], out: &Path) -> Result<()> {
    let refs: Vec<&Path> = dirs.iter().map(PathBuf::as_path).collect();
    let merged = results::merge(&refs)?;
    std::fs::create_dir_all(out).with_context(|| format!("{}: cannot create", out.display()))?;
    let manifest = results::Manifest::read(dirs[0].as_path())?;
    results::write_atomic(
        &out.join(results::MANIFEST),
        &serde_json::to_string_pretty(&results::Manifest {
            shard: "0/1".into(),
            ..manifest
        })?,
    )?;
    results::write_atomic(&out.join(results::RESULTS), &merged.table.to_csv())?;
    println!(
        "merged {} of {} points into {}",
        merged.table.rows.len(),
        merged.table.rows.len() + merged.missing.len(),
        out.join(results::RESULTS).display()
    );
    if !merged.missing.is_empty() {
        println!(
            "  missing points: {}",
            merged
                .missing
                .iter()
                .map(usize::to_string)
                .collect::<Vec<_>>()
                .join(" ")
        );
    }
    Ok(())
}

/// The number in `row`'s `column`, if it holds a finite one.
fn numeric(column: usize, row: &[String]) -> Option<f64> {
    row.get(column)?
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
}

fn plot(dir: &Path, x: &str, y: &str, hue: Option<&str>) -> Result<()> {
    use plotters::prelude::*;
    let table = Table::read(&dir.join(results::RESULTS))?;
    let col = |name: &str| {
        table.column(name).with_context(|| {
            format!(
                "{}: no column `{name}` (columns: {})",
                dir.join(results::RESULTS).display(),
                table.header.join(", ")
            )
        })
    };
    let (cx, cy) = (col(x)?, col(y)?);
    let ch = hue.map(col).transpose()?;
    let mut groups: std::collections::BTreeMap<String, Vec<(f64, f64)>> = Default::default();
    for r in &table.rows {
        if let (Some(vx), Some(vy)) = (numeric(cx, r), numeric(cy, r)) {
            let key = ch.map(|c| r[c].clone()).unwrap_or_default();
            groups.entry(key).or_default().push((vx, vy));
        }
    }
    if groups.is_empty() {
        bail!("{}: no row has numbers in `{x}` and `{y}`", dir.display());
    }
    for g in groups.values_mut() {
        g.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let all = groups.values().flatten();
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (a, b) in all {
        x0 = x0.min(*a);
        x1 = x1.max(*a);
        y0 = y0.min(*b);
        y1 = y1.max(*b);
    }
    let pad = |lo: f64, hi: f64| {
        let d = (hi - lo).abs().max(1e-9) * 0.05;
        (lo - d, hi + d)
    };
    let ((x0, x1), (y0, y1)) = (pad(x0, x1), pad(y0, y1));
    let safe = |s: &str| s.replace(|c: char| !c.is_ascii_alphanumeric(), "_");
    let path = dir.join(format!("{}_vs_{}.png", safe(y), safe(x)));
    spg_workbench::plot::register_font();
    {
        let root = BitMapBackend::new(&path, (900, 600)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{y} vs {x}"), ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc(x)
            .y_desc(y)
            .draw()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        for (k, (name, points)) in groups.iter().enumerate() {
            let color = Palette99::pick(k).to_rgba();
            let label = match hue {
                Some(h) => format!("{h} = {name}"),
                None => y.to_string(),
            };
            chart
                .draw_series(LineSeries::new(
                    points.iter().copied(),
                    color.stroke_width(2),
                ))
                .map_err(|e| anyhow::anyhow!("{e}"))?
                .label(label)
                .legend(move |(a, b)| {
                    PathElement::new(vec![(a, b), (a + 20, b)], color.stroke_width(2))
                });
            chart
                .draw_series(points.iter().map(|p| Circle::new(*p, 4, color.filled())))
                .map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        root.present()
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    }
    println!("wrote {}", path.display());
    Ok(())
}

/// The Slurm job scripts of a sweep.
pub struct SlurmScripts {
    /// The job array: task `$SLURM_ARRAY_TASK_ID` runs that shard into `OUT/shard_<id>`.
    pub array: String,
    /// The merge of all shards into `OUT/merged`.
    pub merge: String,
    /// Submits both, the merge depending on the array's success.
    pub submit: String,
}

/// Writes the scripts for `shards` array tasks of `sweep`, running `spg`, into `out/slurm/`.
pub fn slurm_scripts(sweep: &Path, shards: usize, out: &Path, spg: &Path) -> Result<SlurmScripts> {
    anyhow::ensure!(shards >= 1, "--shards: needs at least 1");
    let q = |p: &Path| format!("'{}'", p.display().to_string().replace('\'', "'\\''"));
    let name = sweep
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "sweep".into());
    let slurm = out.join("slurm");
    let array = format!(
        "#!/bin/bash\n\
         # spg sweep {name}: one shard per array task ({shards} shards).\n\
         #SBATCH --job-name=spg-{name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --output={log}\n\
         set -euo pipefail\n\
         exec {spg} sweep {sweep} --shard \"$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT\" \\\n    \
         --out {out}/shard_\"$SLURM_ARRAY_TASK_ID\" --jobs \"${{SLURM_CPUS_PER_TASK:-1}}\" --quiet\n",
        last = shards - 1,
        log = slurm.join("shard_%a.log").display(),
        spg = q(spg),
        sweep = q(sweep),
        out = q(out),
    );
    let shard_dirs: Vec<String> = (0..shards)
        .map(|k| q(&out.join(format!("shard_{k}"))))
        .collect();
    let merge = format!(
        "#!/bin/bash\n\
         # spg sweep {name}: merge the {shards} shards into {merged}.\n\
         #SBATCH --job-name=spg-{name}-merge\n\
         #SBATCH --ntasks=1\n\
         #SBATCH --output={log}\n\
         set -euo pipefail\n\
         exec {spg} sweep merge {dirs} --out {merged_q}\n",
        merged = out.join("merged").display(),
        log = slurm.join("merge.log").display(),
        spg = q(spg),
        dirs = shard_dirs.join(" "),
        merged_q = q(&out.join("merged")),
    );
    let submit = format!(
        "#!/bin/bash\n\
         # Submits the array, then the merge once every array task has succeeded.\n\
         set -euo pipefail\n\
         array=$(sbatch --parsable {array})\n\
         merge=$(sbatch --parsable --dependency=afterok:\"$array\" {merge})\n\
         echo \"submitted array job $array and merge job $merge\"\n",
        array = q(&slurm.join("array.sbatch")),
        merge = q(&slurm.join("merge.sbatch")),
    );
    Ok(SlurmScripts {
        array,
        merge,
        submit,
    })
}

fn slurm(sweep_path: &Path, shards: usize, out: Option<&Path>, spg: Option<&Path>) -> Result<()> {
    // Check the sweep now: a bad point should not wait for a cluster to find it.
    let sweep = Sweep::load(sweep_path)?;
    let absolute = |p: &Path| -> Result<PathBuf> {
        std::path::absolute(p).with_context(|| format!("{}: no absolute path", p.display()))
    };
    let out = absolute(&out.map_or_else(|| default_out(sweep_path), Path::to_path_buf))?;
    let spg = match spg {
        Some(p) => absolute(p)?,
        None => std::env::current_exe().context("cannot find this program's path")?,
    };
    let scripts = slurm_scripts(&absolute(sweep_path)?, shards, &out, &spg)?;
    let dir = out.join("slurm");
    std::fs::create_dir_all(&dir).with_context(|| format!("{}: cannot create", dir.display()))?;
    for (name, text) in [
        ("array.sbatch", &scripts.array),
        ("merge.sbatch", &scripts.merge),
        ("submit.sh", &scripts.submit),
    ] {
        results::write_atomic(&dir.join(name), text)?;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt as _;
        std::fs::set_permissions(
            dir.join("submit.sh"),
            std::fs::Permissions::from_mode(0o755),
        )?;
    }
    println!(
        "{} points in {shards} shards ({} to {} points each); scripts in {}\n  submit: {}\n  merged results then in {}",
        sweep.points.len(),
        sweep.points.len() / shards,
        sweep.points.len().div_ceil(shards),
        dir.display(),
        dir.join("submit.sh").display(),
        out.join("merged").join(results::RESULTS).display()
    );
    Ok(())
}
