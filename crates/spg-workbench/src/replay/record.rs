//! A robot's run as a replay reads it back: the joint state it reported and the set-point it
//! was sent at every SPG step (the recording's `joints/*` series), and what its summary says
//! of the run (the robot, the scene, the joints' names).

use std::path::{Path, PathBuf};

use super::ReplayError;
use crate::record::{JOINT_Q, JOINT_Q_V, JOINT_QDOT};

/// A run of a robot, read back from its recording and the summary beside it.
#[derive(Debug, Clone)]
pub struct RobotRecord {
    /// The recording (`<scene>.rrd`, or `<scene>.interrupted.rrd`).
    pub recording: PathBuf,
    /// The summary beside it (`<scene>.summary.json`).
    pub summary_file: PathBuf,
    /// The robot the run drove (`franka://…`, `ros2://…`, or the simulation).
    pub robot: String,
    /// Whether that robot was a simulation.
    pub simulated: bool,
    /// The scene file the run was started from, as the summary names it.
    pub scene_file: PathBuf,
    /// The scene's joints, in the robot's order.
    pub joints: Vec<String>,
    /// The SPG's period of the run (s).
    pub dt: f64,
    /// Each step's time (s, on the SPG's clock, which follows the robot's).
    pub times: Vec<f64>,
    /// The joint positions the robot reported at each step (rad).
    pub q: Vec<Vec<f64>>,
    /// Its joint velocities (rad/s).
    pub qdot: Vec<Vec<f64>>,
    /// The set-point each step sent (rad).
    pub q_v: Vec<Vec<f64>>,
}

impl RobotRecord {
    /// Reads a run from its recording or its summary (`<stem>.rrd` or `<stem>.summary.json`:
    /// the other is found beside it). A run of the simulation is refused unless `self_check`
    /// (it records no robot: a replay of it compares the simulator with itself).
    pub fn load(path: &Path, self_check: bool) -> Result<RobotRecord, ReplayError> {
        let (recording, summary_file) = pair(path)?;
        let text = std::fs::read_to_string(&summary_file).map_err(|e| ReplayError::Read {
            file: summary_file.clone(),
            reason: e.to_string(),
        })?;
        let summary: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| ReplayError::Read {
                file: summary_file.clone(),
                reason: format!("not a run's summary: {e}"),
            })?;
        let field = |key: &str| {
            summary.get(key).ok_or_else(|| ReplayError::Field {
                file: summary_file.clone(),
                field: key.to_string(),
                reason: "missing (a summary written before runs recorded their joints?)".into(),
            })
        };
        let bad = |key: &str, what: &str| ReplayError::Field {
            file: summary_file.clone(),
            field: key.to_string(),
            reason: format!("must be {what}"),
        };
        let robot = field("robot")?
            .as_str()
            .ok_or_else(|| bad("robot", "a string"))?
            .to_string();
        let simulated = field("simulated")?
            .as_bool()
            .ok_or_else(|| bad("simulated", "true or false"))?;
        if simulated && !self_check {
            return Err(ReplayError::Simulated {
                file: summary_file,
                robot,
            });
        }
        let scene_file = PathBuf::from(
            field("scene_file")?
                .as_str()
                .ok_or_else(|| bad("scene_file", "a path"))?,
        );
        let joints: Vec<String> = field("joints")?
            .as_array()
            .and_then(|a| a.iter().map(|j| j.as_str().map(String::from)).collect())
            .ok_or_else(|| bad("joints", "a list of joint names"))?;
        let dt = field("spg_dt")?
            .as_f64()
            .filter(|dt| dt.is_finite() && *dt > 0.0)
            .ok_or_else(|| bad("spg_dt", "a positive period (s)"))?;
        let (times, [q, qdot, q_v]) = read_joint_series(&recording, &joints)?;
        Ok(RobotRecord {
            recording,
            summary_file,
            robot,
            simulated,
            scene_file,
            joints,
            dt,
            times,
            q,
            qdot,
            q_v,
        })
    }

    /// The SPG period each step ran in (its time over the period, rounded).
    pub fn period(&self, k: usize) -> usize {
        self.period_at(self.times[k])
    }

    /// The SPG period the time `t` (s) falls in, on the run's period.
    pub fn period_at(&self, t: f64) -> usize {
        (t / self.dt).round().max(0.0) as usize
    }

    /// The recorded step that ran in SPG period `period`, if one did, for a caller going through
    /// the periods in order: `next` is the first step not yet reached, moved past the steps of
    /// earlier periods and past the one returned.
    pub fn step_in(&self, period: usize, next: &mut usize) -> Option<usize> {
        while *next < self.len() && self.period(*next) < period {
            *next += 1;
        }
        (*next < self.len() && self.period(*next) == period).then(|| {
            *next += 1;
            *next - 1
        })
    }

    /// How many steps the run recorded.
    pub fn len(&self) -> usize {
        self.times.len()
    }

    /// Whether it recorded none.
    pub fn is_empty(&self) -> bool {
        self.times.is_empty()
    }
}

/// The recording and the summary of the run `path` names (either of them).
fn pair(path: &Path) -> Result<(PathBuf, PathBuf), ReplayError> {
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .ok_or_else(|| ReplayError::Read {
            file: path.to_path_buf(),
            reason: "not a file name".into(),
        })?;
    let stem = if let Some(stem) = name.strip_suffix(".summary.json") {
        stem
    } else if let Some(stem) = name.strip_suffix(".rrd") {
        stem
    } else {
        return Err(ReplayError::Read {
            file: path.to_path_buf(),
            reason: "give a run's recording (<scene>.rrd) or its summary (<scene>.summary.json)"
                .into(),
        });
    };
    let beside = |ext: &str| path.with_file_name(format!("{stem}{ext}"));
    let (recording, summary) = (beside(".rrd"), beside(".summary.json"));
    for (file, what) in [(&recording, "recording"), (&summary, "summary")] {
        if !file.is_file() {
            return Err(ReplayError::Read {
                file: file.clone(),
                reason: format!("the run's {what} is not there (a replay reads both)"),
            });
        }
    }
    Ok((recording, summary))
}

/// The recording's joint series on common times, each checked against the joints' count.
type JointSeries = (Vec<f64>, [Vec<Vec<f64>>; 3]);

fn read_joint_series(recording: &Path, joints: &[String]) -> Result<JointSeries, ReplayError> {
    let mut series = spg_record::read_series(recording).map_err(|e| ReplayError::Read {
        file: recording.to_path_buf(),
        reason: e.to_string(),
    })?;
    // The recording's entity paths are absolute.
    let mut take = |entity: &str| {
        series
            .remove(&format!("/{entity}"))
            .ok_or_else(|| ReplayError::Field {
                file: recording.to_path_buf(),
                field: entity.to_string(),
                reason: "not in the recording (recorded before runs logged their joints?)".into(),
            })
    };
    let (q, qdot, q_v) = (take(JOINT_Q)?, take(JOINT_QDOT)?, take(JOINT_Q_V)?);
    let n = joints.len();
    for (entity, s) in [(JOINT_Q, &q), (JOINT_QDOT, &qdot), (JOINT_Q_V, &q_v)] {
        if s.times != q.times {
            return Err(ReplayError::Field {
                file: recording.to_path_buf(),
                field: entity.to_string(),
                reason: format!("its times differ from {JOINT_Q}'s (a damaged recording)"),
            });
        }
        if let Some(k) = s.rows.iter().position(|r| r.len() != n) {
            return Err(ReplayError::Field {
                file: recording.to_path_buf(),
                field: entity.to_string(),
                reason: format!(
                    "{} values at t = {:.3} s where the summary names {n} joints",
                    s.rows[k].len(),
                    s.times[k]
                ),
            });
        }
        if let Some(k) = s.rows.iter().position(|r| r.iter().any(|v| !v.is_finite())) {
            return Err(ReplayError::Field {
                file: recording.to_path_buf(),
                field: entity.to_string(),
                reason: format!("a value that is not finite at t = {:.3} s", s.times[k]),
            });
        }
    }
    if q.times.is_empty() {
        return Err(ReplayError::Field {
            file: recording.to_path_buf(),
            field: JOINT_Q.to_string(),
            reason: "no steps recorded".into(),
        });
    }
    Ok((q.times, [q.rows, qdot.rows, q_v.rows]))
}
