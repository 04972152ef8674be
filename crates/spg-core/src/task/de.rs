//! Reading a task specification from a scene file (the `serde` feature), every value read straight
//! from the format's own map and sequence accessors, so that a wrapper such as
//! `serde_path_to_error` sees every key on the way down and an error names its full path —
//! `levels[2].tasks[0].task_frame_rpy_deg`, `…target.circle.u` — where derived `flatten`ed,
//! tagged and untagged forms would buffer the table and lose it.
//!
//! A task table holds `name`, `type`, that type's keys (see [`FunctionSpec`]) and its dynamics
//! (`target` or `lower`/`upper`, `gain`, `feed_forward`). A key of another task type is refused
//! at that key, as soon as the type is known.

use std::fmt;

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, de::IgnoredAny};

use super::spec::{Axis, Bound, FunctionSpec, Gain, JointRows, TaskSpec};
use super::{cartesian_pose, distance, wrench};
use crate::trajectory::Trajectory;

/// The task types a scene file names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum TaskType {
    JointPosition,
    CartesianPose,
    JointTorque,
    Wrench,
    Distance,
}

impl TaskType {
    fn name(self) -> &'static str {
        match self {
            TaskType::JointPosition => "joint_position",
            TaskType::CartesianPose => "cartesian_pose",
            TaskType::JointTorque => "joint_torque",
            TaskType::Wrench => "wrench",
            TaskType::Distance => "distance",
        }
    }

    /// The function keys this type takes.
    fn keys(self) -> &'static [&'static str] {
        match self {
            TaskType::JointPosition | TaskType::JointTorque => &["joints", "subspace"],
            TaskType::CartesianPose => &[
                "frame",
                "axes",
                "task_frame_rpy_deg",
                "subspace",
                "orientation",
            ],
            TaskType::Wrench => &[
                "frame",
                "axes",
                "task_frame_rpy_deg",
                "subspace",
                "pseudoinverse",
            ],
            TaskType::Distance => &["frame", "obstacle", "robot"],
        }
    }
}

/// The keys every task takes.
const COMMON: &[&str] = &[
    "name",
    "type",
    "target",
    "lower",
    "upper",
    "gain",
    "feed_forward",
    "active",
];

/// The function keys of every task type (each type takes some of them, [`TaskType::keys`]).
const FUNCTION: &[&str] = &[
    "frame",
    "axes",
    "task_frame_rpy_deg",
    "subspace",
    "orientation",
    "pseudoinverse",
    "obstacle",
    "robot",
    "joints",
];

/// The function keys as read, each of the one type it has in every task type.
#[derive(Default)]
struct FunctionKeys {
    frame: Option<String>,
    axes: Option<Vec<Axis>>,
    task_frame_rpy_deg: Option<[f64; 3]>,
    subspace: Option<Vec<Vec<f64>>>,
    orientation: Option<cartesian_pose::OrientationSpec>,
    pseudoinverse: Option<wrench::Pseudoinverse>,
    obstacle: Option<String>,
    robot: Option<distance::Robot>,
    joints: Option<Vec<usize>>,
    /// The function keys read before `type`, for a type that turns out not to take them.
    first: Vec<&'static str>,
}

/// A value that is refused where it stands (so that the error carries its key's path).
struct Refuse(String);

impl<'de> DeserializeSeed<'de> for Refuse {
    type Value = ();
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        // Read the value first so that the format stands at the next key, then refuse it.
        IgnoredAny::deserialize(d)?;
        Err(de::Error::custom(self.0))
    }
}

impl<'de> Deserialize<'de> for TaskSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<TaskSpec, D::Error> {
        d.deserialize_map(TaskVisitor)
    }
}

struct TaskVisitor;

impl<'de> Visitor<'de> for TaskVisitor {
    type Value = TaskSpec;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a task table (name, type, that type's keys, target or lower/upper, gain)")
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<TaskSpec, A::Error> {
        let mut name: Option<String> = None;
        let mut kind: Option<TaskType> = None;
        let (mut target, mut lower, mut upper) = (None, None, None);
        let mut gain: Option<Gain> = None;
        let mut feed_forward: Option<bool> = None;
        let mut active: Option<bool> = None;
        let mut keys = FunctionKeys::default();
        while let Some(key) = map.next_key::<String>()? {
            let Some(&known) = COMMON.iter().chain(FUNCTION).find(|k| **k == key) else {
                map.next_value_seed(Refuse(format!(
                    "unknown key `{key}` in a task table, expected one of {}, {}",
                    list(COMMON),
                    list(FUNCTION)
                )))?;
                continue;
            };
            if !COMMON.contains(&known) {
                if let Some(kind) = kind
                    && !kind.keys().contains(&known)
                {
                    map.next_value_seed(Refuse(not_of_type(known, kind)))?;
                    continue;
                }
                keys.first.push(known);
            }
            match known {
                "name" => name = Some(map.next_value()?),
                "type" => kind = Some(map.next_value()?),
                "target" => target = Some(map.next_value()?),
                "lower" => lower = Some(map.next_value()?),
                "upper" => upper = Some(map.next_value()?),
                "gain" => gain = Some(map.next_value()?),
                "feed_forward" => feed_forward = Some(map.next_value()?),
                "active" => active = Some(map.next_value()?),
                "frame" => keys.frame = Some(map.next_value()?),
                "axes" => keys.axes = Some(map.next_value()?),
                "task_frame_rpy_deg" => {
                    keys.task_frame_rpy_deg = Some(map.next_value::<Fixed<3>>()?.0);
                }
                "subspace" => keys.subspace = Some(map.next_value()?),
                "orientation" => keys.orientation = Some(map.next_value()?),
                "pseudoinverse" => keys.pseudoinverse = Some(map.next_value()?),
                "obstacle" => keys.obstacle = Some(map.next_value()?),
                "robot" => keys.robot = Some(map.next_value()?),
                _ => keys.joints = Some(map.next_value()?),
            }
        }
        let name = name.ok_or_else(|| de::Error::missing_field("name"))?;
        let kind = kind.ok_or_else(|| de::Error::missing_field("type"))?;
        // Keys read before `type` named the task's type.
        if let Some(key) = keys.first.iter().find(|k| !kind.keys().contains(k)) {
            return Err(de::Error::custom(not_of_type(key, kind)));
        }
        let function = match kind {
            TaskType::JointPosition => FunctionSpec::JointPosition(JointRows {
                joints: keys.joints,
                subspace: keys.subspace,
            }),
            TaskType::JointTorque => FunctionSpec::JointTorque(JointRows {
                joints: keys.joints,
                subspace: keys.subspace,
            }),
            TaskType::CartesianPose => FunctionSpec::CartesianPose(cartesian_pose::Spec {
                frame: keys.frame,
                axes: keys.axes,
                task_frame_rpy_deg: keys.task_frame_rpy_deg.unwrap_or_default(),
                subspace: keys.subspace,
                orientation: keys.orientation,
            }),
            TaskType::Wrench => FunctionSpec::Wrench(wrench::Spec {
                frame: keys.frame,
                axes: keys.axes,
                task_frame_rpy_deg: keys.task_frame_rpy_deg.unwrap_or_default(),
                subspace: keys.subspace,
                pseudoinverse: keys.pseudoinverse.unwrap_or_default(),
            }),
            TaskType::Distance => FunctionSpec::Distance(distance::Spec {
                frame: keys.frame,
                obstacle: keys
                    .obstacle
                    .ok_or_else(|| de::Error::missing_field("obstacle"))?,
                robot: keys.robot.unwrap_or_default(),
            }),
        };
        Ok(TaskSpec {
            name,
            function,
            target,
            lower,
            upper,
            gain: gain.unwrap_or_else(Gain::one),
            feed_forward: feed_forward.unwrap_or(true),
            active: active.unwrap_or(true),
        })
    }
}

fn list(keys: &[&str]) -> String {
    keys.iter()
        .map(|k| format!("`{k}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn not_of_type(key: &str, kind: TaskType) -> String {
    format!(
        "`{key}` is not a key of a `{}` task, which takes {} besides {}",
        kind.name(),
        list(kind.keys()),
        list(COMMON)
    )
}

/// Exactly N numbers: a longer list is refused, not cut (a fixed-size array's derived reading
/// stops after N elements, and a format may not check for more).
struct Fixed<const N: usize>([f64; N]);

struct FixedVisitor<const N: usize>;

impl<'de, const N: usize> Visitor<'de> for FixedVisitor<N> {
    type Value = Fixed<N>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "an array of length {N}")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Fixed<N>, A::Error> {
        let mut out = [0.0; N];
        let mut len = 0;
        while let Some(v) = seq.next_element::<f64>()? {
            if len < N {
                out[len] = v;
            }
            len += 1;
        }
        if len == N {
            Ok(Fixed(out))
        } else {
            Err(de::Error::invalid_length(len, &self))
        }
    }
}

impl<'de, const N: usize> Deserialize<'de> for Fixed<N> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Fixed<N>, D::Error> {
        d.deserialize_seq(FixedVisitor::<N>)
    }
}

impl<'de> Deserialize<'de> for Gain {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Gain, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Gain;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a gain: a number, or a list of one number per row")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Gain, E> {
                Ok(Gain::All(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Gain, E> {
                Ok(Gain::All(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Gain, E> {
                Ok(Gain::All(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Gain, A::Error> {
                Vec::deserialize(de::value::SeqAccessDeserializer::new(seq)).map(Gain::Each)
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for Bound {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Bound, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Bound;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(
                    "a bound: a list (one value per row), \"initial\", a ramp, circle or \
                     waypoints table, or `relative` to the initial value",
                )
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Bound, E> {
                if v == "initial" {
                    Ok(Bound::Initial)
                } else {
                    Err(E::custom(format!(
                        "unknown bound '{v}' (a list, \"initial\", or a ramp, circle or \
                         waypoints table)"
                    )))
                }
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Bound, A::Error> {
                TrajectoryVisitor.visit_seq(seq).map(Bound::Given)
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Bound, A::Error> {
                Ok(match trajectory_table(&mut map, true)? {
                    Table::Trajectory(t) => Bound::Given(t),
                    Table::Relative(t) => Bound::Relative(t),
                })
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for Trajectory {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Trajectory, D::Error> {
        d.deserialize_any(TrajectoryVisitor)
    }
}

/// A trajectory's tables, each read field by field.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Ramp {
    from: Vec<f64>,
    to: Vec<f64>,
    t0: f64,
    t1: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Circle {
    center: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    radius: f64,
    frequency: f64,
    #[serde(default)]
    phase_deg: f64,
    #[serde(default)]
    t0: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Waypoints {
    times: Vec<f64>,
    points: Vec<Vec<f64>>,
}

struct TrajectoryVisitor;

impl<'de> Visitor<'de> for TrajectoryVisitor {
    type Value = Trajectory;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a list (a constant), or a one-key table: ramp, circle or waypoints")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Trajectory, A::Error> {
        Vec::deserialize(de::value::SeqAccessDeserializer::new(seq)).map(Trajectory::Constant)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Trajectory, A::Error> {
        match trajectory_table(&mut map, false)? {
            Table::Trajectory(t) | Table::Relative(t) => Ok(t),
        }
    }
}

/// A trajectory table, or (where a bound is read) `{ relative = … }`.
enum Table {
    Trajectory(Trajectory),
    Relative(Trajectory),
}

/// Reads a one-key trajectory table (`ramp`, `circle`, `waypoints`; `relative` too if
/// `relative`).
fn trajectory_table<'de, A: MapAccess<'de>>(
    map: &mut A,
    relative: bool,
) -> Result<Table, A::Error> {
    const KINDS: &[&str] = &["ramp", "circle", "waypoints"];
    let Some(kind) = map.next_key::<String>()? else {
        return Err(de::Error::custom(
            "an empty table: expected one of `ramp`, `circle`, `waypoints`",
        ));
    };
    let trajectory = match kind.as_str() {
        "relative" if relative => {
            let t: Trajectory = map.next_value()?;
            if let Some(extra) = map.next_key::<String>()? {
                map.next_value_seed(Refuse(format!(
                    "a `relative` table has one key, not also `{extra}`"
                )))?;
            }
            return Ok(Table::Relative(t));
        }
        "ramp" => {
            let r: Ramp = map.next_value()?;
            Trajectory::Ramp {
                from: r.from,
                to: r.to,
                t0: r.t0,
                t1: r.t1,
            }
        }
        "circle" => {
            let c: Circle = map.next_value()?;
            Trajectory::Circle {
                center: c.center,
                u: c.u,
                v: c.v,
                radius: c.radius,
                frequency: c.frequency,
                phase: c.phase_deg.to_radians(),
                t0: c.t0,
            }
        }
        "waypoints" => {
            let w: Waypoints = map.next_value()?;
            Trajectory::Waypoints {
                times: w.times,
                points: w.points,
            }
        }
        other => {
            let message = format!(
                "unknown trajectory `{other}`, expected one of {}",
                list(KINDS)
            );
            return match map.next_value_seed(Refuse(message.clone())) {
                Err(e) => Err(e),
                Ok(()) => Err(de::Error::custom(message)),
            };
        }
    };
    if let Some(extra) = map.next_key::<String>()? {
        map.next_value_seed(Refuse(format!(
            "a trajectory table has one key ({}), not also `{extra}`",
            list(KINDS)
        )))?;
    }
    Ok(Table::Trajectory(trajectory))
}

impl<'de> Deserialize<'de> for cartesian_pose::OrientationSpec {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = cartesian_pose::OrientationSpec;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("\"initial\" or a unit quaternion [x, y, z, w]")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
                Ok(cartesian_pose::OrientationSpec::Named(v.to_string()))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Self::Value, A::Error> {
                FixedVisitor::<4>
                    .visit_seq(seq)
                    .map(|f| cartesian_pose::OrientationSpec::Quaternion(f.0))
            }
        }
        d.deserialize_any(V)
    }
}
