//! The distance task: its value against closed-form distances, its Jacobian against finite
//! differences (rotated boxes, cylinders, spheres; apart and overlapping), and what a wrong
//! specification is told.

mod common;

use common::{lbr4, loose_config};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use spg_core::task::distance;
use spg_core::{
    Bounds, Environment, FunctionSpec, Level, Obstacle, SetPointGenerator, Stack, TaskSpec,
    Trajectory,
};
use spg_robot::{Geometry, RobotData, RobotModel, forward_kinematics};

/// Tool pointing down, tip near (0.465, 0, 0.233).
const Q: [f64; 7] = [0.0, 0.45, 0.0, -1.85, 0.0, 0.8416, 0.0];

fn obstacle(name: &str, geometry: Geometry, position: [f64; 3], rpy: [f64; 3]) -> Obstacle {
    Obstacle {
        name: name.into(),
        geometry,
        pose: Isometry3::from_parts(
            Translation3::new(position[0], position[1], position[2]),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        ),
    }
}

fn distance_task(frame: &str, obstacle: &str) -> TaskSpec {
    TaskSpec::new(
        "clearance",
        FunctionSpec::Distance(distance::Spec {
            frame: Some(frame.into()),
            obstacle: obstacle.into(),
            ..distance::Spec::default()
        }),
        Bounds::Lower(Trajectory::Constant(vec![-10.0])),
    )
}

/// σ and A of the distance task at `q_v` (measured q = q_v).
fn evaluate(
    model: &RobotModel,
    env: &Environment,
    task: &TaskSpec,
    q_v: &[f64],
) -> (f64, Vec<f64>) {
    let stack = Stack {
        levels: vec![Level::new("only", vec![task.clone()])],
    };
    let mut spg =
        SetPointGenerator::with_environment(model.clone(), loose_config(model), stack, env, q_v)
            .unwrap();
    let sigma = spg.step(0.0, q_v, Some(&[0.0; 7])).tasks[0].sigma[0];
    let p = spg.level_problem(0);
    let a = (0..model.dof()).map(|j| p.a(0, j)).collect();
    (sigma, a)
}

fn tip_sphere_centre(model: &RobotModel, q: &[f64]) -> Vector3<f64> {
    let mut data = RobotData::new(model);
    forward_kinematics(model, &mut data, q).unwrap();
    let tool = model.frame_id("tool").unwrap();
    let c = model
        .collisions()
        .iter()
        .find(|c| c.frame == tool && matches!(c.geometry, Geometry::Sphere { .. }))
        .unwrap();
    (data.frame_pose(tool) * c.origin).translation.vector
}

#[test]
fn the_distance_of_the_tool_sphere_from_a_ball_is_the_gap_between_them() {
    let model = lbr4();
    let centre = tip_sphere_centre(&model, &Q);
    // A ball 5 cm straight below the tip sphere's centre (radii 0.015 and 0.02): gap 0.015 m.
    let ball = obstacle(
        "ball",
        Geometry::Sphere { radius: 0.02 },
        [centre.x, centre.y, centre.z - 0.05],
        [0.0; 3],
    );
    let env = Environment {
        obstacles: vec![ball],
    };
    let (d, _) = evaluate(&model, &env, &distance_task("tool", "ball"), &Q);
    assert!((d - 0.015).abs() < 1e-9, "d = {d}");
    // Overlapping by 5 mm: minus the depth.
    let ball = obstacle(
        "ball",
        Geometry::Sphere { radius: 0.02 },
        [centre.x, centre.y, centre.z - 0.03],
        [0.0; 3],
    );
    let env = Environment {
        obstacles: vec![ball],
    };
    let (d, _) = evaluate(&model, &env, &distance_task("tool", "ball"), &Q);
    assert!((d + 0.005).abs() < 1e-9, "d = {d}");
}

#[test]
fn boxes_cylinders_and_capsules_have_the_sizes_the_obstacle_gives() {
    let model = lbr4();
    let c = tip_sphere_centre(&model, &Q);
    // The tool sphere (radius 0.015) above or beside each obstacle's face, end or side at a
    // known gap; the tool's shaft is farther away.
    let r = 0.015;
    let half_pi = std::f64::consts::FRAC_PI_2;
    let cases = [
        // A box's top face (half height 0.05).
        (
            obstacle(
                "box below",
                Geometry::Box {
                    size: Vector3::new(0.2, 0.3, 0.1),
                },
                [c.x, c.y, c.z - r - 0.02 - 0.05],
                [0.0; 3],
            ),
            0.02,
        ),
        // A box's side face (half width 0.05 along x).
        (
            obstacle(
                "box beside",
                Geometry::Box {
                    size: Vector3::new(0.1, 0.3, 0.3),
                },
                [c.x + r + 0.03 + 0.05, c.y, c.z],
                [0.0; 3],
            ),
            0.03,
        ),
        // A cylinder's end face: its axis is z (half length 0.1).
        (
            obstacle(
                "cylinder end",
                Geometry::Cylinder {
                    radius: 0.04,
                    length: 0.2,
                },
                [c.x, c.y, c.z - r - 0.01 - 0.1],
                [0.0; 3],
            ),
            0.01,
        ),
        // A cylinder turned to lie along x: its side (radius 0.04) below.
        (
            obstacle(
                "cylinder side",
                Geometry::Cylinder {
                    radius: 0.04,
                    length: 0.3,
                },
                [c.x, c.y, c.z - r - 0.025 - 0.04],
                [0.0, half_pi, 0.0],
            ),
            0.025,
        ),
        // A capsule along z: its end cap's top at half length 0.05 + radius 0.02.
        (
            obstacle(
                "capsule",
                Geometry::Capsule {
                    radius: 0.02,
                    length: 0.1,
                },
                [c.x, c.y, c.z - r - 0.015 - 0.07],
                [0.0; 3],
            ),
            0.015,
        ),
    ];
    for (o, gap) in cases {
        let name = o.name.clone();
        let env = Environment { obstacles: vec![o] };
        let (d, _) = evaluate(&model, &env, &distance_task("tool", &name), &Q);
        assert!((d - gap).abs() < 1e-9, "{name}: d = {d}, gap {gap}");
    }
}

/// An environment of one ball, "ball", away from the arm.
fn a_ball() -> Environment {
    Environment {
        obstacles: vec![obstacle(
            "ball",
            Geometry::Sphere { radius: 0.02 },
            [0.5, 0.0, 0.0],
            [0.0; 3],
        )],
    }
}

#[test]
fn a_distance_task_says_which_link_it_measures() {
    let model = lbr4();
    let env = a_ball();
    let stack = Stack {
        levels: vec![Level::new("only", vec![distance_task("tool", "ball")])],
    };
    let spg =
        SetPointGenerator::with_environment(model.clone(), loose_config(&model), stack, &env, &Q)
            .unwrap();
    assert_eq!(spg.tasks().next().unwrap().frame(), model.frame_id("tool"));
}

#[test]
fn the_distance_jacobian_is_the_derivative_of_the_distance() {
    let model = lbr4();
    let centre = tip_sphere_centre(&model, &Q);
    let cases = [
        // A box rotated about all three axes, below and beside the tool.
        obstacle(
            "box",
            Geometry::Box {
                size: Vector3::new(0.1, 0.06, 0.04),
            },
            [centre.x + 0.03, centre.y - 0.02, centre.z - 0.07],
            [0.3, -0.4, 0.7],
        ),
        // A tilted cylinder beside the tool's shaft.
        obstacle(
            "cylinder",
            Geometry::Cylinder {
                radius: 0.03,
                length: 0.2,
            },
            [centre.x, centre.y + 0.08, centre.z + 0.05],
            [0.5, 0.2, 0.0],
        ),
        obstacle(
            "sphere",
            Geometry::Sphere { radius: 0.05 },
            [centre.x - 0.09, centre.y, centre.z],
            [0.0; 3],
        ),
        // Overlapping: the tool sphere 4 mm deep in a box face.
        obstacle(
            "overlap",
            Geometry::Box {
                size: Vector3::new(0.2, 0.2, 0.1),
            },
            [centre.x, centre.y, centre.z - 0.015 - 0.05 + 0.004],
            [0.0, 0.0, 0.3],
        ),
    ];
    // Parry's support-map queries (cylinders: GJK) converge to ~1e-10 m in distance, but their
    // witness points and normal only to ~2e-5 relative, which the tolerance allows; a step of
    // 1e-4 keeps the distance noise and the curvature error below it.
    let eps = 1e-4;
    for o in cases {
        let name = o.name.clone();
        let env = Environment { obstacles: vec![o] };
        let task = distance_task("tool", &name);
        let (d, a) = evaluate(&model, &env, &task, &Q);
        if name == "overlap" {
            assert!(d < 0.0 && d > -0.01, "{name}: d = {d}");
        } else {
            assert!(d > 0.0, "{name}: d = {d}");
        }
        let scale = a.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        assert!(scale > 0.05, "{name}: the distance depends on the joints");
        for j in 0..7 {
            let mut plus = Q;
            let mut minus = Q;
            plus[j] += eps;
            minus[j] -= eps;
            let (dp, _) = evaluate(&model, &env, &task, &plus);
            let (dm, _) = evaluate(&model, &env, &task, &minus);
            let fd = (dp - dm) / (2.0 * eps);
            assert!(
                (fd - a[j]).abs() <= 1e-4 * scale,
                "{name}, joint {j}: finite difference {fd}, A = {}",
                a[j]
            );
        }
    }
}

#[test]
fn unknown_obstacles_and_links_without_geometry_are_named() {
    let model = lbr4();
    let env = a_ball();
    let build = |task: TaskSpec| {
        SetPointGenerator::with_environment(
            model.clone(),
            loose_config(&model),
            Stack {
                levels: vec![Level::new("only", vec![task])],
            },
            &env,
            &Q,
        )
        .err()
        .expect("refused")
        .to_string()
    };
    let e = build(distance_task("tool", "table"));
    assert!(e.contains("no obstacle named 'table'"), "{e}");
    let e = build(distance_task("tool_tip", "ball"));
    assert!(
        e.contains("link 'tool_tip' has no collision primitive"),
        "{e}"
    );
}
