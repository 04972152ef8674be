//! `spg step`: explain one SPG step of a scene's stack at a given state.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Result, bail};
use serde::Serialize;

use crate::commands::model::parse_joint_values;
use spg_workbench::scene::Scene;
use spg_workbench::step_bound::BoundReport;

/// Arguments of `spg step`.
#[derive(Debug, clap::Args)]
pub struct StepArgs {
    /// The scene whose robot, settings and stack are used.
    pub scene: PathBuf,
    /// Time (s), for time-dependent bounds.
    #[arg(long, default_value_t = 0.0)]
    pub t: f64,
    /// Measured joint positions q, comma-separated (rad); the scene's q0 by default.
    #[arg(long, allow_hyphen_values = true)]
    pub q: Option<String>,
    /// Measured joint velocities; zero by default.
    #[arg(long, allow_hyphen_values = true)]
    pub qdot: Option<String>,
    /// The set-point q_v before the step; q by default.
    #[arg(long, allow_hyphen_values = true)]
    pub qv: Option<String>,
    /// For a scene with phases: the phase whose stack steps (its name; the first by default).
    /// `--t` is then the time into the phase.
    #[arg(long)]
    pub phase: Option<String>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// One test of a monitor at the explained step.
#[derive(Debug, Serialize)]
pub struct TestExplained {
    /// How the scene says it (`h_s.fz below -5`).
    pub test: String,
    /// The value it reads at this step (the path travelled taken as 0).
    pub value: f64,
    /// Whether it holds (its hold time aside).
    pub holds: bool,
}

/// One exit of the phase, or one guard, at the explained step.
#[derive(Debug, Serialize)]
pub struct MonitorExplained {
    /// `exit K` or `guard 'NAME'`.
    pub monitor: String,
    /// The outcome it gives.
    pub outcome: String,
    /// The phase it leads to (null: the end).
    pub next: Option<String>,
    /// Whether it is armed at `--t`.
    pub armed: bool,
    /// How far from firing ([`spg_workbench::skill::Condition::distance`]; ≤ 0: it holds).
    pub distance: f64,
    /// Its tests.
    pub tests: Vec<TestExplained>,
}

/// The phase of a scene with phases, at the explained step.
#[derive(Debug, Serialize)]
pub struct PhaseExplained {
    /// Its name.
    pub name: String,
    /// Its exits, then the guards watched in it.
    pub monitors: Vec<MonitorExplained>,
    /// The armed monitor closest to firing.
    pub closest: Option<String>,
}

/// One task row as explained.
#[derive(Debug, Serialize)]
pub struct RowReport {
    /// σ.
    pub value: f64,
    /// σ_m (null when unbounded).
    pub lower: Option<f64>,
    /// σ_M (null when unbounded).
    pub upper: Option<f64>,
    /// The level's optimal slack for the row.
    pub slack: f64,
    /// See [`row_state`].
    pub state: &'static str,
    /// The row's β-bounds crossed and were reconciled to their centre.
    pub crossed: bool,
}

/// The one tolerance of [`row_state`], relative: `|x − y| ≤ ROW_STATE_TOLERANCE · (1 + |y|)`
/// counts as equal. It is the SPG's default hold band: what the stack itself does not resolve.
pub const ROW_STATE_TOLERANCE: f64 = 1e-6;

/// The state of a task row with value `σ`, bounds `[σ_m, σ_M]`, slack `s` and QP row value
/// `a q̇_v = β` (what the slack is measured against):
/// - `violated`: the level could not meet the row's β-bounds (`|s| > tol (1 + |β|)`);
/// - `below lower, converging` / `above upper, converging`: σ is outside its bounds, and the
///   row's bound law brings it back (zero slack);
/// - `on target` (equality), `at lower`, `at upper`, `inside`.
pub fn row_state(value: f64, lower: f64, upper: f64, slack: f64, beta: f64) -> &'static str {
    let tol = |reference: f64| ROW_STATE_TOLERANCE * (1.0 + reference.abs());
    if slack.abs() > tol(beta) {
        "violated"
    } else if value < lower - tol(lower) {
        "below lower, converging"
    } else if value > upper + tol(upper) {
        "above upper, converging"
    } else if lower == upper {
        "on target"
    } else if lower.is_finite() && value - lower <= tol(lower) {
        "at lower"
    } else if upper.is_finite() && upper - value <= tol(upper) {
        "at upper"
    } else {
        "inside"
    }
}

/// One row of a level's QP exactly as the solver saw it.
#[derive(Debug, Clone, Serialize)]
pub struct QpRow {
    /// The row of `A` (n numbers).
    pub a: Vec<f64>,
    /// β_m, or for a held row the lower end of its hold band (null when unbounded).
    pub lower: Option<f64>,
    /// β_M, or the upper end of the hold band (null when unbounded).
    pub upper: Option<f64>,
    /// An own row (soft, with a slack) rather than a held row of a level above (hard).
    pub own: bool,
}

/// The bounds on one joint's q̇_v and what set each.
#[derive(Debug, Serialize)]
pub struct JointBoundExplained {
    /// q̇_vm.
    pub lower: f64,
    /// q̇_vM.
    pub upper: f64,
    /// What set q̇_vm.
    pub lower_source: String,
    /// What set q̇_vM.
    pub upper_source: String,
}

/// One level as explained.
#[derive(Debug, Serialize)]
pub struct LevelExplained {
    /// Level name.
    pub name: String,
    /// Solver status.
    pub status: String,
    /// The solver whose answer the level uses (`active_set` or `clarabel`).
    pub solver: &'static str,
    /// Why the active set handed the level to Clarabel, if it did.
    pub active_set_failure: Option<String>,
    /// Iterations (working-set factorisations, plus Clarabel's interior-point iterations).
    pub iterations: u32,
    /// Whether the active set started from the previous step's working set.
    pub hot_started: bool,
    /// Constraints in the active set's final working set.
    pub working_set: usize,
    /// The level's QP rows (own and held, in stack order); the joint bounds are `joint_bounds`.
    pub rows: Vec<QpRow>,
    /// The level's q̇_v.
    pub qdot_v: Vec<f64>,
    /// Per task: name and rows.
    pub tasks: Vec<(String, Vec<RowReport>)>,
}

/// What `spg step --json` prints.
#[derive(Debug, Serialize)]
pub struct StepExplained {
    /// Outcome of the step.
    pub outcome: String,
    /// ρ of eq. 10, the same in every level.
    pub rho: f64,
    /// Per level.
    pub levels: Vec<LevelExplained>,
    /// Per joint: the bounds on q̇_v and what set each.
    pub joint_bounds: Vec<JointBoundExplained>,
    /// The applied q̇_v.
    pub qdot_v: Vec<f64>,
    /// The new q_v.
    pub q_v: Vec<f64>,
    /// Tank energy after the step (J).
    pub tank_energy: Vec<f64>,
    /// The stack's worst-case step on this machine, against the SPG period and the robot's cycle.
    pub step_bound: BoundReport,
    /// For a scene with phases: the phase stepped and its monitors at this step.
    pub phase: Option<PhaseExplained>,
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The rows of a level's QP: held rows within their hold band, then own rows.
fn qp_rows(p: &spg_core::qp::LevelProblem<'_>) -> Vec<QpRow> {
    let row = |r: usize, (lo, hi): (f64, f64), own: bool| QpRow {
        a: (0..p.n()).map(|j| p.a(r, j)).collect(),
        lower: finite(lo),
        upper: finite(hi),
        own,
    };
    p.held_rows()
        .map(|r| row(r, p.held_bounds(r), false))
        .chain(p.own_rows().map(|r| row(r, p.own_bounds(r), true)))
        .collect()
}

/// Runs one step and explains it.
pub fn explain(args: &StepArgs) -> Result<StepExplained> {
    let scene = Scene::load(&args.scene)?;
    let n = scene.model.dof();
    if !args.t.is_finite() {
        bail!("--t: must be finite");
    }
    let q = match &args.q {
        Some(s) => parse_joint_values(s, n, "--q")?,
        None => scene.file.robot.q0.clone(),
    };
    let qdot = match &args.qdot {
        Some(s) => parse_joint_values(s, n, "--qdot")?,
        None => vec![0.0; n],
    };
    let q_v = match &args.qv {
        Some(s) => parse_joint_values(s, n, "--qv")?,
        None => q.clone(),
    };
    let mut spg = scene.spg_generator_at(&q_v)?;
    let step_bound = spg_workbench::step_bound::measure_on(&scene, &mut spg);
    let phase = match (&scene.application, &args.phase) {
        (None, Some(p)) => bail!("--phase {p}: the scene has no phases"),
        (None, None) => None,
        (Some(app), name) => {
            let k = match name {
                None => 0,
                Some(n) => app.phase(n).ok_or_else(|| {
                    let names: Vec<&str> = app.phases.iter().map(|p| p.name.as_str()).collect();
                    anyhow::anyhow!("--phase {n}: no such phase (phases: {})", names.join(", "))
                })?,
            };
            spg.switch_stack(k, 0.0)?;
            Some(k)
        }
    };
    spg.step(args.t, &q, Some(&qdot));
    let problems: Vec<Vec<QpRow>> = (0..spg.report().levels.len())
        .map(|k| qp_rows(&spg.level_problem(k)))
        .collect();
    // `a q̇_v` of each level's own rows at its solution, and each task's first row in its level.
    let own_values: Vec<Vec<f64>> = problems
        .iter()
        .zip(&spg.report().levels)
        .map(|(rows, l)| {
            rows.iter()
                .filter(|row| row.own)
                .map(|row| row.a.iter().zip(&l.solution).map(|(a, v)| a * v).sum())
                .collect()
        })
        .collect();
    let mut task_offsets = Vec::new();
    let mut level_rows = vec![0; problems.len()];
    for t in &spg.report().tasks {
        task_offsets.push(level_rows[t.level]);
        level_rows[t.level] += t.sigma.len();
    }
    let r = spg.report();
    let levels = r
        .levels
        .iter()
        .enumerate()
        .map(|(k, l)| LevelExplained {
            name: l.name.clone(),
            status: format!(
                "{:?}{}",
                l.status,
                if l.relaxed { " (relaxed retry)" } else { "" }
            ),
            solver: l.solver.name(),
            active_set_failure: l.active_set_failure.map(|f| format!("{f:?}")),
            iterations: l.iterations,
            hot_started: l.hot_started,
            working_set: l.working_set,
            rows: problems[k].clone(),
            qdot_v: l.solution.clone(),
            tasks: r
                .tasks
                .iter()
                .zip(&task_offsets)
                .filter(|(t, _)| t.level == k)
                .map(|(t, &offset)| {
                    let rows = (0..t.sigma.len())
                        .map(|i| {
                            let (v, lo, hi, s) = (t.sigma[i], t.lower[i], t.upper[i], t.slack[i]);
                            let beta = own_values[k][offset + i];
                            RowReport {
                                value: v,
                                lower: finite(lo),
                                upper: finite(hi),
                                slack: s,
                                state: row_state(v, lo, hi, s, beta),
                                crossed: t.crossed[i],
                            }
                        })
                        .collect();
                    (t.name.clone(), rows)
                })
                .collect(),
        })
        .collect();
    Ok(StepExplained {
        outcome: format!("{:?}", r.outcome),
        rho: spg.config().rho,
        levels,
        joint_bounds: r
            .joint_bounds
            .iter()
            .map(|b| JointBoundExplained {
                lower: b.lower,
                upper: b.upper,
                lower_source: format!("{:?}", b.lower_source),
                upper_source: format!("{:?}", b.upper_source),
            })
            .collect(),
        qdot_v: r.qdot_v.clone(),
        q_v: r.q_v.clone(),
        tank_energy: r.tank_energy.clone(),
        step_bound,
        phase: phase.map(|k| {
            let tip = spg
                .physical_data()
                .frame_pose(scene.model.tip_frame())
                .translation
                .vector;
            explain_phase(&scene, k, args.t, r, &tip)
        }),
    })
}

/// Phase `k`'s exits and the guards watched in it, at a step `t` into the phase with the tip at
/// `tip`.
fn explain_phase(
    scene: &Scene,
    k: usize,
    t: f64,
    r: &spg_core::StepReport,
    tip: &nalgebra::Vector3<f64>,
) -> PhaseExplained {
    let app = scene.application.as_ref().expect("a scene with phases");
    let values: Vec<f64> = app
        .leaves
        .iter()
        .map(|l| spg_workbench::skill::leaf_value(l, t, 0.0, tip, r))
        .collect();
    let monitor = |name: String,
                   outcome: &str,
                   next: Option<usize>,
                   armed: bool,
                   condition: &spg_workbench::skill::Condition,
                   leaves: &[usize]| MonitorExplained {
        monitor: name,
        outcome: outcome.to_string(),
        next: next.map(|q| app.phases[q].name.clone()),
        armed,
        distance: condition.distance(&app.leaves, &values),
        tests: leaves
            .iter()
            .map(|&l| {
                let leaf = &app.leaves[l];
                TestExplained {
                    test: leaf.text.clone(),
                    value: values[l],
                    holds: leaf.holds(values[l]),
                }
            })
            .collect(),
    };
    let phase = &app.phases[k];
    let mut monitors: Vec<MonitorExplained> = phase
        .exits
        .iter()
        .enumerate()
        .map(|(j, e)| {
            monitor(
                format!("exit {j}"),
                &e.outcome,
                e.next,
                t + 1e-12 >= e.after,
                &e.condition,
                &e.leaves,
            )
        })
        .collect();
    monitors.extend(app.guards.iter().filter(|g| g.then != Some(k)).map(|g| {
        monitor(
            format!("guard '{}'", g.name),
            &g.name,
            g.then,
            true,
            &g.condition,
            &g.leaves,
        )
    }));
    let closest = monitors
        .iter()
        .filter(|m| m.armed)
        .min_by(|a, b| a.distance.total_cmp(&b.distance))
        .map(|m| format!("{} ({})", m.monitor, m.outcome));
    PhaseExplained {
        name: phase.name.clone(),
        monitors,
        closest,
    }
}

fn row(v: &[f64]) -> String {
    v.iter()
        .map(|x| format!("{x:>9.4}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Runs `spg step`.
pub fn run(args: &StepArgs) -> Result<()> {
    let e = explain(args)?;
    if args.json {
        println!("{}", serde_json::to_string(&e)?);
        return Ok(());
    }
    let mut s = String::new();
    let _ = writeln!(s, "outcome: {}", e.outcome);
    for (k, l) in e.levels.iter().enumerate() {
        let _ = writeln!(
            s,
            "level {} '{}': {} by {}{}, {} iterations, {}, working set of {}",
            k + 1,
            l.name,
            l.status,
            l.solver,
            l.active_set_failure
                .as_ref()
                .map_or(String::new(), |f| format!(" (active set: {f})")),
            l.iterations,
            if l.hot_started {
                "hot-started"
            } else {
                "cold start"
            },
            l.working_set
        );
        let _ = writeln!(s, "  q̇_v {}", row(&l.qdot_v));
        for (task, rows) in &l.tasks {
            for (i, r) in rows.iter().enumerate() {
                let b = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.4}"));
                let _ = writeln!(
                    s,
                    "  {task}[{i}] = {:.4} in [{}, {}], slack {:.2e}: {}{}",
                    r.value,
                    b(r.lower),
                    b(r.upper),
                    r.slack,
                    r.state,
                    if r.crossed {
                        " (β-bounds crossed: held at their centre)"
                    } else {
                        ""
                    }
                );
            }
        }
    }
    let _ = writeln!(s, "joint bounds on q̇_v:");
    for (i, b) in e.joint_bounds.iter().enumerate() {
        let (lo, hi, ls, us) = (b.lower, b.upper, &b.lower_source, &b.upper_source);
        let at = if (e.qdot_v[i] - lo).abs() < 1e-9 {
            " (active: lower)"
        } else if (e.qdot_v[i] - hi).abs() < 1e-9 {
            " (active: upper)"
        } else {
            ""
        };
        let _ = writeln!(s, "  j{}: [{lo:.4} ({ls}), {hi:.4} ({us})]{at}", i + 1);
    }
    let _ = writeln!(s, "applied q̇_v {}", row(&e.qdot_v));
    let _ = writeln!(s, "new q_v     {}", row(&e.q_v));
    let _ = writeln!(s, "tank (J)    {}", row(&e.tank_energy));
    if let Some(p) = &e.phase {
        let _ = writeln!(s, "phase '{}':", p.name);
        for m in &p.monitors {
            let tests: Vec<String> = m
                .tests
                .iter()
                .map(|t| {
                    format!(
                        "{} (reads {:.4}{})",
                        t.test,
                        t.value,
                        if t.holds { ", holds" } else { "" }
                    )
                })
                .collect();
            let _ = writeln!(
                s,
                "  {} → {}{}: {}; distance {:.3}",
                m.monitor,
                m.outcome,
                if m.armed { "" } else { " (not armed yet)" },
                tests.join(", "),
                m.distance
            );
        }
        if let Some(c) = &p.closest {
            let _ = writeln!(s, "  closest to firing: {c}");
        }
    }
    s += &e.step_bound.describe();
    print!("{s}");
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::row_state;

    #[test]
    fn row_states_use_one_relative_tolerance() {
        let inf = f64::INFINITY;
        assert_eq!(row_state(0.5, 0.0, 1.0, 0.0, 0.0), "inside");
        // Outside the bounds with zero slack: the bound law brings σ back.
        assert_eq!(
            row_state(1.2, 0.0, 1.0, 0.0, -0.1),
            "above upper, converging"
        );
        assert_eq!(
            row_state(-0.2, 0.0, 1.0, 0.0, 0.1),
            "below lower, converging"
        );
        // A slack within the tolerance of the row value is no violation; a larger one is.
        assert_eq!(row_state(0.5, 0.0, 1.0, 1e-6, 0.5), "inside");
        assert_eq!(row_state(0.5, 0.0, 1.0, 2e-6, 0.5), "violated");
        assert_eq!(row_state(0.5, 0.0, 1.0, -2e-3, 2000.0), "inside");
        // At a bound within the tolerance of the bound.
        assert_eq!(row_state(1.0 + 1e-7, 0.0, 1.0, 0.0, 0.0), "at upper");
        assert_eq!(row_state(-1e-7, 0.0, 1.0, 0.0, 0.0), "at lower");
        assert_eq!(row_state(10.0, 10.0, 10.0, 0.0, 0.0), "on target");
        assert_eq!(
            row_state(3.0, -inf, 2.0, 0.0, 0.0),
            "above upper, converging"
        );
        assert_eq!(row_state(3.0, 2.0, inf, 0.0, 0.0), "inside");
    }
}
