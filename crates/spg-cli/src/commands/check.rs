//! `spg check`: validate scenes without running them.

use std::path::PathBuf;

use anyhow::Result;

use spg_workbench::scene::Scene;
use spg_workbench::scene::surface::SurfaceVerdict;
use spg_workbench::touchdown::Forecast;

/// Arguments of `spg check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Scene files.
    #[arg(required = true)]
    pub scenes: Vec<PathBuf>,
}

/// Runs `spg check`: every scene is loaded and its SPG and stack built, and its worst-case step
/// measured; the first error stops.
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
        print!("{}", ifc_report(&scene));
        for verdict in SurfaceVerdict::of(&scene.model, &scene.sim) {
            print!("{}", verdict.describe());
        }
        // The touchdowns foreseen; a scene whose simulation stops (a robot the checks above
        // call unstable) is still a valid scene: its run says why it stops.
        let forecast = (!scene.sim.obstacles.is_empty()).then(|| Forecast::of(&scene));
        match forecast {
            None => {}
            Some(Ok(forecast)) => {
                print!("{}", forecast.describe());
                if let Some(e) = forecast.limit_error(&scene) {
                    return Err(e.into());
                }
            }
            Some(Err(e)) => println!("  warning: the approach could not be simulated: {e}"),
        }
        if let Some(app) = &scene.application {
            print!("{}", app.describe());
        }
        print!("{}", spg_workbench::step_bound::measure(&scene)?.describe());
    }
    Ok(())
}

/// What `spg check` (and `spg run`, `spg drive` before they start) say of the robot's own
/// joint impedance law: one line, and a warning per joint unstable or near the boundary.
pub fn ifc_report(scene: &Scene) -> String {
    let Some(verdicts) = scene.ifc_stability() else {
        return String::new();
    };
    let spg_sim::Law::Discrete(law) = &scene.sim.ifc.law else {
        return String::new();
    };
    let worst = verdicts
        .iter()
        .min_by(|a, b| a.stability.gain_margin.total_cmp(&b.stability.gain_margin));
    let mut out = String::new();
    if let Some(w) = worst {
        out += &format!(
            "  robot: discrete joint impedance law at {} Hz, {} cycle(s) late: smallest gain \
             margin {:.2} (joint '{}')\n",
            law.rate_hz, law.delay_cycles, w.stability.gain_margin, w.joint
        );
    }
    for warning in verdicts.iter().filter_map(|v| v.warning()) {
        out += &format!("  warning: {warning}\n");
    }
    out
}
