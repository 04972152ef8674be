//! `spg model`: print a URDF chain, its tip pose and Jacobian at a joint vector.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use nalgebra::Matrix6xX;
use serde::Serialize;
use spg_robot::{JointKind, RobotData, RobotModel, forward_kinematics, frame_jacobian};

/// Arguments of `spg model`.
#[derive(Debug, clap::Args)]
pub struct ModelArgs {
    /// The URDF file.
    #[arg(default_value = spg_workbench::DEFAULT_URDF)]
    pub urdf: PathBuf,
    /// The chain's base link.
    #[arg(long, default_value = spg_workbench::DEFAULT_BASE)]
    pub base: String,
    /// The chain's tip link (the frame whose pose and Jacobian are printed).
    #[arg(long, default_value = spg_workbench::DEFAULT_TIP)]
    pub tip: String,
    /// Joint values, comma-separated (rad or m), one per joint; all zero when left out.
    #[arg(long, allow_hyphen_values = true)]
    pub q: Option<String>,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// One joint as printed.
#[derive(Debug, Serialize)]
pub struct JointReport {
    /// URDF joint name.
    pub name: String,
    /// `revolute`, `continuous` or `prismatic`.
    pub kind: &'static str,
    /// Unit axis in the joint frame.
    pub axis: [f64; 3],
    /// Lower position limit (null when unlimited).
    pub lower: Option<f64>,
    /// Upper position limit (null when unlimited).
    pub upper: Option<f64>,
    /// Velocity limit (null when unlimited).
    pub velocity: Option<f64>,
    /// Effort limit (null when unlimited).
    pub effort: Option<f64>,
}

/// What `spg model --json` prints.
#[derive(Debug, Serialize)]
pub struct ModelReport {
    /// The URDF robot name.
    pub robot: String,
    /// Base and tip links.
    pub base: String,
    /// The tip link.
    pub tip: String,
    /// The joint vector used.
    pub q: Vec<f64>,
    /// The chain's actuated joints, base to tip.
    pub joints: Vec<JointReport>,
    /// Tip position in the base frame (m).
    pub tip_position: [f64; 3],
    /// Tip orientation as a unit quaternion (x, y, z, w).
    pub tip_quaternion_xyzw: [f64; 4],
    /// Geometric Jacobian, row-major, 6 rows (linear then angular) of n columns.
    pub jacobian: Vec<Vec<f64>>,
}

/// Parses `q1,q2,...` into exactly `n` finite numbers.
pub fn parse_joint_values(text: &str, n: usize, what: &str) -> Result<Vec<f64>> {
    let values = text
        .split(',')
        .map(|s| s.trim())
        .enumerate()
        .map(|(i, s)| {
            let v: f64 = s
                .parse()
                .with_context(|| format!("{what}: value {} ('{s}') is not a number", i + 1))?;
            if !v.is_finite() {
                bail!("{what}: value {} ('{s}') is not finite", i + 1);
            }
            Ok(v)
        })
        .collect::<Result<Vec<f64>>>()?;
    if values.len() != n {
        bail!("{what}: expected {n} joint values, got {}", values.len());
    }
    Ok(values)
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// Builds the report for a URDF, chain and joint vector.
pub fn model_report(urdf: &Path, base: &str, tip: &str, q: Option<&str>) -> Result<ModelReport> {
    let model = RobotModel::from_urdf_file(urdf, base, tip)?;
    let n = model.dof();
    let q = match q {
        Some(text) => parse_joint_values(text, n, "--q")?,
        None => vec![0.0; n],
    };
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, &q)?;
    let mut jac = Matrix6xX::zeros(n);
    frame_jacobian(&model, &data, model.tip_frame(), &mut jac)?;
    let pose = data.frame_pose(model.tip_frame());
    let t = pose.translation.vector;
    let r = pose.rotation;
    Ok(ModelReport {
        robot: model.name().to_string(),
        base: base.to_string(),
        tip: tip.to_string(),
        q,
        joints: model
            .joints()
            .iter()
            .map(|j| JointReport {
                name: j.name.clone(),
                kind: match j.kind {
                    JointKind::Revolute => "revolute",
                    JointKind::Continuous => "continuous",
                    JointKind::Prismatic => "prismatic",
                },
                axis: [j.axis.x, j.axis.y, j.axis.z],
                lower: finite(j.limits.lower),
                upper: finite(j.limits.upper),
                velocity: finite(j.limits.velocity),
                effort: finite(j.limits.effort),
            })
            .collect(),
        tip_position: [t.x, t.y, t.z],
        tip_quaternion_xyzw: [r.i, r.j, r.k, r.w],
        jacobian: jac
            .row_iter()
            .map(|row| row.iter().copied().collect())
            .collect(),
    })
}

fn limit(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.4}"))
}

/// The human-readable form of a report.
pub fn format_report(r: &ModelReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "robot '{}', chain {} -> {}, {} joints",
        r.robot,
        r.base,
        r.tip,
        r.joints.len()
    );
    let _ = writeln!(
        s,
        "{:<12} {:<10} {:>22} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "joint", "type", "axis", "lower", "upper", "vel", "effort", "q"
    );
    for (j, q) in r.joints.iter().zip(&r.q) {
        let axis = format!("({:.3}, {:.3}, {:.3})", j.axis[0], j.axis[1], j.axis[2]);
        let _ = writeln!(
            s,
            "{:<12} {:<10} {:>22} {:>9} {:>9} {:>9} {:>9} {:>9.4}",
            j.name,
            j.kind,
            axis,
            limit(j.lower),
            limit(j.upper),
            limit(j.velocity),
            limit(j.effort),
            q
        );
    }
    let [x, y, z] = r.tip_position;
    let [qx, qy, qz, qw] = r.tip_quaternion_xyzw;
    let _ = writeln!(s, "tip position    [{x:.6}, {y:.6}, {z:.6}] m");
    let _ = writeln!(
        s,
        "tip quaternion  [{qx:.6}, {qy:.6}, {qz:.6}, {qw:.6}] (x, y, z, w)"
    );
    let _ = writeln!(s, "Jacobian (rows vx vy vz wx wy wz):");
    for (name, row) in ["vx", "vy", "vz", "wx", "wy", "wz"].iter().zip(&r.jacobian) {
        let cells: Vec<String> = row.iter().map(|v| format!("{v:>9.4}")).collect();
        let _ = writeln!(s, "  {name} {}", cells.join(" "));
    }
    s
}

/// Runs `spg model`.
pub fn run(args: &ModelArgs) -> Result<()> {
    let report = model_report(&args.urdf, &args.base, &args.tip, args.q.as_deref())?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print!("{}", format_report(&report));
    }
    Ok(())
}
