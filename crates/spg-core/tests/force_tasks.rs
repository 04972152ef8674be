//! Force tasks against a rigid wall (q held fixed).

mod common;

use common::*;
use nalgebra::Matrix6xX;
use spg_core::{Bounds, Level, SetPointGenerator, Stack, StepOutcome, TankConfig};
use spg_robot::{RobotData, forward_kinematics, frame_jacobian};

const Q_WALL: [f64; 7] = [0.2, 0.6, -0.1, -1.3, 0.1, 0.9, 0.0];

/// The wrench the springs balance, from the statics alone: the least-squares `h` of
/// `Jᵀ h = τ_s`, i.e. the solution of `J Jᵀ h = J τ_s` (by LU, not with the SPG's damped
/// pseudoinverse; away from singularities the two agree).
fn static_wrench(q: &[f64], q_v: &[f64]) -> nalgebra::Vector6<f64> {
    let model = lbr4();
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, q).unwrap();
    let mut j = Matrix6xX::zeros(7);
    frame_jacobian(&model, &data, model.tip_frame(), &mut j).unwrap();
    let tau = nalgebra::DVector::from_iterator(7, (0..7).map(|i| 200.0 * (q_v[i] - q[i])));
    let jjt: nalgebra::Matrix6<f64> = &j * j.transpose();
    let j_tau: nalgebra::Vector6<f64> = &j * tau;
    jjt.lu().solve(&j_tau).expect("away from singularities")
}

#[test]
fn a_wrench_task_against_a_rigid_wall_converges_to_the_commanded_wrench() {
    let model = lbr4();
    let mut config = loose_config(&model);
    config.tank = TankConfig::uniform(7, 2.0, 5.0);
    let force = [0.0, 5.0, -10.0];
    let wrench = wrench_task(
        &model,
        "push",
        &[0, 1, 2],
        Bounds::Equal(constant(&force)),
        30.0,
    );
    let posture = joint_task(
        "posture",
        7,
        &[0, 1, 2, 3, 4, 5, 6],
        Bounds::Equal(constant(&Q_WALL)),
        1.0,
    );
    let levels = vec![
        Level::new("wrench", vec![wrench]),
        Level::new("posture", vec![posture]),
    ];
    let mut spg = SetPointGenerator::new(model, config, Stack { levels }, &Q_WALL).unwrap();
    for k in 0..1500 {
        let r = spg.step(k as f64 * 0.002, &Q_WALL, Some(&[0.0; 7]));
        assert_eq!(r.outcome, StepOutcome::Solved, "step {k}");
    }
    let h = static_wrench(&Q_WALL, spg.q_v());
    for i in 0..3 {
        assert!(
            (h[i] - force[i]).abs() < 0.05,
            "force {i}: {} vs {}",
            h[i],
            force[i]
        );
    }
    let sigma = &spg.report().tasks[0].sigma;
    assert!(
        (sigma[2] + 10.0).abs() < 0.05,
        "the task sees it too: {sigma:?}"
    );
}

#[test]
fn a_torque_limit_level_caps_tau_s_while_a_position_task_pulls_into_the_wall() {
    let model = lbr4();
    let mut config = loose_config(&model);
    config.tank = TankConfig::uniform(7, 2.0, 5.0);
    let cap = 5.0;
    let torque = torque_task(
        "limit",
        7,
        Bounds::Range {
            lower: constant(&[-cap; 7]),
            upper: constant(&[cap; 7]),
        },
        50.0,
    );
    // The virtual tip is pulled 0.3 m down, through the wall that holds q.
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, &Q_WALL).unwrap();
    let p = data.frame_pose(model.tip_frame()).translation.vector;
    let target = [p.x, p.y, p.z - 0.3];
    let position = pose_task(
        &model,
        "down",
        "tool_tip",
        &[0, 1, 2],
        Bounds::Equal(constant(&target)),
        5.0,
    );
    let levels = vec![
        Level::new("torque", vec![torque]),
        Level::new("position", vec![position]),
    ];
    let mut spg = SetPointGenerator::new(model, config, Stack { levels }, &Q_WALL).unwrap();
    let mut peak = 0.0f64;
    for k in 0..2500 {
        let r = spg.step(k as f64 * 0.002, &Q_WALL, Some(&[0.0; 7]));
        assert_eq!(r.outcome, StepOutcome::Solved);
        peak = r.tau_s.iter().fold(peak, |m, t| m.max(t.abs()));
    }
    let tau: Vec<f64> = (0..7).map(|i| 200.0 * (spg.q_v()[i] - Q_WALL[i])).collect();
    let final_peak = tau.iter().fold(0.0f64, |m, t| m.max(t.abs()));
    assert!(peak <= cap + 1e-3, "τ_s peaked at {peak}");
    assert!(
        final_peak > cap - 0.01,
        "the position task loads the springs up to the cap: {tau:?}"
    );
    // The wall stopped the physical tip, the virtual one went as deep as the cap allowed.
    assert!(spg.report().tasks[1].slack.iter().any(|s| s.abs() > 1e-3));
}
