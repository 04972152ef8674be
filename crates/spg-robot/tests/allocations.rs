//! The per-step functions allocate nothing once the model and data exist.

use nalgebra::{DMatrix, Matrix6xX};
use spg_alloc_count::{Counting, allocations_during};
use spg_robot::{
    PinvDamping, RobotData, RobotModel, forward_kinematics, frame_jacobian, gravity_torque,
    jacobian_transpose_pinv, mass_matrix,
};

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn kinematics_and_dynamics_allocate_nothing_per_step() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/lbr4/lbr4.urdf");
    let model = RobotModel::from_urdf_file(path, "base_link", "tool_tip").unwrap();
    let mut data = RobotData::new(&model);
    let mut jac = Matrix6xX::zeros(7);
    let mut pinv = Matrix6xX::zeros(7);
    let mut m = DMatrix::zeros(7, 7);
    let mut g = vec![0.0; 7];
    let tip = model.tip_frame();
    let mut q = [0.1, 0.5, -0.3, 1.2, 0.4, -0.7, 0.2];

    let ((), allocations) = allocations_during(|| {
        for step in 0..1000 {
            q[step % 7] += 1e-3;
            forward_kinematics(&model, &mut data, &q).unwrap();
            frame_jacobian(&model, &data, tip, &mut jac).unwrap();
            jacobian_transpose_pinv(&jac, PinvDamping::default(), &mut pinv);
            mass_matrix(&model, &mut data, &mut m).unwrap();
            gravity_torque(&model, &mut data, &mut g).unwrap();
        }
    });
    assert_eq!(allocations, 0, "allocations in 1000 steps");
    assert!(jac.iter().all(|v| v.is_finite()) && m[(0, 0)] > 0.0);
}
