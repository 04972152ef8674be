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
//! [`node`] joins the domain, [`joint_map`] matches joints by name, [`robot`] is the robot, its
//! loop and its move to the start.
//!
//! Depends on the robot interface, ros2-client, serde and thiserror only; it must
//! not depend on the SPG, the simulator or the recorder (the workbench couples them).

pub mod address;
pub mod clock;
pub mod joint_map;
pub mod msg;
pub mod node;
pub mod robot;
pub mod view;

pub use address::{AddressError, Reliability, Ros2Options};
pub use node::{Ros2Node, dds_topic, qos};
pub use robot::{LATE_IN_A_ROW, Ros2Robot};
pub use ros2_client::QosProfile;
pub use ros2_client::qos::Durability;
