//! The contact law in the engine against its closed form: a 2 kg mass (what an arm's tool
//! shows along a table's normal is of that order) dropped at speed v on a Kelvin–Voigt surface
//! (k, c) at the scenes' physics step, 1 ms (`spg_sim::drop`), against
//! [`spg_sim::Surface::touchdown`].

use spg_sim::Surface;
use spg_sim::drop::{DropSetup, drop_on};

const MASS: f64 = 2.0;

fn setup(speed: f64) -> DropSetup {
    DropSetup {
        mass: MASS,
        speed,
        dt: 0.001,
        substeps: 1,
        solver_iterations: 4,
    }
}

/// Peak force, contact duration and rebound speed, engine against closed form, relative.
fn errors(k: f64, zeta: f64, speed: f64) -> [f64; 3] {
    let surface = Surface::with_damping_ratio(k, zeta, MASS);
    let m = drop_on(Some(surface), &setup(speed));
    let t = surface.touchdown(MASS, speed);
    println!(
        "k {k:.0e} N/m, ζ {zeta}, v {speed} m/s ({:.0} steps): peak {:.3} / {:.3} N, duration \
         {:.4} / {:.4} s, rebound {:.4} / {:.4} m/s",
        surface.contact_steps(MASS, 0.001),
        m.peak_force,
        t.peak_force,
        m.duration,
        t.duration,
        m.rebound_speed,
        t.rebound_speed
    );
    let rel = |a: f64, b: f64| (a - b).abs() / b;
    [
        rel(m.peak_force, t.peak_force),
        rel(m.duration, t.duration),
        rel(m.rebound_speed, t.rebound_speed),
    ]
}

/// Within 5 % from 10³ to 10⁵ N/m (a contact of 140 down to 14 steps), lightly damped to
/// ζ = 0.2, at a slow and a fast approach.
#[test]
fn a_dropped_mass_touches_down_as_the_closed_form_says() {
    let mut worst = (0.0f64, String::new());
    for k in [1e3, 1e4, 3e4, 1e5] {
        for zeta in [0.0, 0.1, 0.2] {
            for speed in [0.05, 0.2] {
                let e = errors(k, zeta, speed);
                for (what, e) in ["peak force", "duration", "rebound speed"].iter().zip(e) {
                    if e > worst.0 {
                        worst = (e, format!("k {k}, ζ {zeta}, v {speed}: {what}"));
                    }
                }
            }
        }
    }
    println!("largest error {:.2} % ({})", worst.0 * 100.0, worst.1);
    assert!(
        worst.0 < 0.05,
        "{} off by {:.1} %",
        worst.1,
        worst.0 * 100.0
    );
}

/// Without a surface the engine's own contact stops the mass in about a step: a force a
/// hundred times the law's for the table's stiffness — what an obstacle without a surface does.
#[test]
fn the_engines_own_contact_is_a_near_rigid_impact() {
    let m = drop_on(None, &setup(0.05));
    let law = Surface::with_damping_ratio(5e4, 0.1, MASS).touchdown(MASS, 0.05);
    assert!(
        m.peak_force > 3.0 * law.peak_force,
        "{} N against {} N",
        m.peak_force,
        law.peak_force
    );
    assert!(m.duration < 0.003, "{} s", m.duration);
}
