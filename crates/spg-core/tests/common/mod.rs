//! Test robots and stacks for the SPG tests.
#![allow(dead_code)]

use spg_core::qp::Rows;
use spg_core::task::RowKind;
use spg_core::task::spec::{Axis, JointRows};
use spg_core::task::{cartesian_pose, wrench};
use spg_core::{
    Bounds, FunctionSpec, JointLimitConfig, SolverConfig, SpgConfig, TankConfig, TaskSpec,
    Trajectory,
};
use spg_robot::RobotModel;

/// A planar chain of `n` revolute joints about z, 0.5 m links along x, 1 kg each.
pub fn planar(n: usize) -> RobotModel {
    planar_chain(n, true)
}

/// [`planar`] without any `<inertial>`: kinematics only (no mass matrix, no gravity).
pub fn planar_without_inertials(n: usize) -> RobotModel {
    planar_chain(n, false)
}

fn planar_chain(n: usize, inertials: bool) -> RobotModel {
    let mut s = String::from("<robot name='planar'><link name='base'/>");
    let mut parent = "base".to_string();
    for i in 0..n {
        let link = format!("l{i}");
        let inertial = if inertials {
            "<inertial><origin xyz='0.25 0 0'/><mass value='1'/>\
             <inertia ixx='0.001' ixy='0' ixz='0' iyy='0.02' iyz='0' izz='0.02'/></inertial>"
        } else {
            ""
        };
        s += &format!(
            "<link name='{link}'>{inertial}</link>\
             <joint name='j{i}' type='revolute'><parent link='{parent}'/><child link='{link}'/>\
             <origin xyz='{x} 0 0'/><axis xyz='0 0 1'/>\
             <limit lower='-2.5' upper='2.5' velocity='2' effort='100'/></joint>",
            x = if i == 0 { 0.0 } else { 0.5 }
        );
        parent = link;
    }
    s += &format!(
        "<link name='tip'/><joint name='tip_joint' type='fixed'><parent link='{parent}'/>\
         <child link='tip'/><origin xyz='0.5 0 0'/></joint></robot>"
    );
    RobotModel::from_urdf_str(&s, "base", "tip").unwrap()
}

pub fn lbr4() -> RobotModel {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/lbr4/lbr4.urdf");
    RobotModel::from_urdf_file(path, "base_link", "tool_tip").unwrap()
}

/// Settings in which neither the limits nor the tank interfere.
pub fn loose_config(model: &RobotModel) -> SpgConfig {
    let n = model.dof();
    SpgConfig {
        dt: 0.002,
        rho: 0.01,
        stiffness: vec![200.0; n],
        damping: vec![10.0; n],
        limits: JointLimitConfig {
            lower: vec![-10.0; n],
            upper: vec![10.0; n],
            velocity: vec![f64::INFINITY; n],
            acceleration: vec![f64::INFINITY; n],
        },
        tank: TankConfig {
            enabled: false,
            ..TankConfig::uniform(n, 1e6, 1e6)
        },
        solver: SolverConfig {
            hold_tolerance: 1e-7,
            ..SolverConfig::default()
        },
        friction: Default::default(),
    }
}

/// [`loose_config`] with the model's position and velocity limits and `a_M` = 20 rad/s².
pub fn limited_config(model: &RobotModel) -> SpgConfig {
    SpgConfig {
        limits: JointLimitConfig::from_model(model, 20.0),
        ..loose_config(model)
    }
}

/// A level `torque` holding every joint torque of a 7-joint arm within ±`limit`.
pub fn torque_limits(limit: f64, gain: f64) -> spg_core::Level {
    let bounds = Bounds::Range {
        lower: constant(&[-limit; 7]),
        upper: constant(&[limit; 7]),
    };
    spg_core::Level::new("torque", vec![torque_task("torque", 7, bounds, gain)])
}

pub fn constant(v: &[f64]) -> Trajectory {
    Trajectory::Constant(v.to_vec())
}

pub fn joint_task(name: &str, _n: usize, rows: &[usize], bounds: Bounds, gain: f64) -> TaskSpec {
    TaskSpec::new(
        name,
        FunctionSpec::JointPosition(JointRows::joints(rows)),
        bounds,
    )
    .with_gain(vec![gain])
}

pub fn torque_task(name: &str, _n: usize, bounds: Bounds, gain: f64) -> TaskSpec {
    TaskSpec::new(
        name,
        FunctionSpec::JointTorque(JointRows::default()),
        bounds,
    )
    .with_gain(vec![gain])
}

/// The axes with these row indices (0–2 translation, 3–5 rotation).
pub fn axes(rows: &[usize]) -> Option<Vec<Axis>> {
    Some(rows.iter().map(|&r| Axis::ALL[r]).collect())
}

pub fn wrench_task(
    _model: &RobotModel,
    name: &str,
    rows: &[usize],
    bounds: Bounds,
    gain: f64,
) -> TaskSpec {
    let f = FunctionSpec::Wrench(wrench::Spec {
        frame: Some("tool_tip".into()),
        axes: axes(rows),
        ..wrench::Spec::default()
    });
    TaskSpec::new(name, f, bounds).with_gain(vec![gain])
}

pub fn pose_task(
    _model: &RobotModel,
    name: &str,
    frame: &str,
    rows: &[usize],
    bounds: Bounds,
    gain: f64,
) -> TaskSpec {
    let f = FunctionSpec::CartesianPose(cartesian_pose::Spec {
        frame: Some(frame.into()),
        axes: axes(rows),
        ..cartesian_pose::Spec::default()
    });
    TaskSpec::new(name, f, bounds).with_gain(vec![gain])
}

/// SplitMix64: a small deterministic generator.
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

/// A random row kind, each of the four equally likely.
pub fn row_kind(rng: &mut Rng) -> RowKind {
    [
        RowKind::Equality,
        RowKind::Range,
        RowKind::LowerOnly,
        RowKind::UpperOnly,
    ][rng.below(4)]
}

/// Bounds for the held rows `0..h` of a random level: at what `feasible` achieves, some with a
/// slack (their level missed them), as a solved level leaves them.
pub fn hold_rows_around(rng: &mut Rng, rows: &mut Rows, h: usize, feasible: &[f64]) {
    for r in 0..h {
        let v = rows.value(r, feasible);
        let slack = if rng.chance(0.4) {
            rng.range(-1.0, 1.0) * (1.0 + v.abs())
        } else {
            0.0
        };
        let width = rng.range(0.0, 1.0) * (1.0 + v.abs());
        let (lower, upper) = match rows.kinds[r] {
            RowKind::Equality => (v - slack, v - slack),
            RowKind::Range if slack > 0.0 => (v - slack - width, v - slack),
            RowKind::Range if slack < 0.0 => (v - slack, v - slack + width),
            RowKind::Range => (v - width, v + width),
            // A missed one-sided row lies beyond its bound; a met one inside it.
            RowKind::LowerOnly if slack < 0.0 => (v - slack, f64::INFINITY),
            RowKind::LowerOnly => (v - width, f64::INFINITY),
            RowKind::UpperOnly if slack > 0.0 => (f64::NEG_INFINITY, v - slack),
            RowKind::UpperOnly => (f64::NEG_INFINITY, v + width),
        };
        rows.lower[r] = if rows.kinds[r].has_lower() {
            lower
        } else {
            f64::NEG_INFINITY
        };
        rows.upper[r] = if rows.kinds[r].has_upper() {
            upper
        } else {
            f64::INFINITY
        };
        let clamped = v.max(rows.lower[r]).min(rows.upper[r]);
        rows.slack[r] = v - clamped;
        rows.scale[r] = 1.0 + v.abs();
    }
}

/// Bounds for the own rows of a random level: targets anywhere (often unreachable), some rows
/// duplicated with another target.
pub fn own_row_bounds(rng: &mut Rng, rows: &mut Rows, own: std::ops::Range<usize>) {
    let n = rows.a.ncols();
    for r in own.clone() {
        if r > own.start && rng.chance(0.15) {
            // Contradicts the row before it.
            for j in 0..n {
                rows.a[(r, j)] = rows.a[(r - 1, j)];
            }
        }
        let norm: f64 = (0..n).map(|j| rows.a[(r, j)].abs()).sum::<f64>().max(1.0);
        let centre = norm * rng.range(-2.0, 2.0);
        let width = if rng.chance(0.2) {
            0.0
        } else {
            norm * rng.range(0.0, 1.0)
        };
        let (lower, upper) = match rows.kinds[r] {
            RowKind::Equality => (centre, centre),
            RowKind::Range => (centre - width, centre + width),
            RowKind::LowerOnly => (centre, f64::INFINITY),
            RowKind::UpperOnly => (f64::NEG_INFINITY, centre),
        };
        rows.lower[r] = lower;
        rows.upper[r] = upper;
    }
}

/// Moves the own rows' data a little, as one SPG step to the next does.
pub fn drift_own_rows(rng: &mut Rng, rows: &mut Rows, own: std::ops::Range<usize>) {
    let n = rows.a.ncols();
    for r in own {
        for j in 0..n {
            rows.a[(r, j)] *= 1.0 + 1e-3 * rng.range(-1.0, 1.0);
        }
        let shift = 1e-2 * rng.range(-1.0, 1.0) * (1.0 + rows.lower[r].abs().min(1e3));
        if rows.lower[r].is_finite() {
            rows.lower[r] += shift;
        }
        if rows.upper[r].is_finite() {
            rows.upper[r] += shift;
        }
    }
}

/// A random level's `count` rows over `n` joints: their kinds first, then each row drawn by
/// `row` from the rows drawn before it.
pub fn random_rows(
    rng: &mut Rng,
    n: usize,
    count: usize,
    mut row: impl FnMut(&mut Rng, &[Vec<f64>]) -> Vec<f64>,
) -> Rows {
    let kinds: Vec<RowKind> = (0..count).map(|_| row_kind(rng)).collect();
    let mut rows = Rows::new(kinds, n);
    let mut previous: Vec<Vec<f64>> = Vec::new();
    for r in 0..count {
        let a = row(rng, &previous);
        for (j, v) in a.iter().enumerate() {
            rows.a[(r, j)] = *v;
        }
        previous.push(a);
    }
    rows
}

/// A Jacobian-like row of a random level, scaled like a joint (×1), a torque (×200, K) or a
/// wrench row (×600, J⁺ᵀK): with probability `odd` each a combination of earlier rows
/// (rank-deficient) or an earlier row perturbed by the relative amount `apart` draws (nearly
/// parallel); else a single joint 20 % of the time, or dense.
pub fn random_row(
    rng: &mut Rng,
    n: usize,
    previous: &[Vec<f64>],
    odd: f64,
    apart: impl Fn(&mut Rng) -> f64,
) -> Vec<f64> {
    let scale = [1.0, 200.0, 600.0][rng.below(3)];
    if !previous.is_empty() && rng.chance(odd) {
        let a = &previous[rng.below(previous.len())];
        let b = &previous[rng.below(previous.len())];
        let (x, y) = (rng.range(-1.0, 1.0), rng.range(-1.0, 1.0));
        return (0..n).map(|j| x * a[j] + y * b[j]).collect();
    }
    if !previous.is_empty() && rng.chance(odd) {
        let a = &previous[rng.below(previous.len())];
        let e = apart(rng);
        return a
            .iter()
            .map(|v| v * (1.0 + e * rng.range(-1.0, 1.0)))
            .collect();
    }
    if rng.chance(0.2) {
        let mut r = vec![0.0; n];
        r[rng.below(n)] = scale;
        return r;
    }
    (0..n).map(|_| scale * rng.range(-1.0, 1.0)).collect()
}
