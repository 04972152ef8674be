//! Heap allocations of an SPG step: every buffer is allocated when the SPG is built (Clarabel's
//! only on its first solve); a step with the default active-set solver allocates nothing.

// A counting global allocator needs `unsafe impl GlobalAlloc`.
#![allow(unsafe_code)]

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::*;
use nalgebra::Isometry3;
use spg_core::task::{distance, wrench};
use spg_core::{
    Bounds, Environment, FunctionSpec, Level, Obstacle, SetPointGenerator, Stack, StepOutcome,
    TaskSpec,
};
use spg_robot::Geometry;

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
fn a_step_allocates_nothing() {
    let model = lbr4();
    let q0 = [0.2, 0.6, -0.1, -1.3, 0.1, 0.9, 0.0];
    let levels = vec![
        torque_limits(50.0, 10.0),
        Level::new(
            "wrench",
            vec![wrench_task(
                &model,
                "wrench",
                &[0, 1, 2],
                Bounds::Equal(constant(&[0.0, 0.0, -5.0])),
                10.0,
            )],
        ),
        Level::new(
            "pose",
            vec![pose_task(
                &model,
                "pose",
                "tool_tip",
                &[3, 4, 5],
                Bounds::Equal(constant(&[0.0; 3])),
                5.0,
            )],
        ),
    ];
    let mut levels = levels;
    // The dynamically consistent wrench estimate and a distance task (separated and overlapping
    // obstacles) allocate nothing either.
    let dynamic = wrench::Spec {
        axes: axes(&[3, 4]),
        pseudoinverse: wrench::Pseudoinverse::DynamicallyConsistent,
        ..wrench::Spec::default()
    };
    let clearance = |name: &str, obstacle: &str| {
        TaskSpec::new(
            name,
            FunctionSpec::Distance(distance::Spec {
                frame: Some("tool".into()),
                obstacle: obstacle.into(),
                ..distance::Spec::default()
            }),
            Bounds::Lower(constant(&[0.01])),
        )
    };
    levels.push(Level::new(
        "more",
        vec![
            TaskSpec::new(
                "dynamic",
                FunctionSpec::Wrench(dynamic),
                Bounds::Equal(constant(&[0.0; 2])),
            ),
            clearance("apart", "far"),
            clearance("overlapping", "near"),
        ],
    ));
    let ball = |name: &str, z: f64| Obstacle {
        name: name.into(),
        geometry: Geometry::Sphere { radius: 0.1 },
        pose: Isometry3::translation(0.5, 0.0, z),
    };
    let mut data = spg_robot::RobotData::new(&model);
    spg_robot::forward_kinematics(&model, &mut data, &q0).unwrap();
    let tool = data
        .frame_pose(model.frame_id("tool").unwrap())
        .translation
        .vector;
    let mut near = ball("near", 0.0);
    near.pose = Isometry3::translation(tool.x, tool.y, tool.z);
    let environment = Environment {
        obstacles: vec![ball("far", -0.5), near],
    };
    let config = loose_config(&model);
    let mut spg =
        SetPointGenerator::with_environment(model, config, Stack { levels }, &environment, &q0)
            .unwrap();
    for k in 0..10 {
        spg.step(k as f64 * 0.002, &q0, Some(&[0.0; 7]));
    }
    let tasks = &spg.report().tasks;
    assert!(tasks[4].sigma[0] > 0.0, "apart: {:?}", tasks[4].sigma);
    assert!(tasks[5].sigma[0] < 0.0, "overlapping: {:?}", tasks[5].sigma);
    let steps = 100;
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    for k in 10..10 + steps {
        let r = spg.step(k as f64 * 0.002, &q0, Some(&[0.0; 7]));
        assert_eq!(r.outcome, StepOutcome::Solved);
    }
    let per_step = (ALLOCATIONS.load(Ordering::SeqCst) - before) as f64 / steps as f64;
    assert_eq!(per_step, 0.0, "{per_step} allocations per step");
    eprintln!("allocations per step: {per_step}");
}
