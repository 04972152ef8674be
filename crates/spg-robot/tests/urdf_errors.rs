//! Every way a URDF can be unusable gives an error that says what and where.

mod common;

use common::{TWISTED_URDF, lbr4_path};
use nalgebra::DMatrix;
use spg_robot::{ModelError, RobotData, RobotModel, forward_kinematics, mass_matrix};

fn err(urdf: &str, base: &str, tip: &str) -> ModelError {
    RobotModel::from_urdf_str(urdf, base, tip).expect_err("must fail")
}

#[test]
fn unknown_links_are_named_with_their_role() {
    let e = err(TWISTED_URDF, "nowhere", "tip");
    assert!(
        matches!(&e, ModelError::UnknownLink { link, role: "base", .. } if link == "nowhere"),
        "{e}"
    );
    let e = err(TWISTED_URDF, "world", "no_tip");
    assert!(
        e.to_string()
            .contains("no link named 'no_tip' (asked for as the tip link)"),
        "{e}"
    );
}

#[test]
fn a_tip_that_is_not_below_the_base_is_an_error() {
    let e = err(TWISTED_URDF, "l3", "l1");
    assert!(matches!(e, ModelError::TipNotBelowBase { .. }), "{e}");
    // A link on another branch is not below either.
    let e = err(TWISTED_URDF, "side_branch", "tip");
    assert!(
        e.to_string().contains("not below base link 'side_branch'"),
        "{e}"
    );
}

#[test]
fn unsupported_joint_types_are_named() {
    let urdf = TWISTED_URDF.replace(
        r#"<joint name="j2" type="continuous">"#,
        r#"<joint name="j2" type="floating">"#,
    );
    let e = err(&urdf, "world", "tip");
    assert!(
        e.to_string()
            .contains("joint 'j2': type 'floating' is not supported"),
        "{e}"
    );
    // The same joint off the chain does not matter.
    let urdf = TWISTED_URDF.replace(
        r#"<joint name="side" type="revolute">"#,
        r#"<joint name="side" type="planar">"#,
    );
    assert!(RobotModel::from_urdf_str(&urdf, "world", "tip").is_ok());
}

#[test]
fn missing_inertials_fail_only_when_dynamics_are_asked_for() {
    // l4 loses its mass: kinematics still work, the mass matrix does not.
    let urdf = TWISTED_URDF.replace(r#"<mass value="0.8"/>"#, r#"<mass value="0"/>"#);
    let model = RobotModel::from_urdf_str(&urdf, "world", "tip").unwrap();
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, &[0.0; 4]).unwrap();
    let e = mass_matrix(&model, &mut data, &mut DMatrix::zeros(4, 4)).unwrap_err();
    assert!(
        matches!(&e, ModelError::MissingInertial { link, joint } if link == "l4" && joint == "j4"),
        "{e}"
    );
    // l2 without mass is fine: the fixed-attached l2b carries the body's mass.
    let urdf = TWISTED_URDF.replace(r#"<mass value="1.5"/>"#, r#"<mass value="0"/>"#);
    let model = RobotModel::from_urdf_str(&urdf, "world", "tip").unwrap();
    assert!(model.check_dynamics().is_ok());
}

#[test]
fn inconsistent_limits_and_axes_are_errors() {
    let urdf = TWISTED_URDF.replace(r#"lower="-2" upper="2""#, r#"lower="2" upper="-2""#);
    let e = err(&urdf, "world", "tip");
    assert!(
        e.to_string()
            .starts_with("joint 'j1': limit lower = 2 must be below upper = -2"),
        "{e}"
    );
    let urdf = TWISTED_URDF.replace(
        r#"velocity="1" effort="10""#,
        r#"velocity="-1" effort="10""#,
    );
    assert!(
        err(&urdf, "world", "tip")
            .to_string()
            .contains("velocity = -1 is negative")
    );
    let urdf = TWISTED_URDF.replace(r#"<axis xyz="0 1 0"/>"#, r#"<axis xyz="0 0 0"/>"#);
    assert!(
        matches!(err(&urdf, "world", "tip"), ModelError::InvalidAxis { joint, .. } if joint == "j4")
    );
    let urdf = TWISTED_URDF.replace(
        r#"ixx="0.002" ixy="0" ixz="0" iyy="0.003""#,
        r#"ixx="-0.002" ixy="0" ixz="0" iyy="0.003""#,
    );
    assert!(
        err(&urdf, "world", "tip")
            .to_string()
            .contains("link 'l4': inertia tensor is not positive semi-definite")
    );
}

#[test]
fn a_link_with_two_parents_is_not_a_tree() {
    let urdf = TWISTED_URDF.replace(
        r#"<parent link="l3"/><child link="l4"/>"#,
        r#"<parent link="l3"/><child link="l2"/>"#,
    );
    assert!(matches!(err(&urdf, "world", "l3"), ModelError::NotATree { link } if link == "l2"));
}

#[test]
fn unreadable_files_name_the_file() {
    let e = RobotModel::from_urdf_file("/definitely/missing.urdf", "a", "b").unwrap_err();
    assert!(
        e.to_string()
            .starts_with("/definitely/missing.urdf: cannot read URDF"),
        "{e}"
    );
    let e = RobotModel::from_urdf_str("<robot name='x'><link name='a'>", "a", "a").unwrap_err();
    assert!(
        e.to_string().starts_with("<string>: cannot read URDF"),
        "{e}"
    );
    let dir = std::env::temp_dir().join(format!("spg-robot-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let broken = dir.join("broken.urdf");
    std::fs::write(
        &broken,
        "<robot name='x'><joint name='j' type='revolute'></robot>",
    )
    .unwrap();
    let e = RobotModel::from_urdf_file(&broken, "a", "b").unwrap_err();
    assert!(
        e.to_string().contains("broken.urdf: cannot read URDF"),
        "{e}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
    assert!(RobotModel::from_urdf_file(lbr4_path(), "base_link", "tool_tip").is_ok());
}
