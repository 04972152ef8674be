//! A replay's files: the comparison (`<scene>.replay.json`; a closed-loop replay's
//! `<scene>.replay_closed.*`), the robot and its simulation in one recording with its layout
//! (`<scene>.replay.rrd`, `.rbl`) and the plot (`<scene>.replay.png`),
//! staged as a run's outputs are ([`crate::output::Staged`]): a replay that fails leaves the
//! folder's earlier files as they were.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;
use re_sdk_types::archetypes::SeriesLines;
use spg_record::{Layout, Recorder};
use spg_robot::RobotData;

use super::Replay;
use crate::output::Staged;
use crate::record::{APPLICATION, POSE_EVERY, log_obstacles, log_robot};
use crate::scene::Scene;

/// What a replay writes beside its comparison.
#[derive(Debug, Clone, Default)]
pub struct ReplayOutputs {
    /// The output folder (it must exist).
    pub out: PathBuf,
    /// Write the recording and its layout.
    pub record: bool,
    /// Write the plot.
    pub plot: bool,
}

/// The robot's side and the simulation's in the 3D view.
const ROBOT: [u8; 4] = [255, 128, 0, 255];
const SIMULATION: [u8; 4] = [80, 160, 255, 110];

/// Writes the replay's files under `options.out` (`<scene>.replay.*`, `<scene>.replay_closed.*`);
/// returns them.
pub fn write_replay(
    replay: &Replay,
    scene: &Scene,
    options: &ReplayOutputs,
) -> Result<Vec<PathBuf>> {
    let name = format!("{}.{}", scene.name, replay.mode.file_stem());
    let mut staged = Staged::new(&options.out, &name);
    if options.record {
        let rrd = staged.temp("rrd");
        record(replay, scene, &rrd, &name)?;
        let rbl = staged.temp("rbl");
        spg_record::write_layout(
            &rbl,
            APPLICATION,
            &name,
            Layout::Replay {
                joints: scene.model.dof(),
            },
        )?;
    }
    if options.plot {
        let png = staged.temp("png");
        plot(
            replay,
            &png,
            &format!(
                "{}: the robot and its simulation ({})",
                scene.name,
                replay.mode.name()
            ),
        )?;
    }
    let json = staged.temp("json");
    std::fs::write(
        &json,
        serde_json::to_string_pretty(&replay.comparison)? + "\n",
    )
    .with_context(|| format!("{}: cannot write", json.display()))?;
    staged.commit(false)
}

/// The replay's recording: both robots' poses in 3D, and per joint their positions and
/// velocities, the positions' difference, both estimates and the simulation's contact.
fn record(replay: &Replay, scene: &Scene, path: &Path, name: &str) -> Result<()> {
    let mut rec = Recorder::create(path, APPLICATION, name)?;
    let name_lines = |rec: &mut Recorder, entity: &str, names: &[String]| {
        rec.log_static(entity, &SeriesLines::new().with_names(names.to_vec()))
    };
    let links = log_robot(
        &mut rec,
        scene,
        &[
            ("world/replay/robot", ROBOT),
            ("world/replay/simulation", SIMULATION),
        ],
    )?;
    log_obstacles(&mut rec, scene)?;
    let n = scene.model.dof();
    let joints: Vec<String> = (1..=n).map(|j| format!("j{j}")).collect();
    let sides = ["robot".to_string(), "simulation".to_string()];
    for j in &joints {
        name_lines(&mut rec, &format!("replay/q/{j}"), &sides)?;
        name_lines(&mut rec, &format!("replay/qdot/{j}"), &sides)?;
    }
    name_lines(&mut rec, "replay/q_difference", &joints)?;
    let axes = ["fx", "fy", "fz"];
    let h_names: Vec<String> = sides
        .iter()
        .flat_map(|s| axes.iter().map(move |a| format!("{a} {s}")))
        .collect();
    name_lines(&mut rec, "replay/h_s", &h_names)?;
    name_lines(&mut rec, "replay/contact", &axes.map(String::from))?;
    let mut data = RobotData::new(&scene.model);
    let (robot, sim) = (&replay.robot, &replay.simulation);
    for (k, &t) in replay.times.iter().enumerate() {
        for (j, joint) in joints.iter().enumerate() {
            rec.scalars(
                &format!("replay/q/{joint}"),
                t,
                &[robot.q[k][j], sim.q[k][j]],
            );
            rec.scalars(
                &format!("replay/qdot/{joint}"),
                t,
                &[robot.qdot[k][j], sim.qdot[k][j]],
            );
        }
        let difference: Vec<f64> = (0..n).map(|j| sim.q[k][j] - robot.q[k][j]).collect();
        rec.scalars("replay/q_difference", t, &difference);
        let h = [&robot.h_s[k][..3], &sim.h_s[k][..3]].concat();
        rec.scalars("replay/h_s", t, &h);
        if let Some(c) = &sim.contact {
            rec.scalars("replay/contact", t, &c[k][..3]);
        }
        if k % POSE_EVERY == 0 {
            for (prefix, q) in [("robot", &robot.q[k]), ("simulation", &sim.q[k])] {
                spg_robot::forward_kinematics(&scene.model, &mut data, q)
                    .map_err(|e| anyhow!("{}: {e}", scene.path.display()))?;
                for (frame, link) in &links {
                    let pose = data.frame_poses()[*frame];
                    let tr = pose.translation.vector;
                    let r = pose.rotation;
                    rec.transform(
                        &format!("world/replay/{prefix}/{link}"),
                        t,
                        [tr.x, tr.y, tr.z],
                        [r.i, r.j, r.k, r.w],
                    );
                }
            }
        }
        if k % 5000 == 4999 {
            rec.flush()?;
        }
    }
    rec.finish()?;
    Ok(())
}

/// The plot: per joint, the robot's position and the simulation's (top), and their difference
/// (below), over time.
fn plot(replay: &Replay, path: &Path, title: &str) -> Result<()> {
    crate::plot::register_font();
    let n = replay.robot.q.first().map_or(0, Vec::len);
    let t0 = replay.times.first().copied().unwrap_or(0.0);
    let t1 = replay.times.last().copied().unwrap_or(1.0).max(t0 + 1e-3);
    let root = BitMapBackend::new(path, (1400, 250 * n.max(1) as u32)).into_drawing_area();
    let e = |e: &dyn std::fmt::Display| anyhow!("{}: {e}", path.display());
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let root = root.titled(title, ("sans-serif", 26)).map_err(|x| e(&x))?;
    let rows = root.split_evenly((n.max(1), 2));
    for j in 0..n {
        let robot: Vec<(f64, f64)> = replay
            .times
            .iter()
            .zip(&replay.robot.q)
            .map(|(t, q)| (*t, q[j]))
            .collect();
        let sim: Vec<(f64, f64)> = replay
            .times
            .iter()
            .zip(&replay.simulation.q)
            .map(|(t, q)| (*t, q[j]))
            .collect();
        let diff: Vec<(f64, f64)> = robot
            .iter()
            .zip(&sim)
            .map(|(a, b)| (a.0, (b.1 - a.1) * 1e3))
            .collect();
        line_panel(
            &rows[2 * j],
            &format!("j{} q (rad)", j + 1),
            (t0, t1),
            &[
                ("robot", ROBOT_LINE, &robot[..]),
                ("simulation", SIM_LINE, &sim[..]),
            ],
        )
        .map_err(|x| e(&x))?;
        line_panel(
            &rows[2 * j + 1],
            &format!("j{} simulation − robot (mrad)", j + 1),
            (t0, t1),
            &[("difference", DIFF_LINE, &diff[..])],
        )
        .map_err(|x| e(&x))?;
    }
    root.present().map_err(|x| e(&x))?;
    Ok(())
}

const ROBOT_LINE: RGBColor = RGBColor(230, 120, 0);
const SIM_LINE: RGBColor = RGBColor(40, 110, 230);
const DIFF_LINE: RGBColor = RGBColor(60, 60, 60);

/// A line of a panel: its label, colour and points (t, value).
type Line<'a> = (&'a str, RGBColor, &'a [(f64, f64)]);

fn line_panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    title: &str,
    (t0, t1): (f64, f64),
    lines: &[Line<'_>],
) -> std::result::Result<(), Box<dyn std::error::Error>> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, _, points) in lines {
        for (_, v) in points.iter() {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-6);
    // Enough decimals to tell the ticks apart, whatever the range.
    let digits = (2.0 - (hi - lo + 2.0 * pad).log10().floor()).clamp(0.0, 9.0) as usize;
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_label_formatter(&|v| format!("{v:.digits$}"))
        .draw()?;
    for (label, color, points) in lines {
        chart
            .draw_series(LineSeries::new(points.iter().copied(), color))?
            .label(*label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], color));
    }
    if lines.len() > 1 {
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    Ok(())
}
