//! The task functions against their own definitions, through the SPG's public reports:
//! - finite differences: `σ(q_v + εe_j) − σ(q_v − εe_j) ≈ 2ε SᵀA e_j` for every task type, in a
//!   rotated task frame, with orientation rows far from their reference (the rotation vector's
//!   rate is not the angular velocity there) and the wrench w.r.t. `q_v`;
//! - the compensation `γ(q̇)` with `q̇ ≠ 0`: a task whose target is its current value and whose
//!   gain is 0 asks for `A q̇_v = γ`, i.e. to move with the robot.

mod common;

use common::{axes, lbr4, loose_config};
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use spg_core::task::cartesian_pose::{self, OrientationSpec};
use spg_core::task::spec::JointRows;
use spg_core::task::wrench::{self, Pseudoinverse};
use spg_core::{Bounds, FunctionSpec, Level, SetPointGenerator, Stack, TaskSpec, Trajectory};
use spg_robot::{RobotData, RobotModel, forward_kinematics, frame_jacobian};

const Q: [f64; 7] = [0.3, 0.5, -0.4, -1.4, 0.6, 0.9, -0.2];
const QDOT: [f64; 7] = [0.2, -0.1, 0.3, 0.15, -0.25, 0.05, 0.4];

/// A task frame that is neither the base frame nor a permutation of it (roll, pitch, yaw, rad).
const RPY: [f64; 3] = [0.4, -0.7, 1.1];

fn task_frame() -> Rotation3<f64> {
    Rotation3::from_euler_angles(RPY[0], RPY[1], RPY[2])
}

fn rpy_deg() -> [f64; 3] {
    RPY.map(f64::to_degrees)
}

/// Builds a task of each type; `kind` picks it. Bounds are wide (the values do not matter here).
fn task(_model: &RobotModel, kind: &str) -> TaskSpec {
    let wide = |m: usize| Bounds::Range {
        lower: Trajectory::Constant(vec![-1e3; m]),
        upper: Trajectory::Constant(vec![1e3; m]),
    };
    let wrench = |pseudoinverse| {
        FunctionSpec::Wrench(wrench::Spec {
            axes: axes(&[0, 1, 2, 3, 5]),
            task_frame_rpy_deg: rpy_deg(),
            pseudoinverse,
            ..wrench::Spec::default()
        })
    };
    match kind {
        "joint_position" => TaskSpec::new(
            kind,
            FunctionSpec::JointPosition(JointRows::joints(&[0, 3, 6])),
            wide(3),
        ),
        "joint_torque" => TaskSpec::new(
            kind,
            FunctionSpec::JointTorque(JointRows::joints(&[1, 2, 4, 5])),
            wide(4),
        ),
        "cartesian_pose" => {
            // A reference 0.9 rad away from the frame's orientation at Q.
            let r = UnitQuaternion::from_scaled_axis(Vector3::new(0.5, -0.6, 0.4));
            let f = FunctionSpec::CartesianPose(cartesian_pose::Spec {
                task_frame_rpy_deg: rpy_deg(),
                orientation: Some(OrientationSpec::Quaternion([r.i, r.j, r.k, r.w])),
                ..cartesian_pose::Spec::default()
            });
            TaskSpec::new(kind, f, wide(6))
        }
        "wrench" => TaskSpec::new(kind, wrench(Pseudoinverse::MoorePenrose), wide(5)),
        "wrench_dynamically_consistent" => {
            TaskSpec::new(kind, wrench(Pseudoinverse::DynamicallyConsistent), wide(5))
        }
        _ => unreachable!(),
    }
}

/// σ and SᵀA of the task `kind` at set-point `q_v`, measured `q`.
fn evaluate(model: &RobotModel, kind: &str, q_v: &[f64]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let stack = Stack {
        levels: vec![Level::new("only", vec![task(model, kind)])],
    };
    let mut spg = SetPointGenerator::new(model.clone(), loose_config(model), stack, q_v).unwrap();
    let sigma = spg.step(0.0, &Q, Some(&QDOT)).tasks[0].sigma.clone();
    let p = spg.level_problem(0);
    let a = p
        .own_rows()
        .map(|r| (0..model.dof()).map(|j| p.a(r, j)).collect())
        .collect();
    (sigma, a)
}

#[test]
fn every_task_jacobian_is_the_derivative_of_its_value() {
    let model = lbr4();
    let q_v: Vec<f64> = Q.iter().zip(&QDOT).map(|(q, v)| q + 0.05 * v).collect();
    let eps = 1e-6;
    for kind in [
        "joint_position",
        "joint_torque",
        "cartesian_pose",
        "wrench",
        "wrench_dynamically_consistent",
    ] {
        let (sigma, a) = evaluate(&model, kind, &q_v);
        let scale = a.iter().flatten().fold(1.0_f64, |m, v| m.max(v.abs()));
        for j in 0..7 {
            let mut plus = q_v.clone();
            let mut minus = q_v.clone();
            plus[j] += eps;
            minus[j] -= eps;
            let (sp, _) = evaluate(&model, kind, &plus);
            let (sm, _) = evaluate(&model, kind, &minus);
            for (r, row) in a.iter().enumerate() {
                let fd = (sp[r] - sm[r]) / (2.0 * eps);
                assert!(
                    (fd - row[j]).abs() <= 1e-6 * scale,
                    "{kind}: row {r}, joint {j}: finite difference {fd}, A = {} (σ = {})",
                    row[j],
                    sigma[r]
                );
            }
        }
    }
}

#[test]
fn orientation_rows_far_from_the_reference_are_not_the_angular_velocity() {
    // The test above would also pass with A = J_ω if the error were small; make sure this case
    // is far enough from the reference for the difference to show.
    let model = lbr4();
    let (sigma, a) = evaluate(&model, "cartesian_pose", &Q);
    let phi = Vector3::new(sigma[3], sigma[4], sigma[5]);
    assert!(phi.norm() > 0.5, "{phi}");
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, &Q).unwrap();
    let mut j = nalgebra::Matrix6xX::zeros(7);
    frame_jacobian(&model, &data, model.frame_id("tool_tip").unwrap(), &mut j).unwrap();
    let r = task_frame().into_inner();
    let omega_rows = r.transpose() * j.fixed_rows::<3>(3);
    let mut largest = 0.0_f64;
    for row in 0..3 {
        for c in 0..7 {
            largest = largest.max((a[3 + row][c] - omega_rows[(row, c)]).abs());
        }
    }
    assert!(largest > 0.05, "A differs from J_ω by only {largest}");
}

/// The level's solution for one task with target = its current value and gain 0.
fn follow(model: &RobotModel, task: TaskSpec, q_v: &[f64]) -> Vec<f64> {
    let stack = Stack {
        levels: vec![Level::new("only", vec![task])],
    };
    let mut spg = SetPointGenerator::new(model.clone(), loose_config(model), stack, q_v).unwrap();
    spg.step(0.0, &Q, Some(&QDOT)).qdot_v.clone()
}

#[test]
fn a_torque_task_at_its_target_with_no_gain_follows_the_measured_velocity() {
    let model = lbr4();
    let k = 200.0;
    let rho = loose_config(&model).rho;
    let q_v: Vec<f64> = Q.iter().map(|q| q + 0.01).collect();
    let tau: Vec<f64> = q_v.iter().zip(&Q).map(|(v, q)| k * (v - q)).collect();
    let t = TaskSpec::new(
        "torque",
        FunctionSpec::JointTorque(JointRows::default()),
        Bounds::Equal(Trajectory::Constant(tau)),
    )
    .with_gain(vec![0.0]);
    let qdot_v = follow(&model, t, &q_v);
    // min ½(K(q̇_v − q̇))² + ½ρ q̇_v² per joint: q̇_v = K² q̇ / (K² + ρ).
    for i in 0..7 {
        let expected = k * k * QDOT[i] / (k * k + rho);
        assert!(
            (qdot_v[i] - expected).abs() <= 1e-9 * (1.0 + expected.abs()),
            "joint {i}: {} vs {expected}",
            qdot_v[i]
        );
        assert!((qdot_v[i] - QDOT[i]).abs() > 0.0, "ρ must show");
    }
}

#[test]
fn a_wrench_task_at_its_target_with_no_gain_keeps_the_wrench() {
    let model = lbr4();
    let q_v: Vec<f64> = Q.iter().zip(&QDOT).map(|(q, v)| q + 0.02 * v).collect();
    // The current h_s, as the SPG sees it, is the target.
    let probe = Stack {
        levels: vec![Level::new(
            "only",
            vec![
                TaskSpec::new(
                    "wrench",
                    FunctionSpec::Wrench(wrench::Spec::default()),
                    Bounds::Lower(Trajectory::Constant(vec![-1e6; 6])),
                )
                .with_gain(vec![0.0]),
            ],
        )],
    };
    let mut spg = SetPointGenerator::new(model.clone(), loose_config(&model), probe, &q_v).unwrap();
    let h_s = spg.step(0.0, &Q, Some(&QDOT)).tasks[0].sigma.clone();
    let t = TaskSpec::new(
        "wrench",
        FunctionSpec::Wrench(wrench::Spec::default()),
        Bounds::Equal(Trajectory::Constant(h_s)),
    )
    .with_gain(vec![0.0]);
    let qdot_v = follow(&model, t, &q_v);
    // J⁺ᵀK(q̇_v − q̇) = 0 ⟺ J K (q̇_v − q̇) = 0 (J⁺ᵀ and J have the same null space): checked
    // with J from the kinematics, not with the SPG's pseudoinverse.
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, &Q).unwrap();
    let mut j = nalgebra::Matrix6xX::zeros(7);
    frame_jacobian(&model, &data, model.frame_id("tool_tip").unwrap(), &mut j).unwrap();
    let k = 200.0;
    let diff = nalgebra::DVector::from_iterator(7, (0..7).map(|i| k * (qdot_v[i] - QDOT[i])));
    let moving = nalgebra::DVector::from_iterator(7, (0..7).map(|i| k * QDOT[i]));
    let residual = (&j * diff).norm();
    let reference = (&j * moving).norm();
    assert!(reference > 1.0, "the robot moves: {reference}");
    assert!(
        residual <= 1e-4 * reference,
        "J K (q̇_v − q̇) = {residual} against J K q̇ = {reference}"
    );
}
