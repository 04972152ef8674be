//! Mass matrix and gravity torque against independent references.

mod common;

use common::{Rng, lbr4, twisted};
use nalgebra::{DMatrix, Matrix3, Matrix6, Matrix6xX};
use spg_robot::{
    RobotData, RobotModel, forward_kinematics, frame_jacobian, gravity_torque, mass_matrix,
    potential_energy,
};

/// `Σ_k J_kᵀ M_k J_k` with each body's Jacobian at its centre of mass and its 6 × 6 inertia
/// `diag(m I, R I_c Rᵀ)`: the textbook definition the CRBA must reproduce.
fn mass_matrix_from_body_jacobians(model: &RobotModel, q: &[f64]) -> DMatrix<f64> {
    let n = model.dof();
    let mut data = RobotData::new(model);
    forward_kinematics(model, &mut data, q).unwrap();
    let mut m = DMatrix::zeros(n, n);
    let mut jac = Matrix6xX::zeros(n);
    for (k, body) in model.bodies().iter().enumerate() {
        let inertia = body.inertia.unwrap();
        let frame = model.frame_id(&body.links[0]).unwrap();
        frame_jacobian(model, &data, frame, &mut jac).unwrap();
        let pose = data.body_pose(k);
        let r = pose.rotation.to_rotation_matrix();
        let d = r * inertia.com; // body origin → com, base axes
        // v_com = v_origin + ω × d = v_origin − [d]× ω
        let mut j_com = jac.clone();
        for c in 0..n {
            let w = jac.fixed_view::<3, 1>(3, c).into_owned();
            let v = jac.fixed_view::<3, 1>(0, c).into_owned() + w.cross(&d);
            j_com.fixed_view_mut::<3, 1>(0, c).copy_from(&v);
        }
        let mut mk = Matrix6::zeros();
        mk.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Matrix3::identity() * inertia.mass));
        mk.fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(r.matrix() * inertia.rotational * r.matrix().transpose()));
        let jd = DMatrix::from_iterator(6, n, j_com.iter().copied());
        let mkd = DMatrix::from_iterator(6, 6, mk.iter().copied());
        m += jd.transpose() * mkd * jd;
    }
    m
}

fn check_mass_matrix(model: &RobotModel, seed: u64) {
    let n = model.dof();
    let mut rng = Rng::new(seed);
    let mut data = RobotData::new(model);
    let mut m = DMatrix::zeros(n, n);
    for _ in 0..100 {
        let q = rng.config(model);
        forward_kinematics(model, &mut data, &q).unwrap();
        mass_matrix(model, &mut data, &mut m).unwrap();
        assert_eq!(m, m.transpose(), "symmetric");
        let eig = m.clone().symmetric_eigenvalues();
        assert!(eig.min() > 0.0, "positive definite, eigenvalues {eig}");
        let reference = mass_matrix_from_body_jacobians(model, &q);
        let err = (&m - reference).amax();
        assert!(
            err < 1e-12 * m.amax().max(1.0) * 100.0,
            "CRBA differs by {err:e}"
        );
    }
}

#[test]
fn lbr4_mass_matrix_is_spd_and_equals_sum_of_body_terms() {
    check_mass_matrix(&lbr4(), 10);
}

#[test]
fn twisted_mass_matrix_is_spd_and_equals_sum_of_body_terms() {
    check_mass_matrix(&twisted(), 11);
}

fn check_gravity(model: &RobotModel, seed: u64) {
    let n = model.dof();
    let mut rng = Rng::new(seed);
    let mut data = RobotData::new(model);
    let mut g = vec![0.0; n];
    let h = 1e-6;
    for _ in 0..100 {
        let q = rng.config(model);
        forward_kinematics(model, &mut data, &q).unwrap();
        gravity_torque(model, &mut data, &mut g).unwrap();
        for j in 0..n {
            let mut qp = q.clone();
            qp[j] += h;
            forward_kinematics(model, &mut data, &qp).unwrap();
            let vp = potential_energy(model, &data).unwrap();
            let mut qm = q.clone();
            qm[j] -= h;
            forward_kinematics(model, &mut data, &qm).unwrap();
            let vm = potential_energy(model, &data).unwrap();
            let numeric = (vp - vm) / (2.0 * h);
            assert!(
                (g[j] - numeric).abs() < 1e-6,
                "joint {j}: {} vs {numeric}",
                g[j]
            );
        }
    }
}

#[test]
fn lbr4_gravity_is_the_gradient_of_potential_energy() {
    check_gravity(&lbr4(), 20);
}

#[test]
fn twisted_gravity_is_the_gradient_of_potential_energy() {
    check_gravity(&twisted(), 21);
}

#[test]
fn stretched_lbr4_needs_no_gravity_torque_and_a_bent_one_does() {
    let model = lbr4();
    let mut data = RobotData::new(&model);
    let mut g = vec![0.0; 7];
    forward_kinematics(&model, &mut data, &[0.0; 7]).unwrap();
    gravity_torque(&model, &mut data, &mut g).unwrap();
    assert!(g.iter().all(|t| t.abs() < 1e-12), "{g:?}");
    // Shoulder at 90°: everything above A2 hangs out horizontally.
    forward_kinematics(
        &model,
        &mut data,
        &[0.0, std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0, 0.0],
    )
    .unwrap();
    gravity_torque(&model, &mut data, &mut g).unwrap();
    let mass_above: f64 = model.bodies()[1..]
        .iter()
        .map(|b| b.inertia.unwrap().mass)
        .sum();
    assert!(
        g[1].abs() > mass_above * 9.81 * 0.3,
        "A2 holds the arm: {}",
        g[1]
    );
}

#[test]
fn lbr4_mass_is_about_sixteen_kilograms() {
    let model = lbr4();
    let moving: f64 = model.bodies().iter().map(|b| b.inertia.unwrap().mass).sum();
    // links 1–7 and the tool; the 1 kg base plate does not move.
    assert!((moving - 15.25).abs() < 1e-9, "{moving}");
}

#[test]
fn wrong_buffer_sizes_are_errors() {
    let model = lbr4();
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, &[0.0; 7]).unwrap();
    assert!(mass_matrix(&model, &mut data, &mut DMatrix::zeros(6, 7)).is_err());
    assert!(gravity_torque(&model, &mut data, &mut [0.0; 8]).is_err());
}
