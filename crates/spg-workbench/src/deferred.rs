//! Observers off the robot's real-time thread. A real robot calls the closed loop from its
//! 1 kHz callback, where nothing may allocate, lock or write a file; the recorder and the
//! summary run on another thread instead. [`channel`] makes the two ends: a [`Forwarder`] — the
//! one observer the loop calls — copies each sample into a buffer taken from a pool
//! (preallocated, lock-free queues; a copy allocates nothing once the buffer has held one
//! report) and queues it; [`Receiver::run`] rebuilds each sample on its own thread and hands it
//! to the real observers in order. When the observers fall behind and the pool is empty, a
//! sample is dropped and counted, never waited for.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use crossbeam_queue::ArrayQueue;
use nalgebra::Vector6;
use spg_core::StepReport;
use spg_ifc::{ContactMeasure, RobotState};
use spg_robot::{RobotData, RobotModel, forward_kinematics};

use crate::runner::{Observer, Sample};
use crate::skill::{Application, Switch, Transition};

/// One sample as copied off the real-time thread.
struct Slot {
    step: usize,
    t: f64,
    time: f64,
    q: Vec<f64>,
    qdot: Vec<f64>,
    report: StepReport,
    contact: Option<ContactMeasure>,
    phase: usize,
    transition: Option<Transition>,
    /// The monitors' values at a transition (one per leaf of the application).
    values: Vec<f64>,
}

/// The two queues and the counts both ends share.
struct Shared {
    free: ArrayQueue<Box<Slot>>,
    full: ArrayQueue<Box<Slot>>,
    dropped: AtomicU64,
    closed: AtomicBool,
}

/// Makes the two ends for samples of a robot with `n` joints, `capacity` samples in flight,
/// every buffer allocated now, in the shape of `report` (the SPG's, before its first step) and
/// for an application's `leaves` monitor values: the copies on the robot's thread then allocate
/// nothing from the first.
pub fn channel(
    n: usize,
    capacity: usize,
    report: &StepReport,
    leaves: usize,
) -> (Forwarder, Receiver) {
    let shared = Arc::new(Shared {
        free: ArrayQueue::new(capacity),
        full: ArrayQueue::new(capacity),
        dropped: AtomicU64::new(0),
        closed: AtomicBool::new(false),
    });
    for _ in 0..capacity {
        let slot = Box::new(Slot {
            step: 0,
            t: 0.0,
            time: 0.0,
            q: vec![0.0; n],
            qdot: vec![0.0; n],
            report: report.clone(),
            contact: None,
            phase: 0,
            transition: None,
            values: vec![0.0; leaves],
        });
        shared
            .free
            .push(slot)
            .ok()
            .expect("the pool holds `capacity`");
    }
    (
        Forwarder {
            shared: shared.clone(),
        },
        Receiver { shared },
    )
}

/// The loop's end: copies samples into the queue.
pub struct Forwarder {
    shared: Arc<Shared>,
}

impl Forwarder {
    /// Says that no more samples come: [`Receiver::run`] returns once it has handed on the
    /// queued ones.
    pub fn close(&self) {
        self.shared.closed.store(true, Ordering::SeqCst);
    }

    /// Samples dropped because the observers fell behind.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }
}

impl Drop for Forwarder {
    fn drop(&mut self) {
        self.close();
    }
}

impl Observer for Forwarder {
    fn observe(&mut self, s: &Sample<'_>) {
        let Some(mut slot) = self.shared.free.pop() else {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            return;
        };
        slot.step = s.step;
        slot.t = s.t;
        slot.time = s.state.time;
        slot.q.copy_from_slice(s.state.q);
        slot.qdot.copy_from_slice(s.state.qdot);
        slot.report.clone_from(s.report);
        match (&mut slot.contact, s.state.contact) {
            (Some(to), Some(from)) => to.clone_from(from),
            (to, from) => *to = from.cloned(),
        }
        slot.phase = s.phase;
        slot.transition = s.transition.map(|sw| sw.transition);
        if let Some(sw) = &s.transition
            && sw.values.len() == slot.values.len()
        {
            slot.values.copy_from_slice(sw.values);
        }
        // Both queues have room for every slot: this cannot fail.
        let _ = self.shared.full.push(slot);
    }
}

/// The observers' end.
pub struct Receiver {
    shared: Arc<Shared>,
}

impl Receiver {
    /// Hands every queued sample to `observers`, in order, until the forwarder is closed and
    /// the queue is empty; returns the samples dropped on the way. `app`: the scene's phases,
    /// which the samples' transitions refer to.
    pub fn run(
        self,
        model: &RobotModel,
        app: Option<&Application>,
        observers: &mut [&mut dyn Observer],
    ) -> u64 {
        let mut virtual_data = RobotData::new(model);
        let mut physical_data = RobotData::new(model);
        let mut contact_from: Vec<Vector6<f64>> = Vec::new();
        loop {
            let Some(slot) = self.shared.full.pop() else {
                if self.shared.closed.load(Ordering::SeqCst) && self.shared.full.is_empty() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(1));
                continue;
            };
            // The SPG's kinematics of the step, computed again here (the same function of the
            // same joint vectors).
            // (A held step's unusable q keeps the poses of the last usable one.)
            let fk = |data: &mut RobotData, q: &[f64]| {
                let _ = forward_kinematics(model, data, q);
            };
            fk(&mut virtual_data, &slot.report.q_v_start);
            fk(&mut physical_data, &slot.q);
            let mut contact = Vector6::zeros();
            if let Some(c) = &slot.contact {
                contact = Vector6::from_column_slice(&c.tool);
                contact_from.resize(c.from.len(), Vector6::zeros());
                for (to, from) in contact_from.iter_mut().zip(&c.from) {
                    *to = Vector6::from_column_slice(from);
                }
            }
            let state = RobotState {
                time: slot.time,
                q: &slot.q,
                qdot: &slot.qdot,
                tau: None,
                energy: None,
                contact: slot.contact.as_ref(),
                details: None,
            };
            let sample = Sample {
                step: slot.step,
                t: slot.t,
                report: &slot.report,
                virtual_data: &virtual_data,
                physical_data: &physical_data,
                state: &state,
                h_s: Vector6::from(slot.report.tip_wrench),
                contact,
                contact_from: &contact_from,
                contact_measured: slot.contact.is_some(),
                tip_physical: *physical_data.frame_pose(model.tip_frame()),
                tip_virtual: *virtual_data.frame_pose(model.tip_frame()),
                phase: slot.phase,
                transition: slot.transition.zip(app).map(|(t, app)| Switch {
                    transition: t,
                    app,
                    values: &slot.values,
                }),
            };
            for o in observers.iter_mut() {
                o.observe(&sample);
            }
            let _ = self.shared.free.push(slot);
        }
        self.shared.dropped.load(Ordering::Relaxed)
    }
}
