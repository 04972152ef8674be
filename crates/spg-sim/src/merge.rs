//! Links fixed to their parent merged into it before the engine sees the URDF: a flange, a tool
//! and a tip frame hung on the last link by fixed joints become part of that link's body — its
//! colliders and its inertia — instead of bodies of their own that the multibody carries
//! through its mass matrix and kinematics at every step. The dynamics are the same (a fixed
//! joint adds nothing but a rigid body); the engine has fewer links.

use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rapier3d_urdf::urdf_rs::{Inertia, JointType, Pose, Robot, Vec3};

type Iso = nalgebra::Isometry3<f64>;

fn iso(p: &Pose) -> Iso {
    let [r, pi, y] = p.rpy.0;
    Iso::from_parts(
        Translation3::from(Vector3::from(p.xyz.0)),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_euler_angles(r, pi, y)),
    )
}

fn pose(i: &Iso) -> Pose {
    let (r, p, y) = i.rotation.euler_angles();
    let t = i.translation.vector;
    Pose {
        xyz: Vec3([t.x, t.y, t.z]),
        rpy: Vec3([r, p, y]),
    }
}

fn tensor(i: &Inertia) -> Matrix3<f64> {
    Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    )
}

/// The robot with every link that hangs on its parent by a fixed joint merged into the parent
/// (repeatedly: a chain of fixed links ends up on the first moving one, or on the root) — but
/// `base`, the chain's base, keeps its own body.
pub fn merge_fixed_links(robot: &Robot, base: &str) -> Robot {
    let mut robot = robot.clone();
    while let Some(k) = robot
        .joints
        .iter()
        .position(|j| matches!(j.joint_type, JointType::Fixed) && j.child.link != base)
    {
        let joint = robot.joints.remove(k);
        let (parent, child) = (joint.parent.link.clone(), joint.child.link.clone());
        let Some(c) = robot.links.iter().position(|l| l.name == child) else {
            continue;
        };
        let child_link = robot.links.remove(c);
        let Some(p) = robot.links.iter().position(|l| l.name == parent) else {
            // A fixed joint to a link the URDF does not have: leave the child out as the
            // loader would.
            continue;
        };
        let offset = iso(&joint.origin);
        let to = &mut robot.links[p];
        for mut v in child_link.visual {
            v.origin = pose(&(offset * iso(&v.origin)));
            to.visual.push(v);
        }
        for mut c in child_link.collision {
            c.origin = pose(&(offset * iso(&c.origin)));
            to.collision.push(c);
        }
        // Mass, centre of mass and inertia about it, all in the parent's frame.
        let (m1, m2) = (to.inertial.mass.value, child_link.inertial.mass.value);
        if m2 > 0.0 {
            let place = |origin: &Pose, inertia: &Inertia, frame: &Iso| {
                let o = frame * iso(origin);
                let r = o.rotation.to_rotation_matrix();
                (o.translation.vector, r * tensor(inertia) * r.transpose())
            };
            let (c1, i1) = place(&to.inertial.origin, &to.inertial.inertia, &Iso::identity());
            let (c2, i2) = place(
                &child_link.inertial.origin,
                &child_link.inertial.inertia,
                &offset,
            );
            let m = m1 + m2;
            let c = (c1 * m1 + c2 * m2) / m;
            let shift = |mass: f64, d: Vector3<f64>| {
                mass * (Matrix3::identity() * d.norm_squared() - d * d.transpose())
            };
            let i = i1 + shift(m1, c1 - c) + i2 + shift(m2, c2 - c);
            to.inertial.mass.value = m;
            to.inertial.origin = Pose {
                xyz: Vec3([c.x, c.y, c.z]),
                rpy: Vec3([0.0; 3]),
            };
            to.inertial.inertia = Inertia {
                ixx: i[(0, 0)],
                ixy: i[(0, 1)],
                ixz: i[(0, 2)],
                iyy: i[(1, 1)],
                iyz: i[(1, 2)],
                izz: i[(2, 2)],
            };
        }
        for j in robot.joints.iter_mut().filter(|j| j.parent.link == child) {
            j.parent.link = parent.clone();
            j.origin = pose(&(offset * iso(&j.origin)));
        }
    }
    robot
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tool_on_a_link_keeps_the_link_bodys_mass_centre_and_inertia() {
        let urdf = r#"<robot name="r">
          <link name="a"><inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="2"/>
            <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/></inertial>
            <collision><geometry><sphere radius="0.1"/></geometry></collision></link>
          <link name="tool"><inertial><origin xyz="0.1 0 0" rpy="0 0 1.5707963267948966"/>
            <mass value="1"/><inertia ixx="0.004" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.002"/>
            </inertial><collision><origin xyz="0 0 0.05"/><geometry><sphere radius="0.02"/></geometry></collision></link>
          <link name="tip"/>
          <joint name="mount" type="fixed"><parent link="a"/><child link="tool"/>
            <origin xyz="0 0 0.3" rpy="1.5707963267948966 0 0"/></joint>
          <joint name="tip_joint" type="fixed"><parent link="tool"/><child link="tip"/>
            <origin xyz="0 0 0.1"/></joint>
        </robot>"#;
        let robot = rapier3d_urdf::urdf_rs::read_from_string(urdf).unwrap();
        let merged = merge_fixed_links(&robot, "a");
        assert_eq!(merged.links.len(), 1);
        assert!(merged.joints.is_empty());
        let a = &merged.links[0];
        assert_eq!(a.collision.len(), 2);
        // The tool's sphere: 5 cm along its z, turned by the mount's roll onto −y, 0.3 m up.
        let c = a.collision[1].origin.xyz.0;
        for (got, want) in c.iter().zip([0.0, -0.05, 0.3]) {
            assert!((got - want).abs() < 1e-12, "{c:?}");
        }
        assert!((a.inertial.mass.value - 3.0).abs() < 1e-12);
        // The tool's centre: (0.1, 0, 0) in its frame → (0.1, 0, 0.3) in a's; with a's (0, 0, 0.1).
        let com = a.inertial.origin.xyz.0;
        for (got, want) in com.iter().zip([0.1 / 3.0, 0.0, (0.2 + 0.3) / 3.0]) {
            assert!((got - want).abs() < 1e-12, "{com:?}");
        }
        // Inertia about the combined centre, by hand: a's and the tool's own (the tool's turned
        // by yaw 90° then roll 90°: its x → z, its y → −x… diagonal 0.001, 0.002, 0.004 on
        // x, y, z), each shifted by the parallel-axis term.
        let i = &a.inertial.inertia;
        let (d1, d2) = (
            [-0.1 / 3.0, 0.0, 0.1 - 0.5 / 3.0],
            [0.1 - 0.1 / 3.0, 0.0, 0.3 - 0.5 / 3.0],
        );
        let par = |m: f64, d: [f64; 3], a: usize, b: usize| {
            let n2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            m * (if a == b { n2 } else { 0.0 } - d[a] * d[b])
        };
        let own = [
            [0.01 + 0.001, 0.0, 0.0],
            [0.0, 0.02 + 0.002, 0.0],
            [0.0, 0.0, 0.03 + 0.004],
        ];
        let want = |a: usize, b: usize| own[a][b] + par(2.0, d1, a, b) + par(1.0, d2, a, b);
        for (got, (a_, b_)) in [
            (i.ixx, (0, 0)),
            (i.iyy, (1, 1)),
            (i.izz, (2, 2)),
            (i.ixz, (0, 2)),
            (i.ixy, (0, 1)),
            (i.iyz, (1, 2)),
        ] {
            assert!(
                (got - want(a_, b_)).abs() < 1e-12,
                "{got} against {}",
                want(a_, b_)
            );
        }
    }
}
