//! What the SPG computed, published for the ROS 2 tools a user has (`ros2 topic echo`, rqt_plot,
//! PlotJuggler), under `NAMESPACE/spg/`:
//!
//! | topic | type | what |
//! |---|---|---|
//! | `spg/h_s` | `geometry_msgs/WrenchStamped` | the static estimate h_s at the tip, base axes (N, N m) |
//! | `spg/h_s_band` | `geometry_msgs/WrenchStamped` | its friction band per axis: how far the joints' dry friction can put h_s off the true wrench at that pose (N, N m; zero where the robot's friction is not known) |
//! | `spg/task_errors` | `std_msgs/Float64MultiArray` | each task's error norm, in the stack's order (its one dimension's label lists the tasks) |
//! | `spg/tank_energy` | `std_msgs/Float64MultiArray` | the energy tanks' levels (J) |
//! | `spg/phase` | `std_msgs/String` | the application's phase (transient local: published when it changes) |
//! | `spg/set_point` | `std_msgs/Float64MultiArray` | q_v (rad), the scene's joint order (its label lists the joints) |
//!
//! Stamps are the robot's time of the step.

use ros2_client::Publisher;
use ros2_client::qos::Durability;
use spg_ifc::RobotError;

use crate::msg::{Float64MultiArray, StringMsg, Time, WrenchStamped};
use crate::{Reliability, Ros2Node, Ros2Options, qos};

/// One step of the SPG, as the view publishes it.
pub struct ViewSample<'a> {
    /// The step's time (s).
    pub t: f64,
    /// h_s, force then moment.
    pub h_s: [f64; 6],
    /// h_s's friction band per axis.
    pub h_s_band: [f64; 6],
    /// Each task's error norm.
    pub task_errors: &'a [f64],
    /// The tanks' levels (J).
    pub tank_energy: &'a [f64],
    /// The phase's name.
    pub phase: &'a str,
    /// The set-point.
    pub q_v: &'a [f64],
}

/// The view's publishers.
pub struct ViewPublisher {
    _node: Ros2Node,
    frame: String,
    task_label: String,
    joint_label: String,
    h_s: Publisher<WrenchStamped>,
    h_s_band: Publisher<WrenchStamped>,
    task_errors: Publisher<Float64MultiArray>,
    tank_energy: Publisher<Float64MultiArray>,
    phase: Publisher<StringMsg>,
    set_point: Publisher<Float64MultiArray>,
    last_phase: Option<String>,
    failures: u64,
}

impl ViewPublisher {
    /// Opens the view's topics on the robot's domain: `frame` names h_s's frame (the base),
    /// `tasks` and `joints` label the arrays.
    pub fn open(
        options: &Ros2Options,
        frame: &str,
        tasks: &[String],
        joints: &[String],
    ) -> Result<ViewPublisher, RobotError> {
        let mut node = Ros2Node::join(options)?;
        let stream = qos(Reliability::BestEffort, 10, Durability::Volatile);
        let latched = qos(Reliability::Reliable, 1, Durability::TransientLocal);
        Ok(ViewPublisher {
            h_s: node.publisher("spg/h_s", stream.clone())?,
            h_s_band: node.publisher("spg/h_s_band", stream.clone())?,
            task_errors: node.publisher("spg/task_errors", stream.clone())?,
            tank_energy: node.publisher("spg/tank_energy", stream.clone())?,
            phase: node.publisher("spg/phase", latched)?,
            set_point: node.publisher("spg/set_point", stream)?,
            _node: node,
            frame: frame.to_string(),
            task_label: format!("tasks: {}", tasks.join(", ")),
            joint_label: format!("joints: {}", joints.join(", ")),
            last_phase: None,
            failures: 0,
        })
    }

    /// Publishes one step. A sample the middleware refuses is counted, not fatal: the view is
    /// for people watching, and never stops the robot.
    pub fn publish(&mut self, s: &ViewSample<'_>) {
        let stamp = Time::from_seconds(s.t.max(0.0));
        let mut ok = self
            .h_s
            .publish(WrenchStamped::new(stamp, &self.frame, s.h_s))
            .is_ok();
        ok &= self
            .h_s_band
            .publish(WrenchStamped::new(stamp, &self.frame, s.h_s_band))
            .is_ok();
        ok &= self
            .task_errors
            .publish(Float64MultiArray::labelled(
                &self.task_label,
                s.task_errors.to_vec(),
            ))
            .is_ok();
        ok &= self
            .tank_energy
            .publish(Float64MultiArray::labelled(
                "tank energy (J)",
                s.tank_energy.to_vec(),
            ))
            .is_ok();
        ok &= self
            .set_point
            .publish(Float64MultiArray::labelled(
                &self.joint_label,
                s.q_v.to_vec(),
            ))
            .is_ok();
        if self.last_phase.as_deref() != Some(s.phase) {
            ok &= self
                .phase
                .publish(StringMsg {
                    data: s.phase.to_string(),
                })
                .is_ok();
            self.last_phase = Some(s.phase.to_string());
        }
        self.failures += u64::from(!ok);
    }

    /// Steps of which some topic's sample was refused.
    pub fn failures(&self) -> u64 {
        self.failures
    }
}
