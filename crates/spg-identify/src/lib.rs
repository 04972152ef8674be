//! The simulated robot made the user's: its drives' parameters fitted to runs of the real robot.
//!
//! A run of `spg drive` records the set-points the robot was sent and the joint state it
//! reported ([`spg_workbench::replay`]). Replayed open loop on the scene's simulated robot, the
//! joints follow the robot's only as far as the simulated drives are the real ones: their
//! reflected rotor inertia (`armature`), dry friction (`coulomb`) and viscous friction
//! (`viscous`) per joint, the IFC robot's parameters the presets estimate
//! (`assets/ifc/*.toml`). [`identify`] fits them: it minimises the joints' position difference
//! between the replays and the recordings over every recorded step (output error, as a
//! simulator calibration does; the inverse-dynamics regression of Gaz et al., RA-L 2019, needs
//! the joint torques and accelerations, which an IFC robot's recording does not hold), by
//! MINPACK's Levenberg–Marquardt (the `levenberg-marquardt` crate, a faithful port of `lmder`:
//! trust region, column scaling, the termination tests MINPACK users know), the Jacobian by
//! forward differences of whole replays run in parallel. Bounds are kept by clamping: each
//! parameter lies in `[0, upper]` ([`Parameter::upper`]).
//!
//! The controller's set-point latency (`latency`: the time from the SPG's command to the
//! controller's using it, `setpoint_latency` of a discrete law) is fitted by profile, not by LM:
//! the set-point arrives on a physics step, so the replay is a step function of it and has no
//! derivative to follow. Each of `0, 1, …,` [`LATENCY_STEPS`] physics steps is tried with a fit
//! of the other parameters at it, and the latency whose fit leaves the smallest RMS is kept
//! (its profile is reported, each latency's RMS). A latency is what a fit of friction alone
//! would otherwise absorb: both make the joints lag the set-point.
//!
//! The uncertainty of each parameter is the fit's: `σ² (JᵀJ)⁻¹` at the optimum, σ² the
//! residuals' mean square — optimistic where the residuals are correlated in time (they are:
//! it is a lower bound), and infinite where the motion does not excite the parameter (a joint
//! that never moves says nothing of its friction). The result is a preset file a scene names
//! (`[robot.ifc] preset = "my_fr3.toml"`, [`preset::write`]).
//!
//! Depends on the workbench's replay and the simulator's parameters; not on the command line
//! (the `spg` program and Python call it), nor on a robot's backend.

mod fit;
pub mod preset;

use std::path::PathBuf;

use serde::Serialize;
use spg_sim::RobotIfc;
use spg_workbench::replay::{ReplayError, RobotRecord};
use spg_workbench::scene::Scene;

/// A drive parameter the fit can take, per joint.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Parameter {
    /// Reflected rotor inertia (kg m²).
    Armature,
    /// Dry friction (N m).
    Coulomb,
    /// Viscous friction (N m s/rad).
    Viscous,
}

impl Parameter {
    /// Every parameter, in the order the fit lists them.
    pub const ALL: [Parameter; 3] = [Parameter::Armature, Parameter::Coulomb, Parameter::Viscous];

    /// Its key in a preset file and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Parameter::Armature => "armature",
            Parameter::Coulomb => "coulomb",
            Parameter::Viscous => "viscous",
        }
    }

    /// Its unit.
    pub fn unit(self) -> &'static str {
        match self {
            Parameter::Armature => "kg m²",
            Parameter::Coulomb => "N m",
            Parameter::Viscous => "N m s/rad",
        }
    }

    /// The per-joint parameter named `name` (`armature`, `coulomb`, `viscous`; the options read
    /// `latency` too, [`Options::fitting`]).
    fn parse(name: &str) -> Result<Parameter, IdentifyError> {
        Parameter::ALL
            .into_iter()
            .find(|p| p.name() == name.trim())
            .ok_or_else(|| IdentifyError::Options {
                field: "params".into(),
                reason: format!(
                    "no parameter '{name}' (there are: armature, coulomb, viscous, and latency, \
                     the controller's set-point latency; a payload is not fitted yet)"
                ),
            })
    }

    /// Its value per joint in an IFC robot (zeros where the robot has none).
    pub fn values(self, ifc: &RobotIfc, n: usize) -> Vec<f64> {
        let v = match self {
            Parameter::Armature => &ifc.armature,
            Parameter::Coulomb => &ifc.coulomb,
            Parameter::Viscous => &ifc.viscous,
        };
        (0..n).map(|j| RobotIfc::joint_value(v, j)).collect()
    }

    /// Sets its values in an IFC robot.
    pub fn set(self, ifc: &mut RobotIfc, values: Vec<f64>) {
        match self {
            Parameter::Armature => ifc.armature = values,
            Parameter::Coulomb => ifc.coulomb = values,
            Parameter::Viscous => ifc.viscous = values,
        }
    }

    /// The largest value the fit may take, given the preset's `stock`: four times it, and at
    /// least a physical ceiling no arm's drive passes (2 kg m², 10 N m, 10 N m s/rad).
    pub fn upper(self, stock: f64) -> f64 {
        let ceiling = match self {
            Parameter::Armature => 2.0,
            Parameter::Coulomb | Parameter::Viscous => 10.0,
        };
        (4.0 * stock).max(ceiling)
    }

    /// A scale below which a value counts as zero (for the relative uncertainty): a hundredth of
    /// a typical arm's drive (0.01 kg m², 0.01 N m, 0.01 N m s/rad).
    pub fn floor(self) -> f64 {
        0.01
    }
}

/// The set-point latencies a latency profile tries: 0 to this many physics steps.
pub const LATENCY_STEPS: usize = 4;

/// What [`identify`] fits and how hard it tries.
#[derive(Clone, Debug)]
pub struct Options {
    /// The parameters fitted (each for every joint).
    pub params: Vec<Parameter>,
    /// Whether the controller's set-point latency is fitted too (by profile: see the crate's
    /// documentation).
    pub latency: bool,
    /// Largest number of Levenberg–Marquardt iterations (each a Jacobian: one replay per
    /// parameter).
    pub max_iterations: usize,
    /// Threads the replays run on (0: as many as the machine has).
    pub threads: usize,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            params: Parameter::ALL.to_vec(),
            latency: false,
            max_iterations: 20,
            threads: 0,
        }
    }
}

impl Options {
    /// The options fitting what `names` names (`armature`, `coulomb`, `viscous`, `latency`), the
    /// others at their defaults.
    pub fn fitting<S: AsRef<str>>(names: &[S]) -> Result<Options, IdentifyError> {
        let mut options = Options {
            params: Vec::new(),
            ..Options::default()
        };
        for name in names {
            match name.as_ref().trim() {
                "latency" => options.latency = true,
                other => {
                    let p = Parameter::parse(other)?;
                    if !options.params.contains(&p) {
                        options.params.push(p);
                    }
                }
            }
        }
        Ok(options)
    }
}

/// The set-point latency's profile: each latency tried and the RMS its fit left.
#[derive(Clone, Debug, Serialize)]
pub struct LatencyProfile {
    /// The scene's preset's latency (s).
    pub stock: f64,
    /// The latencies tried (s).
    pub latencies: Vec<f64>,
    /// The replays' joint RMS each one's fit left (rad; NaN where that fit did not converge).
    pub rms: Vec<f64>,
    /// The latency kept: the smallest RMS (s).
    pub value: f64,
}

impl LatencyProfile {
    /// Each latency tried with its RMS (`0.0 ms: 0.2838 mrad, 1.0 ms: …`).
    pub fn tried(&self) -> String {
        let tried: Vec<String> = self
            .latencies
            .iter()
            .zip(&self.rms)
            .map(|(t, r)| format!("{:.1} ms: {:.4} mrad", t * 1e3, r * 1e3))
            .collect();
        tried.join(", ")
    }
}

/// One fitted parameter.
#[derive(Clone, Debug, Serialize)]
pub struct Estimate {
    /// Which.
    pub parameter: Parameter,
    /// The joint (index).
    pub joint: usize,
    /// The joint's name.
    pub joint_name: String,
    /// The scene's preset's value, where the fit started.
    pub stock: f64,
    /// The fitted value.
    pub value: f64,
    /// Its standard error (the fit's; infinite where the motion does not determine it).
    pub std_error: f64,
    /// Whether it ended on a bound (0 or [`Parameter::upper`]).
    pub at_bound: bool,
}

impl Estimate {
    /// What to say of it beside its value: on a bound, not determined, or nothing.
    pub fn note(&self) -> &'static str {
        match (self.at_bound, self.determined()) {
            (true, _) => "on its bound",
            (false, false) => "not determined by this motion",
            (false, true) => "",
        }
    }

    /// Whether the motion determines it: its standard error under a quarter of its value (or
    /// of [`Parameter::floor`], for a value near zero).
    pub fn determined(&self) -> bool {
        self.std_error < 0.25 * self.value.abs().max(self.parameter.floor())
    }
}

/// What an identification found.
#[derive(Clone, Debug, Serialize)]
pub struct Identification {
    /// The scene the recordings were replayed on.
    pub scene: String,
    /// Its IFC preset, the fit's start.
    pub base_preset: String,
    /// The recordings fitted.
    pub recordings: Vec<String>,
    /// The robot each recorded.
    pub robots: Vec<String>,
    /// The joints.
    pub joints: Vec<String>,
    /// Every fitted parameter.
    pub estimates: Vec<Estimate>,
    /// The set-point latency's profile, when it was fitted.
    pub latency: Option<LatencyProfile>,
    /// The replays' joint position RMS over every recorded step and joint with the stock
    /// preset (rad).
    pub rms_before: f64,
    /// The same with the fitted parameters (rad).
    pub rms_after: f64,
    /// Residual evaluations (whole replays of every recording) the fit took, its Jacobians
    /// included.
    pub replays: usize,
    /// Why the fit stopped.
    pub termination: String,
    /// The fitted robot.
    #[serde(skip)]
    pub ifc: RobotIfc,
}

impl Identification {
    /// How much the fit cut the replays' RMS (before / after).
    pub fn improvement(&self) -> f64 {
        self.rms_before / self.rms_after.max(f64::MIN_POSITIVE)
    }

    /// The result as a table (what `spg identify` prints).
    pub fn describe(&self) -> String {
        use std::fmt::Write as _;
        let mut out = format!(
            "identified on {} from {} recording(s) ({}), from the '{}' preset: {} replays, {}\n",
            self.scene,
            self.recordings.len(),
            self.robots.join(", "),
            self.base_preset,
            self.replays,
            self.termination
        );
        let _ = writeln!(
            out,
            "  {:<10} {:<20} {:>10} {:>12} {:>12}  ",
            "parameter", "joint", "stock", "fitted", "± std error"
        );
        for e in &self.estimates {
            let _ = writeln!(
                out,
                "  {:<10} {:<20} {:>10.4} {:>12.4} {:>12.2e}  {}{}",
                e.parameter.name(),
                e.joint_name,
                e.stock,
                e.value,
                e.std_error,
                e.parameter.unit(),
                match e.note() {
                    "" => String::new(),
                    note => format!("  ({note})"),
                }
            );
        }
        if let Some(l) = &self.latency {
            let _ = writeln!(
                out,
                "  set-point latency {:.1} ms (stock {:.1} ms; tried {})",
                l.value * 1e3,
                l.stock * 1e3,
                l.tried()
            );
        }
        let less = match self.improvement() {
            f if f > 1e6 => "the replay exact to round-off".to_string(),
            f => format!("{f:.1}× less"),
        };
        let _ = writeln!(
            out,
            "  replay joint RMS {:.4} mrad with the stock preset, {:.4} mrad fitted ({less})",
            self.rms_before * 1e3,
            self.rms_after * 1e3,
        );
        out
    }
}

/// Why an identification failed.
#[derive(Debug, thiserror::Error)]
pub enum IdentifyError {
    /// A recording could not be replayed.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// The options are wrong.
    #[error("{field}: {reason}")]
    Options {
        /// The option.
        field: String,
        /// Why.
        reason: String,
    },
    /// The recordings are not of one robot on one scene.
    #[error("{}: {reason}", file.display())]
    Recordings {
        /// The recording.
        file: PathBuf,
        /// Why.
        reason: String,
    },
    /// The fit did not converge (nothing is written).
    #[error("the fit did not converge ({reason}); nothing is written")]
    NotConverged {
        /// Why it stopped.
        reason: String,
    },
}

/// Fits `options.params` of `scene`'s simulated robot to the recorded runs `records` (of one
/// robot, on this scene's joints), starting from the scene's preset.
pub fn identify(
    scene: &Scene,
    records: &[RobotRecord],
    options: &Options,
) -> Result<Identification, IdentifyError> {
    let Some(first) = records.first() else {
        return Err(IdentifyError::Options {
            field: "recordings".into(),
            reason: "give at least one recording".into(),
        });
    };
    if options.params.is_empty() && !options.latency {
        return Err(IdentifyError::Options {
            field: "params".into(),
            reason: "give at least one parameter".into(),
        });
    }
    for r in records {
        if r.joints != first.joints {
            return Err(IdentifyError::Recordings {
                file: r.recording.clone(),
                reason: format!(
                    "its joints [{}] are not the first recording's [{}]",
                    r.joints.join(", "),
                    first.joints.join(", ")
                ),
            });
        }
    }
    let (fitted, sim, latency) = if options.latency {
        let (fitted, sim, profile) = latency_profile(scene, records, options)?;
        (fitted, sim, Some(profile))
    } else {
        (
            fit::fit(scene, &scene.sim, records, options)?,
            scene.sim.clone(),
            None,
        )
    };
    let n = scene.model.dof();
    let mut ifc = sim.ifc;
    for p in &options.params {
        let values = (0..n)
            .map(|j| {
                fitted
                    .estimates
                    .iter()
                    .find(|e| e.parameter == *p && e.joint == j)
                    .map_or(0.0, |e| e.value)
            })
            .collect();
        p.set(&mut ifc, values);
    }
    Ok(Identification {
        scene: scene.path.display().to_string(),
        base_preset: scene
            .file
            .robot
            .ifc
            .preset
            .clone()
            .unwrap_or_else(|| spg_workbench::scene::DEFAULT_IFC_PRESET.to_string()),
        recordings: records
            .iter()
            .map(|r| r.recording.display().to_string())
            .collect(),
        robots: records.iter().map(|r| r.robot.clone()).collect(),
        joints: first.joints.clone(),
        estimates: fitted.estimates,
        latency,
        rms_before: fitted.rms_before,
        rms_after: fitted.rms_after,
        replays: fitted.replays,
        termination: fitted.termination,
        ifc,
    })
}

/// The set-point latency by profile: the other parameters fitted at each of `0 …`
/// [`LATENCY_STEPS`] physics steps of latency (or, when there are none, the replay at each),
/// and the latency whose fit leaves the smallest RMS kept. Returns its fit, the simulated robot
/// with that latency, and the profile. A latency whose fit does not converge counts as not
/// fitting (NaN in the profile); when none does, nor does the whole.
fn latency_profile(
    scene: &Scene,
    records: &[RobotRecord],
    options: &Options,
) -> Result<(fit::Fitted, spg_sim::SimConfig, LatencyProfile), IdentifyError> {
    let spg_sim::Law::Discrete(law) = &scene.sim.ifc.law else {
        return Err(IdentifyError::Options {
            field: "params".into(),
            reason: format!(
                "latency: {}'s robot applies its set-points at once (law = \"implicit\", the \
                 ideal robot): a latency needs a controller of its own (law = \"discrete\")",
                scene.path.display()
            ),
        });
    };
    let stock = law.setpoint_latency;
    let rms_before = fit::replay_rms(scene, &scene.sim, records)?;
    let latencies: Vec<f64> = (0..=LATENCY_STEPS)
        .map(|k| k as f64 * scene.sim.dt)
        .collect();
    let mut rms = Vec::new();
    let mut best: Option<(fit::Fitted, spg_sim::SimConfig)> = None;
    let mut replays = 1;
    let mut last_refusal = None;
    for &latency in &latencies {
        let mut sim = scene.sim.clone();
        if let spg_sim::Law::Discrete(l) = &mut sim.ifc.law {
            l.setpoint_latency = latency;
        }
        let fitted = if options.params.is_empty() {
            let r = fit::replay_rms(scene, &sim, records)?;
            Ok(fit::Fitted {
                estimates: Vec::new(),
                rms_before,
                rms_after: r,
                replays: 1,
                termination: "the replay at each latency".into(),
            })
        } else {
            fit::fit(scene, &sim, records, options)
        };
        match fitted {
            Ok(f) => {
                replays += f.replays;
                rms.push(f.rms_after);
                if best.as_ref().is_none_or(|(b, _)| f.rms_after < b.rms_after) {
                    best = Some((f, sim));
                }
            }
            Err(IdentifyError::NotConverged { reason }) => {
                rms.push(f64::NAN);
                last_refusal = Some(reason);
            }
            Err(e) => return Err(e),
        }
    }
    let Some((mut fitted, sim)) = best else {
        return Err(IdentifyError::NotConverged {
            reason: format!(
                "at no latency from 0 to {:.1} ms: {}",
                latencies.last().copied().unwrap_or(0.0) * 1e3,
                last_refusal.unwrap_or_default()
            ),
        });
    };
    let value = match &sim.ifc.law {
        spg_sim::Law::Discrete(l) => l.setpoint_latency,
        spg_sim::Law::Implicit => 0.0,
    };
    // The whole's before is the stock preset's, latency included.
    fitted.rms_before = rms_before;
    fitted.replays = replays;
    if fitted.rms_after.partial_cmp(&rms_before) != Some(std::cmp::Ordering::Less) {
        return Err(IdentifyError::NotConverged {
            reason: format!(
                "no latency improved the replay (RMS {:.4} mrad at best, {:.4} mrad before)",
                fitted.rms_after * 1e3,
                rms_before * 1e3
            ),
        });
    }
    let profile = LatencyProfile {
        stock,
        latencies,
        rms,
        value,
    };
    Ok((fitted, sim, profile))
}
