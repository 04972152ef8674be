//! Building a generator's stacks: the start checked, every stack's levels (tasks, stacked
//! rows, QPs) and its report's buffers.

use spg_robot::{RobotData, RobotModel};

use super::LevelState;
use crate::config::SpgConfig;
use crate::environment::Environment;
use crate::error::SpgError;
use crate::qp::{LevelQp, Rows};
use crate::report::{JointBoundReport, LevelReport, StepOutcome, StepReport, TaskReport};
use crate::task::{BuildContext, Stack, Task, TaskContext};

/// `q_v0` has the model's length, is finite and within the joint limits.
pub(super) fn check_start(
    model: &RobotModel,
    config: &SpgConfig,
    q_v0: &[f64],
) -> Result<(), SpgError> {
    model.check_joint_vector("initial set-point q_v0", q_v0)?;
    for (i, &q) in q_v0.iter().enumerate() {
        if q < config.limits.lower[i] || q > config.limits.upper[i] {
            return Err(SpgError::config_at(
                "q_v0",
                i,
                format!(
                    "{q} is outside the joint limits [{}, {}]",
                    config.limits.lower[i], config.limits.upper[i]
                ),
            ));
        }
    }
    Ok(())
}

/// The runtime levels and their stacked rows; `start` holds the kinematics at `q_v0`, where
/// `"initial"` bounds take their tasks' values (with `q = q_v0`, `q̇ = 0`).
pub(super) fn build_levels(
    model: &RobotModel,
    config: &SpgConfig,
    stack: &Stack,
    environment: &Environment,
    start: &RobotData,
) -> Result<(Vec<LevelState>, Rows), SpgError> {
    if stack.levels.is_empty() {
        return Err(SpgError::config("stack", "has no levels"));
    }
    let n = model.dof();
    let cx = BuildContext { model, environment };
    let zeros = vec![0.0; n];
    let start = TaskContext {
        model,
        virtual_data: start,
        physical_data: start,
        q: start.q(),
        qdot: &zeros,
        q_v: start.q(),
        stiffness: &config.stiffness,
        damping: &config.damping,
        friction: &config.friction,
    };
    let mut names = std::collections::HashSet::new();
    let mut kinds = Vec::new();
    let mut built = Vec::new();
    for (k, level) in stack.levels.iter().enumerate() {
        if level.tasks.is_empty() {
            return Err(SpgError::config(
                "stack",
                format!("level {k} ('{}') has no tasks", level.name),
            ));
        }
        let offset = kinds.len();
        let mut tasks = Vec::new();
        for spec in &level.tasks {
            if !names.insert(spec.name.as_str()) {
                return Err(SpgError::task(
                    &spec.name,
                    "the name is used twice in the stack",
                ));
            }
            let task = Task::build(spec, &cx, &start)?;
            kinds.extend(std::iter::repeat_n(task.row_kind(), task.dim()));
            tasks.push(task);
        }
        built.push((level.name.clone(), tasks, offset, kinds.len() - offset));
    }
    let rows = Rows::new(kinds, n);
    let levels = built
        .into_iter()
        .map(|(name, tasks, offset, m)| LevelState {
            qp: LevelQp::new(&rows, offset..offset + m, &config.solver),
            name,
            tasks,
            offset,
            rows: m,
        })
        .collect();
    Ok((levels, rows))
}

/// The report's buffers, sized for the levels and tasks.
pub(super) fn empty_report(
    model: &RobotModel,
    levels: &[LevelState],
    config: &SpgConfig,
    q_v0: &[f64],
) -> StepReport {
    let n = q_v0.len();
    StepReport {
        t: 0.0,
        outcome: StepOutcome::Solved,
        levels: levels
            .iter()
            .map(|l| LevelReport {
                name: l.name.clone(),
                solution: vec![0.0; n],
                ..LevelReport::default()
            })
            .collect(),
        tasks: levels
            .iter()
            .enumerate()
            .flat_map(|(k, l)| {
                l.tasks.iter().map(move |t| TaskReport {
                    name: t.name().to_string(),
                    kind: t.kind(),
                    level: k,
                    subspace: t.subspace().clone(),
                    frame: t.frame().map(|f| model.frame(f).name.clone()),
                    sigma: vec![0.0; t.dim()],
                    lower: vec![0.0; t.dim()],
                    upper: vec![0.0; t.dim()],
                    slack: vec![0.0; t.dim()],
                    crossed: vec![false; t.dim()],
                    active: t.is_active(),
                })
            })
            .collect(),
        joint_bounds: vec![JointBoundReport::default(); n],
        qdot_v: vec![0.0; n],
        q_v_start: q_v0.to_vec(),
        q_v: q_v0.to_vec(),
        tau_s: vec![0.0; n],
        tip_wrench: [0.0; 6],
        tip_wrench_band: [0.0; 6],
        tank_energy: config.tank.initial.clone(),
        seconds: 0.0,
    }
}
