//! The move to the scene's start through the robot's own controller, before a run.

use spg_ifc::motion::JointMove;
use spg_ifc::{IfcRobot, RobotError};

use super::Ros2Robot;

impl Ros2Robot {
    /// Moves to `q0` through the robot's controller: a cosine-shaped joint move from where the
    /// newest state has the arm, whose fastest joint peaks at `max_velocity` (rad/s)
    /// ([`JointMove`]), a set-point published for each joint state, then held for a moment.
    /// Joint states that stop mid-move are [`RobotError::Lost`].
    pub fn move_to(&mut self, q0: &[f64], max_velocity: f64) -> Result<(), RobotError> {
        if q0.len() != self.joints.len() || q0.iter().any(|x| !x.is_finite()) {
            return Err(RobotError::SetPoint {
                robot: self.describe(),
                reason: format!("q0 {q0:?} for {} joints", self.joints.len()),
            });
        }
        if !self.has_state() {
            self.first_state()?;
        }
        let motion = JointMove::new(&self.q, q0, max_velocity).map_err(|m| self.node.error(m))?;
        self.publish_gains()?;
        let t0 = self.time;
        let mut target = self.q.clone();
        loop {
            let t = self.time - t0;
            motion.at(t, &mut target);
            self.publish(&target)?;
            if motion.finished(t) {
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
