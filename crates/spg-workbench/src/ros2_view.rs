//! The SPG's view on ROS 2 (`spg drive --robot ros2://…`): an observer that publishes what each
//! step computed through [`spg_ros2::view::ViewPublisher`] (topics in its documentation). It
//! runs on the observers' thread, never in the robot's loop.

use spg_ifc::RobotError;
use spg_ros2::Ros2Options;
use spg_ros2::view::{ViewPublisher, ViewSample};

use crate::runner::{Observer, Sample};
use crate::scene::Scene;
use crate::summary::violation;

/// Publishes every sample's h_s with its friction band, task errors, tank energy, phase and set-point.
pub struct Ros2View {
    publisher: ViewPublisher,
    phases: Vec<String>,
    errors: Vec<f64>,
}

impl Ros2View {
    /// Opens the view's topics for `scene` on the robot's domain and namespace; `tasks` are the
    /// stack's task names, in its reports' order.
    pub fn open(
        options: &Ros2Options,
        scene: &Scene,
        tasks: &[String],
    ) -> Result<Ros2View, RobotError> {
        let model = &scene.model;
        let frame = &model.frames()[model.base_frame().index()].name;
        let joints: Vec<String> = model.joints().iter().map(|j| j.name.clone()).collect();
        let phases = match &scene.application {
            Some(app) => app.phases.iter().map(|p| p.name.clone()).collect(),
            None => vec![scene.name.clone()],
        };
        Ok(Ros2View {
            publisher: ViewPublisher::open(options, frame, tasks, &joints)?,
            errors: vec![0.0; tasks.len()],
            phases,
        })
    }

    /// Steps of which some topic's sample was refused by the middleware.
    pub fn failures(&self) -> u64 {
        self.publisher.failures()
    }
}

impl Observer for Ros2View {
    fn observe(&mut self, s: &Sample<'_>) {
        for (e, task) in self.errors.iter_mut().zip(&s.report.tasks) {
            *e = task
                .sigma
                .iter()
                .zip(task.lower.iter().zip(&task.upper))
                .map(|(&v, (&lo, &hi))| violation(v, lo, hi).powi(2))
                .sum::<f64>()
                .sqrt();
        }
        let phase = self.phases.get(s.phase).map_or("", String::as_str);
        self.publisher.publish(&ViewSample {
            t: s.t,
            h_s: s.h_s.into(),
            h_s_band: s.report.tip_wrench_band,
            task_errors: &self.errors,
            tank_energy: &s.report.tank_energy,
            phase,
            q_v: &s.report.q_v,
        });
    }
}
