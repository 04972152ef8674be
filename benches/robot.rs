//! `robot/fk_jacobian`: forward kinematics of the LBR-IV plus the 6 × 7 tool-tip Jacobian.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Matrix6xX;
use spg_robot::{RobotData, RobotModel, forward_kinematics, frame_jacobian};
use std::hint::black_box;

fn fk_jacobian(c: &mut Criterion) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/lbr4/lbr4.urdf");
    let model = RobotModel::from_urdf_file(path, "base_link", "tool_tip").unwrap();
    let mut data = RobotData::new(&model);
    let mut jac = Matrix6xX::zeros(model.dof());
    let tip = model.tip_frame();
    let q = [0.1, 0.6, -0.2, -1.4, 0.3, 0.9, 0.0];
    let mut group = c.benchmark_group("robot");
    group.bench_function("fk_jacobian", |b| {
        b.iter(|| {
            forward_kinematics(&model, &mut data, black_box(&q)).unwrap();
            frame_jacobian(&model, &data, tip, &mut jac).unwrap();
            black_box(&jac);
        })
    });
    group.finish();
}

criterion_group!(benches, fk_jacobian);
criterion_main!(benches);
