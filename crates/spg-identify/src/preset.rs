//! An identified robot as a preset file: every key of `[robot.ifc]` (the scene's preset's, with
//! the fitted parameters in place), and where the numbers came from, in comments. A scene names
//! it as it names a shipped preset: `[robot.ifc] preset = "path/to/my_fr3.toml"` (relative to
//! the scene's folder).

use std::fmt::Write as _;
use std::path::Path;

use spg_sim::{Law, QdotSource, RobotIfc};

use crate::{Identification, IdentifyError};

/// The preset file's text.
pub fn text(id: &Identification) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# An IFC preset identified by `spg identify`: the '{}' preset with the drives fitted to",
        id.base_preset
    );
    let _ = writeln!(out, "# the runs of a robot replayed on {}:", id.scene);
    for (r, robot) in id.recordings.iter().zip(&id.robots) {
        let _ = writeln!(out, "#   {r} ({robot})");
    }
    let _ = writeln!(
        out,
        "# The replays' joint RMS: {:.4} mrad with the '{}' preset, {:.4} mrad with this one.",
        id.rms_before * 1e3,
        id.base_preset,
        id.rms_after * 1e3
    );
    let _ = writeln!(
        out,
        "# Fitted (value ± standard error, the stock value): {}.",
        id.termination
    );
    for e in &id.estimates {
        let _ = writeln!(
            out,
            "#   {} {}: {:.6} ± {:.6} {} (stock {:.6}){}",
            e.parameter.name(),
            e.joint_name,
            e.value,
            e.std_error,
            e.parameter.unit(),
            e.stock,
            match e.note() {
                "" => String::new(),
                note => format!(", {note}"),
            }
        );
    }
    if let Some(l) = &id.latency {
        let _ = writeln!(
            out,
            "#   setpoint_latency: {:.6} s by profile (stock {:.6} s; the RMS at each: {})",
            l.value,
            l.stock,
            l.tried()
        );
    }
    out.push_str(&keys(&id.ifc));
    out
}

/// A TOML array of numbers.
fn array(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// Every key of an IFC robot, as a preset file has them.
fn keys(ifc: &RobotIfc) -> String {
    let mut out = String::new();
    match &ifc.law {
        Law::Implicit => out.push_str("law = \"implicit\"\n"),
        Law::Discrete(d) => {
            let _ = writeln!(out, "law = \"discrete\"");
            let _ = writeln!(out, "rate_hz = {:?}", d.rate_hz);
            let _ = writeln!(out, "delay_cycles = {}", d.delay_cycles);
            let _ = writeln!(out, "setpoint_latency = {:?}", d.setpoint_latency);
            let _ = writeln!(
                out,
                "torque_rate_limit = {:?}",
                d.torque_rate_limit.unwrap_or(0.0)
            );
            let _ = writeln!(out, "lowpass_hz = {:?}", d.lowpass_hz.unwrap_or(0.0));
        }
    }
    for (key, v) in [
        ("armature", &ifc.armature),
        ("coulomb", &ifc.coulomb),
        ("viscous", &ifc.viscous),
    ] {
        if !v.is_empty() {
            let _ = writeln!(out, "{key} = {}", array(v));
        }
    }
    let s = &ifc.sensing;
    let _ = writeln!(out, "q_resolution = {:?}", s.q_resolution);
    let _ = writeln!(out, "q_noise = {:?}", s.q_noise);
    let _ = writeln!(
        out,
        "qdot = \"{}\"",
        match s.qdot {
            QdotSource::Measured => "measured",
            QdotSource::Difference => "difference",
        }
    );
    let _ = writeln!(out, "qdot_noise = {:?}", s.qdot_noise);
    let _ = writeln!(out, "lost_probability = {:?}", s.lost_probability);
    let _ = writeln!(out, "max_lost_cycles = {}", s.max_lost_cycles);
    let _ = writeln!(out, "lost_error = {:?}", s.lost_error);
    let _ = writeln!(out, "seed = {}", s.seed);
    out
}

/// Writes the preset file at `path`: to a temporary file beside it, then moved into place, so an
/// earlier file there stays whole until the new one is.
pub fn write(id: &Identification, path: &Path) -> Result<(), IdentifyError> {
    let err = |e: std::io::Error| IdentifyError::Options {
        field: "out".into(),
        reason: format!("{}: cannot write the preset: {e}", path.display()),
    };
    let name = path.file_name().ok_or_else(|| IdentifyError::Options {
        field: "out".into(),
        reason: format!("{}: not a file name", path.display()),
    })?;
    let temp = path.with_file_name(format!(".{}.partial", name.to_string_lossy()));
    std::fs::write(&temp, text(id)).map_err(err)?;
    std::fs::rename(&temp, path).map_err(|e| {
        let _ = std::fs::remove_file(&temp);
        err(e)
    })
}
