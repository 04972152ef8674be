//! A surface's contact law: a Kelvin–Voigt layer (stiffness k in N/m, damping c in N s/m) along
//! the obstacle's normal, and the closed-form touchdown a mass makes on it.
//!
//! The law is the one a force-control user can look up or measure for their surface: the force a
//! contact makes is `F = k δ + c δ̇` while the surface is compressed by δ, and zero once that
//! force would pull (a unilateral contact ends where `F = 0`, before δ returns to zero). A mass
//! m arriving at speed v (no other force) then compresses it as a damped oscillator of natural
//! frequency `ω = √(k/m)` and damping ratio `ζ = c / (2√(k m))`: [`Surface::touchdown`] gives the
//! peak force, how long the contact lasts and the speed the mass leaves with, which the
//! simulation's drop test (`tests/surface_drop.rs`) compares with the engine.
//!
//! How the engine realises the law is [`crate::Simulation`]'s business (a plate on the layer,
//! see the crate documentation, "Surfaces").

use crate::error::SimError;

/// Contact steps below which a touchdown is not resolved: a contact of a mass on a surface that
/// lasts fewer physics steps than this is reported as too stiff for the step
/// ([`Surface::contact_steps`]).
pub const RESOLVED_CONTACT_STEPS: f64 = 10.0;

/// A Kelvin–Voigt surface along an obstacle's normal.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    /// Normal stiffness k (N/m).
    pub stiffness: f64,
    /// Normal damping c (N s/m).
    pub damping: f64,
}

/// What a mass arriving at a speed does on a surface (the closed form of the law).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Touchdown {
    /// The largest contact force (N).
    pub peak_force: f64,
    /// When it is reached after first contact (s).
    pub peak_time: f64,
    /// How long the contact lasts: from first contact to the force's return to zero (s).
    pub duration: f64,
    /// The mass's speed away from the surface when the contact ends (m/s; zero when the
    /// surface is damped enough to keep it).
    pub rebound_speed: f64,
}

impl Surface {
    /// The surface whose damping gives a mass `mass` the damping ratio `zeta`:
    /// `c = 2 ζ √(k m)`.
    pub fn with_damping_ratio(stiffness: f64, zeta: f64, mass: f64) -> Surface {
        Surface {
            stiffness,
            damping: 2.0 * zeta * (stiffness * mass).sqrt(),
        }
    }

    /// Checks the numbers; `field` prefixes the names in errors.
    pub fn validate(&self, field: &str) -> Result<(), SimError> {
        if !(self.stiffness.is_finite() && self.stiffness > 0.0) {
            return Err(SimError::config(
                format!("{field}.stiffness"),
                format!("must be positive and finite (N/m), got {}", self.stiffness),
            ));
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err(SimError::config(
                format!("{field}.damping"),
                format!(
                    "must be non-negative and finite (N s/m), got {}",
                    self.damping
                ),
            ));
        }
        Ok(())
    }

    /// The damping ratio ζ the surface gives a mass `mass`.
    pub fn damping_ratio(&self, mass: f64) -> f64 {
        self.damping / (2.0 * (self.stiffness * mass).sqrt())
    }

    /// The contact's natural frequency ω = √(k/m) for a mass `mass` (rad/s).
    pub fn natural_frequency(&self, mass: f64) -> f64 {
        (self.stiffness / mass).sqrt()
    }

    /// How many physics steps of `dt` the touchdown of a mass `mass` lasts (its undamped
    /// half-period π/ω over `dt`): fewer than [`RESOLVED_CONTACT_STEPS`] and the step does not
    /// resolve the surface.
    pub fn contact_steps(&self, mass: f64, dt: f64) -> f64 {
        std::f64::consts::PI / self.natural_frequency(mass) / dt
    }

    /// The touchdown of a mass `mass` arriving at `speed` (> 0, towards the surface) with no
    /// other force on it: the closed form of the damped oscillator while the force pushes.
    ///
    /// Penetration `δ(t) = (v/ω_d) e^{−ζωt} sin(ω_d t)` (underdamped, ω_d = ω√(1−ζ²)), force
    /// `F = k δ + c δ̇ = v e^{−ζωt} [c cos(ω_d t) + (k − cζω)/ω_d · sin(ω_d t)]`. The force
    /// returns to zero at `ω_d t = π − atan2(2ζ√(1−ζ²), 1 − 2ζ²)` (before δ does), and its
    /// largest value is where its derivative vanishes (`ω_d t = atan2(…)` below; at t = 0 when
    /// the damping's initial force is the largest). At ζ ≥ 1 the mass never leaves: the
    /// duration is then infinite and the rebound zero.
    pub fn touchdown(&self, mass: f64, speed: f64) -> Touchdown {
        let (k, c, v) = (self.stiffness, self.damping, speed);
        let w = self.natural_frequency(mass);
        let zeta = self.damping_ratio(mass);
        if zeta >= 1.0 {
            // Overdamped: the force is largest at first contact (c v) and decays; the mass creeps
            // to rest without leaving.
            return Touchdown {
                peak_force: c * v,
                peak_time: 0.0,
                duration: f64::INFINITY,
                rebound_speed: 0.0,
            };
        }
        let s = (1.0 - zeta * zeta).sqrt();
        let wd = w * s;
        let sigma = zeta * w;
        // F(t) = v e^{−σt} [a cos(ω_d t) + b sin(ω_d t)].
        let (a, b) = (c, (k - c * sigma) / wd);
        let force = |t: f64| v * (-sigma * t).exp() * (a * (wd * t).cos() + b * (wd * t).sin());
        // dF/dt = v e^{−σt} [(b ω_d − σ a) cos − (a ω_d + σ b) sin] = 0.
        let peak_phase = (b * wd - sigma * a).atan2(a * wd + sigma * b);
        let peak_time = if peak_phase > 0.0 {
            peak_phase / wd
        } else {
            0.0
        };
        let end_phase = std::f64::consts::PI - (2.0 * zeta * s).atan2(1.0 - 2.0 * zeta * zeta);
        let duration = end_phase / wd;
        // δ̇(t) = v e^{−σt} [cos(ω_d t) − (σ/ω_d) sin(ω_d t)], negative (leaving) at the end.
        let rate = v
            * (-sigma * duration).exp()
            * ((wd * duration).cos() - sigma / wd * (wd * duration).sin());
        Touchdown {
            peak_force: force(peak_time).max(force(0.0)),
            peak_time,
            duration,
            rebound_speed: (-rate).max(0.0),
        }
    }

    /// The mass of the plate the engine rests on the layer for a physics substep `h`
    /// (kg): `k h² / 2`, so that the plate alone on the layer oscillates at `ω h = √2`, inside
    /// the explicit spring's stability limit of 2 (the crate documentation, "Surfaces").
    pub fn plate_mass(&self, h: f64) -> f64 {
        self.stiffness * h * h / 3.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed form against a fine numerical integration of the same law.
    fn integrate(surface: &Surface, mass: f64, speed: f64) -> Touchdown {
        let h = 1e-7;
        let (mut x, mut v, mut t) = (0.0f64, speed, 0.0f64);
        let (mut peak, mut peak_time) = (surface.damping * speed, 0.0);
        loop {
            let f = surface.stiffness * x + surface.damping * v;
            if t > 0.0 && f <= 0.0 {
                return Touchdown {
                    peak_force: peak,
                    peak_time,
                    duration: t,
                    rebound_speed: -v,
                };
            }
            if f > peak {
                peak = f;
                peak_time = t;
            }
            v -= h * f / mass;
            x += h * v;
            t += h;
        }
    }

    #[test]
    fn closed_form_matches_integration() {
        for (k, zeta, mass, speed) in [
            (1e3, 0.0, 1.0, 0.1),
            (1e4, 0.1, 2.0, 0.05),
            (1e5, 0.3, 0.5, 0.2),
            (5e4, 0.6, 3.0, 0.1),
            (2e3, 0.8, 1.0, 0.3),
        ] {
            let s = Surface::with_damping_ratio(k, zeta, mass);
            let exact = s.touchdown(mass, speed);
            let numeric = integrate(&s, mass, speed);
            let rel = |a: f64, b: f64| (a - b).abs() / b.abs().max(1e-12);
            assert!(
                rel(exact.peak_force, numeric.peak_force) < 1e-4,
                "{exact:?} {numeric:?}"
            );
            assert!(
                rel(exact.duration, numeric.duration) < 1e-4,
                "{exact:?} {numeric:?}"
            );
            if numeric.rebound_speed > 1e-6 {
                assert!(
                    rel(exact.rebound_speed, numeric.rebound_speed) < 1e-3,
                    "{exact:?} {numeric:?}"
                );
            }
        }
    }

    #[test]
    fn undamped_is_the_textbook_case() {
        let s = Surface {
            stiffness: 1e4,
            damping: 0.0,
        };
        let t = s.touchdown(1.0, 0.1);
        assert!((t.peak_force - 0.1 * 100.0).abs() < 1e-9);
        assert!((t.duration - std::f64::consts::PI / 100.0).abs() < 1e-12);
        assert!((t.rebound_speed - 0.1).abs() < 1e-12);
    }

    #[test]
    fn bad_numbers_are_named() {
        let err = Surface {
            stiffness: 0.0,
            damping: 1.0,
        }
        .validate("obstacles[0] ('table')")
        .unwrap_err();
        assert!(
            err.to_string().contains("obstacles[0] ('table').stiffness"),
            "{err}"
        );
        let err = Surface {
            stiffness: 1e4,
            damping: f64::NAN,
        }
        .validate("pad")
        .unwrap_err();
        assert!(err.to_string().contains("pad.damping"), "{err}");
    }
}
