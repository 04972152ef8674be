//! The ROS 2 messages the robot and the SPG's view exchange, as their CDR wire layout: each
//! struct's fields in the order of the message's `.msg` definition (the DDS type is
//! `<package>::msg::dds_::<Type>_`, which [`TypeName`] gives ros2-client). Nothing here but
//! plain data.

use ros2_client::{Message, MessageTypeName};
use serde::{Deserialize, Serialize};

/// A message's ROS 2 type (`package/Type`).
pub trait TypeName {
    /// The package (`sensor_msgs`).
    const PACKAGE: &'static str;
    /// The type (`JointState`).
    const TYPE: &'static str;
    /// For ros2-client.
    fn type_name() -> MessageTypeName {
        MessageTypeName::new(Self::PACKAGE, Self::TYPE)
    }
}

macro_rules! message {
    ($ty:ident, $package:literal, $name:literal) => {
        impl Message for $ty {}
        impl TypeName for $ty {
            const PACKAGE: &'static str = $package;
            const TYPE: &'static str = $name;
        }
    };
}

/// `builtin_interfaces/Time`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, `0 ..= 999 999 999`.
    pub nanosec: u32,
}

impl Time {
    /// The time in seconds.
    pub fn seconds(&self) -> f64 {
        f64::from(self.sec) + f64::from(self.nanosec) * 1e-9
    }

    /// A time of `seconds` (≥ 0), to the nanosecond.
    pub fn from_seconds(seconds: f64) -> Time {
        let whole = seconds.floor();
        let nanosec = ((seconds - whole) * 1e9).round().min(999_999_999.0) as u32;
        Time {
            sec: whole as i32,
            nanosec,
        }
    }

    /// Whether the publisher left the stamp unset.
    pub fn is_zero(&self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When.
    pub stamp: Time,
    /// In which frame.
    pub frame_id: String,
}

/// `sensor_msgs/JointState`: a robot's joints by name; `velocity` and `effort` may be empty.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// The joints' names.
    pub name: Vec<String>,
    /// Positions (rad, m).
    pub position: Vec<f64>,
    /// Velocities (rad/s, m/s), or empty.
    pub velocity: Vec<f64>,
    /// Efforts (N m, N), or empty.
    pub effort: Vec<f64>,
}
message!(JointState, "sensor_msgs", "JointState");

/// `std_msgs/MultiArrayDimension`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayDimension {
    /// The dimension's name.
    pub label: String,
    /// Its length.
    pub size: u32,
    /// Its stride.
    pub stride: u32,
}

/// `std_msgs/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MultiArrayLayout {
    /// The dimensions (none: a flat array).
    pub dim: Vec<MultiArrayDimension>,
    /// Where the data starts.
    pub data_offset: u32,
}

/// `std_msgs/Float64MultiArray`: what ros2_control's forward command controllers read.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64MultiArray {
    /// The layout (flat by default).
    pub layout: MultiArrayLayout,
    /// The values.
    pub data: Vec<f64>,
}
message!(Float64MultiArray, "std_msgs", "Float64MultiArray");

impl Float64MultiArray {
    /// A flat array whose one dimension is labelled `label`.
    pub fn labelled(label: &str, data: Vec<f64>) -> Float64MultiArray {
        let size = data.len() as u32;
        Float64MultiArray {
            layout: MultiArrayLayout {
                dim: vec![MultiArrayDimension {
                    label: label.to_string(),
                    size,
                    stride: size,
                }],
                data_offset: 0,
            },
            data,
        }
    }
}

/// `geometry_msgs/Vector3`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Wrench`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    /// Force (N).
    pub force: Vector3,
    /// Torque (N m).
    pub torque: Vector3,
}

/// `geometry_msgs/WrenchStamped`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WrenchStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The wrench.
    pub wrench: Wrench,
}
message!(WrenchStamped, "geometry_msgs", "WrenchStamped");

impl WrenchStamped {
    /// Force then moment, as the workbench orders a wrench.
    pub fn new(stamp: Time, frame_id: &str, w: [f64; 6]) -> WrenchStamped {
        WrenchStamped {
            header: Header {
                stamp,
                frame_id: frame_id.to_string(),
            },
            wrench: Wrench {
                force: Vector3 {
                    x: w[0],
                    y: w[1],
                    z: w[2],
                },
                torque: Vector3 {
                    x: w[3],
                    y: w[4],
                    z: w[5],
                },
            },
        }
    }
}

/// `std_msgs/String`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMsg {
    /// The text.
    pub data: String,
}
message!(StringMsg, "std_msgs", "String");

/// `std_msgs/Float64`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64 {
    /// The value.
    pub data: f64,
}
message!(Float64, "std_msgs", "Float64");

#[cfg(test)]
mod tests {
    use super::Time;

    #[test]
    fn a_time_round_trips_to_the_nanosecond() {
        for s in [0.0, 0.002, 1.5, 12.345678901, 1e6 + 0.999_999_999_4] {
            let t = Time::from_seconds(s);
            assert!(t.nanosec < 1_000_000_000);
            assert!((t.seconds() - s).abs() < 1e-9, "{s} -> {t:?}");
        }
        assert!(Time::default().is_zero());
    }
}
