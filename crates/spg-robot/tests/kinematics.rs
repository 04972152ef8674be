//! Forward kinematics and Jacobians against finite differences and known poses.

mod common;

use common::{Rng, lbr4, twisted};
use nalgebra::{DMatrix, Matrix6xX, Vector3};
use spg_robot::{
    Jacobian, PinvDamping, RobotData, RobotModel, forward_kinematics, frame_jacobian,
    jacobian_transpose_pinv,
};

/// Central finite-difference Jacobian of a frame: position, and orientation through the
/// rotation-vector log map of `R(q + h e_j) R(q − h e_j)ᵀ`.
fn numeric_jacobian(model: &RobotModel, frame: spg_robot::FrameId, q: &[f64]) -> Jacobian {
    let h = 1e-6;
    let mut data = RobotData::new(model);
    let mut jac = Matrix6xX::zeros(model.dof());
    for j in 0..model.dof() {
        let mut qp = q.to_vec();
        qp[j] += h;
        forward_kinematics(model, &mut data, &qp).unwrap();
        let plus = *data.frame_pose(frame);
        let mut qm = q.to_vec();
        qm[j] -= h;
        forward_kinematics(model, &mut data, &qm).unwrap();
        let minus = *data.frame_pose(frame);
        let dp = (plus.translation.vector - minus.translation.vector) / (2.0 * h);
        let dr = (plus.rotation * minus.rotation.inverse()).scaled_axis() / (2.0 * h);
        jac.fixed_view_mut::<3, 1>(0, j).copy_from(&dp);
        jac.fixed_view_mut::<3, 1>(3, j).copy_from(&dr);
    }
    jac
}

fn check_jacobians(model: &RobotModel, frames: &[&str], seed: u64, configs: usize) {
    let mut rng = Rng::new(seed);
    let mut data = RobotData::new(model);
    let mut jac = Matrix6xX::zeros(model.dof());
    let mut worst = 0.0f64;
    for _ in 0..configs {
        let q = rng.config(model);
        forward_kinematics(model, &mut data, &q).unwrap();
        for name in frames {
            let frame = model.frame_id(name).unwrap();
            frame_jacobian(model, &data, frame, &mut jac).unwrap();
            let numeric = numeric_jacobian(model, frame, &q);
            worst = worst.max((&jac - numeric).amax());
        }
    }
    assert!(worst < 1e-6, "worst Jacobian error {worst:e}");
}

#[test]
fn lbr4_jacobian_matches_finite_differences() {
    check_jacobians(&lbr4(), &["tool_tip", "flange", "link_4", "link_1"], 1, 150);
}

#[test]
fn twisted_chain_jacobian_matches_finite_differences() {
    // Prismatic and continuous joints, skewed axes, rotated origins, a frame below the tip.
    check_jacobians(&twisted(), &["tip", "camera", "l2b", "l3"], 2, 150);
}

#[test]
fn stretched_lbr4_points_straight_up() {
    let model = lbr4();
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, &[0.0; 7]).unwrap();
    let tip = data.frame_pose(model.tip_frame());
    // 0.3105 (base to A2) + 0.400 + 0.390 + 0.078 (A6 to flange) + 0.100 (tool).
    let height = 0.3105 + 0.400 + 0.390 + 0.078 + 0.100;
    assert!((tip.translation.vector - Vector3::new(0.0, 0.0, height)).norm() < 1e-12);
    assert!(tip.rotation.angle() < 1e-12);
    let flange = data.frame_pose(model.frame_id("flange").unwrap());
    assert!((flange.translation.vector.z - (height - 0.1)).abs() < 1e-12);
}

#[test]
fn lbr4_elbow_at_ninety_degrees_puts_the_forearm_horizontal() {
    // A4 turns about −y: +90° swings the forearm towards −x.
    let model = lbr4();
    let mut data = RobotData::new(&model);
    forward_kinematics(
        &model,
        &mut data,
        &[0.0, 0.0, 0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0],
    )
    .unwrap();
    let tip = data.frame_pose(model.tip_frame()).translation.vector;
    let expected = Vector3::new(-(0.390 + 0.078 + 0.100), 0.0, 0.3105 + 0.400);
    assert!((tip - expected).norm() < 1e-12, "tip {tip}");
}

#[test]
fn fixed_frames_below_the_chain_are_known_and_branches_are_not() {
    let model = twisted();
    assert_eq!(model.dof(), 4);
    let names: Vec<_> = model.joints().iter().map(|j| j.name.as_str()).collect();
    assert_eq!(names, ["j1", "j2", "j3", "j4"]);
    assert!(model.frame_id("camera").is_some());
    assert!(model.frame_id("l2b").is_some());
    assert!(model.frame_id("side_branch").is_none());
    assert_eq!(model.joints()[1].limits.lower, f64::NEG_INFINITY);
    // A frame that does not move: the base's fixed child.
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, &[0.3, -0.2, 0.1, 0.5]).unwrap();
    let mount = data.frame_pose(model.frame_id("base").unwrap());
    assert!((mount.translation.vector - Vector3::new(0.1, -0.2, 0.05)).norm() < 1e-15);
}

#[test]
fn transpose_pinv_is_moore_penrose_away_from_singularities() {
    let model = lbr4();
    let mut rng = Rng::new(3);
    let mut data = RobotData::new(&model);
    let mut jac = Matrix6xX::zeros(7);
    let mut pinv = Matrix6xX::zeros(7);
    let mut checked = 0;
    for _ in 0..200 {
        let q = rng.config(&model);
        forward_kinematics(&model, &mut data, &q).unwrap();
        frame_jacobian(&model, &data, model.tip_frame(), &mut jac).unwrap();
        let info = jacobian_transpose_pinv(&jac, PinvDamping::default(), &mut pinv);
        if info.damped {
            continue;
        }
        checked += 1;
        let jt = DMatrix::from_iterator(7, 6, jac.transpose().iter().copied());
        let reference = jt.pseudo_inverse(1e-12).unwrap();
        let err = (DMatrix::from_iterator(6, 7, pinv.iter().copied()) - reference).amax();
        assert!(err < 1e-8, "pinv differs by {err:e}");
        // And it inverts Jᵀ on wrenches: J⁺ᵀ Jᵀ h = h for a full-rank J.
        let h = nalgebra::Vector6::new(1.0, -2.0, 3.0, 0.1, -0.2, 0.3);
        let back = &pinv * (jac.transpose() * h);
        assert!((back - h).norm() < 1e-8);
    }
    assert!(checked > 150, "only {checked} undamped configurations");
}

#[test]
fn transpose_pinv_stays_bounded_at_the_stretched_singularity() {
    let model = lbr4();
    let mut data = RobotData::new(&model);
    let mut jac = Matrix6xX::zeros(7);
    let mut pinv = Matrix6xX::zeros(7);
    let damping = PinvDamping::default();
    for eps in [0.0, 1e-6, 1e-3, 1e-2] {
        forward_kinematics(&model, &mut data, &[0.0, eps, 0.0, eps, 0.0, eps, 0.0]).unwrap();
        frame_jacobian(&model, &data, model.tip_frame(), &mut jac).unwrap();
        let info = jacobian_transpose_pinv(&jac, damping, &mut pinv);
        assert!(info.damped, "stretched arm is singular");
        assert!(pinv.iter().all(|v| v.is_finite()));
        // Each direction's gain is at most 1/ε; a 7-column map of unit torques stays bounded.
        let gain = pinv.clone().svd(false, false).singular_values.max();
        assert!(gain <= 1.0 / damping.threshold + 1e-9, "gain {gain}");
    }
}

#[test]
fn wrong_joint_vectors_are_errors() {
    let model = lbr4();
    let mut data = RobotData::new(&model);
    let err = forward_kinematics(&model, &mut data, &[0.0; 6]).unwrap_err();
    assert!(
        err.to_string().contains("expected 7 values, got 6"),
        "{err}"
    );
    let err = forward_kinematics(&model, &mut data, &[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert!(err.to_string().contains("value 1 is not finite"), "{err}");
    let mut jac = Matrix6xX::zeros(5);
    assert!(frame_jacobian(&model, &data, model.tip_frame(), &mut jac).is_err());
}
