//! The recording of a run: what is logged where (the entity paths are listed in README.md).
//!
//! 3D poses, paths and wrench arrows are logged every [`POSE_EVERY`]-th SPG step (100 Hz at
//! ΔT = 2 ms); time series at every SPG step.

use std::path::Path;

use nalgebra::{Isometry3, Vector3};
use re_sdk_types::archetypes::{
    Arrows3D, Boxes3D, Capsules3D, Cylinders3D, Ellipsoids3D, LineStrips3D, SeriesLines, TextLog,
    Transform3D,
};
use re_sdk_types::components::Color;
use re_sdk_types::components::FillMode;
use spg_core::task::spec::Axis;
use spg_core::{FunctionSpec, StepOutcome, TaskKind};
use spg_record::{RecordError, Recorder};
use spg_robot::urdf_rs;
use spg_sim::Shape;

use crate::runner::{Observer, Sample};
use crate::scene::Scene;

/// An obstacle: its pose on `world/obstacles/<name>` at t = 0 and at every `[[events]]` entry
/// that moves it, its shape (in its own frame) on `…/shape`, and a recursive clear at an event
/// that removes it — so the 3D view shows the environment as the physics had it at any time.
fn log_obstacle(
    recorder: &mut Recorder,
    o: &spg_sim::Obstacle,
    events: &[crate::scene::format::EventSpec],
    moves: &[Option<crate::scene::EventMove>],
) -> Result<(), RecordError> {
    let entity = format!("world/obstacles/{}", o.name);
    let q = re_sdk_types::datatypes::Quaternion::from_xyzw([
        o.rotation.i as f32,
        o.rotation.j as f32,
        o.rotation.k as f32,
        o.rotation.w as f32,
    ]);
    let pose = |p: &Vector3<f64>| {
        Transform3D::from_translation_rotation([p.x as f32, p.y as f32, p.z as f32], q)
    };
    recorder.log_at(&entity, 0.0, &pose(&o.position))?;
    let shape = format!("{entity}/shape");
    let solid = color(OBSTACLE);
    match o.shape {
        Shape::Box { size } => recorder.log_at(
            &shape,
            0.0,
            &Boxes3D::from_half_sizes([[
                size.x as f32 / 2.0,
                size.y as f32 / 2.0,
                size.z as f32 / 2.0,
            ]])
            .with_colors([solid])
            .with_fill_mode(FillMode::Solid),
        )?,
        Shape::Cylinder { radius, length } => recorder.log_at(
            &shape,
            0.0,
            &Cylinders3D::from_lengths_and_radii([length as f32], [radius as f32])
                .with_colors([solid])
                .with_fill_mode(FillMode::Solid),
        )?,
        Shape::Sphere { radius } => recorder.log_at(
            &shape,
            0.0,
            &Ellipsoids3D::from_centers_and_radii([[0.0, 0.0, 0.0]], [radius as f32])
                .with_colors([solid])
                .with_fill_mode(FillMode::Solid),
        )?,
        // A rerun capsule starts at its translation and runs along its +z.
        Shape::Capsule { radius, length } => recorder.log_at(
            &shape,
            0.0,
            &Capsules3D::from_lengths_and_radii([length as f32], [radius as f32])
                .with_translations([[0.0, 0.0, -(length as f32) / 2.0]])
                .with_colors([solid]),
        )?,
    }
    // A move is logged along its way, every MOVE_SAMPLE_SECONDS and at its end, as the physics
    // moves the obstacle a little on every step.
    for (e, m) in events
        .iter()
        .zip(moves)
        .filter(|(e, _)| e.obstacle == o.name)
    {
        match m {
            Some(m) => {
                let samples = (m.duration / MOVE_SAMPLE_SECONDS - 1e-9).ceil().max(1.0) as usize;
                for k in 1..=samples {
                    let s = k as f64 / samples as f64;
                    let at = m.from.lerp(&m.to, s);
                    recorder.log_at(&entity, m.start + s * m.duration, &pose(&at))?;
                }
            }
            None => recorder.log_at(&entity, e.t, &re_sdk_types::archetypes::Clear::recursive())?,
        }
    }
    Ok(())
}

/// How often a moving obstacle's pose is logged (s).
const MOVE_SAMPLE_SECONDS: f64 = 0.01;

/// Poses are logged every this many SPG steps.
pub const POSE_EVERY: usize = 5;

/// The joint positions the robot reported at each SPG step (rad; instances `j1` … `jn`).
pub const JOINT_Q: &str = "joints/q";
/// The joint velocities it reported (rad/s).
pub const JOINT_QDOT: &str = "joints/qdot";
/// The set-point the step sent it, `q_v` (rad): held by the robot until the next step.
pub const JOINT_Q_V: &str = "joints/q_v";

/// RGBA of the physical robot (solid orange), the virtual one (translucent blue ghost) and the
/// environment (grey).
const PHYSICAL: [u8; 4] = [255, 128, 0, 255];
const VIRTUAL: [u8; 4] = [80, 160, 255, 70];
const OBSTACLE: [u8; 4] = [150, 150, 150, 255];

fn color([r, g, b, a]: [u8; 4]) -> Color {
    Color::from_unmultiplied_rgba(r, g, b, a)
}

/// The application id of every workbench recording.
pub const APPLICATION: &str = "spg-workbench";

/// How long a run waits at its end for a live viewer to take what is still queued.
pub const LIVE_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);

/// Writes a scene's run into a `.rrd` file, to a live viewer, or both.
pub struct RunRecorder {
    recorder: Recorder,
    /// The file, if the run writes one.
    file: Option<std::path::PathBuf>,
    /// `(frame index, entity name)` of every link with geometry.
    links: Vec<(usize, String)>,
    /// The position task's path, if the stack has one.
    desired: Option<DesiredPath>,
    /// The paths' points since the last flush (the segment's first point is the previous
    /// segment's last, so the segments join).
    paths: [Vec<[f32; 3]>; 3],
    /// Segments written so far.
    segments: usize,
    /// Simulated time of the next flush (s).
    next_flush: f64,
    /// Series whose line names are logged.
    named: std::collections::BTreeSet<String>,
    /// Whether the robot measured its contact wrench (then its series and arrow are logged).
    contact_measured: bool,
    /// Whether the scene has phases (then the active phase is a series, each switch a log line).
    phases: bool,
    error: Option<RecordError>,
}

/// Buffered series are written every this many simulated seconds (shorter chunks compress
/// worse: 5 s instead of 10 s made table1_c's 30 s recording 2.5 % larger, 1 s 20 %).
pub const FLUSH_EVERY: f64 = 10.0;

const PATH_NAMES: [&str; 3] = ["virtual", "physical", "desired"];
const PATH_COLORS: [[u8; 4]; 3] = [VIRTUAL, PHYSICAL, [40, 200, 40, 255]];

fn quat(iso: &Isometry3<f64>) -> [f64; 4] {
    let q = iso.rotation;
    [q.i, q.j, q.k, q.w]
}

fn p3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

/// Logs the scene's obstacles ([`log_obstacle`]).
pub(crate) fn log_obstacles(recorder: &mut Recorder, scene: &Scene) -> Result<(), RecordError> {
    let moves = scene.event_moves();
    for o in &scene.sim.obstacles {
        log_obstacle(recorder, o, &scene.file.events, &moves)?;
    }
    Ok(())
}

/// Logs the robot's link shapes (the URDF's primitive visuals; meshes are not drawn) once for
/// each `(prefix, colour)`, on `<prefix>/<link>/cylinders` … in the links' frames, and returns
/// the links that have shapes (their model frame index and name), whose poses a step logs on
/// `<prefix>/<link>`.
pub(crate) fn log_robot<W: std::io::Write>(
    recorder: &mut Recorder<W>,
    scene: &Scene,
    robots: &[(&str, [u8; 4])],
) -> Result<Vec<(usize, String)>, RecordError> {
    let robot = &scene.urdf;
    let model = &scene.model;
    let mut links = Vec::new();
    for link in &robot.links {
        let Some(frame) = model.frame_id(&link.name) else {
            continue;
        };
        let (mut cyl_len, mut cyl_r, mut cyl_c, mut cyl_q) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let (mut sph_r, mut sph_c) = (Vec::new(), Vec::new());
        let (mut box_h, mut box_c, mut box_q) = (Vec::new(), Vec::new(), Vec::new());
        let (mut cap_len, mut cap_r, mut cap_t, mut cap_q) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for v in &link.visual {
            let [x, y, z] = v.origin.xyz.0;
            let [r, p, yw] = v.origin.rpy.0;
            let q = nalgebra::UnitQuaternion::from_euler_angles(r, p, yw);
            let c = [x as f32, y as f32, z as f32];
            let rq = re_sdk_types::datatypes::Quaternion::from_xyzw([
                q.i as f32, q.j as f32, q.k as f32, q.w as f32,
            ]);
            match v.geometry {
                urdf_rs::Geometry::Cylinder { radius, length } => {
                    cyl_len.push(length as f32);
                    cyl_r.push(radius as f32);
                    cyl_c.push(c);
                    cyl_q.push(rq);
                }
                urdf_rs::Geometry::Sphere { radius } => {
                    sph_r.push(radius as f32);
                    sph_c.push(c);
                }
                urdf_rs::Geometry::Box { ref size } => {
                    box_h.push([
                        size[0] as f32 / 2.0,
                        size[1] as f32 / 2.0,
                        size[2] as f32 / 2.0,
                    ]);
                    box_c.push(c);
                    box_q.push(rq);
                }
                urdf_rs::Geometry::Capsule { radius, length } => {
                    // A rerun capsule starts at its translation and runs along its +z; the
                    // URDF's is centred on its origin.
                    let start = nalgebra::Vector3::new(x, y, z)
                        - q * nalgebra::Vector3::new(0.0, 0.0, length / 2.0);
                    cap_len.push(length as f32);
                    cap_r.push(radius as f32);
                    cap_t.push([start.x as f32, start.y as f32, start.z as f32]);
                    cap_q.push(rq);
                }
                _ => {} // meshes are not drawn
            }
        }
        if cyl_len.is_empty() && sph_r.is_empty() && box_h.is_empty() && cap_len.is_empty() {
            continue;
        }
        for &(prefix, rgba) in robots {
            let base = format!("{prefix}/{}", link.name);
            let fill = FillMode::Solid;
            if !cyl_len.is_empty() {
                let a = Cylinders3D::from_lengths_and_radii(cyl_len.clone(), cyl_r.clone())
                    .with_centers(cyl_c.clone())
                    .with_quaternions(cyl_q.clone())
                    .with_colors([color(rgba)])
                    .with_fill_mode(fill);
                recorder.log_static(&format!("{base}/cylinders"), &a)?;
            }
            if !sph_r.is_empty() {
                let a = Ellipsoids3D::from_centers_and_radii(sph_c.clone(), sph_r.clone())
                    .with_colors([color(rgba)])
                    .with_fill_mode(fill);
                recorder.log_static(&format!("{base}/spheres"), &a)?;
            }
            if !box_h.is_empty() {
                let a = Boxes3D::from_centers_and_half_sizes(box_c.clone(), box_h.clone())
                    .with_quaternions(box_q.clone())
                    .with_colors([color(rgba)])
                    .with_fill_mode(fill);
                recorder.log_static(&format!("{base}/boxes"), &a)?;
            }
            if !cap_len.is_empty() {
                let a = Capsules3D::from_lengths_and_radii(cap_len.clone(), cap_r.clone())
                    .with_translations(cap_t.clone())
                    .with_quaternions(cap_q.clone())
                    .with_colors([color(rgba)]);
                recorder.log_static(&format!("{base}/capsules"), &a)?;
            }
        }
        links.push((frame.index(), link.name.clone()));
    }
    Ok(links)
}

impl RunRecorder {
    /// Opens the file at `file` (if any) and the `live` viewer stream (if any), and logs the
    /// static parts: robot geometry, obstacles (and, live, the viewer layout).
    pub fn create(
        file: Option<&Path>,
        live: Option<spg_record::LiveStream>,
        scene: &Scene,
    ) -> Result<RunRecorder, RecordError> {
        let mut recorder = match (file, live) {
            (Some(path), live) => {
                let mut r = Recorder::create(path, APPLICATION, &scene.name)?;
                if let Some(live) = live {
                    r.attach(live);
                }
                r
            }
            (None, Some(live)) => Recorder::live_only(live, APPLICATION, &scene.name),
            (None, None) => {
                return Err(RecordError::Data(
                    "a recording needs a file or a live viewer".into(),
                ));
            }
        };
        recorder.send_live(spg_record::blueprint_messages(APPLICATION, &scene.name)?);
        let links = log_robot(
            &mut recorder,
            scene,
            &[
                ("world/robot/physical", PHYSICAL),
                ("world/robot/virtual", VIRTUAL),
            ],
        )?;
        log_obstacles(&mut recorder, scene)?;
        let desired = DesiredPath::of(scene);
        Ok(RunRecorder {
            recorder,
            file: file.map(Path::to_path_buf),
            links,
            desired,
            paths: [Vec::new(), Vec::new(), Vec::new()],
            segments: 0,
            next_flush: FLUSH_EVERY,
            named: Default::default(),
            contact_measured: false,
            phases: scene.application.is_some(),
            error: None,
        })
    }

    /// Samples the recorder holds in memory (series rows and path points not yet written): what
    /// bounds its memory, independently of the run's length.
    pub fn buffered(&self) -> usize {
        self.recorder.buffered_rows() + self.paths.iter().map(Vec::len).sum::<usize>()
    }

    /// Writes the buffered series and the paths' latest segments
    /// (`world/path/<name>/<k>`); the file is a complete recording afterwards.
    fn flush(&mut self) -> Result<(), RecordError> {
        let k = self.segments;
        for (i, points) in self.paths.iter_mut().enumerate() {
            if points.len() > 1 {
                self.recorder.log_static(
                    &format!("world/path/{}/{k}", PATH_NAMES[i]),
                    &LineStrips3D::new([points.clone()]).with_colors([color(PATH_COLORS[i])]),
                )?;
                let last = *points.last().expect("more than one point");
                points.clear();
                points.push(last);
            }
        }
        self.segments += 1;
        self.recorder.flush()
    }

    /// Names the lines of a multi-instance series (once).
    fn name(&mut self, entity: &str, names: impl FnOnce() -> Vec<String>) {
        if !self.named.contains(entity) {
            let lines = SeriesLines::new().with_names(names());
            if let Err(e) = self.recorder.log_static(entity, &lines) {
                self.error.get_or_insert(e);
            }
            self.named.insert(entity.to_string());
        }
    }

    /// Adds a row to a multi-instance series; the first time, names its lines (`names`).
    fn series(
        &mut self,
        entity: &str,
        t: f64,
        values: &[f64],
        names: impl FnOnce() -> Vec<String>,
    ) {
        self.name(entity, names);
        self.recorder.scalars(entity, t, values);
    }

    fn log_step(&mut self, s: &Sample<'_>) -> Result<(), RecordError> {
        let t = s.t;
        let r = s.report;
        let n = r.tau_s.len();
        let joints = || (1..=n).map(|i| format!("j{i}")).collect();
        self.series("plots/tank", t, &r.tank_energy, joints);
        self.series("plots/tau_s", t, &r.tau_s, joints);
        // The joint state the SPG read and the set-point it sent: what a replay applies to a
        // simulated robot and compares it with (`crate::replay`).
        self.series(JOINT_Q, t, s.state.q, joints);
        self.series(JOINT_QDOT, t, s.state.qdot, joints);
        self.series(JOINT_Q_V, t, &r.q_v, joints);
        let bounds_now = s.step.is_multiple_of(POSE_EVERY);
        for (k, task) in r.tasks.iter().enumerate() {
            // The position task is plotted in base axes (`plots/position`), not twice.
            if self.desired.is_some_and(|d| d.task == k) {
                continue;
            }
            // A full joint-torque task's rows are τ_s itself: only its bounds are new.
            let full_torque = task.kind == TaskKind::JointTorque && task.sigma.len() == n;
            let entity = match task.kind {
                _ if full_torque => "plots/tau_s".to_string(),
                TaskKind::Wrench => format!("plots/h_s/{}", task.name),
                _ => format!("plots/task/{}", task.name),
            };
            let row_name = |i: usize| match full_torque {
                true => format!("j{}", i + 1),
                false => format!("{}[{i}]", task.name),
            };
            if !full_torque {
                self.series(&entity, t, &task.sigma, || {
                    (0..task.sigma.len()).map(row_name).collect()
                });
            }
            // Bounds change slowly: at the pose rate, the finite rows only, constant stretches
            // as their two ends.
            if bounds_now {
                for (side, bound) in [("lower", &task.lower), ("upper", &task.upper)] {
                    let rows: Vec<usize> =
                        (0..bound.len()).filter(|i| bound[*i].is_finite()).collect();
                    if rows.is_empty() {
                        continue;
                    }
                    let values: Vec<f64> = rows.iter().map(|i| bound[*i]).collect();
                    let entity = format!("{entity}/{side}");
                    self.name(&entity, || {
                        rows.iter()
                            .map(|i| format!("{} {side}", row_name(*i)))
                            .collect()
                    });
                    self.recorder.stepwise(&entity, t, &values);
                }
            }
        }
        let slacks: Vec<f64> = r.levels.iter().map(|l| l.slack_norm).collect();
        self.series("plots/slack", t, &slacks, || {
            (1..=slacks.len()).map(|k| format!("level {k}")).collect()
        });
        // Solver effort as iterations: wall-clock times differ from run to run and would make
        // the file irreproducible (they are in summary.json).
        let iterations: u32 = r.levels.iter().map(|l| l.iterations).sum();
        self.recorder
            .scalar("plots/qp_iterations", t, f64::from(iterations));
        let pv = s.tip_virtual.translation.vector;
        let pp = s.tip_physical.translation.vector;
        let xyz = || ["x", "y", "z"].map(String::from).to_vec();
        let desired = self.desired.map(|d| d.point(r, &pv));
        // One row for the tool positions: x, y, z of the virtual, physical (and desired) tip.
        let mut positions = [0.0; 9];
        positions[..3].copy_from_slice(pv.as_slice());
        positions[3..6].copy_from_slice(pp.as_slice());
        let tips = match desired {
            Some(d) => {
                positions[6..].copy_from_slice(d.as_slice());
                &positions[..]
            }
            None => &positions[..6],
        };
        self.series("plots/position", t, tips, || {
            ["virtual", "physical", "desired"]
                .iter()
                .flat_map(|w| ["x", "y", "z"].map(|a| format!("{a} {w}")))
                .take(tips.len())
                .collect()
        });
        // The true contact force only where the robot measures it (a real arm without a
        // force sensor does not: its recording has no contact series or arrow).
        self.contact_measured |= s.contact_measured;
        if s.contact_measured {
            self.series("plots/contact_force", t, &s.contact.as_slice()[..3], xyz);
        }
        self.series("plots/h_s_base", t, &s.h_s.as_slice()[..3], xyz);
        // The band the robot's known joint friction can hide in h_s (zero without one).
        self.series(
            "plots/h_s_band_base",
            t,
            &s.report.tip_wrench_band[..3],
            xyz,
        );
        if self.phases {
            // The phase as its index, one line per phase switch with what fired it.
            self.recorder.scalar("plots/phase", t, s.phase as f64);
            if let Some(sw) = &s.transition {
                self.recorder.log_at(
                    "events",
                    t,
                    &TextLog::new(sw.describe())
                        .with_level(re_sdk_types::components::TextLogLevel::INFO),
                )?;
            }
        }
        let rec = &mut self.recorder;
        match &r.outcome {
            StepOutcome::Solved => {}
            other => rec.log_at(
                "events",
                t,
                &TextLog::new(format!("{other:?}"))
                    .with_level(re_sdk_types::components::TextLogLevel::WARN),
            )?,
        }
        if s.step.is_multiple_of(POSE_EVERY) {
            // Both robots as the step found them (the SPG's own kinematics), like the tip samples.
            for (robot_kind, data) in [("physical", s.physical_data), ("virtual", s.virtual_data)] {
                for (frame, name) in &self.links {
                    let pose = data.frame_poses()[*frame];
                    let tr = pose.translation.vector;
                    rec.transform(
                        &format!("world/robot/{robot_kind}/{name}"),
                        t,
                        [tr.x, tr.y, tr.z],
                        quat(&pose),
                    );
                }
            }
            let tip = [pp.x, pp.y, pp.z];
            let scale = 0.01; // 1 cm per newton
            rec.arrow(
                "world/wrench/h_s",
                t,
                tip,
                [s.h_s[0] * scale, s.h_s[1] * scale, s.h_s[2] * scale],
            );
            if s.contact_measured {
                rec.arrow(
                    "world/wrench/contact",
                    t,
                    tip,
                    [
                        s.contact[0] * scale,
                        s.contact[1] * scale,
                        s.contact[2] * scale,
                    ],
                );
            }
            self.paths[0].push(p3(&pv));
            self.paths[1].push(p3(&pp));
            if let Some(d) = desired {
                self.paths[2].push(p3(&d));
            }
        }
        Ok(())
    }

    /// Writes what is buffered and closes the file; the live stream (if any) comes back with
    /// its last messages still on their way.
    pub fn finish(mut self) -> Result<RecordingEnd, RecordError> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        self.flush()?;
        self.recorder.log_static(
            "world/wrench/h_s",
            &Arrows3D::update_fields().with_colors([Color::from_rgb(220, 40, 40)]),
        )?;
        if self.contact_measured {
            self.recorder.log_static(
                "world/wrench/contact",
                &Arrows3D::update_fields().with_colors([Color::from_rgb(40, 40, 220)]),
            )?;
        }
        let finished = self.recorder.finish()?;
        let bytes = match &self.file {
            Some(path) => {
                Some(
                    std::fs::metadata(path)
                        .map(|m| m.len())
                        .map_err(|e| RecordError::Io {
                            path: path.display().to_string(),
                            message: e.to_string(),
                        })?,
                )
            }
            None => None,
        };
        Ok(RecordingEnd {
            bytes,
            live: finished.live,
        })
    }
}

/// What a finished [`RunRecorder`] wrote.
pub struct RecordingEnd {
    /// The file's size in bytes, if the run wrote one.
    pub bytes: Option<u64>,
    /// The live stream, if the run streams to one: [`spg_record::LiveStream::finish`] waits
    /// for the viewer.
    pub live: Option<spg_record::LiveStream>,
}

/// Where the stack's position task wants the tool: the first Cartesian pose task with an
/// equality bound (`target`) on at least two translation axes of its task frame.
///
/// Along a translation axis the task leaves free (a position task in the table plane leaves the
/// table normal to the force task), the desired point is where the virtual tool is.
#[derive(Clone, Copy, Debug)]
pub struct DesiredPath {
    /// The task's index among the stack's tasks.
    pub task: usize,
    /// The task frame's rotation from the base.
    pub frame: nalgebra::Rotation3<f64>,
    /// For the task frame's x, y, z: the task row that bounds it.
    pub rows: [Option<usize>; 3],
}

impl DesiredPath {
    /// The scene's desired path, if its stack has a position task.
    pub fn of(scene: &Scene) -> Option<DesiredPath> {
        scene
            .stack
            .levels
            .iter()
            .flat_map(|l| &l.tasks)
            .enumerate()
            .find_map(|(k, t)| {
                let FunctionSpec::CartesianPose(pose) = &t.function else {
                    return None;
                };
                if t.target.is_none() || pose.subspace.is_some() {
                    return None;
                }
                let axes = pose.axes.as_deref().unwrap_or(&Axis::ALL);
                let rows = [Axis::X, Axis::Y, Axis::Z].map(|a| axes.iter().position(|x| *x == a));
                if rows.iter().flatten().count() < 2 {
                    return None;
                }
                Some(DesiredPath {
                    task: k,
                    frame: pose.rows().task_frame(),
                    rows,
                })
            })
    }

    /// The desired tool position (base frame) at this step, with the virtual tool at `virtual_tip`.
    pub fn point(&self, report: &spg_core::StepReport, virtual_tip: &Vector3<f64>) -> Vector3<f64> {
        let target = &report.tasks[self.task].lower;
        let mut local = self.frame.inverse() * virtual_tip;
        for (axis, row) in self.rows.iter().enumerate() {
            if let Some(r) = row {
                local[axis] = target[*r];
            }
        }
        self.frame * local
    }
}

impl Observer for RunRecorder {
    fn observe(&mut self, sample: &Sample<'_>) {
        if self.error.is_some() {
            return;
        }
        let mut result = self.log_step(sample);
        if result.is_ok() && sample.t + 1e-9 >= self.next_flush {
            self.next_flush += FLUSH_EVERY;
            result = self.flush();
        }
        if let Err(e) = result {
            self.error = Some(e);
        }
    }
}
