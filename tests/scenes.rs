//! Every scene in `scenes/` loads, and the user scenes do what their descriptions say.

mod common;

use common::{SceneEdit, friction_force_bound, readout, root, scene_text};

use spg_workbench::runner::{self, Observer, Sample};
use spg_workbench::scene::Scene;

fn scene(name: &str) -> Scene {
    Scene::load(format!(
        "{}/../../scenes/{name}.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

/// A few numbers of one SPG step.
struct Row {
    t: f64,
    q: Vec<f64>,
    normal_force: f64,
    /// The static estimate's normal force (what the SPG controls without a force sensor).
    estimate: f64,
    /// The largest normal force the joints' dry friction can put between the estimate and the
    /// true force at this configuration (`Σ_j |(J⁺ᵀ)_zj| c_j`; 0 on the ideal robot).
    friction_bound: f64,
    tip: nalgebra::Vector3<f64>,
    min_tank: f64,
}

/// The rows of a run.
struct Trace {
    rows: Vec<Row>,
    model: spg_robot::RobotModel,
    data: spg_robot::RobotData,
    jacobian: spg_robot::Jacobian,
    coulomb: Vec<f64>,
}

impl Trace {
    fn new(scene: &Scene) -> Trace {
        Trace {
            rows: Vec::new(),
            model: scene.model.clone(),
            data: spg_robot::RobotData::new(&scene.model),
            jacobian: spg_robot::Jacobian::zeros(scene.model.dof()),
            coulomb: scene.sim.ifc.coulomb.clone(),
        }
    }
}

impl Observer for Trace {
    fn observe(&mut self, s: &Sample<'_>) {
        let tank = s
            .report
            .tank_energy
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let q = &readout(s).q;
        let mut friction_bound = 0.0;
        if !self.coulomb.is_empty() {
            spg_robot::forward_kinematics(&self.model, &mut self.data, q).unwrap();
            spg_robot::frame_jacobian(
                &self.model,
                &self.data,
                self.model.tip_frame(),
                &mut self.jacobian,
            )
            .unwrap();
            let pinv = self.jacobian.transpose().pseudo_inverse(1e-9).unwrap();
            friction_bound = friction_force_bound(&pinv, &self.coulomb, Some(2));
        }
        self.rows.push(Row {
            t: s.t,
            q: q.clone(),
            normal_force: -s.contact[2],
            estimate: -s.h_s[2],
            friction_bound,
            tip: s.tip_physical.translation.vector,
            min_tank: tank,
        });
    }
}

fn run(name: &str) -> (Scene, Trace) {
    let scene = scene(name);
    let mut trace = Trace::new(&scene);
    let stats = runner::run(&scene, None, &mut [&mut trace], |_, _| {}).unwrap();
    assert_eq!(
        (stats.fallbacks, stats.held),
        (0, 0),
        "{name}: {:?}",
        stats.first_problem
    );
    assert!(
        trace.rows.iter().all(|r| r.min_tank >= 0.0),
        "{name}: the tank stays non-negative"
    );
    (scene, trace)
}

#[test]
fn every_shipped_scene_and_sweep_loads() {
    // Every TOML file in every folder of `scenes/`: a sweep (it names a base scene) expands and
    // checks every point as a scene, a scene loads as one.
    let files = common::shipped_toml_files();
    let (mut scenes, mut sweeps) = (0, 0);
    for path in &files {
        if common::is_sweep(path) {
            spg_workbench::sweep::Sweep::load(path).unwrap_or_else(|e| panic!("{e}"));
            sweeps += 1;
        } else {
            Scene::load(path).unwrap_or_else(|e| panic!("{e}"));
            scenes += 1;
        }
    }
    // The folders hold both kinds: a walk that missed a folder would find fewer.
    for dir in ["fr3", "skills", "sweeps"] {
        assert!(
            files.iter().any(|p| p.parent().unwrap().ends_with(dir)),
            "nothing found in scenes/{dir}: {files:?}"
        );
    }
    assert!(scenes > 0 && sweeps > 0, "{files:?}");
}

#[test]
fn posture_change_follows_the_waypoints_and_returns() {
    let (scene, trace) = run("posture_change");
    let at = |t: f64| &trace.rows.iter().find(|r| r.t >= t).unwrap().q;
    let out = [0.8, 0.2, -0.5, -1.2, 0.6, 0.6, 1.0];
    for (q, target) in at(3.9).iter().zip(out) {
        assert!((q - target).abs() < 0.02, "out: {q} vs {target}");
    }
    let last = &trace.rows.last().unwrap().q;
    for (q, q0) in last.iter().zip(&scene.file.robot.q0) {
        assert!((q - q0).abs() < 0.02, "back: {q} vs {q0}");
    }
}

#[test]
fn press_release_steps_the_force() {
    let (_, trace) = run("press_release");
    // Every window holds the samples it should (500 per second), so `all` cannot pass empty.
    let window = |a: f64, b: f64| {
        let forces: Vec<&Row> = trace.rows.iter().filter(|r| r.t >= a && r.t <= b).collect();
        assert!(forces.len() as f64 >= (b - a) * 500.0, "window {a}–{b} s");
        forces
    };
    // On the scene's robot (the lbr preset) the estimate holds each force step; the true force
    // differs from it by no more than the joints' residual friction can hide in it.
    let within = |rows: Vec<&Row>, f: f64, tol: f64| {
        rows.iter().all(|r| {
            (r.estimate - f).abs() < tol && (r.normal_force - f).abs() < tol + r.friction_bound
        })
    };
    assert!(within(window(1.5, 3.0), 5.0, 0.5), "5 N");
    assert!(within(window(4.0, 6.0), 15.0, 1.0), "15 N");
    assert!(within(window(7.0, 9.0), 0.0, 0.5), "released");
    assert!(
        window(1.5, 3.0).iter().any(|r| r.friction_bound > 0.1),
        "the preset's friction"
    );
}

#[test]
fn obstacle_collision_stops_the_tool_at_the_face() {
    let (scene, trace) = run("obstacle_collision");
    let o = &scene.sim.obstacles[0];
    let spg_sim::Shape::Box { size } = o.shape else {
        panic!()
    };
    let face = o.position.y + size.y / 2.0;
    let min_y = trace
        .rows
        .iter()
        .map(|r| r.tip.y)
        .fold(f64::INFINITY, f64::min);
    assert!(
        min_y >= face + 0.015 - 3e-3,
        "the tip sphere stops at the face: {min_y} vs {face}"
    );
    assert!(min_y < face + 0.015 + 5e-3, "and reaches it");
}

#[test]
fn joint_limit_approach_stops_at_the_limit() {
    let (scene, trace) = run("joint_limit_approach");
    let limit = scene.spg.limits.upper[0];
    let max_q = trace.rows.iter().map(|r| r.q[0]).fold(f64::MIN, f64::max);
    assert!(max_q <= limit + 2e-3, "A1 at {max_q}, limit {limit}");
    assert!(max_q > limit - 0.02, "A1 gets to its limit: {max_q}");
}

#[test]
fn a_circle_phase_is_read_in_degrees() {
    #[derive(serde::Deserialize)]
    struct Bound {
        target: spg_core::Trajectory,
    }
    let text = "target = { circle = { center = [0.0, 0.0], u = [1.0, 0.0], v = [0.0, 1.0], \
                radius = 0.5, frequency = 0.1, phase_deg = 90.0 } }";
    let bound: Bound = toml::from_str(text).unwrap();
    let spg_core::Trajectory::Circle { phase, t0, .. } = bound.target else {
        panic!("a circle: {:?}", bound.target)
    };
    assert_eq!((phase, t0), (std::f64::consts::FRAC_PI_2, 0.0));
    let (mut x, mut r) = ([0.0; 2], [0.0; 2]);
    bound.target.evaluate(0.0, &mut x, &mut r);
    assert!(x[0].abs() < 1e-12 && (x[1] - 0.5).abs() < 1e-12, "{x:?}");
}

#[test]
fn an_obstacle_moves_from_where_its_last_move_ended() {
    // Up 5 mm, then back down: the second move starts where the first ended, so at 0.1 m/s it
    // takes as long as the first (50 ms), not the no time a move from the start would take.
    let text = scene_text("table1_c.toml").edit(
        "[run]",
        "[[events]]\nt = 0.5\nobstacle = \"table\"\nposition = [0.5, -0.1, 0.1718]\nspeed = 0.1\n\n\
         [[events]]\nt = 0.8\nobstacle = \"table\"\nposition = [0.5, -0.1, 0.1668]\nspeed = 0.1\n\n\
         [[events]]\nt = 0.9\nobstacle = \"obstacle\"\nremove = true\n\n[run]",
    );
    let scene = Scene::from_text(root().join("scenes/table1_c.toml"), &text).unwrap();
    let moves = scene.event_moves();
    let up = moves[0].expect("a move");
    let down = moves[1].expect("a move");
    assert!((up.duration - 0.05).abs() < 1e-9, "{up:?}");
    assert!((down.from.z - 0.1718).abs() < 1e-12, "{down:?}");
    assert!((down.duration - 0.05).abs() < 1e-9, "{down:?}");
    assert_eq!(moves[2], None, "a removal is no move");
}
