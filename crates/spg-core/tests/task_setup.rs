//! What the SPG makes of a task specification: `"initial"` bounds resolved to the task's value
//! at the start (joint and Cartesian rows, through the subspace), the orientation reference, and
//! what a built task says about itself (name, type, frame, bounds).

mod common;

use common::{axes, lbr4, loose_config, planar_without_inertials};
use spg_core::task::cartesian_pose::{self, OrientationSpec};
use spg_core::task::spec::{Bound, JointRows};
use spg_core::task::wrench::{self, Pseudoinverse};
use spg_core::{
    Bounds, FunctionSpec, Level, SetPointGenerator, SpgError, Stack, TaskKind, TaskSpec, Trajectory,
};
use spg_robot::{RobotData, forward_kinematics};

const Q0: [f64; 7] = [0.3, 0.5, -0.4, -1.4, 0.6, 0.9, -0.2];

fn initial(name: &str, function: FunctionSpec) -> TaskSpec {
    let mut spec = TaskSpec::new(name, function, Bounds::Equal(Trajectory::Constant(vec![])));
    spec.target = Some(Bound::Initial);
    spec
}

fn pose(rows: &[usize], orientation: Option<OrientationSpec>) -> FunctionSpec {
    FunctionSpec::CartesianPose(cartesian_pose::Spec {
        frame: Some("tool_tip".into()),
        axes: axes(rows),
        orientation,
        ..cartesian_pose::Spec::default()
    })
}

/// The tool tip's position (base frame) at [`Q0`].
fn tip_at_q0() -> nalgebra::Vector3<f64> {
    let model = lbr4();
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, &Q0).unwrap();
    data.frame_pose(model.tip_frame()).translation.vector
}

fn build(tasks: Vec<TaskSpec>) -> Result<SetPointGenerator, SpgError> {
    let model = lbr4();
    let config = loose_config(&model);
    let stack = Stack {
        levels: vec![Level::new("level", tasks)],
    };
    SetPointGenerator::new(model, config, stack, &Q0)
}

#[test]
fn initial_bounds_are_the_task_values_at_the_start() {
    let spg = build(vec![
        initial(
            "joints",
            FunctionSpec::JointPosition(JointRows::joints(&[1, 3])),
        ),
        initial("position", pose(&[2, 0], None)),
    ])
    .unwrap();
    let tip = tip_at_q0();
    let tasks: Vec<_> = spg.tasks().collect();
    assert_eq!(
        tasks[0].bounds(),
        &Bounds::Equal(Trajectory::Constant(vec![Q0[1], Q0[3]]))
    );
    let Bounds::Equal(Trajectory::Constant(p)) = tasks[1].bounds() else {
        panic!("{:?}", tasks[1].bounds())
    };
    // Rows z, x of the tool tip, in that order.
    assert!(
        (p[0] - tip.z).abs() < 1e-12 && (p[1] - tip.x).abs() < 1e-12,
        "{p:?} vs {tip:?}"
    );
}

#[test]
fn a_built_task_says_its_name_type_and_frame() {
    let spg = build(vec![
        initial(
            "joints",
            FunctionSpec::JointPosition(JointRows::joints(&[0])),
        ),
        initial("pose", pose(&[0, 1, 2, 3, 4, 5], None)),
    ])
    .unwrap();
    let tasks: Vec<_> = spg.tasks().collect();
    assert_eq!(
        (tasks[0].name(), tasks[0].kind(), tasks[0].frame()),
        ("joints", TaskKind::JointPosition, None)
    );
    let model = lbr4();
    assert_eq!(
        (tasks[1].name(), tasks[1].kind(), tasks[1].frame()),
        ("pose", TaskKind::CartesianPose, model.frame_id("tool_tip"))
    );
    assert_eq!(tasks[1].dim(), 6);
}

#[test]
fn the_orientation_reference_is_initial_or_a_unit_quaternion() {
    let with = |o: Option<OrientationSpec>| build(vec![initial("pose", pose(&[3, 4, 5], o))]);
    let start = |o: Option<OrientationSpec>| {
        let spg = with(o).unwrap();
        let Bounds::Equal(Trajectory::Constant(v)) = spg.tasks().next().unwrap().bounds() else {
            panic!("a constant target")
        };
        nalgebra::Vector3::from_column_slice(v).norm()
    };
    // The initial orientation: the rotation rows start at no error; a fixed identity reference:
    // at the tool's rotation angle.
    for o in [None, Some(OrientationSpec::Named("initial".into()))] {
        assert!(start(o) < 1e-15);
    }
    let angle = start(Some(OrientationSpec::Quaternion([0.0, 0.0, 0.0, 1.0])));
    assert!(angle > 0.5, "the tool is turned {angle} rad from the base");
    let err = with(Some(OrientationSpec::Named("start".into())))
        .err()
        .expect("an unknown name is refused")
        .to_string();
    assert!(err.contains("unknown orientation 'start'"), "{err}");
    let err = with(Some(OrientationSpec::Quaternion([0.0, 0.0, 0.0, 2.0])))
        .err()
        .expect("a non-unit quaternion is refused")
        .to_string();
    assert!(err.contains("unit length"), "{err}");
}

#[test]
fn gains_are_one_per_task_or_one_per_row() {
    let joints = || FunctionSpec::JointPosition(JointRows::joints(&[0, 2]));
    build(vec![initial("joints", joints()).with_gain(vec![1.0, 2.0])]).unwrap();
    let err = build(vec![
        initial("joints", joints()).with_gain(vec![1.0, 2.0, 3.0]),
    ])
    .err()
    .expect("three gains for two rows")
    .to_string();
    assert!(
        err.contains("gain has 3 values, the task has 2 rows"),
        "{err}"
    );
}

#[test]
fn a_task_without_bounds_or_with_both_kinds_says_so() {
    let joints = || FunctionSpec::JointPosition(JointRows::joints(&[0]));
    let mut none = initial("none", joints());
    none.target = None;
    let err = build(vec![none]).err().unwrap().to_string();
    assert!(err.contains("a task needs `target`"), "{err}");
    let mut both = initial("both", joints());
    both.lower = Some(Bound::Initial);
    let err = build(vec![both]).err().unwrap().to_string();
    assert!(err.contains("not both"), "{err}");
}

#[test]
fn the_rotation_vector_rate_maps_angular_velocity_to_the_rate_of_log_r() {
    use nalgebra::{Rotation3, Vector3};
    use spg_core::task::cartesian_pose::rotation_vector_rate;
    let omega = Vector3::new(0.3, -0.7, 0.5);
    let h = 1e-7;
    // From just above the series' switch at 1e-3 rad (below it the c(θ)θ² term is under 1e-7
    // and finite differences cannot see it) to near π.
    for theta in [5e-3, 0.3, 1.5, 2.8] {
        let phi = Vector3::new(0.48, 0.6, 0.64) * theta;
        let r = Rotation3::new(phi);
        let ahead = (Rotation3::new(omega * h) * r).scaled_axis();
        let behind = (Rotation3::new(-omega * h) * r).scaled_axis();
        let numeric = (ahead - behind) / (2.0 * h);
        let exact = rotation_vector_rate(&phi) * omega;
        assert!(
            (numeric - exact).norm() < 1e-6,
            "θ = {theta}: {exact:?} vs {numeric:?}"
        );
    }
}

#[test]
fn near_zero_the_rotation_vector_rate_is_its_closed_form() {
    use nalgebra::{Matrix3, Vector3};
    use spg_core::task::cartesian_pose::rotation_vector_rate;
    // Below 1e-3 rad the series of c(θ) stands in for the closed form, whose cancellation costs
    // only ~1e-10 in c there, ~1e-16 in the matrix.
    for theta in [5e-4f64, 9.99e-4] {
        let phi = Vector3::new(0.48, 0.6, 0.64) * theta;
        let c = 1.0 / (theta * theta) - (1.0 + theta.cos()) / (2.0 * theta * theta.sin());
        let k = phi.cross_matrix();
        let closed = Matrix3::identity() - 0.5 * k + c * k * k;
        let got = rotation_vector_rate(&phi);
        assert!(
            (got - closed).norm() < 1e-14,
            "θ = {theta}: off by {}",
            (got - closed).norm()
        );
    }
}

#[test]
fn crossed_bounds_meet_at_their_centre_inside_the_feedback_interval() {
    use spg_core::task::reconcile;
    assert_eq!(reconcile((1.0, 2.0), (-1.0, 1.0)), (1.0, 2.0, false));
    assert_eq!(reconcile((4.0, 2.0), (-10.0, 10.0)), (3.0, 3.0, true));
    assert_eq!(reconcile((4.0, 2.0), (-10.0, 2.5)), (2.5, 2.5, true));
    assert_eq!(reconcile((4.0, 2.0), (3.5, 10.0)), (3.5, 3.5, true));
    // A crossed feedback interval: the centre alone.
    assert_eq!(reconcile((4.0, 2.0), (5.0, -5.0)), (3.0, 3.0, true));
    assert_eq!(reconcile((-1.0, -3.0), (5.0, -5.0)), (-2.0, -2.0, true));
}

#[test]
fn equal_lower_and_upper_bounds_are_a_range_of_one_point() {
    let mut spec = initial(
        "joints",
        FunctionSpec::JointPosition(JointRows::joints(&[0])),
    );
    spec.target = None;
    spec.lower = Some(Bound::Given(Trajectory::Constant(vec![0.3])));
    spec.upper = Some(Bound::Given(Trajectory::Constant(vec![0.3])));
    build(vec![spec.clone()]).unwrap();
    spec.lower = Some(Bound::Given(Trajectory::Constant(vec![0.4])));
    let err = build(vec![spec]).err().unwrap().to_string();
    assert!(
        err.contains("lower bound 0.4 exceeds upper bound 0.3 in row 0"),
        "{err}"
    );
}

#[test]
fn an_explicit_cartesian_subspace_is_used_as_given_and_never_mixed_with_axes() {
    // One row along the base's x + y diagonal.
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let diagonal = vec![vec![s], vec![s], vec![0.0], vec![0.0], vec![0.0], vec![0.0]];
    let spec = |axes, task_frame_rpy_deg| {
        FunctionSpec::CartesianPose(cartesian_pose::Spec {
            frame: Some("tool_tip".into()),
            axes,
            task_frame_rpy_deg,
            subspace: Some(diagonal.clone()),
            ..cartesian_pose::Spec::default()
        })
    };
    let spg = build(vec![initial("diagonal", spec(None, [0.0; 3]))]).unwrap();
    let task = spg.tasks().next().unwrap();
    let m = task.subspace().matrix();
    assert_eq!((m.nrows(), m.ncols()), (6, 1));
    for (i, row) in diagonal.iter().enumerate() {
        assert_eq!(m[(i, 0)], row[0], "row {i}");
    }
    // Its "initial" target is the tip's position along the diagonal.
    let tip = tip_at_q0();
    let Bounds::Equal(Trajectory::Constant(p)) = task.bounds() else {
        panic!("{:?}", task.bounds())
    };
    assert!((p[0] - s * (tip.x + tip.y)).abs() < 1e-12, "{p:?}");
    // With axes or a task frame besides it, the task is refused, whichever was added.
    for mixed in [spec(axes(&[0]), [0.0; 3]), spec(None, [0.0, 0.0, 10.0])] {
        let e = build(vec![initial("diagonal", mixed)]).err().unwrap();
        let SpgError::Task {
            task,
            field: Some("subspace"),
            reason,
        } = &e
        else {
            panic!("{e:?}")
        };
        assert_eq!(task, "diagonal");
        assert_eq!(
            reason,
            "give either subspace or axes and task_frame_rpy_deg, not both"
        );
    }
}

#[test]
fn without_inertials_only_the_dynamically_consistent_wrench_estimate_is_refused() {
    let model = planar_without_inertials(2);
    let build = |pseudoinverse| {
        let task = TaskSpec::new(
            "push",
            FunctionSpec::Wrench(wrench::Spec {
                axes: axes(&[0, 1]),
                pseudoinverse,
                ..wrench::Spec::default()
            }),
            Bounds::Equal(Trajectory::Constant(vec![0.0, 0.0])),
        );
        let stack = Stack {
            levels: vec![Level::new("level", vec![task])],
        };
        SetPointGenerator::new(model.clone(), loose_config(&model), stack, &[0.3, 0.5])
    };
    let spg = build(Pseudoinverse::MoorePenrose).expect("J⁺ needs kinematics only");
    // A wrench task says which frame it estimates at: the tip, when left out.
    assert_eq!(spg.tasks().next().unwrap().frame(), model.frame_id("tip"));
    let e = build(Pseudoinverse::DynamicallyConsistent)
        .err()
        .expect("M(q) needs inertials");
    let SpgError::Task {
        task,
        field: Some("pseudoinverse"),
        reason,
    } = &e
    else {
        panic!("{e:?}")
    };
    assert_eq!(task, "push");
    assert!(
        reason.contains("link 'l0' (moved by joint 'j0') has no <inertial>"),
        "{reason}"
    );
}

#[test]
fn the_spg_keeps_its_stack_names_its_levels_and_reports_their_slack() {
    // One level asking joint 0 for 0.1 and for 0.5 at once: its slack is not zero.
    let target = |name: &str, value: f64| {
        TaskSpec::new(
            name,
            FunctionSpec::JointPosition(JointRows::joints(&[0])),
            Bounds::Equal(Trajectory::Constant(vec![value])),
        )
    };
    let stack = Stack {
        levels: vec![Level::new(
            "both",
            vec![target("low", 0.1), target("high", 0.5)],
        )],
    };
    let model = lbr4();
    let mut spg =
        SetPointGenerator::new(model.clone(), loose_config(&model), stack.clone(), &Q0).unwrap();
    assert_eq!(spg.stack(), &stack);
    // Named before the first step, too.
    assert_eq!(spg.report().levels[0].name, "both");
    let r = spg.step(0.0, &Q0, Some(&[0.0; 7]));
    let slacks: Vec<f64> = r.tasks.iter().flat_map(|t| t.slack.clone()).collect();
    let norm = slacks.iter().map(|s| s * s).sum::<f64>().sqrt();
    assert!(norm > 0.1, "slacks {slacks:?}");
    assert!(
        (r.levels[0].slack_norm - norm).abs() <= 1e-12 * norm,
        "{} against |s| = {norm}",
        r.levels[0].slack_norm
    );
}
