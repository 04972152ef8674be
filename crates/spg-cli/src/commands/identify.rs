//! `spg identify`: the scene's simulated drives fitted to runs of a robot (`spg drive`
//! recordings), printed with their uncertainties and written as a preset file a scene can name.

use std::path::PathBuf;

use anyhow::{Result, bail};

use spg_identify::{Options, identify, preset};
use spg_workbench::replay::RobotRecord;
use spg_workbench::scene::Scene;

/// Arguments of `spg identify`.
#[derive(Debug, clap::Args)]
pub struct IdentifyArgs {
    /// The robot's runs: recordings (`<scene>.rrd`) or summaries, of one robot and scene.
    #[arg(required = true)]
    pub recordings: Vec<PathBuf>,
    /// The scene they are replayed on (default: the one the first run's summary names); its
    /// preset is where the fit starts.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// The parameters fitted: `armature`, `coulomb`, `viscous`, each for every joint, and
    /// `latency`, the controller's set-point latency (by profile over 0 to 4 physics steps, each
    /// with a fit of the others: five fits).
    #[arg(
        long,
        default_value = "armature,coulomb,viscous",
        value_delimiter = ','
    )]
    pub params: Vec<String>,
    /// The preset file written (default: `<scene>.identified.toml` beside the first recording).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The most Levenberg–Marquardt iterations (each one replay per parameter); a fit still
    /// moving after them did not converge, and writes nothing.
    #[arg(long, default_value_t = 20)]
    pub max_iterations: usize,
    /// Also fit runs of the simulation (a check of the fit on a robot whose drives are known).
    #[arg(long)]
    pub self_check: bool,
}

/// Runs `spg identify`.
pub fn run(args: &IdentifyArgs) -> Result<()> {
    let mut options = Options::fitting(&args.params)?;
    options.max_iterations = args.max_iterations;
    if args.max_iterations == 0 {
        bail!("--max-iterations: at least 1");
    }
    let records = args
        .recordings
        .iter()
        .map(|r| RobotRecord::load(r, args.self_check))
        .collect::<Result<Vec<_>, _>>()?;
    let scene = Scene::load(args.scene.as_ref().unwrap_or(&records[0].scene_file))?;
    let started = std::time::Instant::now();
    let id = identify(&scene, &records, &options)?;
    print!("{}", id.describe());
    println!("  took {:.1} s", started.elapsed().as_secs_f64());
    let out = args.out.clone().unwrap_or_else(|| {
        records[0]
            .recording
            .with_file_name(format!("{}.identified.toml", scene.name))
    });
    preset::write(&id, &out)?;
    println!(
        "wrote {} (a scene names it: [robot.ifc] preset = \"{}\", relative to the scene)",
        out.display(),
        out.display()
    );
    Ok(())
}
