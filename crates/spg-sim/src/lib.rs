//! The simulated IFC robot ("IFC-robot block" of the paper's Fig. 2): a rapier3d multibody
//! loaded from the URDF, whose joints are spring-dampers `τ = K(q_v − q) − D q̇` (the
//! multibody's implicit joint springs; clamped at the effort limit by the engine's motor),
//! gravity compensated exactly, touching a static table and obstacles. It takes set-points `q_v`
//! (held between SPG steps) and returns the joint state, the applied torques, the contact
//! wrenches on the tool and the energy the IFC delivered.
//!
//! Behind the robot interface ([`SimRobot`], an [`spg_ifc::IfcRobot`]) it is the closed loop's
//! robot like any other: it steps its physics for one control period after each set-point.
//!
//! # The IFC robot as real ones are
//! [`SimConfig::ifc`] ([`ifc`]) makes the simulated robot what a real one is beyond eq. 1: its
//! controller's law either the engine's implicit spring-damper (exact and undelayed: the ideal
//! robot, the default) or a sampled law at the robot's rate, from a state and set-point some
//! cycles old, low-pass filtered, rate limited and saturated, applied as held joint torques
//! (pure moments on the joint's two bodies, which the multibody maps to exactly that
//! generalized force); the drives' rotor inertia and the joints' residual dry and viscous
//! friction (the multibody's per-DoF armature, dry-friction rows and damping); and what the
//! set-point generator is given — quantised, noisy or differenced joint states, lost set-point
//! packets (the robot holds the last one; too many in a row stop it with the error it names).
//! A joint whose velocity passes [`RUNAWAY_VELOCITY_FACTOR`] times its limit stops the robot
//! (`joint_velocity_violation`): an unstable loop ends as a robot error, never in non-finite
//! numbers. The presets the scenes name are `assets/ifc/*.toml` (`assets/README.md`).
//!
//! Depends on rapier3d, rapier3d-urdf, parry3d, the robot model and the robot interface; it
//! must not depend on the set-point generator or the recorder.
//!
//! # Surfaces
//! An obstacle may have a surface ([`Obstacle::surface`], [`Surface`]): a Kelvin–Voigt layer of
//! stiffness k (N/m) and damping c (N s/m) along its normal (its local z axis, a table's top),
//! the law a user can look up or measure (`F = k δ + c δ̇` while compressed, zero once it would
//! pull). rapier's own contact cannot carry that law: its softness is a natural frequency and a
//! damping ratio, mass-normalised (a stiffness in N/m would need the contact's effective mass,
//! which changes with the arm's pose), and it is integrated implicitly, which takes energy out of
//! an oscillation (backward Euler's amplitude falls by `1/√(1 + (ωh)²)` a step: about 15 % by a
//! touchdown's peak at ten steps per contact, by that estimate). So the simulator gives the law an element of its own: the obstacle's
//! collider rides on a plate free to move along the normal (a one-joint multibody from a fixed
//! anchor at the obstacle's pose); the layer's stiffness is a force on the plate from the
//! deflection at each step's start (explicit: symplectic Euler, which keeps the oscillation's
//! energy), and its damping is split in halves, one the joint's (implicit in the multibody's
//! dynamics, so a tool on the plate is damped with it), the other a force from the plate's
//! velocity at the step's start: together the trapezoidal rule, second order and stable at
//! any damping (the implicit damper alone, first order, held a 10⁵ N/m touchdown's peak 5–8 %
//! low at ζ = 0.1–0.2). Contacts between moving bodies — the robot's links and the plates,
//! the only such contacts, self-contacts being off — are made rigid where any obstacle has a
//! surface, so the layer is the contact's only compliance. The plate's mass is `k h²/3` for a
//! substep h ([`Surface::plate_mass`]: the free plate oscillates at `ω h = √3`, inside the
//! explicit spring's limit of 2): 1.7 % of a 2 kg tool at 10⁵ N/m, less for softer surfaces.
//! Friction is rapier's, as on any obstacle. Obstacles touch the robot, not one another (an
//! obstacle resting on a surfaced table does not push its plate). An obstacle an event moves
//! moves a little on every physics step over the event's duration ([`ObstacleEvent::duration`]),
//! never in one: a 3 cm jump into the tool within a step is a blow no real table makes (a raise
//! at 0.1 m/s onto the 5·10⁴ N/m table meets the tool with the law's 54 N, `tests/contact_stress.rs`).
//! Why not a force computed per contact point from
//! the penetration (a penalty contact): rapier's friction is bounded by its own normal impulse,
//! so the friction cone would have to be rebuilt beside it, and the slide the engines agree on
//! today would change with it.
//!
//! Checked against the closed form ([`Surface::touchdown`]; `tests/surface_drop.rs`, a 2 kg mass
//! on the robot's kind of body dropped at 0.05 and 0.2 m/s at 1 ms steps): peak force, contact
//! duration and rebound speed within 5 % from 10³ to 10⁵ N/m (a contact of 140 down to 14
//! steps) at ζ ≤ 0.2, the largest error the duration at 10⁵ N/m (4.7 %: the plate's mass and
//! the step's resolution); the peak there 1.9–2.9 % low. A contact shorter than
//! [`surface::RESOLVED_CONTACT_STEPS`] steps is not resolved: `spg check` says so for a scene's surfaces, with the tool's mass along the
//! normal and the touchdown the law predicts. An obstacle without a surface keeps the engine's
//! own contact, near-rigid: a touchdown stops the tool within about a step
//! ([`drop::drop_on`] with `None`). A physics step with a surface under the tool costs about
//! what one without does (`sim_step/contact_surface` against `sim_step/contact`, benches/README.md).
//!
//! # Stepping: what a setting buys and costs
//! The scenes step 1 ms with one substep of 4 contact-solver iterations, the joints driven by the
//! multibody's implicit joint springs ([`JointDrive::Spring`]; `run.physics_dt`, `run.substeps`,
//! `run.solver_iterations`, `run.joint_drive`), friction solved in both solver passes, the fixed
//! links merged into their parents' engine bodies and idle joint-limit rows left out (all three
//! below). Profiled (`perf` on the `sim_step` bench), a step's cost is the multibody's mass matrix
//! and kinematics, assembled, factored and used per substep (about 60 % of a step at 4 substeps):
//! the substeps set the cost; contact-solver iterations are nearly free (13.8 / 13.4 / 14.2 µs for
//! 1 / 2 / 4 at one substep, one run) and the readouts add about 1.3 µs. Measured on the project's
//! 2-core machine when the spring drive came (`sim_step` bench, the tool sliding on the table,
//! readouts included; the first two rows in one run) and the suites:
//!
//! | joints | substeps × iterations | `sim_step` median | physics tests | workspace tests |
//! |---|---|---|---|---|
//! | motor | 4 × 1 (before) | 55.6 µs | pass | pass |
//! | spring | 1 × 4 (default) | 15.5 µs (3.6× faster) | pass | pass |
//! | spring | 1 × 1 | 13.8 µs | pass | the aggressive stack without the tank pumps 13.6 J into a joint, under the 5 × bound (13.75 J) the test demonstrates; Table I b without the shuffle: the tool gets past the obstacle at 44 s with a 0.6 m/s flick and the run ends stalled away from it |
//! | spring | 1 × 2 | 13.4 µs | pass | the aggressive stack without the tank: 10.9 J, under the 5 × bound |
//! | motor | 1 × 1 | 17.6 µs | pass | the passivity bound breaks (a joint receives 2.47 J of a 2.45 J bound) |
//! | motor | 1 × 4 | — | pass | Table I b without the shuffle stalls 3.3 s; active set and Clarabel 6 % apart on a τ_s row of Table I b |
//! | motor | 2 × 1 | 26.7 µs | pass | Table I b without the shuffle stalls 2.4 s |
//!
//! Why the spring: the force-based motor is a constraint the contact solver iterates on together
//! with the contacts, so at one substep of one iteration the seven coupled motors are not
//! converged and the energy the IFC delivers is off (the passivity bound broke, above); the
//! joint spring is exact backward Euler in the generalized dynamics (`M + hD + h²K`), and the
//! torque it applies over a step is the `K(q_v − q⁺) − D q̇⁺` the readout reports. The
//! iterations matter for the contacts: with one, Table I b's tool, pressed on the table and
//! against the obstacle, slips past it.
//!
//! Kept equal, old against new (`tests/stepping.rs`): touchdown impulse 1.9 %, pressing force
//! 0.006 %, sliding friction 1.7 %, Table I a and c RMS errors within 0.8 % (the bounds' small
//! excursions within 0.05 N), max |τ_s| 0.04 %, max |h_s| 0.9 %. Not kept: how long Table I b
//! without the shuffle stays stalled before the run ends (32.8 s before, 8.2 s now); the old
//! stepping itself gives 8.6 s at 0.5 ms steps, so that length was never converged
//! (`tests/table1.rs` checks that the run ends stalled at the obstacle with the tank empty).
//! Halving the step changes the contact forces by less than 1.3 % (`tests/stepping.rs`).
//! Contact forces are readings of impulses: a step's force is its impulse over `dt`, exact for
//! sustained contact; an impact is read as the accumulated [`Readout::tool_wrench_impulse`] over a
//! window, which does not depend on `dt`, and so is every force reported between two samples of
//! a slower loop (the SPG's period): the mean [`Readout::mean_tool_wrench_since`], which a contact
//! the engine resolves on alternate steps does not alias.
//!
//! **Step-rate chatter.** On a second arm (the FR3, `assets/fr3/`), pressing 10 N and sliding,
//! one solver substep let the wrist joints' velocities alternate from step to step and the tool
//! leave the table on every other step (the count: [`Readout::tool_contact_steps`]). Measured
//! against rapier's parameters: two substeps remove it, and so do switching warm starting off
//! or the stabilization pass off — but those two let the contact solver add energy (the tank's
//! passivity bound broke in `tests/contact_stress.rs`) and harden impacts (a table raised into
//! the tool: 55 N over 10 ms against 30 N allowed); contact softness (15–240 Hz, ζ 1–10), 8
//! PGS iterations, the prediction distance and the corrective velocity change nothing.
//! The cause: rapier 0.36 solves friction only in each substep's relax pass, not in the bias
//! pass that resolves the penetration (`IntegrationParameters::friction_in_bias_pass`, off in
//! rapier by default) — by our reading, the friction impulse the relax pass then adds to the
//! sliding tool lifts it off through the FR3's light wrist. With friction in both passes
//! ([`SimConfig::friction_in_bias_pass`], the default) and one substep, the FR3 stays in contact
//! on every physics step while sliding, at 1 ms and at 0.5 ms, and so does the LBR-IV
//! (`tests/contact_chatter.rs`, which also checks that the count sees the chatter with relax-pass
//! friction). It costs 2–9 % of a step (`sim_step/contact` against
//! `sim_step/contact_relax_pass_friction`, two runs).
//!
//! **Fixed links merged** ([`SimConfig::merge_fixed_links`], the default): the flange and tool that
//! hang on link_7 by fixed joints are part of its engine body (inertia combined with the
//! parallel-axis term, colliders moved) — 4–6 % cheaper (`sim_step/contact` against
//! `sim_step/contact_separate_links`, two runs), the same static press to 1e-3 (`tests/physics.rs`)
//! and the same motion: Table I a's tip to 1e-6 m (the CSV's resolution) with and without, until
//! the tool's first impact on the obstacle, where rounding sends the two runs different ways. The
//! figures that move are those of that impact and of Table I b's ending (`tests/table1.rs` says
//! which and by how much).
//!
//! **Idle limit rows left out** ([`SimConfig::prune_idle_limits`], the default): rapier builds a
//! constraint for every limited joint every step — an inverse-mass solve to set it up and a row
//! in every solver iteration of both passes — though one whose joint starts the step inside its
//! limits is bounded to a zero impulse and does nothing. The simulator hands the engine a
//! spring-driven joint's limit only within twice a step's travel of it (and always a
//! motor-driven joint's, whose target the limit clamps): bit for bit the same step
//! (`tests/physics.rs`, a joint driven into its stop while the tool slides), 1.11× cheaper
//! (`sim_step/contact` against `sim_step/contact_every_limit_row`, one run).
//!
//! Against MuJoCo 4.1 on the same scene (`python3 benches/mujoco/sim_step_ratio.py`, the median
//! of its rounds): 2.25× MuJoCo's step with friction in both passes and the links merged; about 2× with
//! the idle limit rows left out as well (2.00× in a quiet hour, rounds 1.91–2.12; 2.04× in a noisy
//! one). What is left is rapier's multibody (`perf` on `sim_step/contact`: `update_mass_matrix`
//! with its `quadform` 36 %, forward kinematics 8 %, the narrow phase 5 %), which the workbench
//! does not control.
//!
//! Not changed: contacts are recomputed every step (`contact_recycling` off, for exact
//! readouts); every robot link's colliders take part (self-contacts off) — with the tool alone
//! in contact the narrow phase is about 7 % of a step.

mod config;
mod convert;
pub mod drop;
mod environment;
mod error;
pub mod ifc;
mod merge;
mod obstacles;
mod readout;
mod robot;
mod sim;
pub mod surface;

pub use config::{JointDrive, SimConfig};
pub use environment::{Obstacle, Shape};
pub use error::SimError;
pub use ifc::{DiscreteLaw, Law, QdotSource, RobotIfc, RobotStop, Sensing};
pub use readout::{ContactReading, Readout};
pub use robot::{ObstacleEvent, SimRobot};
pub use sim::{RUNAWAY_VELOCITY_FACTOR, Simulation};
pub use surface::{Surface, Touchdown};
