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
//! The same messages can also go to a running viewer as they are written ([`LiveStream`], over
//! gRPC), beside the file or instead of it; the live copy never slows the run down. A headless
//! server that receives such a stream and saves it ([`SaveServer`], rerun's own gRPC server)
//! stands in for a viewer where there is none. [`ViewServer`] serves rerun's web viewer, built
//! into the program, with a recording or a live stream, for a browser on any machine.
//!
//! It depends on rerun only (its SDK crates, its gRPC server and the runtime it needs, its web
//! viewer's files and an HTTP server for them) — not on the SPG, the
//! simulator or the workbench, which hand it plain numbers.

mod layout;
mod live;
mod serve;
mod view;

pub use layout::{Layout, blueprint_messages, write_blueprint, write_layout};
pub use live::{DEFAULT_URL, LiveReport, LiveStream, viewer_address};
pub use serve::SaveServer;
pub use view::{Served, ViewServer, ViewSource};

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use re_log_types::{LogMsg, SetStoreInfo, StoreId, StoreInfo, StoreSource};
use re_sdk::log::{Chunk, ChunkComponents, ChunkId, RowId, TimeColumn};
use re_sdk::{AsComponents, EntityPath};
use re_sdk_types::archetypes::{Scalars, Transform3D};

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
    /// A live viewer's address that is not one.
    #[error("{url}: not a viewer address ({reason}); expected rerun+http://HOST:PORT/proxy")]
    Address {
        /// The address given.
        url: String,
        /// Why it is not one.
        reason: String,
    },
    /// A file could not be read.
    #[error("{path}: cannot read: {message}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        message: String,
    },
    /// A file that should be a recording (or a viewer layout) and is not one.
    #[error("{path}: not a rerun recording: {reason}")]
    NotARecording {
        /// The file.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// rerun refused some data.
    #[error("recording: {0}")]
    Data(String),
}

pub(crate) fn data_err(e: impl std::fmt::Display) -> RecordError {
    RecordError::Data(e.to_string())
}

/// One scalar series: a row of one or more values (instances) per time.
#[derive(Default)]
struct ScalarColumn {
    times: Vec<f64>,
    lengths: Vec<usize>,
    values: Vec<f64>,
}

/// The last row of a stepwise series ([`Recorder::stepwise`]).
struct HeldRow {
    t: f64,
    values: Vec<f64>,
    /// Whether rows equal to `values` came after the last one written (the latest at `t`).
    pending: bool,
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

/// A recording being written: to a file (or any writer), to a live viewer, or both.
pub struct Recorder<W: Write = std::io::BufWriter<std::fs::File>> {
    encoder: Option<re_log_encoding::Encoder<W>>,
    live: Option<LiveStream>,
    store: StoreId,
    /// The message naming the recording (sent again to a viewer attached later).
    name: Option<LogMsg>,
    path: String,
    next_id: u128,
    scalars: BTreeMap<String, ScalarColumn>,
    held: BTreeMap<String, HeldRow>,
    /// The last pose logged per entity.
    last_pose: BTreeMap<String, ([f32; 3], [f32; 4])>,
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
        let mut recorder = Recorder::empty(Some(encoder), name, application, recording);
        recorder.send_msg(store_info(&recorder.store))?;
        recorder.name_recording(recording)?;
        Ok(recorder)
    }

    /// A recording that goes to a live viewer only.
    pub fn live_only(live: LiveStream, application: &'static str, recording: &str) -> Recorder<W> {
        let mut recorder = Recorder::empty(None, "live viewer", application, recording);
        recorder.attach(live);
        // Without a file nothing can fail here.
        let _ = recorder.name_recording(recording);
        recorder
    }

    /// The recording's name in the viewer's list of sources (a static property, no start time:
    /// the file stays the same from run to run).
    fn name_recording(&mut self, recording: &str) -> Result<(), RecordError> {
        let (chunk_id, row_id) = (ChunkId::from_u128(self.id()), RowId::from_u128(self.id()));
        let chunk = Chunk::builder_with_id(chunk_id, EntityPath::properties())
            .with_archetype(
                row_id,
                re_sdk::TimePoint::default(),
                &re_sdk::RecordingInfo::new().with_name(recording),
            )
            .build()
            .map_err(data_err)?;
        let msg = LogMsg::ArrowMsg(self.store.clone(), chunk.to_arrow_msg().map_err(data_err)?);
        self.name = Some(msg.clone());
        self.send_msg(msg)
    }

    /// Also streams everything from here on to `live`, starting with the recording's identity
    /// and name (attach before logging anything else, or the viewer misses what came before).
    pub fn attach(&mut self, live: LiveStream) {
        live.send(store_info(&self.store));
        if let Some(name) = &self.name {
            live.send(name.clone());
        }
        self.live = Some(live);
    }

    /// Sends viewer-only messages (a blueprint) to the live viewer, if there is one.
    pub fn send_live(&self, messages: Vec<LogMsg>) {
        if let Some(live) = &self.live {
            for msg in messages {
                live.send(msg);
            }
        }
    }

    fn empty(
        encoder: Option<re_log_encoding::Encoder<W>>,
        name: &str,
        application: &'static str,
        recording: &str,
    ) -> Recorder<W> {
        Recorder {
            encoder,
            live: None,
            name: None,
            store: StoreId::recording(application, recording.to_string()),
            path: name.to_string(),
            next_id: 1,
            scalars: BTreeMap::new(),
            held: BTreeMap::new(),
            last_pose: BTreeMap::new(),
            transforms: BTreeMap::new(),
            arrows: BTreeMap::new(),
        }
    }

    fn id(&mut self) -> u128 {
        self.next_id += 1;
        self.next_id
    }

    fn send(&mut self, chunk: Chunk) -> Result<(), RecordError> {
        let msg = LogMsg::ArrowMsg(self.store.clone(), chunk.to_arrow_msg().map_err(data_err)?);
        self.send_msg(msg)
    }

    fn send_msg(&mut self, msg: LogMsg) -> Result<(), RecordError> {
        if let Some(encoder) = &mut self.encoder {
            encoder.append(&msg).map_err(|e| RecordError::Io {
                path: self.path.clone(),
                message: e.to_string(),
            })?;
        }
        if let Some(live) = &self.live {
            live.send(msg);
        }
        Ok(())
    }

    /// Logs an archetype that holds for the whole recording (geometry, styles).
    pub fn log_static(&mut self, entity: &str, data: &dyn AsComponents) -> Result<(), RecordError> {
        let (chunk_id, row_id) = (ChunkId::from_u128(self.id()), RowId::from_u128(self.id()));
        let chunk = Chunk::builder_with_id(chunk_id, entity)
            .with_archetype(row_id, re_sdk::TimePoint::default(), data)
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
        let time = re_sdk::TimePoint::default().with(
            re_sdk::Timeline::new_duration(TIMELINE),
            re_sdk::TimeCell::from_duration_nanos((t * 1e9).round() as i64),
        );
        let chunk = Chunk::builder_with_id(chunk_id, entity)
            .with_archetype(row_id, time, data)
            .build()
            .map_err(data_err)?;
        self.send(chunk)
    }

    /// Adds one sample to a scalar series (written as a column at the next [`Recorder::flush`]).
    pub fn scalar(&mut self, entity: &str, t: f64, value: f64) {
        self.scalars(entity, t, &[value]);
    }

    /// Adds one row of several scalars to a series: one plotted line per instance (name them
    /// with a static [`re_sdk_types::archetypes::SeriesLines`]); keep the number of instances the same all along.
    /// One row for many values keeps the file small: every row carries its own id and time.
    pub fn scalars(&mut self, entity: &str, t: f64, values: &[f64]) {
        let c = match self.scalars.get_mut(entity) {
            Some(c) => c,
            None => self.scalars.entry(entity.to_string()).or_default(),
        };
        c.times.push(t);
        c.lengths.push(values.len());
        c.values.extend_from_slice(values);
    }

    /// Adds a row to a series that changes in steps (bounds): a row equal to the one before is
    /// held back and written only before the next change, at a flush, or at the end — the
    /// plotted line is the same, with two rows for a constant stretch instead of one per sample.
    pub fn stepwise(&mut self, entity: &str, t: f64, values: &[f64]) {
        let write_before = match self.held.get_mut(entity) {
            Some(h) if h.values == values => {
                h.t = t;
                h.pending = true;
                return;
            }
            Some(h) => {
                let before = h.pending.then(|| (h.t, std::mem::take(&mut h.values)));
                h.t = t;
                h.values = values.to_vec();
                h.pending = false;
                before
            }
            None => {
                self.held.insert(
                    entity.to_string(),
                    HeldRow {
                        t,
                        values: values.to_vec(),
                        pending: false,
                    },
                );
                None
            }
        };
        if let Some((t0, v0)) = write_before {
            self.scalars(entity, t0, &v0);
        }
        self.scalars(entity, t, values);
    }

    /// Adds one pose to an entity's transform column (written at the next flush). A pose equal
    /// to the entity's previous one is left out: a pose holds until the next, so the recording
    /// shows the same thing (a fixed base is logged once).
    pub fn transform(
        &mut self,
        entity: &str,
        t: f64,
        translation: [f64; 3],
        quaternion_xyzw: [f64; 4],
    ) {
        let (translation, quaternion) = (
            translation.map(|v| v as f32),
            quaternion_xyzw.map(|v| v as f32),
        );
        let last = self.last_pose.get(entity);
        if last == Some(&(translation, quaternion)) {
            return;
        }
        self.last_pose
            .insert(entity.to_string(), (translation, quaternion));
        let c = self.transforms.entry(entity.to_string()).or_default();
        c.times.push(t);
        c.translations.push(translation);
        c.quaternions.push(quaternion);
    }

    /// Adds one arrow (from `origin` along `vector`) to an entity's column (written at the next
    /// [`Recorder::flush`]).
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
        columns: impl Iterator<Item = re_sdk::SerializedComponentColumn>,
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

    /// Samples buffered and not yet written (all series; every scalar counts).
    pub fn buffered_rows(&self) -> usize {
        self.scalars.values().map(|c| c.values.len()).sum::<usize>()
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
        let pending: Vec<(String, f64, Vec<f64>)> = self
            .held
            .iter_mut()
            .filter(|(_, h)| h.pending)
            .map(|(entity, h)| {
                h.pending = false;
                (entity.clone(), h.t, h.values.clone())
            })
            .collect();
        for (entity, t, values) in pending {
            self.scalars(&entity, t, &values);
        }
        for (entity, c) in std::mem::take(&mut self.scalars) {
            let columns = Scalars::update_fields()
                .with_scalars(c.values)
                .columns(c.lengths)
                .map_err(data_err)?;
            self.send_column(&entity, &c.times, columns)?;
        }
        for (entity, c) in std::mem::take(&mut self.transforms) {
            let quaternions = c
                .quaternions
                .iter()
                .map(|q| re_sdk_types::datatypes::Quaternion::from_xyzw(*q));
            let columns = Transform3D::update_fields()
                .with_many_translation(c.translations.iter().copied())
                .with_many_quaternion(quaternions)
                .columns_of_unit_batches()
                .map_err(data_err)?;
            self.send_column(&entity, &c.times, columns)?;
        }
        for (entity, c) in std::mem::take(&mut self.arrows) {
            let columns = re_sdk_types::archetypes::Arrows3D::update_fields()
                .with_origins(c.origins)
                .with_vectors(c.vectors)
                .columns_of_unit_batches()
                .map_err(data_err)?;
            self.send_column(&entity, &c.times, columns)?;
        }
        match &mut self.encoder {
            Some(encoder) => encoder.flush_blocking().map_err(|e| RecordError::Io {
                path: self.path.clone(),
                message: e.to_string(),
            }),
            None => Ok(()),
        }
    }

    /// Writes the buffered columns and closes the file, which is complete when this returns.
    /// The live stream comes back still open: [`LiveStream::finish`] waits for the viewer.
    pub fn finish(mut self) -> Result<Finished<W>, RecordError> {
        self.flush()?;
        let writer = match self.encoder.take() {
            Some(mut encoder) => {
                encoder.finish().map_err(data_err)?;
                let mut w = encoder.into_inner().map_err(data_err)?;
                w.flush().map_err(data_err)?;
                Some(w)
            }
            None => None,
        };
        Ok(Finished {
            writer,
            live: self.live.take(),
        })
    }
}

/// What a finished [`Recorder`] hands back.
pub struct Finished<W> {
    /// The file's writer (none for a live-only recording).
    pub writer: Option<W>,
    /// The live stream, if there is one, with its last messages still on their way.
    pub live: Option<LiveStream>,
}

fn store_info(store: &StoreId) -> LogMsg {
    let info = StoreInfo::new(
        store.clone(),
        StoreSource::RustSdk {
            rustc_version: String::new(),
            llvm_version: String::new(),
        },
    );
    LogMsg::SetStoreInfo(SetStoreInfo {
        row_id: re_tuid::Tuid::from_u128(1),
        info,
    })
}

/// What a recording holds, per entity path: the number of rows (static rows included), whether
/// any of them is static, their times and their row ids.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EntityContents {
    /// Rows logged to the entity.
    pub rows: usize,
    /// Whether static data was logged to it.
    pub has_static: bool,
    /// The rows' times on the simulation timeline (s), in file order (none for static rows).
    pub times: Vec<f64>,
    /// The rows' ids, in file order (the viewer tells rows apart by them: unique in a file).
    pub row_ids: Vec<u128>,
}

/// Reads a `.rrd` file back and counts the rows of every entity (for tests and inspection).
pub fn read_contents(path: &Path) -> Result<BTreeMap<String, EntityContents>, RecordError> {
    let mut out: BTreeMap<String, EntityContents> = BTreeMap::new();
    for chunk in read_chunks(path)? {
        let entry = out.entry(chunk.entity_path().to_string()).or_default();
        entry.rows += chunk.num_rows();
        entry.has_static |= chunk.is_static();
        if let Some(times) = chunk.timelines().get(&re_sdk::TimelineName::from(TIMELINE)) {
            let seconds = times.times_raw().iter().map(|ns| *ns as f64 / 1e9);
            entry.times.extend(seconds);
        }
        entry
            .row_ids
            .extend(chunk.row_ids().map(|id| id.as_tuid().as_u128()));
    }
    Ok(out)
}

/// Every chunk of a `.rrd` file, in file order.
fn read_chunks(path: &Path) -> Result<Vec<Chunk>, RecordError> {
    let file = std::fs::File::open(path).map_err(|e| RecordError::Io {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let bad = |e: &dyn std::fmt::Display| RecordError::Data(format!("{}: {e}", path.display()));
    let decoder = re_log_encoding::DecoderApp::decode_eager(std::io::BufReader::new(file))
        .map_err(|e| bad(&e))?;
    let mut chunks = Vec::new();
    for msg in decoder {
        if let re_sdk::log::LogMsg::ArrowMsg(_, arrow) = msg.map_err(|e| bad(&e))? {
            chunks.push(Chunk::from_arrow_msg(&arrow).map_err(|e| bad(&e))?);
        }
    }
    Ok(chunks)
}

/// A scalar series read back from a recording: one row of values (one per instance) per time.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Series {
    /// Times on [`TIMELINE`] (s).
    pub times: Vec<f64>,
    /// The values at each time.
    pub rows: Vec<Vec<f64>>,
}

/// Reads every scalar series of a `.rrd` file (rows in time order), for tests and inspection.
pub fn read_series(path: &Path) -> Result<BTreeMap<String, Series>, RecordError> {
    let component = Scalars::descriptor_scalars().component;
    let timeline = re_sdk::TimelineName::from(TIMELINE);
    let mut out: BTreeMap<String, Series> = BTreeMap::new();
    for chunk in read_chunks(path)? {
        if !chunk.components().contains_component(component) {
            continue;
        }
        let Some(times) = chunk.timelines().get(&timeline) else {
            continue;
        };
        let series = out.entry(chunk.entity_path().to_string()).or_default();
        series
            .times
            .extend(times.times_raw().iter().map(|ns| *ns as f64 / 1e9));
        series
            .rows
            .extend(chunk.iter_slices::<f64>(component).map(|r| r.to_vec()));
    }
    for series in out.values_mut() {
        let mut order: Vec<usize> = (0..series.times.len()).collect();
        order.sort_by(|a, b| series.times[*a].total_cmp(&series.times[*b]));
        series.times = order.iter().map(|k| series.times[*k]).collect();
        series.rows = order.iter().map(|k| series.rows[*k].clone()).collect();
    }
    Ok(out)
}

/// A pose series read back from a recording (entities logged with [`Recorder::transform`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Poses {
    /// Times on [`TIMELINE`] (s).
    pub times: Vec<f64>,
    /// Translations.
    pub translations: Vec<[f32; 3]>,
    /// Rotations as quaternions, `[x, y, z, w]`.
    pub quaternions: Vec<[f32; 4]>,
}

/// Reads every pose series of a `.rrd` file (rows with a translation and a rotation, in time
/// order), for tests and inspection.
pub fn read_poses(path: &Path) -> Result<BTreeMap<String, Poses>, RecordError> {
    let translation = Transform3D::descriptor_translation().component;
    let quaternion = Transform3D::descriptor_quaternion().component;
    let timeline = re_sdk::TimelineName::from(TIMELINE);
    /// Time, translation, quaternion.
    type PoseRow = (f64, [f32; 3], [f32; 4]);
    let mut rows: BTreeMap<String, Vec<PoseRow>> = BTreeMap::new();
    for chunk in read_chunks(path)? {
        let components = chunk.components();
        if !components.contains_component(translation) || !components.contains_component(quaternion)
        {
            continue;
        }
        let Some(times) = chunk.timelines().get(&timeline) else {
            continue;
        };
        let entry = rows.entry(chunk.entity_path().to_string()).or_default();
        let ts = chunk.iter_slices::<[f32; 3]>(translation);
        let qs = chunk.iter_slices::<[f32; 4]>(quaternion);
        for ((ns, t), q) in times.times_raw().iter().zip(ts).zip(qs) {
            if let (Some(t), Some(q)) = (t.first(), q.first()) {
                entry.push((*ns as f64 / 1e9, *t, *q));
            }
        }
    }
    Ok(rows
        .into_iter()
        .map(|(entity, mut r)| {
            r.sort_by(|a, b| a.0.total_cmp(&b.0));
            let poses = Poses {
                times: r.iter().map(|x| x.0).collect(),
                translations: r.iter().map(|x| x.1).collect(),
                quaternions: r.iter().map(|x| x.2).collect(),
            };
            (entity, poses)
        })
        .collect())
}
