//! The simulation as an IFC robot ([`spg_ifc::IfcRobot`]): the closed loop's robot, stepping
//! its physics for one control period after each set-point, moving obstacles at their times,
//! and reporting the tool's contact wrench as its mean over each period.

use nalgebra::{UnitQuaternion, Vector3, Vector6};
use spg_ifc::{ContactMeasure, Controller, Flow, IfcRobot, LoopReport, RobotError, RobotState};

use crate::ifc::{QdotSource, Rng, Sensing};
use crate::{Readout, Simulation};

/// A change of the environment at a time of the run.
#[derive(Clone, Debug, PartialEq)]
pub struct ObstacleEvent {
    /// When (s of simulated time): applied before the first control period at or after it.
    pub time: f64,
    /// The obstacle (index into [`crate::SimConfig::obstacles`]).
    pub obstacle: usize,
    /// Its new pose, or `None`: it is removed (no longer touches anything).
    pub pose: Option<(Vector3<f64>, UnitQuaternion<f64>)>,
    /// How long a move takes (s): the obstacle moves there at constant speed from where it is,
    /// a little on every physics step (0: at once; a removal is always at once).
    pub duration: f64,
}

/// An obstacle on its way: from a pose to another over a time span.
struct Motion {
    obstacle: usize,
    from: (Vector3<f64>, UnitQuaternion<f64>),
    to: (Vector3<f64>, UnitQuaternion<f64>),
    start: f64,
    duration: f64,
}

impl Motion {
    /// The pose at time `t` (the end pose from the end on) and whether the move is over.
    fn at(&self, t: f64) -> ((Vector3<f64>, UnitQuaternion<f64>), bool) {
        let s = ((t - self.start) / self.duration).clamp(0.0, 1.0);
        let position = self.from.0.lerp(&self.to.0, s);
        let rotation = self.from.1.slerp(&self.to.1, s);
        ((position, rotation), s >= 1.0)
    }
}

/// A [`Simulation`] behind the robot interface.
pub struct SimRobot {
    sim: Simulation,
    events: Vec<ObstacleEvent>,
    next_event: usize,
    /// The moves under way.
    motions: Vec<Motion>,
    contact: ContactMeasure,
    /// The readout's time and tool impulses at the last controller call.
    mark_time: f64,
    mark_tool: Vector6<f64>,
    mark_from: Vec<Vector6<f64>>,
    /// What the set-point generator is given of the state.
    sensed: SensedState,
}

/// The joint state as the robot reports it ([`Sensing`]): quantised, noisy, differenced.
struct SensedState {
    q: Vec<f64>,
    qdot: Vec<f64>,
    /// The positions reported last period (for differenced velocities), once there are some.
    previous: Option<Vec<f64>>,
    noise: Rng,
}

impl SensedState {
    /// The report of the true state `q`, `qdot`, `period` after the last report.
    fn report(&mut self, sensing: &Sensing, q: &[f64], qdot: &[f64], period: f64) {
        for (reported, &true_q) in self.q.iter_mut().zip(q) {
            let mut x = true_q;
            if sensing.q_noise > 0.0 {
                x += sensing.q_noise * self.noise.normal();
            }
            if sensing.q_resolution > 0.0 {
                x = (x / sensing.q_resolution).round() * sensing.q_resolution;
            }
            *reported = x;
        }
        match sensing.qdot {
            QdotSource::Measured => {
                for (reported, &true_qdot) in self.qdot.iter_mut().zip(qdot) {
                    *reported = true_qdot;
                    if sensing.qdot_noise > 0.0 {
                        *reported += sensing.qdot_noise * self.noise.normal();
                    }
                }
            }
            QdotSource::Difference => match &mut self.previous {
                Some(p) => {
                    for ((v, now), before) in self.qdot.iter_mut().zip(&self.q).zip(p.iter()) {
                        *v = (now - before) / period;
                    }
                    p.copy_from_slice(&self.q);
                }
                // Nothing to difference yet: the robot starts at rest.
                None => {
                    self.qdot.fill(0.0);
                    self.previous = Some(self.q.clone());
                }
            },
        }
    }
}

impl SimRobot {
    /// The simulation as it is, with `events` to apply at their times (in time order; events
    /// at one time in the order given).
    pub fn new(sim: Simulation, mut events: Vec<ObstacleEvent>) -> SimRobot {
        events.sort_by(|a, b| a.time.total_cmp(&b.time));
        let r = sim.readout();
        let obstacles = r.tool_wrench_impulse_from.len();
        let n = r.q.len();
        let sensed = SensedState {
            q: vec![0.0; n],
            qdot: vec![0.0; n],
            previous: None,
            noise: Rng::new(sim.config().ifc.sensing.seed, 1),
        };
        SimRobot {
            sensed,
            mark_time: r.time,
            mark_tool: r.tool_wrench_impulse,
            mark_from: r.tool_wrench_impulse_from.clone(),
            contact: ContactMeasure {
                tool: [0.0; 6],
                from: vec![[0.0; 6]; obstacles],
                max_penetration: 0.0,
                engine_steps: None,
            },
            sim,
            events,
            next_event: 0,
            motions: Vec::new(),
        }
    }

    /// The simulation.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// Applies the events due at time `t`.
    fn apply_events(&mut self, t: f64) {
        while let Some(e) = self.events.get(self.next_event)
            && e.time <= t + 1e-12
        {
            match e.pose {
                Some(to) if e.duration > 0.0 => {
                    self.motions.retain(|m| m.obstacle != e.obstacle);
                    self.motions.push(Motion {
                        obstacle: e.obstacle,
                        from: self.sim.obstacle_pose(e.obstacle),
                        to,
                        start: e.time,
                        duration: e.duration,
                    });
                }
                Some((position, rotation)) => {
                    self.sim.set_obstacle_pose(e.obstacle, position, rotation)
                }
                None => self.sim.set_obstacle_enabled(e.obstacle, false),
            }
            self.next_event += 1;
        }
    }

    /// Moves the obstacles under way to where they are at time `t`.
    fn apply_motions(&mut self, t: f64) {
        let sim = &mut self.sim;
        self.motions.retain(|m| {
            let ((position, rotation), done) = m.at(t);
            sim.set_obstacle_pose(m.obstacle, position, rotation);
            !done
        });
    }

    /// The tool's mean wrench since the mark (what it exerted: the negated reading), and the
    /// mark moved to now.
    fn take_period_mean(&mut self) {
        let r = self.sim.readout();
        let tool = -r.mean_tool_wrench_since(self.mark_time, &self.mark_tool);
        self.contact.tool.copy_from_slice(tool.as_slice());
        for (k, f) in self.contact.from.iter_mut().enumerate() {
            let w = -r.mean_tool_wrench_from_since(k, self.mark_time, &self.mark_from[k]);
            f.copy_from_slice(w.as_slice());
        }
        self.contact.engine_steps = Some(spg_ifc::EngineSteps {
            steps: r.steps,
            touching: r.tool_contact_steps,
        });
        self.mark_time = r.time;
        self.mark_tool = r.tool_wrench_impulse;
        self.mark_from.copy_from_slice(&r.tool_wrench_impulse_from);
    }
}

/// The robot state of a readout, with the joint state as the robot reports it (`sensed`, or the
/// readout's own where the robot reports it exactly).
fn state<'a>(
    r: &'a Readout,
    sensed: Option<&'a SensedState>,
    contact: &'a ContactMeasure,
) -> RobotState<'a> {
    let (q, qdot) = match sensed {
        Some(s) => (&s.q[..], &s.qdot[..]),
        None => (&r.q[..], &r.qdot[..]),
    };
    RobotState {
        time: r.time,
        q,
        qdot,
        tau: Some(&r.tau),
        energy: Some(&r.energy),
        contact: Some(contact),
        details: Some(r),
    }
}

impl IfcRobot for SimRobot {
    fn describe(&self) -> String {
        format!("rapier simulation of {}", self.sim.config().urdf.display())
    }

    fn simulated(&self) -> bool {
        true
    }

    fn dof(&self) -> usize {
        self.sim.model().dof()
    }

    fn run(
        &mut self,
        period: f64,
        q_v0: &[f64],
        controller: &mut dyn Controller,
    ) -> Result<LoopReport, RobotError> {
        let dt = self.sim.config().dt;
        let Some(steps) = spg_ifc::cycles_per_period(period, dt) else {
            return Err(RobotError::Command {
                robot: self.describe(),
                message: format!(
                    "a control period of {period} s is not a whole number of physics steps of \
                     {dt} s"
                ),
            });
        };
        let refused = |robot: &SimRobot, e: crate::SimError| RobotError::SetPoint {
            robot: robot.describe(),
            reason: e.to_string(),
        };
        self.sim.set_setpoint(q_v0).map_err(|e| refused(self, e))?;
        let mut q_v = q_v0.to_vec();
        let mut periods = 0;
        let sensing = self.sim.config().ifc.sensing.clone();
        let exact = sensing.is_exact();
        loop {
            self.apply_events(self.sim.readout().time);
            self.take_period_mean();
            let r = self.sim.readout();
            if !exact {
                self.sensed.report(&sensing, &r.q, &r.qdot, period);
            }
            let sensed = (!exact).then_some(&self.sensed);
            let flow = controller.control(&state(r, sensed, &self.contact), &mut q_v);
            if flow == Flow::Finish {
                break;
            }
            periods += 1;
            self.sim.set_setpoint(&q_v).map_err(|e| refused(self, e))?;
            self.contact.max_penetration = 0.0;
            for _ in 0..steps {
                if !self.motions.is_empty() {
                    let t = self.sim.readout().time + dt;
                    self.apply_motions(t);
                }
                let depth = self.sim.step().max_penetration();
                self.contact.max_penetration = self.contact.max_penetration.max(depth);
                if let Some(stop) = self.sim.stopped() {
                    return Err(RobotError::Stopped {
                        robot: self.describe(),
                        errors: stop.error.clone(),
                        message: stop.message.clone(),
                    });
                }
            }
        }
        let r = self.sim.readout();
        Ok(LoopReport {
            periods,
            robot_time: r.time,
            cycles: r.steps,
            timing: None,
            command_success_rate: None,
            stale_periods: None,
            late_states: None,
        })
    }
}
