//! The per-step functions allocate nothing once the model and data exist.

// A counting global allocator needs `unsafe impl GlobalAlloc`.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use nalgebra::{DMatrix, Matrix6xX};
use spg_robot::{
    PinvDamping, RobotData, RobotModel, forward_kinematics, frame_jacobian, gravity_torque,
    jacobian_transpose_pinv, mass_matrix,
};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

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

    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for step in 0..1000 {
        q[step % 7] += 1e-3;
        forward_kinematics(&model, &mut data, &q).unwrap();
        frame_jacobian(&model, &data, tip, &mut jac).unwrap();
        jacobian_transpose_pinv(&jac, PinvDamping::default(), &mut pinv);
        mass_matrix(&model, &mut data, &mut m).unwrap();
        gravity_torque(&model, &mut data, &mut g).unwrap();
    }
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert_eq!(after - before, 0, "allocations in 1000 steps");
    assert!(jac.iter().all(|v| v.is_finite()) && m[(0, 0)] > 0.0);
}
