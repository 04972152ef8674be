//! Any ROS 2 robot as an IFC robot ([`spg_ifc::IfcRobot`]): its joint states in, the set-point
//! out, over DDS with ROS 2's naming and types (ros2-client on RustDDS, pure Rust — no ROS 2
//! installation needed on the machine that runs the SPG).
//!
//! The robot's own controller realises the IFC law `τ = K(q_v − q) − D q̇` (eq. 1): a
//! ros2_control joint-impedance or forward command controller that takes `q_v` as a
//! `std_msgs/Float64MultiArray` in the scene's joint order, and optionally K and D on a second
//! topic ([`address`]). The loop runs in the joint states' time: each `sensor_msgs/JointState`
//! that starts a control period (its header stamp, or its arrival where the stamp is unset) is
//! matched to the scene's joints **by name** (other joints, a gripper's, are ignored), its
//! velocities estimated by differences where it has none, handed to the controller, and the
//! set-point it writes published at once. Joint states that stop for longer than the address's
//! `timeout` end the run with [`RobotError::Lost`]; the robot's controller holds the last
//! set-point it received (what a ros2_control forward command controller does).
//!
//! [`view::ViewPublisher`] publishes what the SPG computed (h_s, the task errors, the tank's
//! energy, the phase) for the ROS 2 tools a user already has; [`msg`] has the messages.
//!
//! Depends on the robot interface, ros2-client, hdrhistogram, serde and thiserror only; it must
//! not depend on the SPG, the simulator or the recorder (the workbench couples them).

pub mod address;
pub mod clock;
pub mod msg;
pub mod view;

use std::time::{Duration, Instant};

pub use address::{AddressError, Reliability, Ros2Options};
use msg::{Float64MultiArray, JointState, MultiArrayDimension, MultiArrayLayout, TypeName};
pub use ros2_client::QosProfile;
use ros2_client::dds::rustdds::Topic;
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token};
pub use ros2_client::qos::Durability;
use ros2_client::qos::{History, WhenFull};
use ros2_client::{
    Context, ContextOptions, Name, Node, NodeName, NodeOptions, Publisher, Subscription,
};
use spg_ifc::rate::{StatePeriod, state_period};

use clock::{Arrival, PeriodClock};
use spg_ifc::{Controller, CycleTiming, Flow, IfcRobot, LoopReport, RobotError, RobotState};

/// The absolute name of `topic`, relative to `namespace` or absolute (`/…`).
fn resolve(namespace: &str, topic: &str) -> String {
    if topic.starts_with('/') {
        topic.to_string()
    } else {
        format!("{}/{topic}", namespace.trim_end_matches('/'))
    }
}

/// `topic` resolved against `namespace`, as ros2-client names it (always absolute).
fn topic_name(namespace: &str, topic: &str) -> Result<Name, String> {
    let full = resolve(namespace, topic);
    let (parent, base) = full.rsplit_once('/').expect("an absolute name has a '/'");
    let parent = if parent.is_empty() { "/" } else { parent };
    Name::new(parent, base).map_err(|e| format!("topic {full}: {e:?}"))
}

/// The DDS topic ROS 2 gives `topic` in `namespace` (`rt/…`).
pub fn dds_topic(namespace: &str, topic: &str) -> String {
    format!("rt{}", resolve(namespace, topic))
}

/// A QoS profile: keep last `depth`, with this reliability and durability.
pub fn qos(reliability: Reliability, depth: usize, durability: Durability) -> QosProfile {
    let q = QosProfile::publisher_default()
        .durability(durability)
        .history(History::KeepLast { depth });
    match reliability {
        Reliability::Reliable => q.reliability_reliable(WhenFull::Wait(Duration::from_millis(5))),
        Reliability::BestEffort => q.reliability_best_effort(),
    }
}

/// A node on the robot's domain and namespace, and what it creates there.
pub struct Ros2Node {
    node: Node,
    options: Ros2Options,
}

impl Ros2Node {
    /// Joins the robot's DDS domain as node `spg` in its namespace.
    pub fn join(options: &Ros2Options) -> Result<Ros2Node, RobotError> {
        let fail = |message: String| RobotError::Connection {
            address: options.address.clone(),
            message,
        };
        let context = Context::with_options(ContextOptions::new().domain_id(options.domain))
            .map_err(|e| fail(format!("cannot join DDS domain {}: {e:?}", options.domain)))?;
        let node = context
            .new_node(
                NodeName::new(&options.namespace, "spg").map_err(|e| fail(format!("{e:?}")))?,
                NodeOptions::new().enable_rosout(false),
            )
            .map_err(|e| fail(format!("cannot create the node: {e:?}")))?;
        Ok(Ros2Node {
            node,
            options: options.clone(),
        })
    }

    fn error(&self, message: String) -> RobotError {
        RobotError::Command {
            robot: self.options.address.clone(),
            message,
        }
    }

    /// The DDS topic of `M` named `topic` (resolved against the namespace).
    fn topic<M: TypeName>(&self, topic: &str, qos: &QosProfile) -> Result<Topic, RobotError> {
        let name = topic_name(&self.options.namespace, topic).map_err(|e| self.error(e))?;
        self.node
            .create_topic(&name, M::type_name(), qos)
            .map_err(|e| self.error(format!("topic {topic}: {e:?}")))
    }

    /// A publisher of `M` on `topic`.
    pub fn publisher<M: TypeName + serde::Serialize>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Publisher<M>, RobotError> {
        let t = self.topic::<M>(topic, &qos)?;
        self.node
            .create_publisher(&t, Some(qos))
            .map_err(|e| self.error(format!("publisher on {topic}: {e:?}")))
    }

    /// A subscription to `M` on `topic`.
    pub fn subscription<M: TypeName + 'static>(
        &mut self,
        topic: &str,
        qos: QosProfile,
    ) -> Result<Subscription<M>, RobotError> {
        let t = self.topic::<M>(topic, &qos)?;
        self.node
            .create_subscription(&t, Some(qos))
            .map_err(|e| self.error(format!("subscription to {topic}: {e:?}")))
    }
}

/// The scene's joints in a joint-state message: where each is, by name.
#[derive(Clone, Debug, Default)]
struct NameMap {
    /// The message's names the map was built for.
    names: Vec<String>,
    /// The message's index of each scene joint.
    index: Vec<usize>,
}

impl NameMap {
    /// Maps `joints` into `names`, or says which are missing.
    fn build(joints: &[String], names: &[String]) -> Result<NameMap, Vec<String>> {
        let mut index = Vec::with_capacity(joints.len());
        let mut missing = Vec::new();
        for j in joints {
            match names.iter().position(|n| n == j) {
                Some(i) => index.push(i),
                None => missing.push(j.clone()),
            }
        }
        if missing.is_empty() {
            Ok(NameMap {
                names: names.to_vec(),
                index,
            })
        } else {
            Err(missing)
        }
    }
}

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

/// Late joint states in a row that stop the run: the robot's clock no longer keeps the SPG's.
pub const LATE_IN_A_ROW: u64 = 50;

/// Latency from a state's arrival to its set-point published, and the cycles over the period.
struct Timing {
    latency: hdrhistogram::Histogram<u64>,
    overruns: u64,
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
        let mut timing = Timing {
            latency: hdrhistogram::Histogram::new_with_bounds(1, 10_000_000_000, 3)
                .expect("valid histogram bounds"),
            overruns: 0,
        };
        let timeout = self.options().timeout;
        let (mut periods, mut cycles) = (0u64, 0u64);
        let mut start: Option<f64> = None;
        let mut clock = PeriodClock::new(period);
        let mut elapsed = 0.0;
        let mut last_period = Instant::now();
        loop {
            // The state the last period's control read is in `q`; a new one is awaited, except
            // for the first period, which uses the state the move to q0 ended on.
            let awaited = start.is_some() || !self.has_state();
            if awaited && !self.next_state(timeout)? {
                return Err(RobotError::Lost {
                    robot: self.describe(),
                    at: elapsed,
                    message: format!(
                        "no joint state on {} for {:.3} s; the robot's controller holds the last \
                         set-point",
                        self.options().joint_states,
                        timeout.as_secs_f64()
                    ),
                });
            }
            cycles += 1;
            let t0 = *start.get_or_insert(self.time);
            let time = self.time - t0;
            if clock.arrive(time) == Arrival::Early {
                // States that keep coming without their stamps reaching the next period (a
                // robot whose clock stopped or went back) are no robot to drive either.
                if last_period.elapsed() > timeout {
                    return Err(RobotError::Lost {
                        robot: self.describe(),
                        at: elapsed,
                        message: format!(
                            "joint states on {} arrive, but their stamps have not advanced to \
                             the next period ({time:.3} s, due {:.3} s) for {:.3} s",
                            self.options().joint_states,
                            clock.due(),
                            timeout.as_secs_f64()
                        ),
                    });
                }
                continue;
            }
            last_period = Instant::now();
            if clock.late_in_a_row() >= LATE_IN_A_ROW {
                return Err(RobotError::Lost {
                    robot: self.describe(),
                    at: time,
                    message: format!(
                        "joint states on {} came late for {} periods in a row (each more than \
                         half a period after it was due, {:.3} ms): the robot's clock no longer \
                         keeps the SPG's; the robot's controller holds the last set-point",
                        self.options().joint_states,
                        clock.late_in_a_row(),
                        period * 1e3
                    ),
                });
            }
            elapsed = time;
            let state = RobotState {
                time,
                q: &self.q,
                qdot: &self.qdot,
                tau: None,
                energy: None,
                contact: None,
                details: None,
            };
            let flow = controller.control(&state, &mut q_v);
            if flow == Flow::Finish {
                break;
            }
            periods += 1;
            self.publish(&q_v)?;
            let ns = self.arrived.elapsed().as_nanos().min(u128::from(u64::MAX)) as u64;
            timing.latency.saturating_record(ns.max(1));
            timing.overruns += u64::from(ns as f64 > period * 1e9);
        }
        let s = |ns: u64| ns as f64 * 1e-9;
        Ok(LoopReport {
            periods,
            robot_time: elapsed,
            cycles,
            timing: Some(CycleTiming {
                what: "joint state in to set-point out",
                period,
                p50: s(timing.latency.value_at_quantile(0.5)),
                p99: s(timing.latency.value_at_quantile(0.99)),
                max: s(timing.latency.max()),
                overruns: timing.overruns,
            }),
            command_success_rate: None,
            stale_periods: Some(clock.stale_periods()),
            late_states: Some(clock.late_states()),
        })
    }
}

impl Ros2Robot {
    fn has_state(&self) -> bool {
        !self.map.names.is_empty()
    }

    /// Moves to `q0` through the robot's controller: a cosine-shaped joint move from where the
    /// newest state has the arm, whose fastest joint peaks at `max_velocity` (rad/s), a set-point
    /// published for each joint state, then held for a moment. Joint states that stop mid-move
    /// are [`RobotError::Lost`].
    pub fn move_to(&mut self, q0: &[f64], max_velocity: f64) -> Result<(), RobotError> {
        if q0.len() != self.joints.len() || q0.iter().any(|x| !x.is_finite()) {
            return Err(RobotError::SetPoint {
                robot: self.describe(),
                reason: format!("q0 {q0:?} for {} joints", self.joints.len()),
            });
        }
        if !(max_velocity.is_finite() && max_velocity > 0.0) {
            return Err(self.node.error(format!(
                "the joint move's velocity must be positive, got {max_velocity}"
            )));
        }
        if !self.has_state() {
            self.first_state()?;
        }
        self.publish_gains()?;
        let start_q = self.q.clone();
        let distance = start_q
            .iter()
            .zip(q0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        // q(s) = q_a + (q_b − q_a)(1 − cos πs)/2 peaks at π/2 · Δ/T.
        let duration = (std::f64::consts::FRAC_PI_2 * distance / max_velocity).max(0.1);
        let settle = 0.2;
        let t0 = self.time;
        let mut target = start_q.clone();
        loop {
            let t = self.time - t0;
            let s = (t / duration).min(1.0);
            let blend = (1.0 - (std::f64::consts::PI * s).cos()) / 2.0;
            for (k, q) in target.iter_mut().enumerate() {
                *q = start_q[k] + (q0[k] - start_q[k]) * blend;
            }
            self.publish(&target)?;
            if t >= duration + settle {
                return Ok(());
            }
            if !self.next_state(self.options().timeout)? {
                return Err(RobotError::Lost {
                    robot: self.describe(),
                    at: t,
                    message: format!(
                        "no joint state on {} for {:.3} s during the move to q0",
                        self.options().joint_states,
                        self.options().timeout.as_secs_f64()
                    ),
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{NameMap, dds_topic, topic_name};

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn joints_are_found_by_name_whatever_the_order() {
        let scene = names(&["j1", "j2", "j3"]);
        let m = NameMap::build(&scene, &names(&["finger", "j3", "j1", "j2"])).unwrap();
        assert_eq!(m.index, vec![2, 3, 1]);
        let missing = NameMap::build(&scene, &names(&["j1", "joint_2", "j3"])).unwrap_err();
        assert_eq!(missing, names(&["j2"]));
    }

    #[test]
    fn topic_names_are_relative_to_the_namespace_or_absolute() {
        assert_eq!(dds_topic("/", "joint_states"), "rt/joint_states");
        assert_eq!(dds_topic("/lbr", "joint_states"), "rt/lbr/joint_states");
        assert_eq!(dds_topic("/lbr", "/joint_states"), "rt/joint_states");
        assert_eq!(dds_topic("/a/b", "c/commands"), "rt/a/b/c/commands");
        for (ns, topic) in [
            ("/", "joint_states"),
            ("/lbr", "c/commands"),
            ("/x", "/y/z"),
        ] {
            let name = topic_name(ns, topic).unwrap();
            let node = ros2_client::NodeName::new(ns, "spg").unwrap();
            assert_eq!(
                name.to_dds_name("rt", &node, ""),
                dds_topic(ns, topic),
                "{ns} {topic}"
            );
        }
    }
}
