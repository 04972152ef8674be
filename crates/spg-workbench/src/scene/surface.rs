//! An obstacle's surface from the scene: a named material of `assets/surfaces.toml` and the
//! scene's own numbers over it (`[[obstacles]]`'s `material`, `stiffness`, `damping` or
//! `damping_ratio`, `friction`).

use std::path::Path;

use nalgebra::{UnitQuaternion, Vector3};
use serde::Deserialize;
use spg_robot::RobotModel;
use spg_sim::Surface;

use crate::error::SceneError;
use crate::scene::format::ObstacleSpec;

/// The materials file, as the MuJoCo models read it too (`assets/ifc_preset.py`).
pub const MATERIALS: (&str, &str) = (
    "assets/surfaces.toml",
    include_str!("../../../../assets/surfaces.toml"),
);

/// An obstacle's friction where neither the scene nor a material gives one.
pub const DEFAULT_FRICTION: f64 = 0.5;

/// A material of `assets/surfaces.toml`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Normal stiffness (N/m).
    pub stiffness: f64,
    /// Normal damping (N s/m).
    pub damping: f64,
    /// Coulomb friction of a tool on it.
    pub friction: f64,
    /// Where the numbers come from.
    pub source: String,
}

/// Every material, by name, in the file's order.
pub fn materials() -> Result<Vec<(String, Material)>, SceneError> {
    let (file, text) = MATERIALS;
    let table: toml::Table = toml::from_str(text)
        .map_err(|e| SceneError::new(Path::new(file), "", e.message().to_string()))?;
    let mut out = Vec::new();
    for (name, value) in table {
        let material: Material = value
            .try_into()
            .map_err(|e: toml::de::Error| SceneError::new(Path::new(file), &name, e.message()))?;
        out.push((name, material));
    }
    Ok(out)
}

/// What the scene's keys make of an obstacle's surface: its contact law (`None`: the engine's
/// own rigid contact, where neither a material nor a stiffness is given) and its friction.
///
/// A `damping_ratio` is turned into N s/m with the mass the robot's tool shows along the
/// obstacle's normal at `q0` (`armature`: the drives' rotor inertia).
pub struct SurfaceContext<'a> {
    /// The scene file (for errors).
    pub path: &'a Path,
    /// The robot model.
    pub model: &'a RobotModel,
    /// The start configuration.
    pub q0: &'a [f64],
    /// The drives' reflected rotor inertia.
    pub armature: &'a [f64],
}

impl SurfaceContext<'_> {
    /// The surface and friction of obstacle `key` (`obstacles[i]`).
    pub fn resolve(
        &self,
        key: &str,
        spec: &ObstacleSpec,
        rotation: &UnitQuaternion<f64>,
    ) -> Result<(Option<Surface>, f64), SceneError> {
        let err = |field: &str, reason: String| {
            SceneError::new(
                self.path,
                format!("{key}.{field}"),
                format!("obstacle '{}': {reason}", spec.name),
            )
        };
        let material = match &spec.material {
            None => None,
            Some(name) => {
                let all = materials()?;
                let found = all.iter().find(|(n, _)| n == name).map(|(_, m)| m.clone());
                match found {
                    Some(m) => Some(m),
                    None => {
                        let names: Vec<&str> = all.iter().map(|(n, _)| n.as_str()).collect();
                        return Err(err(
                            "material",
                            format!(
                                "no material '{name}' in {} (there are: {})",
                                MATERIALS.0,
                                names.join(", ")
                            ),
                        ));
                    }
                }
            }
        };
        if let Some(limit) = spec.touchdown_limit
            && !(limit.is_finite() && limit > 0.0)
        {
            return Err(err(
                "touchdown_limit",
                format!("must be a positive force (N), got {limit}"),
            ));
        }
        let friction = spec
            .friction
            .or(material.as_ref().map(|m| m.friction))
            .unwrap_or(DEFAULT_FRICTION);
        let stiffness = spec.stiffness.or(material.as_ref().map(|m| m.stiffness));
        let Some(stiffness) = stiffness else {
            if spec.damping.is_some() || spec.damping_ratio.is_some() {
                let field = if spec.damping.is_some() {
                    "damping"
                } else {
                    "damping_ratio"
                };
                return Err(err(
                    field,
                    "a damping needs a surface: give `stiffness` (N/m) or a `material`".into(),
                ));
            }
            return Ok((None, friction));
        };
        if !(stiffness.is_finite() && stiffness > 0.0) {
            return Err(err(
                "stiffness",
                format!("must be positive and finite (N/m), got {stiffness}"),
            ));
        }
        let damping = match (spec.damping, spec.damping_ratio) {
            (Some(_), Some(_)) => {
                return Err(err(
                    "damping_ratio",
                    "give `damping` (N s/m) or `damping_ratio`, not both".into(),
                ));
            }
            (Some(c), None) => {
                if !(c.is_finite() && c >= 0.0) {
                    return Err(err(
                        "damping",
                        format!("must be non-negative and finite (N s/m), got {c}"),
                    ));
                }
                c
            }
            (None, Some(zeta)) => {
                if !(zeta.is_finite() && (0.0..=1.0).contains(&zeta)) {
                    return Err(err(
                        "damping_ratio",
                        format!(
                            "must be in [0, 1], got {zeta} (above 1 the tool would never leave the \
                             surface; give `damping` in N s/m for such a surface)"
                        ),
                    ));
                }
                let normal = rotation * Vector3::z();
                let mass =
                    spg_robot::tip_effective_mass(self.model, self.q0, self.armature, &normal)
                        .map_err(|e| err("damping_ratio", e.to_string()))?;
                if !mass.is_finite() {
                    return Err(err(
                        "damping_ratio",
                        "the tool cannot move along the obstacle's normal at q0, so a ratio has \
                         no mass to refer to: give `damping` in N s/m"
                            .into(),
                    ));
                }
                Surface::with_damping_ratio(stiffness, zeta, mass).damping
            }
            (None, None) => material.as_ref().map_or(0.0, |m| m.damping),
        };
        Ok((Some(Surface { stiffness, damping }), friction))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_material_is_a_valid_surface() {
        let all = materials().unwrap();
        assert!(all.len() >= 4, "{all:?}");
        for (name, m) in all {
            Surface {
                stiffness: m.stiffness,
                damping: m.damping,
            }
            .validate(&name)
            .unwrap();
            assert!(m.friction >= 0.0 && !m.source.is_empty(), "{name}");
        }
    }
}

/// What `spg check` says of an obstacle's surface before a run: the law, the mass the robot's
/// tool shows along its normal at `q0`, whether the physics step resolves a touchdown on it and
/// the touchdown the law predicts.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceVerdict {
    /// The obstacle.
    pub obstacle: String,
    /// Its surface (`None`: the engine's own contact).
    pub surface: Option<Surface>,
    /// The tool's mass along the obstacle's normal at q0, with the drives' rotor inertia (kg).
    pub tool_mass: f64,
    /// Physics steps a touchdown of that mass lasts ([`Surface::contact_steps`]).
    pub contact_steps: f64,
    /// The law's touchdown peak per m/s of approach speed along the normal (N s/m): the peak
    /// is proportional to the speed.
    pub peak_per_speed: f64,
    /// The physics substep the engine's plate is sized for (s).
    pub substep: f64,
}

impl SurfaceVerdict {
    /// The verdicts of every obstacle of a simulation.
    pub fn of(model: &RobotModel, sim: &spg_sim::SimConfig) -> Vec<SurfaceVerdict> {
        let (q0, armature, physics_dt) = (&sim.q0, &sim.ifc.armature, sim.dt);
        let substep = sim.dt / sim.substeps as f64;
        sim.obstacles
            .iter()
            .map(|o| {
                let normal = o.rotation * Vector3::z();
                let tool_mass = spg_robot::tip_effective_mass(model, q0, armature, &normal)
                    .unwrap_or(f64::INFINITY);
                let (contact_steps, peak_per_speed) = match (&o.surface, tool_mass.is_finite()) {
                    (Some(s), true) => (
                        s.contact_steps(tool_mass, physics_dt),
                        s.touchdown(tool_mass, 1.0).peak_force,
                    ),
                    _ => (f64::NAN, f64::NAN),
                };
                SurfaceVerdict {
                    obstacle: o.name.clone(),
                    surface: o.surface,
                    tool_mass,
                    contact_steps,
                    peak_per_speed,
                    substep,
                }
            })
            .collect()
    }

    /// One line, and a warning where the step does not resolve the surface.
    pub fn describe(&self) -> String {
        let Some(s) = &self.surface else {
            return format!(
                "  obstacle '{}': the engine's own contact (no surface given): near-rigid, a \
                 touchdown stops the tool within about a step whatever the speed; give it a \
                 `material` or a `stiffness` to say how hard it is\n",
                self.obstacle
            );
        };
        if !self.tool_mass.is_finite() {
            return format!(
                "  obstacle '{}': surface k = {:.3e} N/m, c = {:.1} N s/m; the tool cannot move \
                 along its normal at q0\n",
                self.obstacle, s.stiffness, s.damping
            );
        }
        let mut out = format!(
            "  obstacle '{}': surface k = {:.3e} N/m, c = {:.1} N s/m (ζ = {:.2} for the tool's \
             {:.2} kg along its normal at q0): a touchdown lasts {:.0} physics steps, its peak \
             {:.1} N per 10 mm/s of approach speed\n",
            self.obstacle,
            s.stiffness,
            s.damping,
            s.damping_ratio(self.tool_mass),
            self.tool_mass,
            self.contact_steps,
            self.peak_per_speed * 0.01,
        );
        if self.contact_steps < spg_sim::surface::RESOLVED_CONTACT_STEPS {
            out += &format!(
                "  warning: obstacle '{}' is stiffer than the physics step resolves (a touchdown \
                 of {:.1} steps, fewer than {}): the engine rests it on a plate of {:.3} kg that \
                 takes part in the impact, so the touchdown is softer and longer than the law's; \
                 a smaller `run.physics_dt` or a softer surface resolves it\n",
                self.obstacle,
                self.contact_steps,
                spg_sim::surface::RESOLVED_CONTACT_STEPS,
                s.plate_mass(self.substep),
            );
        }
        out
    }
}
