//! The fit: the recordings' joint positions against their open-loop replays, as a least-squares
//! problem over the drive parameters, solved by MINPACK's Levenberg–Marquardt.

use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra_lm::{DMatrix, DVector, Dyn, Owned};
use spg_sim::SimConfig;
use spg_workbench::replay::{Mode, RobotRecord, simulate};
use spg_workbench::scene::Scene;

use crate::{Estimate, IdentifyError, Options, Parameter};

/// What the fit found.
pub(crate) struct Fitted {
    pub estimates: Vec<Estimate>,
    pub rms_before: f64,
    pub rms_after: f64,
    pub replays: usize,
    pub termination: String,
}

/// One fitted number: which parameter of which joint, and its bounds.
#[derive(Clone, Copy, Debug)]
struct Slot {
    parameter: Parameter,
    joint: usize,
    upper: f64,
}

/// The fit's own coordinates: LM moves `x` freely and the parameter is `p = s·ln(1 + e^{x/s})`
/// (a softplus of scale `s`, [`SCALE`]): always positive, its slope `dp/dx` never zero, so a
/// parameter the data push towards zero can come back (clamping `p` at 0 would leave LM a flat
/// residual below the bound, and it stalls there). The upper bound is a clamp.
const SCALE: f64 = 0.05;

fn softplus(x: f64) -> f64 {
    let z = x / SCALE;
    SCALE * if z > 30.0 { z } else { z.exp().ln_1p() }
}

fn softplus_slope(x: f64) -> f64 {
    1.0 / (1.0 + (-x / SCALE).exp())
}

/// The `x` whose parameter is `p` (> 0).
fn softplus_inverse(p: f64) -> f64 {
    let z = p / SCALE;
    SCALE * if z > 30.0 { z } else { z.exp_m1().ln() }
}

/// The residuals at one point, or why they could not be computed.
type Residuals = Result<Vec<f64>, IdentifyError>;

/// The residuals `q_sim − q_robot` of every recorded step and joint, all recordings one after
/// the other, with the simulated robot `sim`.
fn residuals(scene: &Scene, sim: &SimConfig, records: &[RobotRecord]) -> Residuals {
    let mut out = Vec::new();
    for record in records {
        let trace = simulate(scene, sim.clone(), record, Mode::OpenLoop)?;
        if trace.q.len() != record.len() {
            return Err(IdentifyError::Recordings {
                file: record.recording.clone(),
                reason: format!(
                    "the replay covered {} of its {} steps",
                    trace.q.len(),
                    record.len()
                ),
            });
        }
        for (sim_q, robot_q) in trace.q.iter().zip(&record.q) {
            out.extend(sim_q.iter().zip(robot_q).map(|(a, b)| a - b));
        }
    }
    Ok(out)
}

/// The replays' joint position RMS over every recorded step and joint with `sim` (rad).
pub(crate) fn replay_rms(
    scene: &Scene,
    sim: &SimConfig,
    records: &[RobotRecord],
) -> Result<f64, IdentifyError> {
    Ok(rms(&residuals(scene, sim, records)?))
}

/// The least-squares problem: the parameters `p` (physical units, kept in their bounds), the
/// residuals `q_sim − q_robot` of every recorded step and joint, all recordings one after the
/// other.
struct Problem<'a> {
    scene: &'a Scene,
    /// The simulated robot the parameters are set in (the scene's, or a variant of it).
    base: &'a SimConfig,
    records: &'a [RobotRecord],
    slots: Vec<Slot>,
    /// LM's coordinates of the parameters (softplus).
    x: Vec<f64>,
    threads: usize,
    /// The residuals at the last parameters evaluated (LM asks for the residuals, then the
    /// Jacobian at the same point).
    cache: Mutex<Option<(Vec<f64>, Vec<f64>)>>,
    /// Replays of every recording run so far.
    replays: AtomicUsize,
    /// The first replay that failed (the fit then stops).
    failure: Mutex<Option<IdentifyError>>,
    /// Jacobians the fit may take (its iterations), and those taken.
    max_jacobians: usize,
    jacobians: AtomicUsize,
}

impl Problem<'_> {
    /// `p` inside its bounds.
    fn clamp(&self, p: &[f64]) -> Vec<f64> {
        p.iter()
            .zip(&self.slots)
            .map(|(v, s)| v.clamp(0.0, s.upper))
            .collect()
    }

    /// The residuals at `p` (clamped): every recording replayed with these drives.
    fn residuals_at(&self, p: &[f64]) -> Result<Vec<f64>, IdentifyError> {
        let p = self.clamp(p);
        let n = self.scene.model.dof();
        let mut sim = self.base.clone();
        for parameter in Parameter::ALL {
            let mut values = parameter.values(&sim.ifc, n);
            let mut touched = false;
            for (s, v) in self.slots.iter().zip(&p) {
                if s.parameter == parameter {
                    values[s.joint] = *v;
                    touched = true;
                }
            }
            if touched {
                parameter.set(&mut sim.ifc, values);
            }
        }
        let out = residuals(self.scene, &sim, self.records)?;
        self.replays.fetch_add(1, Ordering::Relaxed);
        Ok(out)
    }

    /// The residuals at each of `points`, on the problem's threads.
    fn residuals_many(&self, points: &[Vec<f64>]) -> Vec<Residuals> {
        let next = AtomicUsize::new(0);
        let results: Vec<Mutex<Option<Residuals>>> =
            points.iter().map(|_| Mutex::new(None)).collect();
        std::thread::scope(|scope| {
            for _ in 0..self.threads.min(points.len()).max(1) {
                scope.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(p) = points.get(i) else { break };
                        let r = self.residuals_at(p);
                        *results[i].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
                    }
                });
            }
        });
        results
            .into_iter()
            .map(|m| {
                m.into_inner()
                    .unwrap_or_else(|e| e.into_inner())
                    .expect("every point evaluated")
            })
            .collect()
    }

    /// The parameters at LM's coordinates (clamped to their upper bounds).
    fn p(&self) -> Vec<f64> {
        let p: Vec<f64> = self.x.iter().map(|x| softplus(*x)).collect();
        self.clamp(&p)
    }

    /// The residuals at the current parameters (cached).
    fn current(&self) -> Option<Vec<f64>> {
        let p = self.p();
        if let Some((cp, r)) = &*self.cache.lock().unwrap_or_else(|e| e.into_inner())
            && *cp == p
        {
            return Some(r.clone());
        }
        match self.residuals_at(&p) {
            Ok(r) => {
                *self.cache.lock().unwrap_or_else(|e| e.into_inner()) = Some((p, r.clone()));
                Some(r)
            }
            Err(e) => {
                self.fail(e);
                None
            }
        }
    }

    fn fail(&self, e: IdentifyError) {
        self.failure
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get_or_insert(e);
    }

    /// The forward-difference step of slot `i` at value `v`: 1 % of it, at least a hundredth of
    /// the parameter's floor scale, towards the inside of its bounds.
    fn step(&self, i: usize, v: f64) -> f64 {
        let s = self.slots[i];
        let h = (0.01 * v.abs()).max(0.1 * s.parameter.floor());
        if v + h > s.upper { -h } else { h }
    }

    /// The Jacobian of the residuals in `p` at `p` (columns by forward differences, run in
    /// parallel), with the residuals there.
    fn jacobian_at(&self, p: &[f64]) -> Option<(DMatrix<f64>, Vec<f64>)> {
        let p = self.clamp(p);
        let base = {
            let cached = self.cache.lock().unwrap_or_else(|e| e.into_inner()).clone();
            match cached {
                Some((cp, r)) if cp == p => r,
                _ => match self.residuals_at(&p) {
                    Ok(r) => r,
                    Err(e) => {
                        self.fail(e);
                        return None;
                    }
                },
            }
        };
        let steps: Vec<f64> = (0..p.len()).map(|i| self.step(i, p[i])).collect();
        let points: Vec<Vec<f64>> = (0..p.len())
            .map(|i| {
                let mut q = p.clone();
                q[i] += steps[i];
                q
            })
            .collect();
        let mut jacobian = DMatrix::zeros(base.len(), p.len());
        for (i, r) in self.residuals_many(&points).into_iter().enumerate() {
            match r {
                Ok(r) => {
                    for (k, (a, b)) in r.iter().zip(&base).enumerate() {
                        jacobian[(k, i)] = (a - b) / steps[i];
                    }
                }
                Err(e) => {
                    self.fail(e);
                    return None;
                }
            }
        }
        Some((jacobian, base))
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Problem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.x = x.iter().copied().collect();
    }

    fn params(&self) -> DVector<f64> {
        DVector::from_column_slice(&self.x)
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        self.current().map(DVector::from_vec)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        // The iteration cap: no Jacobian past it ends the minimisation (as `User`).
        if self.jacobians.fetch_add(1, Ordering::Relaxed) >= self.max_jacobians {
            return None;
        }
        let (mut j, _) = self.jacobian_at(&self.p())?;
        for (i, x) in self.x.iter().enumerate() {
            let slope = softplus_slope(*x);
            j.column_mut(i).scale_mut(slope);
        }
        Some(j)
    }
}

/// The root mean square of `r`.
fn rms(r: &[f64]) -> f64 {
    (r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt()
}

/// Fits the parameters of `sim` (the scene's simulated robot, or a variant of it), from its
/// values; see the crate's documentation.
pub(crate) fn fit(
    scene: &Scene,
    sim: &SimConfig,
    records: &[RobotRecord],
    options: &Options,
) -> Result<Fitted, IdentifyError> {
    let n = scene.model.dof();
    let mut slots = Vec::new();
    let mut start = Vec::new();
    for parameter in &options.params {
        let stock = parameter.values(&sim.ifc, n);
        for (joint, value) in stock.into_iter().enumerate() {
            slots.push(Slot {
                parameter: *parameter,
                joint,
                upper: parameter.upper(value),
            });
            start.push(value);
        }
    }
    let threads = match options.threads {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        t => t,
    };
    let problem = Problem {
        scene,
        base: sim,
        records,
        slots: slots.clone(),
        // A parameter the preset has at zero starts a little above it (softplus is never 0).
        x: start
            .iter()
            .map(|p| softplus_inverse(p.max(0.1 * SCALE)))
            .collect(),
        threads,
        cache: Mutex::new(None),
        replays: AtomicUsize::new(0),
        failure: Mutex::new(None),
        max_jacobians: options.max_iterations.max(1),
        jacobians: AtomicUsize::new(0),
    };
    let before = problem.residuals_at(&start)?;
    let rms_before = rms(&before);
    // Done when an iteration lowers the sum of squares by less than 0.01 % of it, or moves the
    // parameters by less than 0.01 % (the physics is f32, and no robot's replay is exact).
    let lm = LevenbergMarquardt::new()
        .with_ftol(1e-4)
        .with_xtol(1e-4)
        .with_gtol(1e-9)
        .with_patience(8 * options.max_iterations.max(1));
    let (problem, report) = lm.minimize(problem);
    if let Some(e) = problem
        .failure
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .take()
    {
        return Err(e);
    }
    let termination = format!("{:?}", report.termination);
    let capped = problem.jacobians.load(Ordering::Relaxed) > problem.max_jacobians
        || matches!(
            report.termination,
            levenberg_marquardt::TerminationReason::LostPatience
        );
    if capped {
        return Err(IdentifyError::NotConverged {
            reason: format!(
                "still moving after {} iterations, the replays' RMS {:.4} mrad from {:.4} mrad: \
                 give more iterations",
                options.max_iterations,
                rms(&problem.current().unwrap_or_default()) * 1e3,
                rms_before * 1e3
            ),
        });
    }
    if !report.termination.was_successful() {
        return Err(IdentifyError::NotConverged {
            reason: termination,
        });
    }
    let p = problem.p();
    let Some((jacobian, after)) = problem.jacobian_at(&p) else {
        return Err(problem
            .failure
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take()
            .unwrap_or(IdentifyError::NotConverged {
                reason: "the replays at the fitted parameters failed".into(),
            }));
    };
    let rms_after = rms(&after);
    // (A NaN RMS, which no replay gives, fails here too.)
    if rms_after.partial_cmp(&rms_before) != Some(std::cmp::Ordering::Less) {
        return Err(IdentifyError::NotConverged {
            reason: format!(
                "{termination}: the fit did not improve the replay (RMS {:.4} mrad, {:.4} mrad \
                 before)",
                rms_after * 1e3,
                rms_before * 1e3
            ),
        });
    }
    let std_errors = standard_errors(&jacobian, &after);
    let estimates = slots
        .iter()
        .zip(&start)
        .zip(&p)
        .zip(&std_errors)
        .map(|(((s, stock), v), e)| Estimate {
            parameter: s.parameter,
            joint: s.joint,
            joint_name: records[0].joints[s.joint].clone(),
            stock: *stock,
            value: *v,
            std_error: *e,
            // At zero as softplus reaches it (a thousandth of its scale), or at the ceiling.
            at_bound: *v <= 1e-3 * SCALE || *v >= s.upper,
        })
        .collect();
    Ok(Fitted {
        estimates,
        rms_before,
        rms_after,
        replays: problem.replays.load(Ordering::Relaxed),
        termination,
    })
}

/// The parameters' standard errors: `√diag(σ² (JᵀJ)⁻¹)`, `σ²` the residuals' sum of squares
/// over the degrees of freedom left; infinite for a parameter the residuals do not depend on.
fn standard_errors(jacobian: &DMatrix<f64>, residuals: &[f64]) -> Vec<f64> {
    let (m, n) = jacobian.shape();
    let sigma2 = residuals.iter().map(|r| r * r).sum::<f64>() / (m.saturating_sub(n).max(1)) as f64;
    let jtj = jacobian.transpose() * jacobian;
    let scale: Vec<f64> = (0..n).map(|i| jtj[(i, i)].sqrt()).collect();
    // On the scaled normal matrix (unit diagonal), so that its condition reflects the motion,
    // not the parameters' units.
    let mut scaled = jtj.clone();
    for i in 0..n {
        for k in 0..n {
            let d = scale[i] * scale[k];
            scaled[(i, k)] = if d > 0.0 { jtj[(i, k)] / d } else { 0.0 };
        }
    }
    let svd = scaled.svd(true, true);
    let largest = svd.singular_values.max();
    let inverse = svd.pseudo_inverse(largest * 1e-12).ok();
    (0..n)
        .map(|i| match &inverse {
            Some(inv) if scale[i] > 0.0 && inv[(i, i)].is_finite() => {
                (sigma2 * inv[(i, i)]).sqrt() / scale[i]
            }
            _ => f64::INFINITY,
        })
        .collect()
}
