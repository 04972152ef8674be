//! `ros2://DOMAIN/NAMESPACE?key=value&…`: where the robot is on ROS 2 and how to talk to it.

use std::time::Duration;

/// How a topic's samples are delivered (DDS reliability).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reliability {
    /// Lost samples are resent.
    Reliable,
    /// Lost samples are lost (ROS 2's sensor-data profile).
    BestEffort,
}

/// Everything `ros2://…` says, with its defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct Ros2Options {
    /// The address as given, for messages.
    pub address: String,
    /// The DDS domain (`ROS_DOMAIN_ID`), 0–232.
    pub domain: u16,
    /// The robot's namespace (`/` or `/lbr`): relative topic names are under it.
    pub namespace: String,
    /// The robot's `sensor_msgs/JointState` topic.
    pub joint_states: String,
    /// Where the set-point goes, a `std_msgs/Float64MultiArray` in the scene's joint order.
    pub command: String,
    /// Where K and D go, a `std_msgs/Float64MultiArray` of 2 × n values (stiffness then damping,
    /// the scene's joint order; transient local: a controller that starts later gets them), if
    /// the robot's controller takes them.
    pub gains: Option<String>,
    /// The joint-state subscription's reliability (best effort matches any publisher).
    pub state_reliability: Reliability,
    /// The command publisher's reliability (reliable matches any subscriber).
    pub command_reliability: Reliability,
    /// History depth of every topic.
    pub depth: usize,
    /// How long to wait for the first joint state.
    pub wait: Duration,
    /// Joint states that stop for longer than this mid-run: the robot is lost.
    pub timeout: Duration,
    /// Publish the SPG's view (h_s, task errors, tank energy, phase) under `NAMESPACE/spg/`.
    pub view: bool,
    /// Put before every URDF joint name to get the robot's (ros2_control's `prefix`: `fr3_`).
    pub joint_prefix: String,
    /// URDF joint names the robot calls otherwise: `(urdf, robot)` pairs, after the prefix.
    pub joint_names: Vec<(String, String)>,
}

impl Ros2Options {
    /// The robot's name for the URDF's joint `urdf`.
    pub fn robot_joint_name(&self, urdf: &str) -> String {
        match self.joint_names.iter().find(|(u, _)| u == urdf) {
            Some((_, robot)) => robot.clone(),
            None => format!("{}{urdf}", self.joint_prefix),
        }
    }
}

/// The query keys, with what each means, for the usage message.
pub const KEYS: &str = "joint_states=TOPIC (joint_states), command=TOPIC \
(forward_position_controller/commands), gains=TOPIC (off), state_reliability=best_effort|reliable \
(best_effort), command_reliability=reliable|best_effort (reliable), depth=N (10), wait=SECONDS (10), \
timeout=SECONDS (0.25), view=true|false (true), joint_prefix=PREFIX (none), \
joint_names=URDF:ROBOT,… (none)";

/// What is wrong with an address.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{address}: {reason} (expected ros2://DOMAIN/NAMESPACE?key=value&…, keys: {KEYS})")]
pub struct AddressError {
    /// The address.
    pub address: String,
    /// What is wrong.
    pub reason: String,
}

impl Ros2Options {
    /// Reads `ros2://DOMAIN[/NAMESPACE][?key=value&…]`; `ros2://` alone is domain 0, namespace `/`.
    pub fn parse(address: &str) -> Result<Ros2Options, AddressError> {
        let fail = |reason: String| AddressError {
            address: address.to_string(),
            reason,
        };
        let rest = address
            .strip_prefix("ros2://")
            .ok_or_else(|| fail("not a ros2:// address".into()))?;
        let (path, query) = rest.split_once('?').unwrap_or((rest, ""));
        let (domain, namespace) = path.split_once('/').unwrap_or((path, ""));
        let domain = if domain.is_empty() {
            0
        } else {
            match domain.parse::<u16>() {
                Ok(d) if d <= 232 => d,
                _ => return Err(fail(format!("domain '{domain}': expected 0 to 232"))),
            }
        };
        let namespace = format!("/{}", namespace.trim_matches('/'));
        if let Some(bad) = namespace[1..]
            .split('/')
            .find(|part| !part.is_empty() && !is_name(part))
        {
            return Err(fail(format!(
                "namespace part '{bad}': letters, digits and '_', not starting with a digit"
            )));
        }
        let mut o = Ros2Options {
            address: address.to_string(),
            domain,
            namespace,
            joint_states: "joint_states".into(),
            command: "forward_position_controller/commands".into(),
            gains: None,
            state_reliability: Reliability::BestEffort,
            command_reliability: Reliability::Reliable,
            depth: 10,
            wait: Duration::from_secs(10),
            timeout: Duration::from_millis(250),
            view: true,
            joint_prefix: String::new(),
            joint_names: Vec::new(),
        };
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| fail(format!("'{pair}': expected key=value")))?;
            let topic = |value: &str| -> Result<String, AddressError> {
                let t = value.trim_end_matches('/');
                let bad = t.is_empty()
                    || t.trim_start_matches('/')
                        .split('/')
                        .any(|part| !is_name(part));
                if bad {
                    return Err(fail(format!("{key}='{value}': not a ROS 2 topic name")));
                }
                Ok(t.to_string())
            };
            let seconds = |value: &str| -> Result<Duration, AddressError> {
                match value.parse::<f64>() {
                    Ok(s) if s.is_finite() && s > 0.0 => Ok(Duration::from_secs_f64(s)),
                    _ => Err(fail(format!("{key}='{value}': expected positive seconds"))),
                }
            };
            let reliability = |value: &str| match value {
                "reliable" => Ok(Reliability::Reliable),
                "best_effort" => Ok(Reliability::BestEffort),
                _ => Err(fail(format!(
                    "{key}='{value}': expected reliable or best_effort"
                ))),
            };
            match key {
                "joint_states" => o.joint_states = topic(value)?,
                "command" => o.command = topic(value)?,
                "gains" => o.gains = Some(topic(value)?),
                "state_reliability" => o.state_reliability = reliability(value)?,
                "command_reliability" => o.command_reliability = reliability(value)?,
                "depth" => {
                    o.depth = match value.parse::<usize>() {
                        Ok(d) if (1..=1000).contains(&d) => d,
                        _ => return Err(fail(format!("depth='{value}': expected 1 to 1000"))),
                    }
                }
                "wait" => o.wait = seconds(value)?,
                "timeout" => o.timeout = seconds(value)?,
                "view" => {
                    o.view = match value {
                        "true" => true,
                        "false" => false,
                        _ => return Err(fail(format!("view='{value}': expected true or false"))),
                    }
                }
                "joint_prefix" => {
                    if !value.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
                        return Err(fail(format!(
                            "joint_prefix='{value}': letters, digits and '_'"
                        )));
                    }
                    o.joint_prefix = value.to_string();
                }
                "joint_names" => {
                    for pair in value.split(',') {
                        match pair.split_once(':') {
                            Some((u, r)) if !u.is_empty() && !r.is_empty() => {
                                o.joint_names.push((u.to_string(), r.to_string()))
                            }
                            _ => {
                                return Err(fail(format!(
                                    "joint_names: '{pair}': expected URDF_NAME:ROBOT_NAME"
                                )));
                            }
                        }
                    }
                }
                _ => return Err(fail(format!("unknown key '{key}'"))),
            }
        }
        Ok(o)
    }
}

/// A ROS 2 name part: letters, digits and `_`, not starting with a digit.
fn is_name(part: &str) -> bool {
    let mut chars = part.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

#[cfg(test)]
mod tests {
    use super::{Reliability, Ros2Options};
    use std::time::Duration;

    #[test]
    fn the_defaults_and_every_key() {
        let o = Ros2Options::parse("ros2://").unwrap();
        assert_eq!((o.domain, o.namespace.as_str()), (0, "/"));
        assert_eq!(o.joint_states, "joint_states");
        assert_eq!(o.command, "forward_position_controller/commands");
        assert_eq!(o.state_reliability, Reliability::BestEffort);
        let o = Ros2Options::parse(
            "ros2://7/lbr/arm?joint_states=/lbr/joint_states&command=cmd/q&gains=imp/gains\
             &state_reliability=reliable&command_reliability=best_effort&depth=1&wait=2.5\
             &timeout=0.1&view=false&joint_prefix=lbr_&joint_names=joint4:elbow,joint5:A5",
        )
        .unwrap();
        assert_eq!((o.domain, o.namespace.as_str()), (7, "/lbr/arm"));
        assert_eq!(o.joint_states, "/lbr/joint_states");
        assert_eq!(o.command, "cmd/q");
        assert_eq!(o.gains.as_deref(), Some("imp/gains"));
        assert_eq!(o.state_reliability, Reliability::Reliable);
        assert_eq!(o.command_reliability, Reliability::BestEffort);
        assert_eq!(o.depth, 1);
        assert_eq!(o.wait, Duration::from_millis(2500));
        assert_eq!(o.timeout, Duration::from_millis(100));
        assert!(!o.view);
        assert_eq!(o.robot_joint_name("joint1"), "lbr_joint1");
        assert_eq!(o.robot_joint_name("joint4"), "elbow");
        assert_eq!(o.robot_joint_name("joint5"), "A5");
    }

    #[test]
    fn a_bad_address_names_what_is_wrong() {
        for (address, says) in [
            ("franka://x", "not a ros2:// address"),
            ("ros2://300", "domain '300'"),
            ("ros2://0/9lives", "namespace part '9lives'"),
            ("ros2://0?depth=0", "depth='0'"),
            ("ros2://0?timeout=-1", "timeout='-1'"),
            ("ros2://0?command=a//b", "command='a//b'"),
            ("ros2://0?colour=red", "unknown key 'colour'"),
            ("ros2://0?view", "'view': expected key=value"),
            (
                "ros2://0?joint_names=joint1",
                "'joint1': expected URDF_NAME:ROBOT_NAME",
            ),
            ("ros2://0?joint_prefix=a-b", "joint_prefix='a-b'"),
        ] {
            let e = Ros2Options::parse(address).unwrap_err().to_string();
            assert!(e.contains(says), "{address}: {e}");
        }
    }
}
