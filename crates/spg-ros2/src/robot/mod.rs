//! The robot: its joint states in, matched to the scene's joints, the set-point (and the
//! gains) out, and the closed loop in the joint states' time ([`IfcRobot::run`]).

use std::time::{Duration, Instant};

use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
use ros2_client::qos::Durability;
use ros2_client::{Publisher, Subscription};
use spg_ifc::latency::Latencies;
use spg_ifc::rate::{StatePeriod, state_period};
use spg_ifc::{Controller, Flow, IfcRobot, LoopReport, RobotError, RobotState};

use crate::address::{Reliability, Ros2Options};
use crate::clock::{Arrival, PeriodClock};
use crate::joint_map::NameMap;
use crate::msg::{Float64MultiArray, JointState, MultiArrayDimension, MultiArrayLayout};
use crate::node::{Ros2Node, dds_topic, qos};

mod move_to;

/// Late joint states in a row that stop the run: the robot's clock no longer keeps the SPG's.
pub const LATE_IN_A_ROW: u64 = 50;

/// A robot on ROS 2.
pub struct Ros2Robot {
    node: Ros2Node,
    joints: Vec<String>,
    states: Subscription<JointState>,
    command: Publisher<Float64MultiArray>,
    gains: Option<(Publisher<Float64MultiArray>, Vec<f64>, Vec<f64>)>,
    poll: Poll,
    events: Events,
    map: NameMap,
    /// The newest state: time (s, the stamp or arrival), positions and velocities in the scene's
    /// order, and when it arrived.
    time: f64,
    q: Vec<f64>,
    qdot: Vec<f64>,
    arrived: Instant,
    /// Whether `qdot` was estimated, and the previous state for that.
    estimated: bool,
    previous: Option<(f64, Vec<f64>)>,
    clock: Instant,
}

impl Ros2Robot {
    /// Joins the robot's domain: subscribes to its joint states, opens the command topic (and
    /// the gains topic, publishing `stiffness` and `damping` there, where the address names
    /// one). `urdf_joints` are the scene's joint names, in its order; the robot's are these
    /// through the address's `joint_prefix` and `joint_names`.
    pub fn connect(
        options: &Ros2Options,
        urdf_joints: &[String],
        stiffness: &[f64],
        damping: &[f64],
    ) -> Result<Ros2Robot, RobotError> {
        let mut node = Ros2Node::join(options)?;
        let o = &node.options.clone();
        let joints: Vec<String> = urdf_joints
            .iter()
            .map(|j| options.robot_joint_name(j))
            .collect();
        let mut states = node.subscription::<JointState>(
            &o.joint_states,
            qos(o.state_reliability, o.depth, Durability::Volatile),
        )?;
        let command = node.publisher::<Float64MultiArray>(
            &o.command,
            qos(o.command_reliability, o.depth, Durability::Volatile),
        )?;
        let gains = match &o.gains {
            Some(topic) => Some((
                node.publisher::<Float64MultiArray>(
                    topic,
                    qos(Reliability::Reliable, 1, Durability::TransientLocal),
                )?,
                stiffness.to_vec(),
                damping.to_vec(),
            )),
            None => None,
        };
        let poll = Poll::new().map_err(|e| node.error(format!("cannot poll: {e}")))?;
        poll.registry()
            .register(&mut states, Token(0), Interest::READABLE)
            .map_err(|e| node.error(format!("cannot poll the joint states: {e}")))?;
        let n = joints.len();
        Ok(Ros2Robot {
            node,
            joints,
            states,
            command,
            gains,
            poll,
            events: Events::with_capacity(4),
            map: NameMap::default(),
            time: 0.0,
            q: vec![0.0; n],
            qdot: vec![0.0; n],
            arrived: Instant::now(),
            estimated: false,
            previous: None,
            clock: Instant::now(),
        })
    }

    fn options(&self) -> &Ros2Options {
        &self.node.options
    }

    /// Waits for the first joint state (the address's `wait`) and returns the joints' positions
    /// in the scene's order. A time-out names the topic; names the scene has and the robot's
    /// state lacks are a [`RobotError::Mismatch`] naming them.
    pub fn first_state(&mut self) -> Result<Vec<f64>, RobotError> {
        let wait = self.options().wait;
        if !self.next_state(wait)? {
            let o = self.options();
            return Err(RobotError::Connection {
                address: o.address.clone(),
                message: format!(
                    "no sensor_msgs/JointState on {} (DDS topic {}) within {:.1} s on domain {}",
                    o.joint_states,
                    self.states_dds_name(),
                    wait.as_secs_f64(),
                    o.domain
                ),
            });
        }
        Ok(self.q.clone())
    }

    /// How often the robot's joint states come: the times (header stamps, or arrivals where
    /// the stamps are unset) of the next `states` states, each awaited as the loop awaits one.
    /// Fresh states only: the one [`Ros2Robot::first_state`] took may have waited, and a robot's
    /// first stamp may be its clock's zero, which reads as unset.
    pub fn state_period(&mut self, states: usize) -> Result<StatePeriod, RobotError> {
        let mut times = Vec::with_capacity(states);
        let timeout = self.options().timeout;
        for _ in 0..states {
            if !self.next_state(timeout)? {
                return Err(RobotError::Lost {
                    robot: self.describe(),
                    at: 0.0,
                    message: format!(
                        "no joint state on {} for {:.3} s while measuring their rate",
                        self.options().joint_states,
                        timeout.as_secs_f64()
                    ),
                });
            }
            times.push(self.time);
        }
        state_period(&times).map_err(|e| {
            self.node.error(format!(
                "the joint states on {} give no rate: {e}",
                self.options().joint_states
            ))
        })
    }

    fn states_dds_name(&self) -> String {
        dds_topic(&self.options().namespace, &self.options().joint_states)
    }

    /// Whether the newest joint state's velocities were estimated (the robot sends none).
    pub fn velocities_estimated(&self) -> bool {
        self.estimated
    }

    /// Takes the newest joint state that arrives within `wait` into `q`, `qdot` and `time`;
    /// `false` if none did.
    fn next_state(&mut self, wait: Duration) -> Result<bool, RobotError> {
        let deadline = Instant::now() + wait;
        loop {
            let mut newest = None;
            loop {
                match self.states.take() {
                    Ok(Some((m, _))) => newest = Some(m),
                    Ok(None) => break,
                    Err(e) => {
                        return Err(self.node.error(format!(
                            "{}: cannot read a joint state: {e:?}",
                            self.options().joint_states
                        )));
                    }
                }
            }
            if let Some(m) = newest {
                self.arrived = Instant::now();
                self.accept(&m)?;
                return Ok(true);
            }
            let now = Instant::now();
            if now >= deadline {
                return Ok(false);
            }
            // Edge-triggered: woken when samples arrive, then drained above. The poll's
            // time-out is capped so that a sample that arrived between the drain and the poll
            // is taken within a millisecond.
            let left = (deadline - now).min(Duration::from_millis(1));
            match self.poll.poll(&mut self.events, Some(left)) {
                // A signal (Ctrl-C: the runner's stop flag ends the run at the next period).
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(self.node.error(format!("cannot poll: {e}"))),
                Ok(()) => {}
            }
        }
    }

    /// A joint state into the scene's order.
    fn accept(&mut self, m: &JointState) -> Result<(), RobotError> {
        let address = self.options().address.clone();
        let malformed = |what: String| RobotError::Command {
            robot: address.clone(),
            message: format!("malformed sensor_msgs/JointState: {what}"),
        };
        if m.position.len() != m.name.len() {
            return Err(malformed(format!(
                "{} names, {} positions",
                m.name.len(),
                m.position.len()
            )));
        }
        let has_velocity = !m.velocity.is_empty();
        if has_velocity && m.velocity.len() != m.name.len() {
            return Err(malformed(format!(
                "{} names, {} velocities",
                m.name.len(),
                m.velocity.len()
            )));
        }
        if m.name != self.map.names {
            self.map =
                NameMap::build(&self.joints, &m.name).map_err(|missing| RobotError::Mismatch {
                    robot: address.clone(),
                    what: "joint names".into(),
                    expected: format!(
                        "{} (the scene's URDF joints, as the address names them)",
                        self.joints.join(", ")
                    ),
                    found: format!(
                        "{} (on {}: no {})",
                        m.name.join(", "),
                        self.options().joint_states,
                        missing.join(", ")
                    ),
                })?;
        }
        let time = if m.header.stamp.is_zero() {
            self.clock.elapsed().as_secs_f64()
        } else {
            m.header.stamp.seconds()
        };
        for (k, &i) in self.map.index.iter().enumerate() {
            let (q, v) = (m.position[i], m.velocity.get(i).copied());
            if !q.is_finite() || v.is_some_and(|v| !v.is_finite()) {
                return Err(malformed(format!("joint {} is not finite", self.joints[k])));
            }
            self.q[k] = q;
            self.qdot[k] = v.unwrap_or(0.0);
        }
        self.estimated = !has_velocity;
        if !has_velocity {
            // q̇ from the difference to the previous state.
            if let Some((t0, q0)) = &self.previous
                && time > *t0
            {
                for ((v, q), q0) in self.qdot.iter_mut().zip(&self.q).zip(q0) {
                    *v = (q - q0) / (time - t0);
                }
            }
            match &mut self.previous {
                Some((t0, q0)) => {
                    *t0 = time;
                    q0.copy_from_slice(&self.q);
                }
                None => self.previous = Some((time, self.q.clone())),
            }
        }
        self.time = time;
        Ok(())
    }

    /// Publishes `q_v` on the command topic (a flat array: what ros2_control's forward command
    /// controllers read). The middleware serialises and sends it from this thread: unlike the
    /// FCI loop, this path allocates.
    fn publish(&mut self, q_v: &[f64]) -> Result<(), RobotError> {
        let message = Float64MultiArray {
            layout: MultiArrayLayout::default(),
            data: q_v.to_vec(),
        };
        self.command.publish(message).map_err(|e| {
            self.node.error(format!(
                "cannot publish the set-point on {}: {e:?}",
                self.options().command
            ))
        })
    }

    /// Publishes K and D on the gains topic: 2 × n values, stiffness then damping.
    fn publish_gains(&mut self) -> Result<(), RobotError> {
        let Some((publisher, k, d)) = &self.gains else {
            return Ok(());
        };
        let n = k.len() as u32;
        let message = Float64MultiArray {
            layout: MultiArrayLayout {
                dim: vec![
                    MultiArrayDimension {
                        label: "stiffness_damping".into(),
                        size: 2,
                        stride: 2 * n,
                    },
                    MultiArrayDimension {
                        label: "joint".into(),
                        size: n,
                        stride: n,
                    },
                ],
                data_offset: 0,
            },
            data: k.iter().chain(d).copied().collect(),
        };
        publisher
            .publish(message)
            .map_err(|e| self.node.error(format!("cannot publish the gains: {e:?}")))
    }
}

impl IfcRobot for Ros2Robot {
    fn describe(&self) -> String {
        self.options().address.clone()
    }

    fn dof(&self) -> usize {
        self.joints.len()
    }

    fn run(
        &mut self,
        period: f64,
        q_v0: &[f64],
        controller: &mut dyn Controller,
    ) -> Result<LoopReport, RobotError> {
        if q_v0.len() != self.joints.len() || q_v0.iter().any(|x| !x.is_finite()) {
            return Err(RobotError::SetPoint {
                robot: self.describe(),
                reason: format!("q_v0 {q_v0:?} for {} joints", self.joints.len()),
            });
        }
        if !(period.is_finite() && period > 0.0) {
            return Err(self.node.error(format!("a control period of {period} s")));
        }
        self.publish_gains()?;
        let mut q_v = q_v0.to_vec();
        self.publish(&q_v)?;
        let mut latency = Latencies::new();
        let mut periods = Periods {
            clock: PeriodClock::new(period),
            period,
            start: None,
            elapsed: 0.0,
            last: Instant::now(),
            cycles: 0,
        };
        let mut count = 0u64;
        loop {
            let time = self.next_period(&mut periods)?;
            let state = RobotState {
                time,
                q: &self.q,
                qdot: &self.qdot,
                tau: None,
                energy: None,
                contact: None,
                details: None,
            };
            if controller.control(&state, &mut q_v) == Flow::Finish {
                break;
            }
            count += 1;
            self.publish(&q_v)?;
            let ns = self.arrived.elapsed().as_nanos().min(u128::from(u64::MAX)) as u64;
            latency.record_cycle(ns, period);
        }
        Ok(LoopReport {
            periods: count,
            robot_time: periods.elapsed,
            cycles: periods.cycles,
            timing: Some(latency.cycle_timing("joint state in to set-point out", period)),
            command_success_rate: None,
            stale_periods: Some(periods.clock.stale_periods()),
            late_states: Some(periods.clock.late_states()),
        })
    }
}

/// Where the loop stands in the joint states' time.
struct Periods {
    clock: PeriodClock,
    /// The control period (s).
    period: f64,
    /// The first period's state's time (its stamp or arrival).
    start: Option<f64>,
    /// The last period's time since then (s).
    elapsed: f64,
    /// When the last period started, on this machine's clock.
    last: Instant,
    /// Joint states read.
    cycles: u64,
}

impl Ros2Robot {
    /// Whether a joint state has been read.
    fn has_state(&self) -> bool {
        !self.map.names.is_empty()
    }

    /// Awaits the joint state that starts the next control period and returns its time on the
    /// robot's clock (s since the first period's): states before it is due are skipped. The
    /// first period uses the state the move to q0 ended on. No state within the timeout, states
    /// whose stamps stopped advancing for that long, and [`LATE_IN_A_ROW`] late states in a row
    /// are [`RobotError::Lost`].
    fn next_period(&mut self, p: &mut Periods) -> Result<f64, RobotError> {
        let timeout = self.options().timeout;
        loop {
            let awaited = p.start.is_some() || !self.has_state();
            if awaited && !self.next_state(timeout)? {
                return Err(RobotError::Lost {
                    robot: self.describe(),
                    at: p.elapsed,
                    message: format!(
                        "no joint state on {} for {:.3} s; the robot's controller holds the last \
                         set-point",
                        self.options().joint_states,
                        timeout.as_secs_f64()
                    ),
                });
            }
            p.cycles += 1;
            let t0 = *p.start.get_or_insert(self.time);
            let time = self.time - t0;
            if p.clock.arrive(time) == Arrival::Early {
                // States that keep coming without their stamps reaching the next period (a
                // robot whose clock stopped or went back) are no robot to drive either.
                if p.last.elapsed() > timeout {
                    return Err(RobotError::Lost {
                        robot: self.describe(),
                        at: p.elapsed,
                        message: format!(
                            "joint states on {} arrive, but their stamps have not advanced to \
                             the next period ({time:.3} s, due {:.3} s) for {:.3} s",
                            self.options().joint_states,
                            p.clock.due(),
                            timeout.as_secs_f64()
                        ),
                    });
                }
                continue;
            }
            p.last = Instant::now();
            if p.clock.late_in_a_row() >= LATE_IN_A_ROW {
                return Err(RobotError::Lost {
                    robot: self.describe(),
                    at: time,
                    message: format!(
                        "joint states on {} came late for {} periods in a row (each more than \
                         half a period after it was due, {:.3} ms): the robot's clock no longer \
                         keeps the SPG's; the robot's controller holds the last set-point",
                        self.options().joint_states,
                        p.clock.late_in_a_row(),
                        p.period * 1e3
                    ),
                });
            }
            p.elapsed = time;
            return Ok(time);
        }
    }
}
