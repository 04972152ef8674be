//! Joint-space mass matrix (composite rigid body algorithm) and gravity torque.
//!
//! Both use the poses of the last [`crate::forward_kinematics`] and need every moving body to
//! have mass ([`RobotModel::check_dynamics`]). Neither allocates.

use nalgebra::{DMatrix, Matrix3, Vector3};

use crate::data::RobotData;
use crate::error::ModelError;
use crate::model::{JointKind, RobotModel};

/// Fills the composite (subtree) mass, first moment and rotational inertia about the base origin
/// of every body, in the base frame.
fn composite_bodies(model: &RobotModel, data: &mut RobotData) -> Result<(), ModelError> {
    model.check_dynamics()?;
    let n = model.dof();
    let mut mass = 0.0;
    let mut moment = Vector3::zeros();
    let mut inertia = Matrix3::zeros();
    for k in (0..n).rev() {
        let body = model.bodies[k]
            .inertia
            .as_ref()
            .expect("check_dynamics guarantees an inertia per body");
        let pose = &data.body_poses[k];
        let r = pose.rotation.to_rotation_matrix();
        let c = pose * nalgebra::Point3::from(body.com) - nalgebra::Point3::origin();
        let about_com = r.matrix() * body.rotational * r.matrix().transpose();
        mass += body.mass;
        moment += c * body.mass;
        inertia +=
            about_com + (Matrix3::identity() * c.norm_squared() - c * c.transpose()) * body.mass;
        data.composite_mass[k] = mass;
        data.composite_moment[k] = moment;
        data.composite_inertia[k] = inertia;
    }
    Ok(())
}

/// The motion subspace of joint `j` as a twist at the base origin: (angular, linear).
fn motion_subspace(model: &RobotModel, data: &RobotData, j: usize) -> (Vector3<f64>, Vector3<f64>) {
    let z = data.axes[j];
    match model.joints[j].kind {
        JointKind::Prismatic => (Vector3::zeros(), z),
        _ => (z, data.origins[j].cross(&z)),
    }
}

/// Writes the joint-space mass matrix `M(q)` (n × n, symmetric positive definite) into `m`.
pub fn mass_matrix(
    model: &RobotModel,
    data: &mut RobotData,
    m: &mut DMatrix<f64>,
) -> Result<(), ModelError> {
    let n = model.dof();
    if m.nrows() != n || m.ncols() != n {
        return Err(ModelError::Dimension {
            what: "mass matrix rows and columns",
            expected: n,
            got: if m.nrows() != n { m.nrows() } else { m.ncols() },
        });
    }
    composite_bodies(model, data)?;
    for j in 0..n {
        // Spatial momentum of the composite body j moving with unit speed of joint j.
        let (w, v) = motion_subspace(model, data, j);
        let h = data.composite_moment[j];
        let angular = data.composite_inertia[j] * w + h.cross(&v);
        let linear = v * data.composite_mass[j] - h.cross(&w);
        for i in 0..=j {
            let (wi, vi) = motion_subspace(model, data, i);
            let mij = wi.dot(&angular) + vi.dot(&linear);
            m[(i, j)] = mij;
            m[(j, i)] = mij;
        }
    }
    Ok(())
}

/// Writes the gravity torque `g(q) = ∂V/∂q` into `tau_g`: the torque that holds the arm still
/// against gravity (the `τ_g` of paper eq. 1).
pub fn gravity_torque(
    model: &RobotModel,
    data: &mut RobotData,
    tau_g: &mut [f64],
) -> Result<(), ModelError> {
    let n = model.dof();
    if tau_g.len() != n {
        return Err(ModelError::Dimension {
            what: "gravity torque",
            expected: n,
            got: tau_g.len(),
        });
    }
    composite_bodies(model, data)?;
    let g = model.gravity;
    for (j, tau) in tau_g.iter_mut().enumerate() {
        let z = data.axes[j];
        let mass = data.composite_mass[j];
        *tau = match model.joints[j].kind {
            JointKind::Prismatic => -g.dot(&z) * mass,
            _ => -g.dot(&z.cross(&(data.composite_moment[j] - data.origins[j] * mass))),
        };
    }
    Ok(())
}

/// The potential energy `V(q) = −Σ m_k gᵀ c_k` of the moving bodies (J), zero at the base origin.
pub fn potential_energy(model: &RobotModel, data: &RobotData) -> Result<f64, ModelError> {
    model.check_dynamics()?;
    let mut v = 0.0;
    for (k, body) in model.bodies.iter().enumerate() {
        let body = body.inertia.as_ref().expect("checked above");
        let c = data.body_poses[k] * nalgebra::Point3::from(body.com);
        v -= body.mass * model.gravity.dot(&c.coords);
    }
    Ok(v)
}

/// The IFC damping for a damping ratio: `D_i = 2 ζ sqrt(K_i (M_ii + a_i))`, with the mass
/// matrix of the stretched arm (q = 0) and the drives' reflected rotor inertia `a` (empty:
/// none) — each joint as a mass-spring-damper of its own diagonal inertia.
pub fn damping_for_ratio(
    model: &RobotModel,
    stiffness: &[f64],
    armature: &[f64],
    zeta: f64,
) -> Result<Vec<f64>, ModelError> {
    let n = model.dof();
    let m = mass_matrix_at(model, &vec![0.0; n])?;
    Ok((0..n)
        .map(|i| {
            let a = armature.get(i).copied().unwrap_or(0.0);
            2.0 * zeta * (stiffness[i] * (m[(i, i)] + a)).sqrt()
        })
        .collect())
}

/// The mass matrix at `q`, in a new matrix.
fn mass_matrix_at(model: &RobotModel, q: &[f64]) -> Result<DMatrix<f64>, ModelError> {
    let n = model.dof();
    let mut data = RobotData::new(model);
    crate::forward_kinematics(model, &mut data, q)?;
    let mut m = DMatrix::zeros(n, n);
    mass_matrix(model, &mut data, &mut m)?;
    Ok(m)
}

/// The inertia each joint shows at `q` when the other joints move freely,
/// `1 / ((M(q) + diag(a))⁻¹)_ii` with the drives' reflected rotor inertia `a` (empty: none):
/// the smallest inertia the joint can show in that configuration (the largest, `M_ii + a_i`,
/// with the others held).
pub fn free_joint_inertia(
    model: &RobotModel,
    q: &[f64],
    armature: &[f64],
) -> Result<Vec<f64>, ModelError> {
    let n = model.dof();
    let mut m = mass_matrix_at(model, q)?;
    for i in 0..n {
        m[(i, i)] += armature.get(i).copied().unwrap_or(0.0);
    }
    let inverse = m
        .cholesky()
        .ok_or(ModelError::MassNotPositiveDefinite)?
        .inverse();
    Ok((0..n).map(|i| 1.0 / inverse[(i, i)]).collect())
}

/// The mass the tip frame's origin shows along the unit `direction` (base frame) at `q`, with
/// the drives' reflected rotor inertia `armature` (empty: none) and every joint free:
/// `1 / (dᵀ J_v (M(q) + diag(a))⁻¹ J_vᵀ d)` (the robot's Cartesian inertia along d, kg). What a
/// surface feels of the arm when the tool touches it along `direction`: infinite where the
/// joints cannot move the tip that way.
pub fn tip_effective_mass(
    model: &RobotModel,
    q: &[f64],
    armature: &[f64],
    direction: &Vector3<f64>,
) -> Result<f64, ModelError> {
    let n = model.dof();
    let mut data = RobotData::new(model);
    crate::forward_kinematics(model, &mut data, q)?;
    let mut m = DMatrix::zeros(n, n);
    mass_matrix(model, &mut data, &mut m)?;
    for i in 0..n {
        m[(i, i)] += armature.get(i).copied().unwrap_or(0.0);
    }
    let mut jacobian = crate::Jacobian::zeros(n);
    crate::frame_jacobian(model, &data, model.tip_frame(), &mut jacobian)?;
    let row = direction.transpose() * jacobian.fixed_rows::<3>(0);
    let solved = m
        .cholesky()
        .ok_or(ModelError::MassNotPositiveDefinite)?
        .solve(&row.transpose());
    let mobility = (row * solved)[(0, 0)];
    Ok(if mobility > 0.0 {
        1.0 / mobility
    } else {
        f64::INFINITY
    })
}
