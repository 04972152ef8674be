//! The LBR-IV description in `assets/lbr4/` is what its README says it is.

mod common;

use common::{lbr4, lbr4_path};
use nalgebra::{Matrix3, Vector3};
use spg_robot::urdf_rs;

#[test]
fn joints_axes_and_limits_are_the_documented_ones() {
    let model = lbr4();
    let deg = std::f64::consts::PI / 180.0;
    let expected = [
        ("a1", Vector3::z(), 170.0, 110.0, 176.0),
        ("a2", Vector3::y(), 120.0, 110.0, 176.0),
        ("a3", Vector3::z(), 170.0, 128.0, 100.0),
        ("a4", -Vector3::y(), 120.0, 128.0, 100.0),
        ("a5", Vector3::z(), 170.0, 204.0, 100.0),
        ("a6", Vector3::y(), 120.0, 184.0, 38.0),
        ("a7", Vector3::z(), 170.0, 184.0, 38.0),
    ];
    assert_eq!(model.dof(), 7);
    for (joint, (name, axis, pos, vel, effort)) in model.joints().iter().zip(expected) {
        assert_eq!(joint.name, name);
        assert!((joint.axis.into_inner() - axis).norm() < 1e-15);
        assert!((joint.limits.upper - pos * deg).abs() < 1e-8);
        assert!((joint.limits.lower + pos * deg).abs() < 1e-8);
        assert!((joint.limits.velocity - vel * deg).abs() < 1e-8);
        assert_eq!(joint.limits.effort, effort);
    }
}

/// Inertia of a solid cylinder along z or a solid sphere, about its centre.
fn primitive_inertia(geometry: &urdf_rs::Geometry, mass: f64) -> (f64, Matrix3<f64>) {
    match *geometry {
        urdf_rs::Geometry::Cylinder { radius, length } => {
            let v = std::f64::consts::PI * radius * radius * length;
            let side = mass * (3.0 * radius * radius + length * length) / 12.0;
            (
                v,
                Matrix3::from_diagonal(&Vector3::new(side, side, mass * radius * radius / 2.0)),
            )
        }
        urdf_rs::Geometry::Sphere { radius } => {
            let v = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
            (v, Matrix3::identity() * (0.4 * mass * radius * radius))
        }
        _ => panic!("the LBR-IV uses cylinders and spheres only"),
    }
}

#[test]
fn inertials_are_those_of_the_collision_primitives() {
    let robot = urdf_rs::read_file(lbr4_path()).unwrap();
    let mut checked = 0;
    for link in &robot.links {
        let inertial = &link.inertial;
        if inertial.mass.value == 0.0 {
            assert!(
                link.collision.is_empty(),
                "{} has shapes but no mass",
                link.name
            );
            continue;
        }
        assert_eq!(
            inertial.origin.rpy.0, [0.0; 3],
            "{}: inertial frames are unrotated",
            link.name
        );
        // Split the mass over the primitives by volume (uniform density).
        let volumes: Vec<f64> = link
            .collision
            .iter()
            .map(|c| primitive_inertia(&c.geometry, 1.0).0)
            .collect();
        let total: f64 = volumes.iter().sum();
        let mass = inertial.mass.value;
        let mut com = Vector3::zeros();
        for (c, v) in link.collision.iter().zip(&volumes) {
            com += Vector3::from(c.origin.xyz.0) * (mass * v / total);
        }
        com /= mass;
        let mut inertia = Matrix3::zeros();
        for (c, v) in link.collision.iter().zip(&volumes) {
            let m = mass * v / total;
            let (_, about_centre) = primitive_inertia(&c.geometry, m);
            let d = Vector3::from(c.origin.xyz.0) - com;
            inertia +=
                about_centre + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * m;
        }
        assert!(
            (Vector3::from(inertial.origin.xyz.0) - com).norm() < 1e-8,
            "{} com",
            link.name
        );
        let i = &inertial.inertia;
        let written = Matrix3::new(
            i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
        );
        assert!(
            (written - inertia).amax() < 1e-10,
            "{}: {written} vs {inertia}",
            link.name
        );
        checked += 1;
    }
    assert_eq!(checked, 9, "base, seven links and the tool");
}

#[test]
fn the_tool_tip_sphere_is_centred_on_the_tool_tip_frame() {
    let robot = urdf_rs::read_file(lbr4_path()).unwrap();
    let tool = robot.links.iter().find(|l| l.name == "tool").unwrap();
    let tip_joint = robot
        .joints
        .iter()
        .find(|j| j.child.link == "tool_tip")
        .unwrap();
    let sphere = tool
        .collision
        .iter()
        .find(|c| matches!(c.geometry, urdf_rs::Geometry::Sphere { radius } if radius == 0.015))
        .expect("a 15 mm tip sphere");
    assert_eq!(sphere.origin.xyz.0, tip_joint.origin.xyz.0);
}
