//! The touchdown section of a run's summary: per obstacle, the tool's first touch — how it came
//! (its speed along the obstacle's normal, its mass along it, the force the robot already pressed
//! with), the peak the surface's law predicts from that, and the peak measured.
//!
//! The prediction ([`Approach::peak`]) reduces the arm to one line along the obstacle's normal n:
//! the tool's mass along n (`spg_robot::tip_effective_mass`, rotor inertia included) meets the
//! surface's Kelvin–Voigt layer (k, c) at the approach speed, pushed by the springs the robot had
//! wound as it touched, less the joints' dry friction that holds once the arm stops, and held
//! back by the joint stiffness and damper as seen along n (`1 / (J_n K⁻¹ J_nᵀ)`, likewise D):
//!
//! `m ẍ = P − k_r x − d_r ẋ − max(0, k x + c ẋ)`, `x(0) = 0`, `ẋ(0) = v`,
//!
//! with the set-point held where it was at the touch. That holds while the impact is over before
//! the SPG's set-point has moved on: a stiff surface (the table's touchdown lasts tens of
//! milliseconds) — the peak is then `≈ P + v √(k m)`. On a soft one the stack keeps acting while
//! the layer gives and the prediction is the touch's share only. The measured peak is the largest
//! SPG-period mean of the normal force within [`TOUCHDOWN_WINDOW`] of the touch — the fidelity
//! matrix's "touchdown peak" (`benches/fidelity.py`), as the robot measured it.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use spg_robot::RobotModel;
use spg_sim::Surface;

use crate::runner::{Observer, Sample};
use crate::scene::{EventMove, Scene, SceneError};

/// How long after the touch its peak is looked for (s): the fidelity matrix's window.
pub const TOUCHDOWN_WINDOW: f64 = 1.0;

/// The normal force above which the tool touches an obstacle (N): the summary's contact force.
pub const TOUCH_FORCE: f64 = crate::runner::CONTACT_FORCE;

/// The arm as a surface meets it along the normal (the module's one-line model).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Approach {
    /// The tool's speed towards the surface over the SPG period before the touch (m/s,
    /// relative to the obstacle where it moves).
    pub speed: f64,
    /// The tool's mass along the normal, with the drives' rotor inertia (kg).
    pub mass: f64,
    /// The force the wound springs push with along the normal once the arm stops: the joints'
    /// spring torques `K (q_v − q)` less their dry friction, through `J⁺ᵀ` as h_s is (N).
    pub push: f64,
    /// The joint stiffness as seen along the normal, `1 / (J_n K⁻¹ J_nᵀ)` (N/m).
    pub stiffness: f64,
    /// The joint damper as seen along the normal, `1 / (J_n D⁻¹ J_nᵀ)` (N s/m).
    pub damping: f64,
}

impl Approach {
    /// The largest normal force the surface takes within `window` of the touch, from the
    /// one-line model (integrated by fourth-order Runge–Kutta at 1/400 of its period). A tool
    /// that moves away or cannot move along the normal only pushes.
    pub fn peak(&self, surface: &Surface, window: f64) -> f64 {
        let (k, c) = (surface.stiffness, surface.damping);
        if !(self.mass.is_finite() && self.mass > 0.0) || self.speed <= 0.0 {
            return self.push.max(0.0);
        }
        let (m, p, kr, dr) = (self.mass, self.push.max(0.0), self.stiffness, self.damping);
        let layer = |x: f64, v: f64| {
            if x > 0.0 {
                (k * x + c * v).max(0.0)
            } else {
                0.0
            }
        };
        let accel = |x: f64, v: f64| (p - kr * x - dr * v - layer(x, v)) / m;
        let period = std::f64::consts::TAU * (m / (k + kr)).sqrt();
        let h = (period / 400.0).min(window / 100.0);
        let (mut x, mut v, mut peak) = (0.0f64, self.speed, layer(0.0, self.speed));
        for _ in 0..(window / h).ceil() as usize {
            let (k1x, k1v) = (v, accel(x, v));
            let (k2x, k2v) = (
                v + 0.5 * h * k1v,
                accel(x + 0.5 * h * k1x, v + 0.5 * h * k1v),
            );
            let (k3x, k3v) = (
                v + 0.5 * h * k2v,
                accel(x + 0.5 * h * k2x, v + 0.5 * h * k2v),
            );
            let (k4x, k4v) = (v + h * k3v, accel(x + h * k3x, v + h * k3v));
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            peak = peak.max(layer(x, v));
        }
        peak
    }
}

/// The tool's first touch of one obstacle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TouchdownSummary {
    /// The obstacle.
    pub obstacle: String,
    /// When the tool touched it (s): the first SPG period whose mean normal force passed
    /// [`TOUCH_FORCE`].
    pub at: f64,
    /// How the arm came.
    pub approach: Approach,
    /// The peak [`Approach::peak`] predicts on the obstacle's surface (N); `None` on the
    /// engine's own contact (no surface given), which has no law to predict from.
    pub predicted_peak: Option<f64>,
    /// The largest SPG-period mean normal force within [`TOUCHDOWN_WINDOW`] of the touch (N).
    pub measured_peak: f64,
    /// The scene's `touchdown_limit` for the obstacle (N).
    pub limit: Option<f64>,
}

impl TouchdownSummary {
    /// Whether the prediction or the measurement passed the scene's limit.
    pub fn over_limit(&self) -> bool {
        self.limit.is_some_and(|limit| {
            self.measured_peak > limit || self.predicted_peak.is_some_and(|p| p > limit)
        })
    }

    /// One line for the CLI.
    pub fn describe(&self) -> String {
        let predicted = match self.predicted_peak {
            Some(p) => format!("{p:.1} N predicted"),
            None => "no law to predict from (the engine's own contact)".to_string(),
        };
        let limit = match self.limit {
            Some(l) if self.over_limit() => format!("; OVER its limit of {l:.1} N"),
            Some(l) => format!("; limit {l:.1} N"),
            None => String::new(),
        };
        let a = &self.approach;
        format!(
            "touchdown on '{}' at {:.3} s: {:.1} mm/s towards it, {:.2} kg along that way, \
             pushing {:.1} N: peak {:.1} N measured, {predicted}{limit}",
            self.obstacle,
            self.at,
            a.speed * 1e3,
            a.mass,
            a.push,
            self.measured_peak,
        )
    }
}

/// One obstacle as the observer watches it.
struct Watched {
    name: String,
    /// Its outward normal (base frame; obstacles turn with no event).
    normal: Vector3<f64>,
    surface: Option<Surface>,
    limit: Option<f64>,
    /// Its scheduled moves, in time order.
    moves: Vec<EventMove>,
    touchdown: Option<TouchdownSummary>,
}

impl Watched {
    /// The obstacle's velocity at `t`: the latest move under way's, as the simulated robot has a
    /// new move replace the one before.
    fn velocity(&self, t: f64) -> Vector3<f64> {
        self.moves
            .iter()
            .rev()
            .find(|m| m.moving_at(t))
            .map_or_else(Vector3::zeros, EventMove::velocity)
    }
}

/// What the observer keeps of the sample before.
struct Before {
    t: f64,
    tip: Vector3<f64>,
    q: Vec<f64>,
    /// The spring torques `K (q_v − q)`.
    tau_s: Vec<f64>,
}

/// Watches a run for the tool's first touch of every obstacle ([`TouchdownSummary`]).
pub struct TouchdownObserver {
    model: RobotModel,
    armature: Vec<f64>,
    /// The joints' stiffness K, damping D and dry friction as the SPG knows them.
    stiffness: Vec<f64>,
    damping: Vec<f64>,
    coulomb: Vec<f64>,
    obstacles: Vec<Watched>,
    /// The sample before.
    last: Option<Before>,
    /// The tip's velocity over the period before the last sample.
    velocity: Option<Vector3<f64>>,
}

impl TouchdownObserver {
    /// The observer of a run of `scene`.
    pub fn for_scene(scene: &Scene) -> TouchdownObserver {
        let moves = scene.event_moves();
        let obstacles = scene
            .sim
            .obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| Watched {
                name: o.name.clone(),
                normal: o.rotation * Vector3::z(),
                surface: o.surface,
                limit: scene
                    .file
                    .obstacles
                    .get(i)
                    .and_then(|spec| spec.touchdown_limit),
                moves: {
                    let mut mine: Vec<EventMove> = scene
                        .file
                        .events
                        .iter()
                        .zip(&moves)
                        .filter(|(e, _)| e.obstacle == o.name)
                        .filter_map(|(_, m)| *m)
                        .collect();
                    mine.sort_by(|a, b| a.start.total_cmp(&b.start));
                    mine
                },
                touchdown: None,
            })
            .collect();
        TouchdownObserver {
            model: scene.model.clone(),
            armature: scene.sim.ifc.armature.clone(),
            stiffness: scene.spg.stiffness.clone(),
            damping: scene.spg.damping.clone(),
            coulomb: scene.spg.friction.coulomb.clone(),
            obstacles,
            last: None,
            velocity: None,
        }
    }

    /// Whether the tool has touched every obstacle and every touch's window has closed at `t`.
    pub fn done(&self, t: f64) -> bool {
        self.obstacles.iter().all(|o| {
            o.touchdown
                .as_ref()
                .is_some_and(|d| t >= d.at + TOUCHDOWN_WINDOW)
        })
    }

    /// The touchdowns so far, in the scene's obstacle order.
    pub fn touchdowns(&self) -> Vec<TouchdownSummary> {
        self.obstacles
            .iter()
            .filter_map(|o| o.touchdown.clone())
            .collect()
    }

    /// The obstacles the tool has not touched.
    pub fn untouched(&self) -> Vec<&str> {
        self.obstacles
            .iter()
            .filter(|o| o.touchdown.is_none())
            .map(|o| o.name.as_str())
            .collect()
    }

    /// The one-line model along `normal` at `q` with spring torques `tau_s`, met at `speed`.
    fn approach(&self, q: &[f64], tau_s: &[f64], normal: &Vector3<f64>, speed: f64) -> Approach {
        let n = self.model.dof();
        let mass = spg_robot::tip_effective_mass(&self.model, q, &self.armature, normal)
            .unwrap_or(f64::INFINITY);
        let mut data = spg_robot::RobotData::new(&self.model);
        let mut jacobian = spg_robot::Jacobian::zeros(n);
        let mut pinv = spg_robot::Jacobian::zeros(n);
        let known = spg_robot::forward_kinematics(&self.model, &mut data, q).is_ok()
            && spg_robot::frame_jacobian(&self.model, &data, self.model.tip_frame(), &mut jacobian)
                .is_ok();
        if !known {
            return Approach {
                speed,
                mass,
                push: 0.0,
                stiffness: 0.0,
                damping: 0.0,
            };
        }
        spg_robot::jacobian_transpose_pinv(&jacobian, Default::default(), &mut pinv);
        // What the springs push with once friction holds what it can of them.
        let held = nalgebra::DVector::from_iterator(
            n,
            tau_s.iter().enumerate().map(|(i, t)| {
                let c = self.coulomb.get(i).copied().unwrap_or(0.0);
                t.signum() * (t.abs() - c).max(0.0)
            }),
        );
        let wrench = &pinv * held;
        let push = -normal.dot(&Vector3::new(wrench[0], wrench[1], wrench[2]));
        let row = normal.transpose() * jacobian.fixed_rows::<3>(0);
        let along = |gains: &[f64]| {
            let compliance: f64 = (0..n)
                .map(|i| row[i] * row[i] / gains.get(i).copied().unwrap_or(f64::INFINITY))
                .sum();
            if compliance > 0.0 {
                1.0 / compliance
            } else {
                0.0
            }
        };
        Approach {
            speed,
            mass,
            push,
            stiffness: along(&self.stiffness),
            damping: along(&self.damping),
        }
    }
}

impl Observer for TouchdownObserver {
    fn observe(&mut self, s: &Sample<'_>) {
        let tip = s.tip_physical.translation.vector;
        let velocity = self
            .last
            .as_ref()
            .filter(|b| s.t > b.t)
            .map(|b| (tip - b.tip) / (s.t - b.t));
        if s.contact_measured {
            for i in 0..self.obstacles.len() {
                let o = &self.obstacles[i];
                let force = s
                    .contact_from
                    .get(i)
                    .map_or_else(Vector3::zeros, |w| w.fixed_rows::<3>(0).into_owned());
                // Into the surface: the force the tool exerts against the outward normal; on the
                // engine's own contact (no law, no normal) the force's size.
                let normal_force = match o.surface {
                    Some(_) => -o.normal.dot(&force),
                    None => force.norm(),
                };
                match &o.touchdown {
                    Some(d) if s.t < d.at + TOUCHDOWN_WINDOW => {
                        let peak = d.measured_peak.max(normal_force);
                        if let Some(d) = &mut self.obstacles[i].touchdown {
                            d.measured_peak = peak;
                        }
                    }
                    None if normal_force > TOUCH_FORCE => {
                        // The direction the tool pushes in: the surface's inward normal, or the
                        // first contact force's.
                        let inward = match o.surface {
                            Some(_) => -o.normal,
                            None => force / force.norm(),
                        };
                        let before = self.velocity.unwrap_or_else(Vector3::zeros);
                        let speed = inward.dot(&(before - o.velocity(s.t)));
                        let (q, tau) = match &self.last {
                            Some(b) => (b.q.as_slice(), b.tau_s.as_slice()),
                            None => (s.state.q, s.report.tau_s.as_slice()),
                        };
                        let approach = self.approach(q, tau, &-inward, speed);
                        let o = &self.obstacles[i];
                        let touchdown = TouchdownSummary {
                            obstacle: o.name.clone(),
                            at: s.t,
                            approach,
                            predicted_peak: o
                                .surface
                                .map(|sf| approach.peak(&sf, TOUCHDOWN_WINDOW)),
                            measured_peak: normal_force,
                            limit: o.limit,
                        };
                        self.obstacles[i].touchdown = Some(touchdown);
                    }
                    _ => {}
                }
            }
        }
        self.velocity = velocity;
        // The buffers of the sample before, reused.
        let mut before = self.last.take().unwrap_or(Before {
            t: s.t,
            tip,
            q: Vec::new(),
            tau_s: Vec::new(),
        });
        before.t = s.t;
        before.tip = tip;
        before.q.clear();
        before.q.extend_from_slice(s.state.q);
        before.tau_s.clone_from(&s.report.tau_s);
        self.last = Some(before);
    }
}

/// What `spg check` foresees of a scene's touchdowns: its run in simulation, stopped once the
/// tool has touched every obstacle and each touch's [`TOUCHDOWN_WINDOW`] has passed.
#[derive(Clone, Debug)]
pub struct Forecast {
    /// The touches, in the scene's obstacle order.
    pub touchdowns: Vec<TouchdownSummary>,
    /// The obstacles the tool did not touch within the scene's duration.
    pub untouched: Vec<String>,
    /// How far the simulation ran (s).
    pub simulated: f64,
}

impl Forecast {
    /// Runs the scene (in simulation, without recording) until its touchdowns are known.
    pub fn of(scene: &Scene) -> Result<Forecast, SceneError> {
        struct Until<'a> {
            touchdowns: TouchdownObserver,
            stop: &'a std::sync::atomic::AtomicBool,
        }
        impl Observer for Until<'_> {
            fn observe(&mut self, s: &Sample<'_>) {
                self.touchdowns.observe(s);
                if self.touchdowns.done(s.t) {
                    self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
                }
            }
        }
        let stop = std::sync::atomic::AtomicBool::new(false);
        let mut until = Until {
            touchdowns: TouchdownObserver::for_scene(scene),
            stop: &stop,
        };
        let stats = crate::runner::run_until(scene, None, &mut [&mut until], |_, _| {}, &stop)?;
        Ok(Forecast {
            touchdowns: until.touchdowns.touchdowns(),
            untouched: until
                .touchdowns
                .untouched()
                .into_iter()
                .map(str::to_string)
                .collect(),
            simulated: stats.duration,
        })
    }

    /// The lines `spg check` prints.
    pub fn describe(&self) -> String {
        let mut out = format!(
            "  the approach, simulated for {:.2} s (until every obstacle was touched and {:.0} s \
             more, or the scene's end):\n",
            self.simulated, TOUCHDOWN_WINDOW
        );
        for d in &self.touchdowns {
            out += &format!("    {}\n", d.describe());
        }
        for name in &self.untouched {
            out += &format!(
                "    obstacle '{name}': not touched in the scene's {:.1} s\n",
                self.simulated
            );
        }
        out
    }

    /// The touches over their obstacle's `touchdown_limit`.
    pub fn over_limit(&self) -> Vec<&TouchdownSummary> {
        self.touchdowns.iter().filter(|d| d.over_limit()).collect()
    }

    /// The error of the first touch over its obstacle's `touchdown_limit`, naming the key.
    pub fn limit_error(&self, scene: &Scene) -> Option<SceneError> {
        let d = self.over_limit().into_iter().next()?;
        let i = scene
            .file
            .obstacles
            .iter()
            .position(|o| o.name == d.obstacle)
            .unwrap_or(0);
        let predicted = d
            .predicted_peak
            .map_or_else(String::new, |p| format!("predicted {p:.1} N, "));
        Some(SceneError::new(
            &scene.path,
            format!("obstacles[{i}].touchdown_limit"),
            format!(
                "obstacle '{}': the touchdown ({predicted}{:.1} N in simulation, the tool at \
                 {:.1} mm/s) passes the limit of {:.1} N: approach slower or give a softer \
                 surface",
                d.obstacle,
                d.measured_peak,
                d.approach.speed * 1e3,
                d.limit.unwrap_or(f64::NAN)
            ),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn free(speed: f64, mass: f64) -> Approach {
        Approach {
            speed,
            mass,
            push: 0.0,
            stiffness: 0.0,
            damping: 0.0,
        }
    }

    /// Without the robot's push, stiffness and damper the line is the surface's closed-form
    /// touchdown.
    #[test]
    fn a_free_mass_meets_the_closed_form() {
        for (k, c, m, v) in [
            (5e4, 60.0, 5.5, 0.027),
            (2e3, 25.0, 5.5, 0.03),
            (1e5, 0.0, 1.0, 0.1),
        ] {
            let surface = Surface {
                stiffness: k,
                damping: c,
            };
            let exact = surface.touchdown(m, v).peak_force;
            let line = free(v, m).peak(&surface, TOUCHDOWN_WINDOW);
            assert!(
                (line - exact).abs() <= 1e-3 * exact,
                "k {k}: {line} N against {exact} N"
            );
        }
    }

    /// A push that the surface takes statically: at rest on the layer, the push shared between
    /// the layer and the robot's own stiffness, `P k / (k + k_r)`, its overshoot on top.
    #[test]
    fn a_push_is_shared_with_the_robots_stiffness() {
        let surface = Surface {
            stiffness: 2e3,
            damping: 0.0,
        };
        let mut approach = Approach {
            speed: 1e-6,
            mass: 5.0,
            push: 10.0,
            stiffness: 2e3,
            damping: 2e3,
        };
        // The robot's damper makes it creep: the peak is the static share.
        let peak = approach.peak(&surface, 5.0);
        assert!((4.99..5.001).contains(&peak), "{peak} N");
        approach.damping = 0.0;
        // A stiff surface takes nearly all of it, twice over for a sudden push on an undamped one.
        let stiff = Surface {
            stiffness: 1e5,
            damping: 0.0,
        };
        let peak = approach.peak(&stiff, 1.0);
        assert!((19.0..20.0).contains(&peak), "{peak} N");
    }

    /// Moves that overlap: the later one replaces the earlier (as the simulated robot has it),
    /// the velocities are not added.
    #[test]
    fn the_latest_move_under_way_gives_the_obstacles_velocity() {
        let z = |v: f64| Vector3::new(0.0, 0.0, v);
        let watched = Watched {
            name: "table".into(),
            normal: Vector3::z(),
            surface: None,
            limit: None,
            moves: vec![
                EventMove {
                    start: 1.0,
                    from: z(0.0),
                    to: z(0.02),
                    duration: 2.0,
                },
                EventMove {
                    start: 2.0,
                    from: z(0.02),
                    to: z(0.0),
                    duration: 1.0,
                },
            ],
            touchdown: None,
        };
        assert_eq!(watched.velocity(0.5), Vector3::zeros());
        assert_eq!(watched.velocity(1.5), z(0.01));
        assert_eq!(watched.velocity(2.5), z(-0.02));
        assert_eq!(watched.velocity(3.5), Vector3::zeros());
    }

    /// A tool moving away, or one that cannot move along the normal, only pushes.
    #[test]
    fn a_tool_moving_away_only_pushes() {
        let surface = Surface {
            stiffness: 5e4,
            damping: 60.0,
        };
        let mut a = free(-0.01, 5.0);
        a.push = 3.0;
        assert_eq!(a.peak(&surface, 1.0), 3.0);
        a.speed = 0.01;
        a.mass = f64::INFINITY;
        assert_eq!(a.peak(&surface, 1.0), 3.0);
    }
}
