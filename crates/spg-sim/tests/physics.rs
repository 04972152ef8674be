//! The simulated IFC robot against the robot model and against statics and dynamics.

use nalgebra::{DMatrix, Matrix6xX, Vector3};
use spg_robot::{
    PinvDamping, RobotData, RobotModel, forward_kinematics, frame_jacobian,
    jacobian_transpose_pinv, mass_matrix,
};
use spg_sim::{Obstacle, SimConfig, Simulation};

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/lbr4/lbr4.urdf");
/// Tool pointing straight down, tip at (0.541, 0, 0.233).
const Q_DOWN: [f64; 7] = [0.0, 0.6, 0.0, -1.6, 0.0, 0.9416, 0.0];

fn model() -> RobotModel {
    RobotModel::from_urdf_file(URDF, "base_link", "tool_tip").unwrap()
}

fn config(q0: &[f64]) -> SimConfig {
    SimConfig::new(URDF, &model(), "tool_tip", 200.0, 0.7, q0.to_vec()).unwrap()
}

fn tip_of(q: &[f64]) -> Vector3<f64> {
    let m = model();
    let mut d = RobotData::new(&m);
    forward_kinematics(&m, &mut d, q).unwrap();
    d.frame_pose(m.tip_frame()).translation.vector
}

#[test]
fn engine_link_poses_match_the_robot_model() {
    let m = model();
    let mut data = RobotData::new(&m);
    for q in [[0.0; 7], Q_DOWN, [0.4, -0.8, 1.2, 1.0, -2.0, -0.7, 2.5]] {
        let sim = Simulation::new(config(&q)).unwrap();
        forward_kinematics(&m, &mut data, &q).unwrap();
        for (name, pose) in sim.link_names().iter().zip(sim.link_poses()) {
            let expected = data.frame_pose(m.frame_id(name).unwrap());
            let dp = (pose.translation.vector - expected.translation.vector).norm();
            let dr = (pose.rotation * expected.rotation.inverse()).angle();
            assert!(
                dp < 1e-5 && dr < 1e-5,
                "{name} at {q:?}: {dp:e} m, {dr:e} rad"
            );
        }
        for (a, b) in sim.readout().q.iter().zip(&q) {
            assert!((a - b).abs() < 1e-6, "q0 is set exactly");
        }
        assert!((sim.tip_pose().translation.vector - tip_of(&q)).norm() < 1e-5);
    }
}

#[test]
fn with_gravity_compensated_a_resting_arm_does_not_move() {
    for q in [
        [0.0; 7],
        Q_DOWN,
        [0.4, -0.8, 1.2, 1.0, -2.0, -0.7, 2.5],
        [1.0, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0],
    ] {
        let mut sim = Simulation::new(config(&q)).unwrap();
        for _ in 0..5000 {
            sim.step();
        }
        let drift = sim
            .readout()
            .q
            .iter()
            .zip(&q)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(drift < 1e-4, "{q:?}: drift {drift:e} rad in 5 s");
    }
}

/// The configuration of the A2 tests: A2 bent, the others to be made nearly rigid.
const A2_Q0: [f64; 7] = [0.0, 0.5, 0.0, -1.0, 0.0, 0.5, 0.0];

/// A2's inertia M_11 at [`A2_Q0`], from the robot model.
fn a2_inertia() -> f64 {
    let m = model();
    let mut data = RobotData::new(&m);
    forward_kinematics(&m, &mut data, &A2_Q0).unwrap();
    let mut mm = DMatrix::zeros(7, 7);
    mass_matrix(&m, &mut data, &mut mm).unwrap();
    mm[(1, 1)]
}

/// A simulation at [`A2_Q0`] in which every other joint is nearly rigid (so A2 sees exactly
/// M_11) and A2 has stiffness `k` and damping `d`.
fn a2_alone(k: f64, d: f64) -> Simulation {
    let mut cfg = config(&A2_Q0);
    cfg.stiffness = vec![1e5; 7];
    cfg.damping = vec![2.0 * 1e5f64.sqrt(); 7];
    cfg.stiffness[1] = k;
    cfg.damping[1] = d;
    Simulation::new(cfg).unwrap()
}

#[test]
fn a_joint_step_rings_at_the_frequency_the_mass_matrix_predicts() {
    let q0 = A2_Q0;
    let k = 200.0;
    let inertia = a2_inertia();
    let zeta = 0.05;
    let mut sim = a2_alone(k, 2.0 * zeta * (k * inertia).sqrt());
    let mut q_v = q0;
    q_v[1] += 0.01;
    sim.set_setpoint(&q_v).unwrap();
    // Upward crossings of the set-point give the damped period.
    let mut crossings = Vec::new();
    let mut prev = sim.readout().q[1] - q_v[1];
    for _ in 0..6000 {
        let r = sim.step();
        let e = r.q[1] - q_v[1];
        if prev < 0.0 && e >= 0.0 {
            crossings.push(r.time - 0.001 * e / (e - prev));
        }
        prev = e;
    }
    assert!(crossings.len() >= 4, "{crossings:?}");
    let period = (crossings[3] - crossings[0]) / 3.0;
    let omega_n = (k / inertia).sqrt();
    let expected = 2.0 * std::f64::consts::PI / (omega_n * (1.0 - zeta * zeta).sqrt());
    assert!(
        (period / expected - 1.0).abs() < 0.05,
        "period {period} s, expected {expected} s"
    );
}

#[test]
fn a_torque_past_the_effort_limit_is_clamped_at_it() {
    // A2 (effort 176 Nm) pulled 2 rad at K = 200 Nm/rad: 400 Nm asked. The other joints nearly
    // rigid, so A2 sees M_11: clamped, it accelerates at 176 Nm / M_11 while K(q_v − q) − D q̇
    // stays above the limit; unclamped it would start at 400 Nm / M_11. (The implicit joint spring
    // has no clamp: the drive hands such a joint to the engine's force-based motor.)
    let q0 = A2_Q0;
    let effort = model().joints()[1].limits.effort;
    assert_eq!(effort, 176.0);
    let (inertia, mut sim) = (a2_inertia(), a2_alone(200.0, 5.0));
    let mut q_v = q0;
    q_v[1] += 2.0;
    sim.set_setpoint(&q_v).unwrap();
    let steps = 20;
    for _ in 0..steps {
        let r = sim.step();
        assert_eq!(r.tau[1], effort, "the torque read is the limit");
    }
    // Semi-implicit Euler: the n-th step moves by n·a·h², n(n+1)/2·a·h² in all.
    let (n, h) = (steps as f64, 0.001);
    let t = n * h;
    let moved = sim.readout().q[1] - q0[1];
    let expected = effort / inertia * h * h * n * (n + 1.0) / 2.0;
    assert!(
        (moved / expected - 1.0).abs() < 0.05,
        "A2 moved {moved} rad in {t} s, {expected} rad at the effort limit"
    );
}

fn table_under(tip: Vector3<f64>, friction: f64) -> Obstacle {
    // The tip sphere (r = 15 mm) rests on the table's top face.
    let mut t = Obstacle::table(tip.x, tip.y, tip.z - 0.015, Vector3::new(0.6, 0.8, 0.1));
    t.friction = friction;
    t
}

/// Pushes the tip down into the table by lowering the virtual tip 5 cm; returns the simulation.
fn pressing(friction: f64) -> (Simulation, [f64; 7]) {
    pressing_with(friction, false)
}

fn pressing_with(friction: f64, merge_fixed_links: bool) -> (Simulation, [f64; 7]) {
    let mut cfg = config(&Q_DOWN);
    cfg.merge_fixed_links = merge_fixed_links;
    cfg.obstacles.push(table_under(tip_of(&Q_DOWN), friction));
    let mut sim = Simulation::new(cfg).unwrap();
    // A virtual set-point 5 cm lower (via the model's Jacobian, a small step).
    let m = model();
    let mut data = RobotData::new(&m);
    forward_kinematics(&m, &mut data, &Q_DOWN).unwrap();
    let mut j = Matrix6xX::zeros(7);
    frame_jacobian(&m, &data, m.tip_frame(), &mut j).unwrap();
    let jd = DMatrix::from_iterator(6, 7, j.iter().copied());
    let dx = nalgebra::DVector::from_vec(vec![0.0, 0.0, -0.05, 0.0, 0.0, 0.0]);
    let dq = jd.pseudo_inverse(1e-9).unwrap() * dx;
    let mut q_v = Q_DOWN;
    for i in 0..7 {
        q_v[i] += dq[i];
    }
    sim.set_setpoint(&q_v).unwrap();
    for _ in 0..3000 {
        sim.step();
    }
    (sim, q_v)
}

#[test]
fn a_static_press_matches_the_static_wrench_estimate() {
    let (sim, q_v) = pressing(0.5);
    let r = sim.readout();
    let w = r.tool_wrench();
    assert!(
        r.qdot.iter().all(|v| v.abs() < 1e-3),
        "at rest: {:?}",
        r.qdot
    );
    assert!(w[2] > 5.0, "the table pushes up: {w}");
    // Estimate h_s = J⁺ᵀ K (q_v − q): the wrench the springs exert on the table.
    let m = model();
    let mut data = RobotData::new(&m);
    forward_kinematics(&m, &mut data, &r.q).unwrap();
    let mut j = Matrix6xX::zeros(7);
    frame_jacobian(&m, &data, m.tip_frame(), &mut j).unwrap();
    let mut pinv = Matrix6xX::zeros(7);
    jacobian_transpose_pinv(&j, PinvDamping::default(), &mut pinv);
    let tau_s = nalgebra::DVector::from_iterator(7, (0..7).map(|i| 200.0 * (q_v[i] - r.q[i])));
    let h = &pinv * &tau_s;
    let normal = -h[2];
    assert!(
        (normal - w[2]).abs() < 0.02 * w[2],
        "estimate {normal} N vs measured {} N",
        w[2]
    );
    // Statics: Jᵀ F_contact + τ = 0.
    let tau = nalgebra::DVector::from_vec(r.tau.clone());
    let residual = j.transpose() * w + tau;
    assert!(residual.amax() < 0.02 * w[2], "Jᵀ F + τ = {residual}");
    // The soft contact gives a little under the load, never 2 mm.
    assert!(
        r.max_penetration() > 0.0 && r.max_penetration() < 2e-3,
        "{}",
        r.max_penetration()
    );
    // All of it comes from the table (obstacle 0), none from an obstacle that is not there.
    assert_eq!(r.tool_wrench_from(0), w);
    assert_eq!(r.tool_wrench_from(1), nalgebra::Vector6::zeros());
}

#[test]
fn fixed_links_merged_into_their_parent_keep_the_physics() {
    let (apart, _) = pressing_with(0.5, false);
    let (merged, _) = pressing_with(0.5, true);
    // Fewer engine links: the flange and the tool are part of link_7's body.
    let fixed = ["flange", "tool", "tool_tip"];
    assert!(
        !merged
            .link_names()
            .iter()
            .any(|n| fixed.contains(&n.as_str())),
        "{:?}",
        merged.link_names()
    );
    assert!(
        merged.link_names().len() < apart.link_names().len(),
        "{:?} against {:?}",
        merged.link_names(),
        apart.link_names()
    );
    let (a, m) = (apart.readout(), merged.readout());
    // The same press, to the engine's f32 rounding: force, joints, the tool's contact.
    let (wa, wm) = (a.tool_wrench(), m.tool_wrench());
    assert!((wa - wm).norm() < 1e-3 * wa.norm(), "{wa} against {wm}");
    for (qa, qm) in a.q.iter().zip(&m.q) {
        assert!((qa - qm).abs() < 1e-5, "{:?} against {:?}", a.q, m.q);
    }
    assert!(m.contacts.iter().all(|c| c.on_tool), "{:?}", m.contacts);
}

#[test]
fn sliding_along_the_table_meets_coulomb_friction() {
    for mu in [0.2, 0.6] {
        let (mut sim, mut q_v) = pressing(mu);
        // Swing A1 so that the tip slides sideways (along y) at about 0.1 m/s.
        let mut tangential = Vec::new();
        let mut last = sim.tip_pose().translation.vector;
        for k in 0..400 {
            q_v[0] += 0.2 * 0.002;
            let w = sim.run_setpoint(&q_v).unwrap().tool_wrench();
            let now = sim.tip_pose().translation.vector;
            let speed = (now - last).xy().norm() / 0.002;
            last = now;
            // Only while sliding: sticking friction may be anything up to μN.
            if k > 20 && speed > 0.02 {
                tangential.push(w.x.hypot(w.y) / w[2]);
            }
        }
        assert!(
            tangential.len() > 100,
            "μ = {mu}: slid for {} set-points only",
            tangential.len()
        );
        let worst = tangential
            .iter()
            .map(|r| (r - mu).abs())
            .fold(0.0, f64::max);
        assert!(
            worst < 0.01 * mu,
            "μ = {mu}: tangential/normal off by up to {worst}"
        );
    }
}

#[test]
fn an_obstacle_stops_the_tip_at_its_face() {
    // A low box whose −y face is 3 cm beside the tip (only the tool reaches it); A1 swings the
    // virtual tip into it until the contact force passes 20 N, then holds.
    let tip = tip_of(&Q_DOWN);
    let face = tip.y + 0.03;
    let mut cfg = config(&Q_DOWN);
    let size = Vector3::new(0.2, 0.1, 0.15);
    cfg.obstacles.push(Obstacle::cuboid(
        "obstacle",
        Vector3::new(tip.x, face + 0.05, tip.z - 0.025),
        size,
    ));
    let mut sim = Simulation::new(cfg).unwrap();
    let mut q_v = Q_DOWN;
    let mut pressed = 0;
    for _ in 0..4000 {
        let r = sim.run_setpoint(&q_v).unwrap().clone();
        let w = r.tool_wrench();
        let f = w.fixed_rows::<3>(0).norm();
        assert!(
            r.contacts.iter().all(|c| c.on_tool),
            "only the tool touches: {:?}",
            r.contacts
        );
        if f > 20.0 {
            pressed += 1;
        } else if pressed == 0 {
            q_v[0] += 5e-5; // about 1.4 cm/s at the tip
        }
        if f > 0.5 {
            let sphere = sim.tip_pose().translation.vector.y + 0.015;
            assert!(
                (sphere - face).abs() < 2e-3,
                "the sphere rests on the face: {sphere} vs {face}"
            );
            assert!(
                r.max_penetration() < 2e-3,
                "penetration {} at {f} N",
                r.max_penetration()
            );
            assert!(w.y < -0.9 * f, "the face pushes back along −y: {w}");
        }
    }
    assert!(
        pressed > 100,
        "the tip held 20 N against the obstacle ({pressed} set-points)"
    );
}

#[test]
fn runs_are_bitwise_repeatable() {
    let run = || {
        let (mut sim, mut q_v) = pressing(0.4);
        let mut trace = Vec::new();
        for _ in 0..200 {
            q_v[0] += 0.0005;
            let r = sim.run_setpoint(&q_v).unwrap();
            trace.extend(r.q.iter().map(|v| v.to_bits()));
            trace.extend(r.tool_wrench().iter().map(|v| v.to_bits()));
        }
        trace
    };
    assert_eq!(run(), run());
}

#[test]
fn bad_configurations_name_the_field() {
    let mut cfg = config(&Q_DOWN);
    cfg.setpoint_period = 0.0025;
    assert!(
        Simulation::new(cfg)
            .err()
            .unwrap()
            .to_string()
            .contains("not a whole multiple of dt")
    );
    let mut cfg = config(&Q_DOWN);
    cfg.stiffness[2] = 0.0;
    assert!(
        Simulation::new(cfg)
            .err()
            .unwrap()
            .to_string()
            .contains("stiffness[2]")
    );
    let mut cfg = config(&Q_DOWN);
    cfg.obstacles.push(Obstacle::cuboid(
        "wall",
        Vector3::zeros(),
        Vector3::new(0.1, -0.1, 0.1),
    ));
    let e = Simulation::new(cfg).err().unwrap().to_string();
    assert!(e.contains("obstacles[0] ('wall').size.y"), "{e}");
    let mut cfg = config(&Q_DOWN);
    cfg.urdf = "missing.urdf".into();
    assert!(
        Simulation::new(cfg)
            .err()
            .unwrap()
            .to_string()
            .starts_with("missing.urdf: cannot read URDF")
    );
    let mut sim = Simulation::new(config(&Q_DOWN)).unwrap();
    assert!(sim.set_setpoint(&[f64::NAN; 7]).is_err());
    assert_eq!(sim.setpoint(), Q_DOWN);
}

/// Handing the engine a joint's limit constraint only near the limit
/// (`SimConfig::prune_idle_limits`) is the same step as rapier's way, a row for every limited
/// joint every step: while the tool slides on the table with friction, and while the last joint
/// is driven through its limit into the stop and held there.
#[test]
fn limit_constraints_only_near_the_limits_change_nothing() {
    let run = |prune: bool| {
        let tip = tip_of(&Q_DOWN);
        let mut cfg = config(&Q_DOWN);
        cfg.prune_idle_limits = prune;
        let mut table = Obstacle::table(tip.x, tip.y, tip.z - 0.01, Vector3::new(0.6, 0.8, 0.1));
        table.friction = 0.3;
        cfg.obstacles.push(table);
        let upper = model().joints()[6].limits.upper;
        let mut sim = Simulation::new(cfg).unwrap();
        let mut trace = Vec::new();
        let mut q_v = Q_DOWN;
        for k in 0..3000 {
            let t = k as f64 * 1e-3;
            q_v[0] = 0.15 * (2.0 * t).sin();
            // Joint 7 runs through its limit at 1.5 rad/s to a set-point 0.2 rad beyond it.
            q_v[6] = (1.5 * t).min(upper + 0.2);
            sim.set_setpoint(&q_v).unwrap();
            let r = sim.step();
            trace.push((
                r.q.clone(),
                r.qdot.clone(),
                r.tau.clone(),
                r.tool_wrench_impulse,
            ));
        }
        (trace, upper)
    };
    let (pruned, upper) = run(true);
    let (every, _) = run(false);
    let last = &pruned.last().unwrap().0;
    assert!(
        last[6] > upper - 1e-3 && last[6] < upper + 0.05,
        "joint 7 at its stop: {} against {upper}",
        last[6]
    );
    assert!(
        pruned.last().unwrap().3.z.abs() > 0.1,
        "the tool pressed on the table"
    );
    let mut worst = 0.0f64;
    for ((q, qdot, tau, w), (q2, qdot2, tau2, w2)) in pruned.iter().zip(&every) {
        for (a, b) in q
            .iter()
            .chain(qdot)
            .chain(tau)
            .zip(q2.iter().chain(qdot2).chain(tau2))
        {
            worst = worst.max((a - b).abs());
        }
        worst = worst.max((w - w2).abs().max());
    }
    eprintln!("largest difference over 3 s: {worst:e}");
    assert_eq!(worst, 0.0, "the two steppings differ by up to {worst:e}");
}
