//! `spg check`: validate scenes without running them.

use std::path::PathBuf;

use anyhow::Result;

use crate::scene::Scene;

/// Arguments of `spg check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Scene files.
    #[arg(required = true)]
    pub scenes: Vec<PathBuf>,
}

/// Runs `spg check`: every scene is loaded and its SPG and stack built; the first error stops.
pub fn run(args: &CheckArgs) -> Result<()> {
    for path in &args.scenes {
        let scene = Scene::load(path)?;
        println!(
            "ok: {} ({} joints, {} levels, {} tasks, {} obstacles, {:.1} s)",
            path.display(),
            scene.model.dof(),
            scene.file.levels.len(),
            scene.task_count(),
            scene.sim.obstacles.len(),
            scene.file.run.duration
        );
    }
    Ok(())
}
