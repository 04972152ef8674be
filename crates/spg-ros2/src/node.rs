//! The node the workbench joins the robot's domain with, and ROS 2's names and QoS for its
//! topics.

use std::time::Duration;

use ros2_client::dds::rustdds::Topic;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, ContextOptions, Name, Node, NodeName, NodeOptions, Publisher, QosProfile, Subscription,
};
use spg_ifc::RobotError;

use crate::address::{Reliability, Ros2Options};
use crate::msg::TypeName;

/// The absolute name of `topic`, relative to `namespace` or absolute (`/…`).
fn resolve(namespace: &str, topic: &str) -> String {
    if topic.starts_with('/') {
        topic.to_string()
    } else {
        format!("{}/{topic}", namespace.trim_end_matches('/'))
    }
}

/// `topic` resolved against `namespace`, as ros2-client names it (always absolute).
pub(crate) fn topic_name(namespace: &str, topic: &str) -> Result<Name, String> {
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
    pub(crate) options: Ros2Options,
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

    pub(crate) fn error(&self, message: String) -> RobotError {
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

#[cfg(test)]
mod tests {
    use super::{dds_topic, topic_name};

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
