//! Settings of the set-point generator: sample time, regularisation, IFC gains, limits, tank.

use spg_robot::RobotModel;

use crate::error::SpgError;

/// Joint limits the SPG shapes into bounds on `q̇_v` (paper, after eq. 13).
#[derive(Clone, Debug, PartialEq)]
pub struct JointLimitConfig {
    /// Lower position limits `q_m` (rad).
    pub lower: Vec<f64>,
    /// Upper position limits `q_M` (rad).
    pub upper: Vec<f64>,
    /// Velocity limits `v_M` (rad/s).
    pub velocity: Vec<f64>,
    /// Acceleration limits `a_M` (rad/s²).
    pub acceleration: Vec<f64>,
}

impl JointLimitConfig {
    /// Position and velocity limits from the model, and one acceleration limit for all joints.
    pub fn from_model(model: &RobotModel, acceleration: f64) -> JointLimitConfig {
        let j = model.joints();
        JointLimitConfig {
            lower: j.iter().map(|j| j.limits.lower).collect(),
            upper: j.iter().map(|j| j.limits.upper).collect(),
            velocity: j.iter().map(|j| j.limits.velocity).collect(),
            acceleration: vec![acceleration; j.len()],
        }
    }
}

/// The per-joint energy tank of Sec. V.
#[derive(Clone, Debug, PartialEq)]
pub struct TankConfig {
    /// Whether the tank bounds `q̇_v` (eqs. 19–20). When off, energies are still tracked and
    /// reported, for comparison, and may go negative.
    pub enabled: bool,
    /// `E_r[0] = E_r,init` per joint (J): the "take-off" energy.
    pub initial: Vec<f64>,
    /// The energy ceiling `E_r,max` per joint (J).
    pub max: Vec<f64>,
    /// Shuffle power per joint (W): `ΔE_shuffle = P_shuffle ΔT` is credited every step.
    pub shuffle_power: Vec<f64>,
}

impl TankConfig {
    /// The same tank on each of `n` joints, no shuffle.
    pub fn uniform(n: usize, initial: f64, max: f64) -> TankConfig {
        TankConfig {
            enabled: true,
            initial: vec![initial; n],
            max: vec![max; n],
            shuffle_power: vec![0.0; n],
        }
    }
}

/// Everything the SPG needs to know about the IFC robot and its own loop.
#[derive(Clone, Debug, PartialEq)]
pub struct SpgConfig {
    /// SPG sample time `ΔT` (s); 2 ms in the paper (500 Hz).
    pub dt: f64,
    /// Regularisation `ρ` of eq. 10.
    pub rho: f64,
    /// IFC joint stiffness, the diagonal of `K` (Nm/rad).
    pub stiffness: Vec<f64>,
    /// IFC joint damping, the diagonal of `D` (Nms/rad); the tank's `ΔE_D,min` needs it.
    pub damping: Vec<f64>,
    /// Joint limits shaped into `q̇_v` bounds.
    pub limits: JointLimitConfig,
    /// The energy tank.
    pub tank: TankConfig,
    /// How the level QPs are solved.
    pub solver: SolverConfig,
    /// The robot's residual joint friction as far as it is known (none by default): the
    /// static wrench estimate cannot see it, and reports the band it can hide in `h_s`
    /// ([`crate::StepReport::tip_wrench_band`]).
    pub friction: JointFriction,
}

/// A robot's residual joint friction, which its joint-impedance controller leaves and the
/// springs' torques `τ_s` therefore carry: the torque the contact sees is `τ_s` less the friction,
/// so the static estimate `h_s = J⁺ᵀ τ_s` is off the true wrench by `J⁺ᵀ τ_f`. Dry friction is
/// set-valued at rest (any torque within ±`coulomb`), so only its bound is known:
/// `|J⁺ᵀ τ_f|_r ≤ Σ_j |(J⁺ᵀ)_rj| (coulomb_j + viscous_j |q̇_j|)` per row r of the wrench.
/// Empty vectors: unknown (no band).
///
/// With `compensate_above` set (off by default: the paper's estimate), the estimate takes out
/// the friction of the joints that move faster than that (rad/s), whose sign is known:
/// `h_s = J⁺ᵀ (τ_s − τ̂_f)`, `τ̂_f,j = coulomb_j sign(q̇_j) + viscous_j q̇_j`; their share of the
/// band is then what the preset's numbers miss, which the band does not count.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct JointFriction {
    /// Dry friction per joint (N m).
    pub coulomb: Vec<f64>,
    /// Viscous friction per joint (N m s/rad).
    pub viscous: Vec<f64>,
    /// The joint speed above which the estimate compensates a joint's friction (rad/s), or
    /// `None`: no compensation.
    pub compensate_above: Option<f64>,
}

impl JointFriction {
    /// Joint `i`'s friction torque bound at joint speed `qdot` (N m): what the springs' torque
    /// may carry of it, `coulomb + viscous |q̇|`.
    pub fn bound(&self, i: usize, qdot: f64) -> f64 {
        self.coulomb.get(i).copied().unwrap_or(0.0)
            + self.viscous.get(i).copied().unwrap_or(0.0) * qdot.abs()
    }

    /// The friction torque a compensating estimate takes out of joint `i`'s spring torque at
    /// speed `qdot` (N m), `coulomb sign(q̇) + viscous q̇`, or `None` where the joint does not
    /// move faster than [`JointFriction::compensate_above`] (or compensation is off).
    pub fn compensation(&self, i: usize, qdot: f64) -> Option<f64> {
        self.compensate_above.filter(|v| qdot.abs() > *v)?;
        Some(
            self.coulomb.get(i).copied().unwrap_or(0.0) * qdot.signum()
                + self.viscous.get(i).copied().unwrap_or(0.0) * qdot,
        )
    }
}

/// Which method solves the level QPs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum SolverKind {
    /// The dense primal active-set method, hot-started from the previous step
    /// ([`crate::qp::active_set`]); Clarabel solves a level it cannot certify.
    #[default]
    ActiveSet,
    /// Clarabel's interior-point method on every level ([`crate::qp::clarabel`]).
    Clarabel,
}

impl SolverKind {
    /// The scene-file name: `active_set` or `clarabel`.
    pub fn name(self) -> &'static str {
        match self {
            SolverKind::ActiveSet => "active_set",
            SolverKind::Clarabel => "clarabel",
        }
    }
}

/// Settings of the level solvers. [`SolverConfig::default`] is the one source of their defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct SolverConfig {
    /// The method (default: active set).
    pub kind: SolverKind,
    /// How far a higher level's rows may move beyond what that level achieved, in a lower
    /// level's QP, relative to `1 + |A q̇*|` of the row (default 1e-6). An interior-point solver
    /// needs a feasible set with interior; both solvers see the same band, so that they solve the
    /// same problem. A solver tolerance, not a task tolerance.
    pub hold_tolerance: f64,
    /// Working-set factorisations the active-set method may spend on one level before the level
    /// goes to Clarabel (default 40).
    pub active_set_max_iterations: u32,
    /// Working-set factorisations the active-set method may spend on all the levels of one step
    /// together, per level of the stack (default 16: a five-level stack's step may spend 80,
    /// two levels at their cap). A level that would pass what the levels above it left of the
    /// step's budget goes to Clarabel as a level at its cap does
    /// ([`crate::qp::SolveFailure::IterationBudget`]); the budget is what makes the stated
    /// worst-case step ([`crate::bound`]) depend on the step's work rather than on every level
    /// at its cap at once.
    pub step_iterations_per_level: u32,
    /// Relative tolerance of the active-set method's KKT certificate (default 1e-9).
    pub certificate_tolerance: f64,
    /// Interior-point iterations Clarabel may spend on one level (default 100).
    pub clarabel_max_iterations: u32,
    /// Clarabel's gap and feasibility tolerances (default 1e-7).
    pub clarabel_tolerance: f64,
    /// Whether Clarabel refines its linear solves iteratively (default off: it costs about half
    /// the solve time at 1e-7; tighter tolerances need it).
    pub clarabel_refinement: bool,
}

impl Default for SolverConfig {
    fn default() -> SolverConfig {
        SolverConfig {
            kind: SolverKind::ActiveSet,
            hold_tolerance: 1e-6,
            active_set_max_iterations: 40,
            step_iterations_per_level: 16,
            certificate_tolerance: 1e-9,
            clarabel_max_iterations: 100,
            clarabel_tolerance: 1e-7,
            clarabel_refinement: false,
        }
    }
}

impl SolverConfig {
    /// The working-set solves the active set may spend on all `levels` of one step together.
    pub fn step_iteration_budget(&self, levels: usize) -> u32 {
        u32::try_from(levels)
            .unwrap_or(u32::MAX)
            .saturating_mul(self.step_iterations_per_level)
    }

    /// The defaults with another method.
    pub fn with_kind(kind: SolverKind) -> SolverConfig {
        SolverConfig {
            kind,
            ..SolverConfig::default()
        }
    }

    fn validate(&self) -> Result<(), SpgError> {
        positive("solver.hold_tolerance", self.hold_tolerance)?;
        positive("solver.certificate_tolerance", self.certificate_tolerance)?;
        positive("solver.clarabel_tolerance", self.clarabel_tolerance)?;
        for (field, v) in [
            (
                "solver.active_set_max_iterations",
                self.active_set_max_iterations,
            ),
            (
                "solver.clarabel_max_iterations",
                self.clarabel_max_iterations,
            ),
            (
                "solver.step_iterations_per_level",
                self.step_iterations_per_level,
            ),
        ] {
            if v == 0 {
                return Err(SpgError::config(field, "must be at least 1"));
            }
        }
        Ok(())
    }
}

impl SpgConfig {
    /// The paper's sample time ΔT: 2 ms (500 Hz).
    pub const DEFAULT_DT: f64 = 0.002;
    /// The paper's regularisation ρ.
    pub const DEFAULT_RHO: f64 = 0.01;
    /// The tank's take-off energy `E_r,init` per joint (J).
    pub const DEFAULT_TANK_INITIAL: f64 = 2.0;
    /// The tank's ceiling `E_r,max` per joint (J).
    pub const DEFAULT_TANK_MAX: f64 = 5.0;

    /// The paper's settings for a model: [`SpgConfig::DEFAULT_DT`], [`SpgConfig::DEFAULT_RHO`],
    /// the given K and D on every joint, the model's position and velocity limits,
    /// `a_M` = 10 rad/s², the default tank (no shuffle) and the default solver settings.
    pub fn paper(model: &RobotModel, stiffness: f64, damping: f64) -> SpgConfig {
        let n = model.dof();
        SpgConfig {
            dt: SpgConfig::DEFAULT_DT,
            rho: SpgConfig::DEFAULT_RHO,
            stiffness: vec![stiffness; n],
            damping: vec![damping; n],
            limits: JointLimitConfig::from_model(model, 10.0),
            tank: TankConfig::uniform(
                n,
                SpgConfig::DEFAULT_TANK_INITIAL,
                SpgConfig::DEFAULT_TANK_MAX,
            ),
            solver: SolverConfig::default(),
            friction: JointFriction::default(),
        }
    }

    /// Checks sizes and ranges against a model with `n` joints.
    pub fn validate(&self, n: usize) -> Result<(), SpgError> {
        positive("dt", self.dt)?;
        if !(self.rho.is_finite() && self.rho > 0.0) {
            return Err(SpgError::config(
                "rho",
                format!("must be positive and finite, got {}", self.rho),
            ));
        }
        self.solver.validate()?;
        let vectors: [(&'static str, &Vec<f64>, Check); 9] = [
            ("stiffness", &self.stiffness, Check::Positive),
            ("damping", &self.damping, Check::NonNegative),
            ("limits.lower", &self.limits.lower, Check::Any),
            ("limits.upper", &self.limits.upper, Check::Any),
            (
                "limits.velocity",
                &self.limits.velocity,
                Check::PositiveOrInf,
            ),
            (
                "limits.acceleration",
                &self.limits.acceleration,
                Check::PositiveOrInf,
            ),
            ("tank.initial", &self.tank.initial, Check::NonNegative),
            ("tank.max", &self.tank.max, Check::NonNegative),
            (
                "tank.shuffle_power",
                &self.tank.shuffle_power,
                Check::NonNegative,
            ),
        ];
        for (name, v, check) in vectors {
            if v.len() != n {
                return Err(SpgError::config(
                    name,
                    format!("expected {n} values, got {}", v.len()),
                ));
            }
            for (i, &x) in v.iter().enumerate() {
                let ok = match check {
                    Check::Positive => x.is_finite() && x > 0.0,
                    Check::NonNegative => x.is_finite() && x >= 0.0,
                    Check::PositiveOrInf => x > 0.0 && !x.is_nan(),
                    Check::Any => !x.is_nan(),
                };
                if !ok {
                    return Err(SpgError::config_at(
                        name,
                        i,
                        format!("{} value, got {x}", check.describe()),
                    ));
                }
            }
        }
        if let Some(v) = self.friction.compensate_above
            && !(v.is_finite() && v > 0.0)
        {
            return Err(SpgError::config(
                "friction.compensate_above",
                format!("must be a positive speed (rad/s), got {v}"),
            ));
        }
        for (name, v) in [
            ("friction.coulomb", &self.friction.coulomb),
            ("friction.viscous", &self.friction.viscous),
        ] {
            if !v.is_empty() && v.len() != n {
                return Err(SpgError::config(
                    name,
                    format!("expected {n} values (or none), got {}", v.len()),
                ));
            }
            if let Some(i) = v.iter().position(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(SpgError::config_at(
                    name,
                    i,
                    format!("a non-negative finite value, got {}", v[i]),
                ));
            }
        }
        for i in 0..n {
            let (lo, hi) = (self.limits.lower[i], self.limits.upper[i]);
            if lo >= hi {
                return Err(SpgError::config_at(
                    "limits.lower",
                    i,
                    format!("must be below limits.upper[{i}] ({lo} >= {hi})"),
                ));
            }
            if self.tank.initial[i] > self.tank.max[i] {
                return Err(SpgError::config_at(
                    "tank.initial",
                    i,
                    format!(
                        "{} exceeds the ceiling tank.max[{i}] = {}",
                        self.tank.initial[i], self.tank.max[i]
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[derive(Clone, Copy)]
enum Check {
    Positive,
    NonNegative,
    PositiveOrInf,
    Any,
}

impl Check {
    fn describe(self) -> &'static str {
        match self {
            Check::Positive => "must be a positive finite",
            Check::NonNegative => "must be a non-negative finite",
            Check::PositiveOrInf => "must be a positive (or infinite)",
            Check::Any => "must be a number, not a NaN",
        }
    }
}

fn positive(field: &'static str, v: f64) -> Result<(), SpgError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(SpgError::config(
            field,
            format!("must be positive and finite, got {v}"),
        ))
    }
}
