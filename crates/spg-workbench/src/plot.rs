//! `--plot`: a PNG like the paper's Fig. 5 — joint torques τ_s, the wrench task's rows and the
//! tool position (virtual, physical, desired), each with its bounds, over time.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use plotters::prelude::*;

use spg_core::TaskKind;

use crate::runner::{Observer, Sample};

/// The font the plots are labelled with, shipped in `assets/fonts` (DejaVu Sans, free licence).
const FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// Collects what the plot shows, every [`PlotObserver::EVERY`]-th SPG step.
#[derive(Default)]
pub struct PlotObserver {
    t: Vec<f64>,
    tau: Vec<Vec<f64>>,
    tau_bounds: Vec<(f64, f64)>,
    wrench_name: Option<String>,
    wrench: Vec<Vec<(f64, f64, f64)>>,
    position: Vec<[f64; 6]>,
    desired: Vec<Option<[f64; 3]>>,
    /// (task index, task-frame rotation) of the first Cartesian position task.
    desired_task: Option<crate::record::DesiredPath>,
}

impl PlotObserver {
    /// A plot of a scene's run.
    pub fn new(scene: &crate::scene::Scene) -> PlotObserver {
        PlotObserver {
            desired_task: crate::record::DesiredPath::of(scene),
            ..PlotObserver::default()
        }
    }

    /// Samples kept: every 5th SPG step (100 Hz at ΔT = 2 ms).
    pub const EVERY: usize = 5;
}

impl Observer for PlotObserver {
    fn observe(&mut self, s: &Sample<'_>) {
        if !s.step.is_multiple_of(Self::EVERY) {
            return;
        }
        let r = s.report;
        self.t.push(s.t);
        self.tau.push(r.tau_s.clone());
        if self.tau_bounds.is_empty()
            && let Some(task) = r
                .tasks
                .iter()
                .find(|t| t.kind == TaskKind::JointTorque && t.sigma.len() == r.tau_s.len())
        {
            self.tau_bounds = task
                .lower
                .iter()
                .zip(&task.upper)
                .map(|(l, u)| (*l, *u))
                .collect();
        }
        if let Some(task) = r.tasks.iter().find(|t| t.kind == TaskKind::Wrench) {
            self.wrench_name.get_or_insert_with(|| task.name.clone());
            self.wrench.push(
                (0..task.sigma.len())
                    .map(|i| (task.sigma[i], task.lower[i], task.upper[i]))
                    .collect(),
            );
        }
        let (v, p) = (
            s.tip_virtual.translation.vector,
            s.tip_physical.translation.vector,
        );
        self.position.push([v.x, v.y, v.z, p.x, p.y, p.z]);
        self.desired.push(self.desired_task.map(|path| {
            let d = path.point(r, &v);
            [d.x, d.y, d.z]
        }));
    }
}

type Series = Vec<(String, RGBColor, Vec<(f64, f64)>, bool)>;

fn panel(
    area: &DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>,
    title: &str,
    unit: &str,
    t_end: f64,
    series: &Series,
) -> Result<()> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, _, points, _) in series {
        for (_, v) in points.iter().filter(|(_, v)| v.is_finite()) {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
    }
    if !lo.is_finite() {
        (lo, hi) = (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-6);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 22))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))
        .map_err(|e| anyhow!("{e}"))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(unit)
        .label_style(("sans-serif", 14))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    for (name, color, points, dashed) in series {
        let style = ShapeStyle::from(*color).stroke_width(if *dashed { 1 } else { 2 });
        let finite: Vec<(f64, f64)> = points
            .iter()
            .copied()
            .filter(|(_, v)| v.is_finite())
            .collect();
        let drawn = chart
            .draw_series(LineSeries::new(finite, style))
            .map_err(|e| anyhow!("{e}"))?;
        if !name.is_empty() {
            let c = *color;
            drawn
                .label(name.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

/// Makes the shipped font plotters' `sans-serif` (registering twice is harmless).
pub fn register_font() {
    let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
}

impl PlotObserver {
    /// Draws the three panels into `path` (PNG).
    pub fn write(&self, path: &Path, title: &str) -> Result<()> {
        register_font();
        let t_end = self.t.last().copied().unwrap_or(1.0).max(1e-3);
        let root = BitMapBackend::new(path, (1400, 1200)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let root = root
            .titled(title, ("sans-serif", 26))
            .map_err(|e| anyhow!("{e}"))?;
        let panels = root.split_evenly((3, 1));
        let palette = [
            RED,
            BLUE,
            GREEN,
            MAGENTA,
            CYAN,
            RGBColor(230, 140, 0),
            BLACK,
        ];
        let grey = RGBColor(120, 120, 120);
        let column = |f: &dyn Fn(usize) -> f64| {
            self.t
                .iter()
                .enumerate()
                .map(|(k, t)| (*t, f(k)))
                .collect::<Vec<_>>()
        };

        let mut torque: Series = Vec::new();
        let n = self.tau.first().map_or(0, Vec::len);
        for j in 0..n {
            torque.push((
                format!("j{}", j + 1),
                palette[j % palette.len()],
                column(&|k| self.tau[k][j]),
                false,
            ));
        }
        for (j, (lo, hi)) in self.tau_bounds.iter().enumerate() {
            let label = if j == 0 {
                "bounds".to_string()
            } else {
                String::new()
            };
            if lo.is_finite()
                && hi.is_finite()
                && (j == 0 || self.tau_bounds[j] != self.tau_bounds[0])
            {
                torque.push((label.clone(), grey, vec![(0.0, *lo), (t_end, *lo)], true));
                torque.push((String::new(), grey, vec![(0.0, *hi), (t_end, *hi)], true));
            }
        }
        panel(&panels[0], "joint torques τ_s", "Nm", t_end, &torque)?;

        let mut wrench: Series = Vec::new();
        if let Some(name) = &self.wrench_name {
            let rows = self.wrench.first().map_or(0, Vec::len);
            for i in 0..rows {
                let c = palette[i % palette.len()];
                wrench.push((
                    format!("{name}[{i}]"),
                    c,
                    column(&|k| self.wrench[k][i].0),
                    false,
                ));
                wrench.push((String::new(), c, column(&|k| self.wrench[k][i].1), true));
                wrench.push((String::new(), c, column(&|k| self.wrench[k][i].2), true));
            }
        }
        panel(
            &panels[1],
            "wrench h_s (task frame), dashed: bounds",
            "N",
            t_end,
            &wrench,
        )?;

        let mut position: Series = Vec::new();
        for (i, axis) in ["x", "y", "z"].iter().enumerate() {
            let c = palette[i];
            position.push((
                format!("{axis} virtual"),
                c,
                column(&|k| self.position[k][i]),
                false,
            ));
            position.push((
                format!("{axis} physical"),
                c.mix(0.5).to_rgba().into_rgb(),
                column(&|k| self.position[k][3 + i]),
                false,
            ));
            if self.desired.iter().any(Option::is_some) {
                position.push((
                    String::new(),
                    grey,
                    column(&|k| self.desired[k].map_or(f64::NAN, |d| d[i])),
                    true,
                ));
            }
        }
        panel(
            &panels[2],
            "tool position (base frame), grey: desired",
            "m",
            t_end,
            &position,
        )?;
        root.present()
            .with_context(|| format!("{}: cannot write the plot", path.display()))?;
        Ok(())
    }
}

trait IntoRgb {
    fn into_rgb(self) -> RGBColor;
}

impl IntoRgb for RGBAColor {
    fn into_rgb(self) -> RGBColor {
        // Blend with white by the alpha: a lighter shade of the same colour.
        let RGBAColor(r, g, b, a) = self;
        let mix = |c: u8| (c as f64 * a + 255.0 * (1.0 - a)) as u8;
        RGBColor(mix(r), mix(g), mix(b))
    }
}
