//! Headless rerun recordings for spg-workbench: plain data in (entity paths, times, numbers,
//! archetypes), a `.rrd` file out, on one `sim_time` timeline.
//!
//! The file is encoded here, message by message, on the calling thread: the store info and
//! every chunk carry ids counted up from the recording's start instead of drawn from the clock,
//! and there is no wall-clock timeline, so the same run writes a byte-identical file. Series
//! (scalars, transforms, arrows) are buffered and written as columns whenever the caller calls
//! [`Recorder::flush`] (the workbench does every 5 simulated seconds) and at [`Recorder::finish`]:
//! memory stays bounded however long a run is, and the file is a valid recording after every
//! flush. The optional rrd footer (a random-access index whose byte order is not reproducible)
//! is left out.
//!
//! It depends on rerun only — not on the SPG, the simulator or the workbench, which hand it
//! plain numbers.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use re_log_types::{LogMsg, SetStoreInfo, StoreId, StoreInfo, StoreSource};
use rerun::log::{Chunk, ChunkComponents, ChunkId, RowId, TimeColumn};
use rerun::{AsComponents, EntityPath, Scalars, Transform3D};

/// The one timeline of every recording: simulated time in seconds.
pub const TIMELINE: &str = "sim_time";

/// Recording failures.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created or written.
    #[error("{path}: cannot write the recording: {message}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// rerun refused some data.
    #[error("recording: {0}")]
    Data(String),
}

fn data_err(e: impl std::fmt::Display) -> RecordError {
    RecordError::Data(e.to_string())
}

#[derive(Default)]
struct TransformColumn {
    times: Vec<f64>,
    translations: Vec<[f32; 3]>,
    quaternions: Vec<[f32; 4]>,
}

#[derive(Default)]
struct ArrowColumn {
    times: Vec<f64>,
    origins: Vec<[f32; 3]>,
    vectors: Vec<[f32; 3]>,
}

/// A recording being written.
pub struct Recorder<W: Write = std::io::BufWriter<std::fs::File>> {
    encoder: re_log_encoding::Encoder<W>,
    store: StoreId,
    path: String,
    next_id: u128,
    scalars: BTreeMap<String, (Vec<f64>, Vec<f64>)>,
    transforms: BTreeMap<String, TransformColumn>,
    arrows: BTreeMap<String, ArrowColumn>,
}

impl Recorder {
    /// A recording written to `path` (created or truncated).
    pub fn create(
        path: &Path,
        application: &'static str,
        recording: &str,
    ) -> Result<Recorder, RecordError> {
        let io = |e: &dyn std::fmt::Display| RecordError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        };
        let file = std::fs::File::create(path).map_err(|e| io(&e))?;
        Recorder::to_writer(
            std::io::BufWriter::new(file),
            &path.display().to_string(),
            application,
            recording,
        )
    }
}

impl<W: Write> Recorder<W> {
    /// A recording written to any writer (a `Vec<u8>` in tests).
    pub fn to_writer(
        write: W,
        name: &str,
        application: &'static str,
        recording: &str,
    ) -> Result<Recorder<W>, RecordError> {
        let options = re_log_encoding::EncodingOptions::PROTOBUF_COMPRESSED;
        let version = re_build_info::CrateVersion::LOCAL;
        let mut encoder =
            re_log_encoding::Encoder::new_eager(version, options, write).map_err(data_err)?;
        // The optional footer (a random-access index) is built from hash maps and its byte
        // order varies from run to run; without it the file is the same every time and still
        // reads as a stream.
        encoder.do_not_emit_footer();
        let store = StoreId::recording(application, recording.to_string());
        let info = StoreInfo::new(
            store.clone(),
            StoreSource::RustSdk {
                rustc_version: String::new(),
                llvm_version: String::new(),
            },
        );
        encoder
            .append(&LogMsg::SetStoreInfo(SetStoreInfo {
                row_id: re_tuid::Tuid::from_u128(1),
                info,
            }))
            .map_err(data_err)?;
        Ok(Recorder {
            encoder,
            store,
            path: name.to_string(),
            next_id: 1,
            scalars: BTreeMap::new(),
            transforms: BTreeMap::new(),
            arrows: BTreeMap::new(),
        })
    }

    fn id(&mut self) -> u128 {
        self.next_id += 1;
        self.next_id
    }

    fn send(&mut self, chunk: Chunk) -> Result<(), RecordError> {
        let msg = LogMsg::ArrowMsg(self.store.clone(), chunk.to_arrow_msg().map_err(data_err)?);
        self.encoder.append(&msg).map_err(|e| RecordError::Io {
            path: self.path.clone(),
            message: e.to_string(),
        })?;
        Ok(())
    }

    /// Logs an archetype that holds for the whole recording (geometry, styles).
    pub fn log_static(&mut self, entity: &str, data: &dyn AsComponents) -> Result<(), RecordError> {
        let (chunk_id, row_id) = (ChunkId::from_u128(self.id()), RowId::from_u128(self.id()));
        let chunk = Chunk::builder_with_id(chunk_id, entity)
            .with_archetype(row_id, rerun::TimePoint::default(), data)
            .build()
            .map_err(data_err)?;
        self.send(chunk)
    }

    /// Logs an archetype at time `t` (s).
    pub fn log_at(
        &mut self,
        entity: &str,
        t: f64,
        data: &dyn AsComponents,
    ) -> Result<(), RecordError> {
        let (chunk_id, row_id) = (ChunkId::from_u128(self.id()), RowId::from_u128(self.id()));
        let time = rerun::TimePoint::default().with(
            rerun::Timeline::new_duration(TIMELINE),
            rerun::TimeCell::from_duration_nanos((t * 1e9).round() as i64),
        );
        let chunk = Chunk::builder_with_id(chunk_id, entity)
            .with_archetype(row_id, time, data)
            .build()
            .map_err(data_err)?;
        self.send(chunk)
    }

    /// Adds one sample to a scalar series (written as a column at [`Recorder::finish`]).
    pub fn scalar(&mut self, entity: &str, t: f64, value: f64) {
        let (times, values) = self.scalars.entry(entity.to_string()).or_default();
        times.push(t);
        values.push(value);
    }

    /// Adds one pose to an entity's transform column (written at [`Recorder::finish`]).
    pub fn transform(
        &mut self,
        entity: &str,
        t: f64,
        translation: [f64; 3],
        quaternion_xyzw: [f64; 4],
    ) {
        let c = self.transforms.entry(entity.to_string()).or_default();
        c.times.push(t);
        c.translations.push(translation.map(|v| v as f32));
        c.quaternions.push(quaternion_xyzw.map(|v| v as f32));
    }

    /// Adds one arrow (from `origin` along `vector`) to an entity's column (written at
    /// [`Recorder::finish`]).
    pub fn arrow(&mut self, entity: &str, t: f64, origin: [f64; 3], vector: [f64; 3]) {
        let c = self.arrows.entry(entity.to_string()).or_default();
        c.times.push(t);
        c.origins.push(origin.map(|v| v as f32));
        c.vectors.push(vector.map(|v| v as f32));
    }

    fn send_column(
        &mut self,
        entity: &str,
        times: &[f64],
        columns: impl Iterator<Item = rerun::SerializedComponentColumn>,
    ) -> Result<(), RecordError> {
        let chunk_id = ChunkId::from_u128(self.id());
        let first = self.next_id + 1;
        self.next_id += times.len() as u128;
        let row_ids: Vec<RowId> = (0..times.len() as u128)
            .map(|i| RowId::from_u128(first + i))
            .collect();
        let time = TimeColumn::new_duration_secs(TIMELINE, times.iter().copied());
        let components: ChunkComponents = columns.collect();
        let chunk = Chunk::from_native_row_ids(
            chunk_id,
            EntityPath::from(entity),
            Some(true),
            &row_ids,
            std::iter::once((*time.timeline().name(), time)).collect(),
            components,
        )
        .map_err(data_err)?;
        self.send(chunk)
    }

    /// Samples buffered and not yet written (all series).
    pub fn buffered_rows(&self) -> usize {
        self.scalars.values().map(|(t, _)| t.len()).sum::<usize>()
            + self
                .transforms
                .values()
                .map(|c| c.times.len())
                .sum::<usize>()
            + self.arrows.values().map(|c| c.times.len()).sum::<usize>()
    }

    /// Writes every buffered series as a column chunk and empties the buffers (series in
    /// entity order, so the file is the same for the same calls). The file read up to here is
    /// a complete recording.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        for (entity, (times, values)) in std::mem::take(&mut self.scalars) {
            let columns = Scalars::update_fields()
                .with_scalars(values)
                .columns_of_unit_batches()
                .map_err(data_err)?;
            self.send_column(&entity, &times, columns)?;
        }
        for (entity, c) in std::mem::take(&mut self.transforms) {
            let quaternions = c
                .quaternions
                .iter()
                .map(|q| rerun::Quaternion::from_xyzw(*q));
            let columns = Transform3D::update_fields()
                .with_many_translation(c.translations.iter().copied())
                .with_many_quaternion(quaternions)
                .columns_of_unit_batches()
                .map_err(data_err)?;
            self.send_column(&entity, &c.times, columns)?;
        }
        for (entity, c) in std::mem::take(&mut self.arrows) {
            let columns = rerun::Arrows3D::update_fields()
                .with_origins(c.origins)
                .with_vectors(c.vectors)
                .columns_of_unit_batches()
                .map_err(data_err)?;
            self.send_column(&entity, &c.times, columns)?;
        }
        self.encoder.flush_blocking().map_err(|e| RecordError::Io {
            path: self.path.clone(),
            message: e.to_string(),
        })
    }

    /// Writes the buffered columns and closes the stream; returns the writer. The file is
    /// complete when this returns.
    pub fn finish(mut self) -> Result<W, RecordError> {
        self.flush()?;
        self.encoder.finish().map_err(data_err)?;
        let mut w = self.encoder.into_inner().map_err(data_err)?;
        w.flush().map_err(data_err)?;
        Ok(w)
    }
}

/// What a recording holds, per entity path: the number of rows (static rows included) and
/// whether any of them is static.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct EntityContents {
    /// Rows logged to the entity.
    pub rows: usize,
    /// Whether static data was logged to it.
    pub has_static: bool,
}

/// Reads a `.rrd` file back and counts the rows of every entity (for tests and inspection).
pub fn read_contents(path: &Path) -> Result<BTreeMap<String, EntityContents>, RecordError> {
    let file = std::fs::File::open(path).map_err(|e| RecordError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let decoder = re_log_encoding::DecoderApp::decode_eager(std::io::BufReader::new(file))
        .map_err(|e| RecordError::Data(format!("{}: {e}", path.display())))?;
    let mut out: BTreeMap<String, EntityContents> = BTreeMap::new();
    for msg in decoder {
        let msg = msg.map_err(|e| RecordError::Data(format!("{}: {e}", path.display())))?;
        if let rerun::log::LogMsg::ArrowMsg(_, arrow) = msg {
            let chunk =
                Chunk::from_arrow_msg(&arrow).map_err(|e| RecordError::Data(e.to_string()))?;
            let entry = out.entry(chunk.entity_path().to_string()).or_default();
            entry.rows += chunk.num_rows();
            entry.has_static |= chunk.is_static();
        }
    }
    Ok(out)
}

/// Writes the viewer layout for workbench recordings into its own file (`.rbl`): the 3D view of
/// `world` beside a column of time series laid out like the paper's Fig. 5 (joint torques,
/// wrenches, tool positions) with tabs for tank energies, slacks, contact forces and solver
/// effort. Kept out of the `.rrd` because rerun gives blueprint data random ids; open both with
/// `rerun <scene>.rrd <scene>.rbl`.
pub fn write_blueprint(
    path: &Path,
    application: &'static str,
    recording: &str,
) -> Result<(), RecordError> {
    use rerun::blueprint::{
        Blueprint, BlueprintActivation, Horizontal, Spatial3DView, Tabs, TimeSeriesView, Vertical,
    };
    let io = |e: &dyn std::fmt::Display| RecordError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    };
    let rec = rerun::RecordingStreamBuilder::new(application)
        .recording_id(recording.to_string())
        .save(path)
        .map_err(|e| io(&e))?;
    rec.set_log_time_enabled(false);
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
            series("slack per level", "+ /plots/slack/**").into(),
            series("QP iterations", "+ /plots/qp_iterations").into(),
            series("other tasks", "+ /plots/task/**").into(),
        ])
        .into(),
    ]);
    let layout = Horizontal::new([
        Spatial3DView::new("robot").with_origin("/world").into(),
        plots.into(),
    ])
    .with_column_shares([1.0, 1.0]);
    Blueprint::new(layout)
        .send(
            &rec,
            BlueprintActivation {
                make_active: true,
                make_default: true,
            },
        )
        .map_err(data_err)?;
    rec.flush_blocking().map_err(data_err)?;
    Ok(())
}
