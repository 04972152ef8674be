//! The paper's experiment (Sec. VI, Table I): what each specification must show.

use nalgebra::{Rotation3, Vector3};
use spg_workbench::runner::{self, Observer, Sample};
use spg_workbench::scene::Scene;

/// The checks of one run, gathered step by step.
#[derive(Default)]
struct Table1Checks {
    /// Rotation of the position task's frame (task → base).
    task_frame: Option<Rotation3<f64>>,
    position_task: usize,
    before: (f64, f64),
    normal_min: f64,
    normal_max: f64,
    path_sq: f64,
    path_n: usize,
    min_tank: f64,
    max_tau_s: f64,
    /// max |h_s| along base y and x (the task's y and z) after the first 0.5 s.
    max_h_s_y_x: (f64, f64),
    min_physical_y: f64,
    min_virtual_y: f64,
}

impl Observer for Table1Checks {
    fn observe(&mut self, s: &Sample<'_>) {
        let r = s.report;
        self.min_tank = r.tank_energy.iter().copied().fold(self.min_tank, f64::min);
        self.max_tau_s = r.tau_s.iter().fold(self.max_tau_s, |m, t| m.max(t.abs()));
        if s.t > 0.5 {
            self.max_h_s_y_x.0 = self.max_h_s_y_x.0.max(s.h_s[1].abs());
            self.max_h_s_y_x.1 = self.max_h_s_y_x.1.max(s.h_s[0].abs());
        }
        self.min_physical_y = self.min_physical_y.min(s.tip_physical.translation.y);
        self.min_virtual_y = self.min_virtual_y.min(s.tip_virtual.translation.y);
        if s.t >= self.before.0 && s.t <= self.before.1 {
            // The robot presses down: the normal force is minus the z of what it exerts.
            let normal = -s.contact[2];
            self.normal_min = self.normal_min.min(normal);
            self.normal_max = self.normal_max.max(normal);
            let task = &r.tasks[self.position_task];
            let desired = self.task_frame.unwrap()
                * Vector3::new(task.lower[0], task.lower[1], task.lower[2]);
            let e = (s.tip_virtual.translation.vector - desired).xy();
            self.path_sq += e.norm_squared();
            self.path_n += 1;
        }
    }
}

fn run(name: &str) -> (Table1Checks, runner::RunStats, Scene) {
    let path = format!("{}/../../scenes/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let scene = Scene::load(&path).unwrap();
    let position_task = scene
        .file
        .levels
        .iter()
        .flat_map(|l| &l.tasks)
        .position(|t| t.name == "position")
        .unwrap();
    let rpy = scene
        .file
        .levels
        .iter()
        .flat_map(|l| &l.tasks)
        .nth(position_task)
        .unwrap()
        .task_frame_rpy_deg
        .map(f64::to_radians);
    let mut checks = Table1Checks {
        task_frame: Some(Rotation3::from_euler_angles(rpy[0], rpy[1], rpy[2])),
        position_task,
        // The circle starts at 2 s; the tip meets the obstacle after 10 s.
        before: (2.5, 9.5),
        normal_min: f64::INFINITY,
        normal_max: f64::NEG_INFINITY,
        min_tank: f64::INFINITY,
        min_physical_y: f64::INFINITY,
        min_virtual_y: f64::INFINITY,
        ..Table1Checks::default()
    };
    let stats = runner::run(&scene, None, &mut [&mut checks], |_, _| {}).unwrap();
    (checks, stats, scene)
}

/// The +y face of the obstacle the circle runs into.
fn obstacle_face(scene: &Scene) -> f64 {
    let o = scene
        .sim
        .obstacles
        .iter()
        .find(|o| o.name == "obstacle")
        .unwrap();
    let spg_sim::Shape::Box { size } = o.shape else {
        panic!("a box")
    };
    o.position.y + size.y / 2.0
}

fn common(c: &Table1Checks, stats: &runner::RunStats) {
    assert!(c.min_tank >= 0.0, "tank energy went to {}", c.min_tank);
    assert_eq!(stats.fallbacks, 0, "{:?}", stats.first_problem);
    assert_eq!(stats.held, 0);
    assert!(
        c.normal_min >= 9.0 && c.normal_max <= 11.0,
        "normal force {}..{} N before the obstacle",
        c.normal_min,
        c.normal_max
    );
    let rms = (c.path_sq / c.path_n as f64).sqrt();
    assert!(
        rms < 1e-3,
        "virtual tip {rms} m RMS off the path in the table plane"
    );
}

#[test]
fn specification_a_the_obstacle_blocks_the_tip_and_forces_grow() {
    let (c, stats, scene) = run("table1_a");
    common(&c, &stats);
    let face = obstacle_face(&scene);
    assert!(
        c.min_physical_y >= face + 0.015 - 2e-3,
        "the physical tip passed the face: {} vs {face}",
        c.min_physical_y
    );
    assert!(
        c.min_virtual_y < face - 0.01,
        "the virtual tip goes on into the obstacle: {}",
        c.min_virtual_y
    );
    assert!(
        c.max_h_s_y_x.0 > 10.0 && c.max_h_s_y_x.1 > 10.0,
        "forces along y and z grow beyond 10 N: {:?}",
        c.max_h_s_y_x
    );
}

#[test]
fn specification_b_caps_the_joint_torques_at_5_nm() {
    let (c, stats, _) = run("table1_b");
    common(&c, &stats);
    assert!(c.max_tau_s <= 5.1, "|τ_s| reached {}", c.max_tau_s);
}

#[test]
fn specification_c_caps_the_tangential_forces_at_10_n() {
    let (c, stats, _) = run("table1_c");
    common(&c, &stats);
    assert!(
        c.max_h_s_y_x.0 <= 10.5 && c.max_h_s_y_x.1 <= 10.5,
        "|h_s,y|, |h_s,z| reached {:?}",
        c.max_h_s_y_x
    );
}
