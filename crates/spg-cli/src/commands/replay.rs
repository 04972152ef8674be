//! `spg replay`: a robot's run (`spg drive`) replayed on the scene's simulated robot, and the
//! two compared; prints the differences, writes `<scene>.replay.json` (and the recording, the
//! plot).

use std::path::PathBuf;

use anyhow::{Result, bail};

use spg_workbench::replay::{self, Mode, ReplayOutputs, RobotRecord};
use spg_workbench::scene::Scene;

/// Arguments of `spg replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The robot's run: its recording (`<scene>.rrd`) or summary (`<scene>.summary.json`), the
    /// other beside it.
    pub recording: PathBuf,
    /// The scene (default: the one the run's summary names).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// `open` (the recorded set-points on the simulated robot) or `closed` (the scene's SPG on
    /// it, from the recorded start).
    #[arg(long, default_value = "open")]
    pub mode: String,
    /// Output folder (default: the recording's).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also write the Fig.-like plot of both robots' joints (`<scene>.replay.png`).
    #[arg(long)]
    pub plot: bool,
    /// Do not write the recording.
    #[arg(long)]
    pub no_record: bool,
    /// Replay a run of the simulation itself (a self-check: the differences are then the
    /// simulator's round-off, zero on one machine).
    #[arg(long)]
    pub self_check: bool,
}

/// Runs `spg replay`.
pub fn run(args: &ReplayArgs) -> Result<()> {
    let mode = match args.mode.as_str() {
        "open" => Mode::OpenLoop,
        "closed" => Mode::ClosedLoop,
        other => bail!("--mode: `open` or `closed`, not `{other}`"),
    };
    let record = RobotRecord::load(&args.recording, args.self_check)?;
    let scene = Scene::load(args.scene.as_ref().unwrap_or(&record.scene_file))?;
    let out = args.out.clone().unwrap_or_else(|| {
        record
            .recording
            .parent()
            .map_or_else(|| PathBuf::from("."), PathBuf::from)
    });
    std::fs::create_dir_all(&out)?;
    let replay = replay::replay(&scene, &record, mode)?;
    let written = replay::write_replay(
        &replay,
        &scene,
        &ReplayOutputs {
            out,
            record: !args.no_record,
            plot: args.plot,
        },
    )?;
    print!("{}", replay.comparison.describe());
    for path in written {
        println!("wrote {}", path.display());
    }
    Ok(())
}
