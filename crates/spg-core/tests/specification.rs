//! Building blocks of a task specification: trajectories, subspaces, and the errors of a bad one.

mod common;

use common::*;
use nalgebra::{DMatrix, Rotation3, Vector3};
use spg_core::task::spec::JointRows;
use spg_core::{
    Bounds, FunctionSpec, Level, SetPointGenerator, SpgError, Stack, Subspace, TaskSpec, Trajectory,
};

fn check_rate(tr: &Trajectory, times: &[f64]) {
    tr.validate().unwrap();
    let m = tr.dim();
    let (mut v, mut r, mut vp, mut vm, mut dummy) = (
        vec![0.0; m],
        vec![0.0; m],
        vec![0.0; m],
        vec![0.0; m],
        vec![0.0; m],
    );
    let h = 1e-6;
    for &t in times {
        tr.evaluate(t, &mut v, &mut r);
        tr.evaluate(t + h, &mut vp, &mut dummy);
        tr.evaluate(t - h, &mut vm, &mut dummy);
        for i in 0..m {
            let numeric = (vp[i] - vm[i]) / (2.0 * h);
            assert!(
                (numeric - r[i]).abs() < 1e-5,
                "{tr:?} at t = {t}: rate {} vs {numeric}",
                r[i]
            );
        }
    }
}

#[test]
fn trajectory_rates_are_their_time_derivatives() {
    check_rate(&Trajectory::Constant(vec![1.0, -2.0]), &[0.0, 1.0]);
    check_rate(
        &Trajectory::Ramp {
            from: vec![0.0, 1.0],
            to: vec![2.0, -1.0],
            t0: 1.0,
            t1: 3.0,
        },
        &[0.5, 1.5, 2.9, 4.0],
    );
    check_rate(
        &Trajectory::Circle {
            center: vec![0.5, 0.0, 0.3],
            u: vec![0.0, 1.0, 0.0],
            v: vec![0.0, 0.0, 1.0],
            radius: 0.1,
            frequency: 0.2,
            phase: 0.3,
            t0: 1.0,
        },
        &[0.5, 1.2, 3.7],
    );
    check_rate(
        &Trajectory::Waypoints {
            times: vec![0.0, 1.0, 3.0],
            points: vec![vec![0.0], vec![1.0], vec![-1.0]],
        },
        &[-1.0, 0.5, 1.5, 2.5, 4.0],
    );
}

#[test]
fn trajectory_values() {
    let mut v = [0.0; 2];
    let mut r = [0.0; 2];
    let ramp = Trajectory::Ramp {
        from: vec![0.0, 1.0],
        to: vec![2.0, -1.0],
        t0: 1.0,
        t1: 3.0,
    };
    ramp.evaluate(2.0, &mut v, &mut r);
    assert_eq!(v, [1.0, 0.0]);
    ramp.evaluate(10.0, &mut v, &mut r);
    assert_eq!((v, r), ([2.0, -1.0], [0.0, 0.0]));
    let circle = Trajectory::Circle {
        center: vec![1.0, 2.0],
        u: vec![1.0, 0.0],
        v: vec![0.0, 1.0],
        radius: 0.5,
        frequency: 1.0,
        phase: 0.0,
        t0: 0.0,
    };
    circle.evaluate(0.25, &mut v, &mut r);
    assert!(
        (v[0] - 1.0).abs() < 1e-12 && (v[1] - 2.5).abs() < 1e-12,
        "{v:?}"
    );
    let wp = Trajectory::Waypoints {
        times: vec![0.0, 2.0],
        points: vec![vec![0.0, 0.0], vec![4.0, -2.0]],
    };
    wp.evaluate(0.5, &mut v, &mut r);
    assert_eq!((v, r), ([1.0, -0.5], [2.0, -1.0]));
}

/// Evaluates a one-dimensional trajectory: (value, rate).
fn at(tr: &Trajectory, t: f64) -> (f64, f64) {
    let (mut v, mut r) = ([0.0], [0.0]);
    tr.evaluate(t, &mut v, &mut r);
    (v[0], r[0])
}

#[test]
fn waypoints_hold_before_and_after_and_interpolate_every_segment() {
    let wp = Trajectory::Waypoints {
        times: vec![1.0, 2.0, 4.0],
        points: vec![vec![10.0], vec![12.0], vec![8.0]],
    };
    assert_eq!(at(&wp, 0.0), (10.0, 0.0), "before the first time");
    assert_eq!(at(&wp, 1.0), (10.0, 0.0), "at the first time");
    assert_eq!(at(&wp, 1.5), (11.0, 2.0));
    assert_eq!(
        at(&wp, 2.0),
        (12.0, -2.0),
        "a waypoint starts the next segment"
    );
    assert_eq!(at(&wp, 3.0), (10.0, -2.0));
    assert_eq!(at(&wp, 4.0), (8.0, 0.0), "at the last time");
    assert_eq!(at(&wp, 9.0), (8.0, 0.0), "after the last time");
    let single = Trajectory::Waypoints {
        times: vec![1.0],
        points: vec![vec![3.0]],
    };
    assert_eq!(
        (at(&single, 0.0), at(&single, 5.0)),
        ((3.0, 0.0), (3.0, 0.0))
    );
}

#[test]
fn ramps_and_circles_move_only_after_t0_and_ramps_only_before_t1() {
    // At the kinks the one-sided rate of the part that holds still: 0 at t0 (and at t1).
    let ramp = Trajectory::Ramp {
        from: vec![1.0],
        to: vec![3.0],
        t0: 1.0,
        t1: 2.0,
    };
    assert_eq!(at(&ramp, 1.0), (1.0, 0.0));
    assert_eq!(at(&ramp, 1.5), (2.0, 2.0));
    assert_eq!(at(&ramp, 2.0), (3.0, 0.0));
    let (u, v) = (vec![0.6, 0.8], vec![-0.8, 0.6]);
    let circle = Trajectory::Circle {
        center: vec![1.0, 2.0],
        u: u.clone(),
        v: v.clone(),
        radius: 0.5,
        frequency: 0.25,
        phase: 0.0,
        t0: 1.0,
    };
    let eval = |t: f64| {
        let (mut x, mut r) = ([0.0; 2], [0.0; 2]);
        circle.evaluate(t, &mut x, &mut r);
        (x, r)
    };
    // θ = 0 at t0: center + radius u, at rest until then.
    let (x, r) = eval(1.0);
    assert_eq!(r, [0.0, 0.0]);
    assert!(
        (x[0] - 1.3).abs() < 1e-12 && (x[1] - 2.4).abs() < 1e-12,
        "{x:?}"
    );
    let (x0, r0) = eval(0.0);
    assert_eq!((x0, r0), (x, [0.0, 0.0]), "before t0");
    // θ = π/2 one second later: center + radius v, moving along −u at radius ω.
    let (x, r) = eval(2.0);
    let speed = 0.5 * std::f64::consts::TAU * 0.25;
    for i in 0..2 {
        assert!((x[i] - ([1.0, 2.0][i] + 0.5 * v[i])).abs() < 1e-12, "{x:?}");
        assert!((r[i] + speed * u[i]).abs() < 1e-12, "{r:?}");
    }
    // Just after t0 it moves along +v.
    let (_, r) = eval(1.0 + 1e-9);
    for i in 0..2 {
        assert!((r[i] - speed * v[i]).abs() < 1e-6, "{r:?}");
    }
}

/// A circle's parameters, to vary one at a time.
#[derive(Clone)]
struct Circle {
    center: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
    radius: f64,
    frequency: f64,
}

impl Circle {
    fn unit() -> Circle {
        Circle {
            center: vec![0.0; 2],
            u: vec![1.0, 0.0],
            v: vec![0.0, 1.0],
            radius: 1.0,
            frequency: 1.0,
        }
    }

    fn build(self) -> Trajectory {
        Trajectory::Circle {
            center: self.center,
            u: self.u,
            v: self.v,
            radius: self.radius,
            frequency: self.frequency,
            phase: 0.0,
            t0: 0.0,
        }
    }
}

#[test]
fn bad_trajectories_say_why() {
    let cases = [
        (
            Trajectory::Ramp {
                from: vec![0.0],
                to: vec![1.0],
                t0: 2.0,
                t1: 1.0,
            },
            "t1 = 1 must be after t0 = 2",
        ),
        (
            Trajectory::Ramp {
                from: vec![0.0],
                to: vec![1.0, 2.0],
                t0: 0.0,
                t1: 1.0,
            },
            "from has 1 values, to has 2",
        ),
        (
            Trajectory::Circle {
                center: vec![0.0; 2],
                u: vec![1.0, 0.0],
                v: vec![1.0, 0.0],
                radius: 1.0,
                frequency: 1.0,
                phase: 0.0,
                t0: 0.0,
            },
            "orthogonal unit vectors",
        ),
        (
            Trajectory::Waypoints {
                times: vec![0.0, 0.0],
                points: vec![vec![0.0], vec![1.0]],
            },
            "strictly increasing",
        ),
        (Trajectory::Constant(vec![f64::NAN]), "NaN"),
        (
            Circle {
                radius: -0.1,
                ..Circle::unit()
            }
            .build(),
            "radius -0.1 is negative",
        ),
        (
            Circle {
                v: vec![0.0, 1.0, 0.0],
                ..Circle::unit()
            }
            .build(),
            "same length",
        ),
        (
            Circle {
                u: vec![0.0, 1.0, 0.0],
                ..Circle::unit()
            }
            .build(),
            "same length",
        ),
        (
            Circle {
                u: vec![2.0, 0.0],
                ..Circle::unit()
            }
            .build(),
            "orthogonal unit vectors",
        ),
        (
            Circle {
                v: vec![0.0, 0.5],
                ..Circle::unit()
            }
            .build(),
            "orthogonal unit vectors",
        ),
        (
            Trajectory::Waypoints {
                times: vec![],
                points: vec![],
            },
            "at least one",
        ),
        (
            Trajectory::Waypoints {
                times: vec![0.0, 1.0],
                points: vec![vec![0.0]],
            },
            "at least one (got 2 and 1)",
        ),
        (
            Trajectory::Waypoints {
                times: vec![0.0, 1.0],
                points: vec![vec![0.0], vec![f64::INFINITY]],
            },
            "points must be finite and of equal length",
        ),
        (
            Trajectory::Waypoints {
                times: vec![0.0, 1.0],
                points: vec![vec![0.0], vec![1.0, 2.0]],
            },
            "points must be finite and of equal length",
        ),
        (
            Trajectory::Waypoints {
                times: vec![0.0, f64::NAN],
                points: vec![vec![0.0], vec![1.0]],
            },
            "strictly increasing",
        ),
    ];
    // Every non-finite parameter on its own.
    let ramp = |from: f64, to: f64, t0: f64, t1: f64| Trajectory::Ramp {
        from: vec![from],
        to: vec![to],
        t0,
        t1,
    };
    let bad = [f64::NAN, f64::INFINITY];
    let mut non_finite = Vec::new();
    for x in bad {
        non_finite.push(ramp(x, 0.0, 0.0, 1.0));
        non_finite.push(ramp(0.0, x, 0.0, 1.0));
        non_finite.push(ramp(0.0, 0.0, x, 1.0));
        non_finite.push(ramp(0.0, 0.0, 0.0, x));
        non_finite.push(
            Circle {
                center: vec![x, 0.0],
                ..Circle::unit()
            }
            .build(),
        );
        non_finite.push(
            Circle {
                u: vec![x, 0.0],
                ..Circle::unit()
            }
            .build(),
        );
        non_finite.push(
            Circle {
                v: vec![0.0, x],
                ..Circle::unit()
            }
            .build(),
        );
        non_finite.push(
            Circle {
                frequency: x,
                ..Circle::unit()
            }
            .build(),
        );
    }
    for tr in non_finite {
        let err = tr.validate().unwrap_err();
        assert!(err.contains("finite"), "{tr:?}: {err}");
    }
    // The edges that are fine: a point circle, orthogonality at its 1e-9 tolerance.
    Circle::unit().build().validate().unwrap();
    Circle {
        radius: 0.0,
        ..Circle::unit()
    }
    .build()
    .validate()
    .unwrap();
    Circle {
        v: vec![1e-9, 1.0],
        ..Circle::unit()
    }
    .build()
    .validate()
    .unwrap();
    for (tr, message) in cases {
        let err = tr.validate().unwrap_err();
        assert!(err.contains(message), "{err}");
    }
}

#[test]
fn subspaces_select_and_rotate() {
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
    let s = Subspace::cartesian(&r, &[0, 5]).unwrap();
    assert_eq!((s.full_dim(), s.dim()), (6, 2));
    // The task frame's x axis is the base's y axis; its z rotation is the base's z rotation.
    let m = s.matrix();
    assert!((m[(1, 0)] - 1.0).abs() < 1e-15 && m[(0, 0)].abs() < 1e-15);
    assert!((m[(5, 1)] - 1.0).abs() < 1e-15);
    assert!(
        Subspace::explicit(DMatrix::from_row_slice(2, 1, &[1.0, 1.0]))
            .unwrap_err()
            .contains("orthonormal")
    );
    assert!(
        Subspace::rows(7, &[7])
            .unwrap_err()
            .contains("row 7 is outside")
    );
    assert!(Subspace::cartesian(&r, &[6]).is_err());
    assert!(Subspace::explicit(DMatrix::zeros(6, 0)).is_err());
}

fn build_err(levels: Vec<Level>) -> SpgError {
    let model = planar(2);
    let config = loose_config(&model);
    match SetPointGenerator::new(model, config, Stack { levels }, &[0.0, 0.0]) {
        Ok(_) => panic!("must fail"),
        Err(e) => e,
    }
}

#[test]
fn inconsistent_specifications_are_errors_naming_the_task() {
    let range = |lo: f64, hi: f64| Bounds::Range {
        lower: constant(&[lo]),
        upper: constant(&[hi]),
    };
    let cases: Vec<(Vec<Level>, &str)> = vec![
        (
            vec![Level::new(
                "a",
                vec![joint_task("crossed", 2, &[0], range(1.0, -1.0), 1.0)],
            )],
            "task 'crossed': lower bound 1 exceeds upper bound -1 in row 0",
        ),
        (
            vec![Level::new(
                "a",
                vec![joint_task(
                    "short",
                    2,
                    &[0, 1],
                    Bounds::Equal(constant(&[1.0])),
                    1.0,
                )],
            )],
            "task 'short': bounds have 1 values, the task has 2 rows",
        ),
        (
            vec![Level::new(
                "a",
                vec![joint_task(
                    "inf",
                    2,
                    &[0],
                    Bounds::Upper(constant(&[f64::INFINITY])),
                    1.0,
                )],
            )],
            "task 'inf': an infinite bound",
        ),
        (
            vec![Level::new(
                "a",
                vec![joint_task(
                    "neg",
                    2,
                    &[0],
                    Bounds::Equal(constant(&[0.0])),
                    -1.0,
                )],
            )],
            "task 'neg': gain -1",
        ),
        (
            vec![Level::new(
                "a",
                vec![
                    joint_task("twice", 2, &[0], Bounds::Equal(constant(&[0.0])), 1.0),
                    joint_task("twice", 2, &[1], Bounds::Equal(constant(&[0.0])), 1.0),
                ],
            )],
            "task 'twice': the name is used twice",
        ),
        (
            vec![Level::new("empty", vec![])],
            "stack: level 0 ('empty') has no tasks",
        ),
        (vec![], "stack: has no levels"),
    ];
    for (levels, message) in cases {
        let e = build_err(levels);
        assert!(e.to_string().contains(message), "{e}");
    }
    // A 6-row subspace on a joint task of a 2-joint robot.
    let mut six = vec![vec![0.0]; 6];
    six[0][0] = 1.0;
    let t = TaskSpec::new(
        "x",
        FunctionSpec::JointPosition(JointRows {
            joints: None,
            subspace: Some(six),
        }),
        Bounds::Equal(constant(&[0.0])),
    );
    let e = build_err(vec![Level::new("a", vec![t])]).to_string();
    assert!(
        e.contains("task 'x': must be 2 rows of equal length"),
        "{e}"
    );
}

#[test]
fn bad_configurations_name_the_field() {
    let model = planar(2);
    let task = || {
        vec![Level::new(
            "a",
            vec![joint_task(
                "q",
                2,
                &[0],
                Bounds::Equal(constant(&[0.0])),
                1.0,
            )],
        )]
    };
    type Edit = Box<dyn Fn(&mut spg_core::SpgConfig)>;
    let cases: Vec<(Edit, &str)> = vec![
        (Box::new(|c| c.dt = 0.0), "dt: must be positive"),
        (Box::new(|c| c.rho = f64::NAN), "rho: must be positive"),
        (
            Box::new(|c| c.stiffness[1] = -200.0),
            "stiffness[1]: must be a positive finite value, got -200",
        ),
        (
            Box::new(|c| c.damping = vec![1.0]),
            "damping: expected 2 values, got 1",
        ),
        (
            Box::new(|c| c.limits.lower[0] = 20.0),
            "limits.lower[0]: must be below limits.upper[0]",
        ),
        (
            Box::new(|c| c.tank.initial[0] = 2e6),
            "tank.initial[0]: 2000000 exceeds the ceiling",
        ),
        (
            Box::new(|c| c.limits.velocity[0] = 0.0),
            "limits.velocity[0]: must be a positive (or infinite) value",
        ),
        (Box::new(|c| c.rho = 0.0), "rho: must be positive"),
        (Box::new(|c| c.rho = f64::INFINITY), "rho: must be positive"),
        (
            Box::new(|c| c.stiffness[0] = 0.0),
            "stiffness[0]: must be a positive finite value, got 0",
        ),
        (
            Box::new(|c| c.damping[1] = f64::INFINITY),
            "damping[1]: must be a non-negative finite value, got inf",
        ),
        (
            Box::new(|c| c.solver.hold_tolerance = 0.0),
            "solver.hold_tolerance: must be positive",
        ),
        (
            Box::new(|c| c.solver.active_set_max_iterations = 0),
            "solver.active_set_max_iterations: must be at least 1",
        ),
    ];
    for (edit, message) in cases {
        let mut config = loose_config(&model);
        edit(&mut config);
        let e =
            SetPointGenerator::new(model.clone(), config, Stack { levels: task() }, &[0.0, 0.0])
                .err()
                .unwrap();
        assert!(e.to_string().contains(message), "{e}");
    }
    // The start q_v0: inside the joint limits (which include their ends), of the model's length.
    let start = |q_v0: &[f64]| {
        SetPointGenerator::new(
            model.clone(),
            loose_config(&model),
            Stack { levels: task() },
            q_v0,
        )
    };
    let e = start(&[0.0, 11.0]).err().unwrap();
    assert!(
        e.to_string()
            .contains("q_v0[1]: 11 is outside the joint limits"),
        "{e}"
    );
    let e = start(&[-10.5, 0.0]).err().unwrap().to_string();
    assert!(
        e.contains("q_v0[0]: -10.5 is outside the joint limits [-10, 10]"),
        "{e}"
    );
    start(&[-10.0, 10.0]).expect("the limits belong to the range");
    let e = start(&[0.0]).err().unwrap();
    assert!(e.to_string().contains("expected 2 values, got 1"), "{e}");
}

#[test]
fn a_solver_kind_has_its_scene_name_and_defaults() {
    use spg_core::{SolverConfig, SolverKind};
    assert_eq!(SolverKind::ActiveSet.name(), "active_set");
    assert_eq!(SolverKind::Clarabel.name(), "clarabel");
    assert_eq!(
        SolverConfig::with_kind(SolverKind::Clarabel),
        SolverConfig {
            kind: SolverKind::Clarabel,
            ..SolverConfig::default()
        }
    );
    assert_eq!(SolverConfig::default().kind, SolverKind::ActiveSet);
}
