//! The viewer layouts (rerun blueprints) the workbench's recordings open with: a run's, and a
//! replay's (a robot's run beside its simulation).

use std::io::Write as _;
use std::path::Path;

use re_log_types::LogMsg;

use crate::{RecordError, data_err};

/// Which recording a layout is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// A run of a scene (`spg run`, `spg drive`).
    Run,
    /// A replay of a robot's run in simulation (`spg replay`), of a robot with `joints` joints.
    Replay {
        /// The robot's joint count (a tab per joint).
        joints: usize,
    },
}

impl Layout {
    fn blueprint(self) -> re_sdk::blueprint::Blueprint {
        match self {
            Layout::Run => run_blueprint(),
            Layout::Replay { joints } => replay_blueprint(joints),
        }
    }
}

/// A replay's layout: the robot and its simulation in one 3D view (`/world`), beside the joint
/// positions of both (a tab per joint, `/replay/q/j<i>`), their differences
/// (`/replay/q_difference`), and tabs for the velocities, the static estimate of both and the
/// simulation's contact.
fn replay_blueprint(joints: usize) -> re_sdk::blueprint::Blueprint {
    use re_sdk::blueprint::{Blueprint, Horizontal, Spatial3DView, Tabs, TimeSeriesView, Vertical};
    let series = |name: &str, contents: &str| {
        TimeSeriesView::new(name)
            .with_origin("/replay")
            .with_contents([contents.to_string()])
    };
    let per_joint = |what: &str, unit: &str| {
        Tabs::new((1..=joints).map(|j| {
            series(
                &format!("j{j} {what}, robot and simulation ({unit})"),
                &format!("+ /replay/{what}/j{j}"),
            )
            .into()
        }))
    };
    let plots = Vertical::new([
        per_joint("q", "rad").into(),
        series("q: simulation − robot (rad)", "+ /replay/q_difference").into(),
        Tabs::new([
            per_joint("qdot", "rad/s").into(),
            series("h_s, robot and simulation (N)", "+ /replay/h_s").into(),
            series("the simulation's contact (N)", "+ /replay/contact").into(),
        ])
        .into(),
    ]);
    Blueprint::new(
        Horizontal::new([
            Spatial3DView::new("robot and simulation")
                .with_origin("/world")
                .into(),
            plots.into(),
        ])
        .with_column_shares([1.0, 1.0]),
    )
}

/// The viewer layout for workbench recordings: the 3D view of `world` beside a column of time
/// series laid out like the paper's Fig. 5 (joint torques, wrenches, tool positions) with tabs
/// for tank energies, contact forces, the estimate beside its friction band and the contact,
/// slacks, solver effort, the application's phase and the
/// log of events and phase switches.
fn run_blueprint() -> re_sdk::blueprint::Blueprint {
    use re_sdk::blueprint::{
        Blueprint, Horizontal, Spatial3DView, Tabs, TextLogView, TimeSeriesView, Vertical,
    };
    let series = |name: &str, contents: &str| {
        TimeSeriesView::new(name)
            .with_origin("/plots")
            .with_contents([contents.to_string()])
    };
    let plots = Vertical::new([
        series("joint torques τ_s (Nm)", "+ /plots/tau_s/**").into(),
        series("wrench h_s (N)", "+ /plots/h_s/**").into(),
        series("tool position (m)", "+ /plots/position/**").into(),
        Tabs::new([
            series("tank energy (J)", "+ /plots/tank/**").into(),
            series("contact force (N)", "+ /plots/contact_force/**").into(),
            TimeSeriesView::new("h_s, its band, contact (N)")
                .with_origin("/plots")
                .with_contents([
                    "+ /plots/h_s_base/**".to_string(),
                    "+ /plots/h_s_band_base/**".to_string(),
                    "+ /plots/contact_force/**".to_string(),
                ])
                .into(),
            series("slack per level", "+ /plots/slack/**").into(),
            series("QP iterations", "+ /plots/qp_iterations").into(),
            series("other tasks", "+ /plots/task/**").into(),
            series("phase", "+ /plots/phase").into(),
            TextLogView::new("events and phase switches")
                .with_origin("/events")
                .into(),
        ])
        .into(),
    ]);
    let layout = Horizontal::new([
        Spatial3DView::new("robot").with_origin("/world").into(),
        plots.into(),
    ])
    .with_column_shares([1.0, 1.0]);
    Blueprint::new(layout)
}

const ACTIVATE: re_sdk::blueprint::BlueprintActivation = re_sdk::blueprint::BlueprintActivation {
    make_active: true,
    make_default: true,
};

/// Writes the viewer layout (see `blueprint`) into its own file (`.rbl`). Kept out of the `.rrd`
/// because rerun gives blueprint data random ids; open both with `rerun <scene>.rrd <scene>.rbl`.
pub fn write_blueprint(
    path: &Path,
    application: &'static str,
    recording: &str,
) -> Result<(), RecordError> {
    write_layout(path, application, recording, Layout::Run)
}

/// Writes the viewer layout `layout` into its own file (`.rbl`), as [`write_blueprint`] does a
/// run's.
pub fn write_layout(
    path: &Path,
    application: &'static str,
    recording: &str,
    layout: Layout,
) -> Result<(), RecordError> {
    let io = |e: &dyn std::fmt::Display| RecordError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    // The messages are taken from memory and encoded here, on the calling thread: a file sink
    // writes from a thread of its own, and a file read right after the call could miss its
    // last chunk.
    let (rec, storage) = re_sdk::RecordingStreamBuilder::new(application)
        .recording_id(recording.to_string())
        .memory()
        .map_err(data_err)?;
    rec.set_log_time_enabled(false);
    layout.blueprint().send(&rec, ACTIVATE).map_err(data_err)?;
    rec.flush_blocking().map_err(data_err)?;
    let file = std::fs::File::create(path).map_err(|e| io(&e))?;
    let mut encoder = re_log_encoding::Encoder::new_eager(
        re_build_info::CrateVersion::LOCAL,
        re_log_encoding::EncodingOptions::PROTOBUF_COMPRESSED,
        std::io::BufWriter::new(file),
    )
    .map_err(data_err)?;
    for message in storage.take() {
        encoder.append(&message).map_err(|e| io(&e))?;
    }
    encoder.finish().map_err(data_err)?;
    encoder
        .into_inner()
        .map_err(data_err)?
        .flush()
        .map_err(|e| io(&e))?;
    Ok(())
}

/// The viewer layout as messages for a live viewer ([`Recorder::send_live`]): the blueprint
/// store's messages and the command that activates it.
pub fn blueprint_messages(
    application: &'static str,
    recording: &str,
) -> Result<Vec<LogMsg>, RecordError> {
    let (rec, storage) = re_sdk::RecordingStreamBuilder::new(application)
        .recording_id(recording.to_string())
        .memory()
        .map_err(data_err)?;
    rec.set_log_time_enabled(false);
    run_blueprint().send(&rec, ACTIVATE).map_err(data_err)?;
    Ok(storage
        .take()
        .into_iter()
        .filter(|m| {
            matches!(m, LogMsg::BlueprintActivationCommand(_))
                || m.store_id().kind() == re_log_types::StoreKind::Blueprint
        })
        .collect())
}
