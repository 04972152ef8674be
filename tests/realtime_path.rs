//! What `spg drive` does on a real robot's 1 kHz thread — the closed loop's control period (the
//! SPG step, the outcome counts) and the copy that hands each sample to the observers' thread
//! (`spg_workbench::deferred`) — allocates nothing from the first period on (the SPG builds its
//! fallback solvers when it is built), while the summary and the recorder run on their own
//! thread and see every step.

mod common;

use std::sync::atomic::AtomicBool;

use spg_alloc_count::{Counting, allocations_during};
use spg_ifc::{Controller, Flow, IfcRobot, LoopReport, RobotError, RobotState};
use spg_workbench::deferred;
use spg_workbench::runner::{self, Observer};
use spg_workbench::scene::Scene;
use spg_workbench::summary::SummaryObserver;

use common::*;

#[global_allocator]
static GLOBAL: Counting = Counting;

/// A robot that calls the controller on the calling thread, lagging 1 mrad behind each
/// set-point, and counts the allocations inside every call (the first period's apart).
struct Counted {
    n: usize,
    allocations: usize,
    first: usize,
    periods: u64,
}

impl IfcRobot for Counted {
    fn describe(&self) -> String {
        "a counted robot".into()
    }

    fn dof(&self) -> usize {
        self.n
    }

    fn run(
        &mut self,
        period: f64,
        q_v0: &[f64],
        controller: &mut dyn Controller,
    ) -> Result<LoopReport, RobotError> {
        let mut q = q_v0.to_vec();
        let qdot = vec![0.0; self.n];
        let mut q_v = q_v0.to_vec();
        loop {
            let state = RobotState {
                time: self.periods as f64 * period,
                q: &q,
                qdot: &qdot,
                tau: None,
                energy: None,
                contact: None,
                details: None,
            };
            let (flow, allocations) = allocations_during(|| controller.control(&state, &mut q_v));
            if self.periods == 0 {
                self.first = allocations;
            } else {
                self.allocations += allocations;
            }
            if flow == Flow::Finish {
                break;
            }
            self.periods += 1;
            for (q, v) in q.iter_mut().zip(&q_v) {
                *q = v - 1e-3;
            }
        }
        Ok(LoopReport::default())
    }
}

/// Counts the samples it sees, checking they come in order.
struct Seen(usize);

impl Observer for Seen {
    fn observe(&mut self, s: &spg_workbench::runner::Sample<'_>) {
        assert!(s.step >= self.0, "step {} after {} samples", s.step, self.0);
        assert_eq!(s.report.q_v_start.len(), s.state.q.len());
        self.0 += 1;
    }
}

/// What a run through the real-time path gave.
struct PathRun {
    stats: runner::RunStats,
    robot: Counted,
    summary: SummaryObserver,
    seen: usize,
    dropped: u64,
}

/// Runs `scene` on the counted robot the way `spg drive` runs a real one: the loop on this
/// thread with the forwarder as its one observer, the summary and a sample counter on their own
/// thread, `capacity` samples in flight.
fn through_the_real_time_path(scene: &Scene, capacity: usize) -> PathRun {
    let mut robot = Counted {
        n: scene.model.dof(),
        allocations: 0,
        first: 0,
        periods: 0,
    };
    let template = scene.spg_generator().unwrap().report().clone();
    let leaves = scene.application.as_ref().map_or(0, |a| a.leaves.len());
    let (mut forward, receive) = deferred::channel(scene.model.dof(), capacity, &template, leaves);
    let mut summary = SummaryObserver::for_scene(scene);
    let mut seen = Seen(0);
    let (stats, dropped) = std::thread::scope(|threads| {
        let observer = threads.spawn(|| {
            let mut observers: Vec<&mut dyn Observer> = vec![&mut summary, &mut seen];
            receive.run(&scene.model, scene.application.as_ref(), &mut observers)
        });
        let stats = runner::run_robot(
            &mut robot,
            scene,
            None,
            &mut [&mut forward],
            |_, _| {},
            &AtomicBool::new(false),
        )
        .unwrap();
        forward.close();
        (stats, observer.join().unwrap())
    });
    PathRun {
        stats,
        robot,
        summary,
        seen: seen.0,
        dropped,
    }
}

#[test]
fn the_real_time_path_allocates_nothing_and_the_observers_see_every_step() {
    for name in ["fr3/waypoints.toml", "fr3/press_circle.toml"] {
        let dir = temp_dir("realtime-path");
        let scene = Scene::from_text(
            root().join("scenes").join(name),
            &with_duration(&scene_text(name), 2.0),
        )
        .unwrap();
        let PathRun {
            stats,
            robot,
            seen,
            dropped,
            ..
        } = through_the_real_time_path(&scene, 64);
        assert_eq!(stats.steps, 1000, "{name}");
        assert_eq!(robot.periods, 1000, "{name}");
        assert_eq!(
            robot.first, 0,
            "{name}: {} allocations in the first control period",
            robot.first
        );
        assert_eq!(
            robot.allocations, 0,
            "{name}: {} allocations in control periods 2 to 1000",
            robot.allocations
        );
        // This robot runs as fast as it can, not in real time: the observers may fall behind
        // and the pool run dry; every step is then either observed or counted as dropped.
        assert!(seen > 0, "{name}: nothing observed");
        assert_eq!(
            seen as u64 + dropped,
            1000,
            "{name}: {} seen, {dropped} dropped",
            seen
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn phase_switches_on_the_real_time_path_allocate_nothing_and_reach_the_observers() {
    // The FR3 wipe with every phase ended by its clock (this robot touches nothing).
    let name = "skills/fr3_wipe.toml";
    let text = scene_text(name)
        .edit(
            "when = { h_s = { axis = \"fz\", below = -5.0 } }",
            "when = { time = { above = 0.3 } }",
        )
        .edit(
            "when = { error = { task = \"wrench\", below = 1.0, for = 0.3 } }",
            "when = { time = { above = 0.3 } }",
        )
        .edit("{ time = { above = 6.5 } }", "{ time = { above = 0.3 } }");
    let scene = Scene::from_text(root().join("scenes").join(name), &text).unwrap();
    let PathRun {
        stats,
        robot,
        summary,
        dropped,
        ..
    } = through_the_real_time_path(&scene, 4096);
    assert!(stats.ended_by_outcome, "{stats:?}");
    assert_eq!(
        robot.first + robot.allocations,
        0,
        "allocations in the control periods"
    );
    assert_eq!(dropped, 0, "a pool of 4096 holds the whole run");
    let summary = summary.finish(&scene.name, scene.spg.solver.kind, &stats, 0);
    let names: Vec<&str> = summary.phases.iter().map(|p| p.name.as_str()).collect();
    assert_eq!(names, ["approach", "press", "wipe", "retract"]);
    assert!(summary.phases[..3].iter().all(|p| {
        p.ended_by
            .as_deref()
            .is_some_and(|e| e.contains("time above 0.3"))
    }));
    assert!(
        summary.application_outcome.is_some(),
        "{:?}",
        summary.phases
    );
}
