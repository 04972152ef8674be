//! Scenes: TOML files that state the robot, the environment, the SPG settings, the task stack
//! and the run (format in `scenes/README.md`). [`Scene::load`] parses and checks a file; the
//! pieces it builds (SPG configuration and stack, simulator configuration) are what the runner
//! couples.

mod build;
pub mod format;
mod stability;
pub mod surface;

/// An obstacle's move as a scene's event asks for it ([`Scene::event_moves`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EventMove {
    /// When the move begins (s): the event's time.
    pub start: f64,
    /// Where the obstacle's centre is when the move begins (m).
    pub from: nalgebra::Vector3<f64>,
    /// Where it ends (m): the event's position.
    pub to: nalgebra::Vector3<f64>,
    /// How long the move takes (s).
    pub duration: f64,
}

impl EventMove {
    /// The obstacle's velocity while it moves (m/s; zero for a move at once).
    pub fn velocity(&self) -> nalgebra::Vector3<f64> {
        if self.duration > 0.0 {
            (self.to - self.from) / self.duration
        } else {
            nalgebra::Vector3::zeros()
        }
    }

    /// Whether the obstacle is moving at time `t` (in `(start, start + duration]`).
    pub fn moving_at(&self, t: f64) -> bool {
        t > self.start && t <= self.start + self.duration
    }
}

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use spg_core::{Environment, SetPointGenerator, SpgConfig, SpgError, Stack};
use spg_robot::RobotModel;
use spg_sim::{ObstacleEvent, SimConfig, SimRobot, Simulation};

pub use crate::error::SceneError;
pub use build::{DEFAULT_IFC_PRESET, IFC_PRESETS, ifc_preset};
pub use format::SceneFile;
pub use stability::JointVerdict;

/// A parsed and checked scene.
pub struct Scene {
    /// The scene file.
    pub path: PathBuf,
    /// The file stem, used to name outputs.
    pub name: String,
    /// The raw contents.
    pub file: SceneFile,
    /// The robot model of the chain.
    pub model: RobotModel,
    /// SPG settings.
    pub spg: SpgConfig,
    /// Simulator settings.
    pub sim: SimConfig,
    /// The task stack (the file's `[[levels]]`), built once.
    pub stack: Stack,
    /// The phases and guards (`[[phases]]`, `[[guards]]`), checked and compiled; `None`: the
    /// stack runs for the scene's duration.
    pub application: Option<crate::skill::Application>,
    /// The obstacles as the SPG knows them (shape and pose), for its distance tasks.
    pub environment: Environment,
    /// The URDF, parsed once: the model, the simulator and the recorder's visuals come from it.
    pub urdf: spg_robot::urdf_rs::Robot,
}

impl Scene {
    /// Reads, parses and checks a scene; every problem names the file, key and reason.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|e| SceneError::new(path, "", format!("cannot read the scene: {e}")))?;
        Scene::from_text(path, &text)
    }

    /// Parses and checks scene text as if it were the file at `path` (which names the scene,
    /// anchors its relative paths and is named in errors): a sweep's points are scenes that
    /// exist only as text.
    pub fn from_text(path: impl AsRef<Path>, text: &str) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        Scene::checked(path, parse(path, text)?)
    }

    /// The scene of the file at `path` with its SPG period `spg.dt` set to `dt`, checked again
    /// as a whole (the gains, the tank, the phases at that period): what `spg drive
    /// --at-robot-rate` runs on a robot whose states come slower than the scene's period.
    pub fn load_at_spg_period(path: impl AsRef<Path>, dt: f64) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|e| SceneError::new(path, "", format!("cannot read the scene: {e}")))?;
        let mut file = parse(path, &text)?;
        file.spg.dt = dt;
        Scene::checked(path, file)
    }

    /// Checks a scene given as a document (the scene format's tables as JSON values: what the
    /// Python package hands over) as if it were the file at `path`, like [`Scene::from_text`].
    pub fn from_json(
        path: impl AsRef<Path>,
        document: serde_json::Value,
    ) -> Result<Scene, SceneError> {
        let path = path.as_ref();
        let file = serde_path_to_error::deserialize(document).map_err(|e| {
            let key = e.path().to_string();
            SceneError::new(
                path,
                if key == "." { String::new() } else { key },
                e.into_inner().to_string(),
            )
        })?;
        Scene::checked(path, file)
    }

    /// Checks a parsed scene section by section and builds its parts.
    fn checked(path: &Path, file: SceneFile) -> Result<Scene, SceneError> {
        let mut scene = build::scene(path, file)?;
        // Build the SPG once: everything it checks is checked now, not mid-run; then the
        // phases against its tasks, and the SPG again with every phase's stack.
        let base = scene.spg_generator()?;
        scene.application = crate::skill::Application::build(
            path,
            &scene.file.phases,
            &scene.file.guards,
            &scene.stack,
            base.report(),
        )?;
        if scene.application.is_some() {
            scene.spg_generator()?;
        }
        Ok(scene)
    }

    /// The number of tasks over all levels.
    pub fn task_count(&self) -> usize {
        self.stack.levels.iter().map(|l| l.tasks.len()).sum()
    }

    /// A fresh set-point generator at `q0`: with the scene's stack, or with every phase's
    /// stack, the first active.
    pub fn spg_generator(&self) -> Result<SetPointGenerator, SceneError> {
        self.spg_generator_at(&self.file.robot.q0)
    }

    /// As [`Scene::spg_generator`], starting at the set-point `q_v0` instead of `q0`.
    pub fn spg_generator_at(&self, q_v0: &[f64]) -> Result<SetPointGenerator, SceneError> {
        SetPointGenerator::with_stacks(
            self.model.clone(),
            self.spg.clone(),
            self.stacks(),
            &self.environment,
            q_v0,
        )
        .map_err(|e| self.spg_error(e))
    }

    /// A generator at `q0` with `stacks` (a caller's own phases, [`crate::skill::phase_stacks`]);
    /// an error of one names `phases[k]`.
    pub fn spg_generator_with(&self, stacks: Vec<Stack>) -> Result<SetPointGenerator, SceneError> {
        SetPointGenerator::with_stacks(
            self.model.clone(),
            self.spg.clone(),
            stacks,
            &self.environment,
            &self.file.robot.q0,
        )
        .map_err(|e| self.spg_error(e))
    }

    /// The generator's stacks: every phase's, or the scene's one.
    pub fn stacks(&self) -> Vec<Stack> {
        match &self.application {
            Some(app) => app.stacks.clone(),
            None => vec![self.stack.clone()],
        }
    }

    /// The scene's simulated robot, at `q0`, with the scene's obstacle events.
    pub fn sim_robot(&self) -> Result<SimRobot, SceneError> {
        self.sim_robot_with(self.sim.clone())
    }

    /// The scene's simulated robot and obstacle events with the simulator's settings `sim`
    /// instead of the scene's (a replay's start, an identification's drives).
    pub fn sim_robot_with(&self, sim: SimConfig) -> Result<SimRobot, SceneError> {
        let sim = Simulation::from_robot(sim, &self.urdf)
            .map_err(|e| SceneError::new(&self.path, "robot", e.to_string()))?;
        let moves = self.event_moves();
        let events = self
            .file
            .events
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let k = self
                    .sim
                    .obstacles
                    .iter()
                    .position(|o| o.name == e.obstacle)
                    .expect("checked at load");
                ObstacleEvent {
                    time: e.t,
                    obstacle: k,
                    pose: e
                        .position
                        .map(|p| (Vector3::from(p), self.sim.obstacles[k].rotation)),
                    duration: moves[i].map_or(0.0, |m| m.duration),
                }
            })
            .collect();
        Ok(SimRobot::new(sim, events))
    }

    /// Each `[[events]]` entry's move (`None` for a removal): where the obstacle then is — its
    /// start, or where its last earlier move ended — and how long the move takes, its `duration`
    /// or its distance at its `speed`.
    pub fn event_moves(&self) -> Vec<Option<EventMove>> {
        let events = &self.file.events;
        let mut order: Vec<usize> = (0..events.len()).collect();
        order.sort_by(|&a, &b| events[a].t.total_cmp(&events[b].t));
        let mut at: Vec<Vector3<f64>> = self.sim.obstacles.iter().map(|o| o.position).collect();
        let mut moves = vec![None; events.len()];
        for i in order {
            let e = &events[i];
            let (Some(k), Some(to)) = (
                self.sim.obstacles.iter().position(|o| o.name == e.obstacle),
                e.position.map(Vector3::from),
            ) else {
                continue;
            };
            let from = at[k];
            let duration = match (e.duration, e.speed) {
                (Some(d), _) => d,
                (None, Some(v)) => (to - from).norm() / v,
                (None, None) => 0.0,
            };
            moves[i] = Some(EventMove {
                start: e.t,
                from,
                to,
                duration,
            });
            at[k] = to;
        }
        moves
    }

    /// The recordings folder of this scene's run.
    pub fn output_dir(&self) -> PathBuf {
        PathBuf::from(&self.file.run.output)
    }

    /// Maps an SPG configuration error onto the scene's key.
    fn spg_error(&self, e: SpgError) -> SceneError {
        match e {
            SpgError::Task {
                task,
                field,
                reason,
            } => {
                let mut key = self
                    .stack
                    .levels
                    .iter()
                    .enumerate()
                    .find_map(|(l, level)| {
                        level
                            .tasks
                            .iter()
                            .position(|t| t.name == task)
                            .map(|k| format!("levels[{l}].tasks[{k}]"))
                    })
                    .unwrap_or_else(|| "levels".into());
                if let Some(f) = field {
                    key = format!("{key}.{f}");
                }
                SceneError::new(&self.path, key, format!("task '{task}': {reason}"))
            }
            SpgError::Config {
                field,
                index,
                reason,
            } => {
                // The SPG's configuration fields and the scene keys they come from.
                let key = match field {
                    "dt" | "rho" => format!("spg.{field}"),
                    "stiffness" | "damping" | "limits.lower" | "limits.upper"
                    | "limits.velocity" => format!("robot.{field}"),
                    "limits.acceleration" => "robot.acceleration_limit".to_string(),
                    "q_v0" => "robot.q0".to_string(),
                    "stack" => "levels".to_string(),
                    f if f.starts_with("tank.") => format!("spg.{f}"),
                    f if f.starts_with("solver.") => format!("spg.{f}"),
                    "friction.compensate_above" => "spg.friction_compensation".to_string(),
                    "friction.coulomb" => "robot.ifc.coulomb".to_string(),
                    "friction.viscous" => "robot.ifc.viscous".to_string(),
                    f => f.to_string(),
                };
                let key = match index {
                    Some(i) => format!("{key}[{i}]"),
                    None => key,
                };
                SceneError::new(&self.path, key, reason)
            }
            SpgError::Model(m) => SceneError::new(&self.path, "robot", m.to_string()),
            SpgError::InStack { stack, error } => {
                let name = self
                    .file
                    .phases
                    .get(stack)
                    .map_or(String::new(), |p| p.name.clone());
                SceneError::new(
                    &self.path,
                    format!("phases[{stack}]"),
                    format!("phase '{name}': {error}"),
                )
            }
        }
    }
}

/// Parses TOML into the scene format, with the key path and line of the first problem.
fn parse(path: &Path, text: &str) -> Result<SceneFile, SceneError> {
    let line_of = |offset: usize| text[..offset.min(text.len())].matches('\n').count() + 1;
    let de = toml::Deserializer::parse(text).map_err(|e| SceneError {
        file: path.to_path_buf(),
        key: String::new(),
        line: e.span().map(|s| line_of(s.start)),
        reason: e.message().to_string(),
    })?;
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        let inner = e.into_inner();
        SceneError {
            file: path.to_path_buf(),
            key: if key == "." { String::new() } else { key },
            line: inner.span().map(|s| line_of(s.start)),
            reason: inner.message().to_string(),
        }
    })
}
