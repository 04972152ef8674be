//! The simulated IFC robot: loading, set-points, stepping, readouts.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3, Vector6};
use rapier3d::prelude::*;
use rapier3d::utils::OrthonormalBasis;
use rapier3d_urdf::{UrdfLoaderOptions, UrdfMultibodyOptions, UrdfRobot};
use spg_robot::{FrameParent, JointKind, RobotModel};

use crate::config::{JointDrive, SimConfig};
use crate::convert::{to_iso, to_na, to_pose};
use crate::error::SimError;
use crate::ifc::{ControllerState, Law, RobotIfc, RobotStop};
use crate::obstacles::{EngineObstacle, insert_obstacles};
use crate::readout::{ContactReading, Readout};

/// One actuated joint in the engine.
struct EngineJoint {
    handle: MultibodyJointHandle,
    link_id: usize,
    axis: JointAxis,
    coordinate: usize,
    effort: f64,
    /// Whether the URDF limits the joint's position (the engine's limit constraint, which
    /// [`Simulation::drive_joints`] hands the solver only near the limit).
    limited: bool,
    /// The engine bodies the joint joins (parent, child): a discrete law's torque acts on the
    /// child and, opposite, on the parent.
    parent_body: RigidBodyHandle,
    child_body: RigidBodyHandle,
    /// The velocity past which the robot stops itself (rad/s or m/s): a loop gone unstable.
    runaway_velocity: f64,
}

/// Multiples of a joint's velocity limit past which the simulated robot stops itself, as a
/// real robot's velocity monitoring does: the mark of a loop that has gone unstable, well
/// above what the set-point generator ever commands (the limit itself) and what an impact adds.
pub const RUNAWAY_VELOCITY_FACTOR: f64 = 4.0;

/// The runaway velocity of a joint whose URDF gives no velocity limit (rad/s or m/s).
const RUNAWAY_VELOCITY_DEFAULT: f64 = 50.0;

/// The rapier multibody LBR-IV (or any URDF chain) under joint impedance control, with gravity
/// compensated exactly (`gravity_scale = 0` on every robot link: the `+τ_g` of eq. 1), touching
/// a static environment.
pub struct Simulation {
    world: PhysicsWorld,
    model: RobotModel,
    config: SimConfig,
    joints: Vec<EngineJoint>,
    link_names: Vec<String>,
    link_bodies: Vec<RigidBodyHandle>,
    tool_links: Vec<bool>,
    collider_link: std::collections::HashMap<ColliderHandle, usize>,
    /// The obstacles in the engine, in the configuration's order.
    obstacles: Vec<EngineObstacle>,
    tip: (RigidBodyHandle, Isometry3<f64>),
    q_v: Vec<f64>,
    /// The robot's own controller: the set-point it received, a discrete law's state.
    controller: ControllerState,
    /// Set when the robot stopped itself (lost packets, a runaway joint).
    stop: Option<RobotStop>,
    readout: Readout,
}

/// The robot as inserted into the engine: its links' names and bodies, which link each
/// collider belongs to, its joints' names and handles.
struct RobotInEngine {
    link_names: Vec<String>,
    link_bodies: Vec<RigidBodyHandle>,
    collider_link: std::collections::HashMap<ColliderHandle, usize>,
    joint_names: Vec<String>,
    joint_handles: Vec<Option<MultibodyJointHandle>>,
}

/// Stage 1: the URDF's links and joints into the engine as one multibody (fixed links merged
/// where the configuration asks), without gravity on its links and without self-contacts.
fn insert_robot(
    world: &mut PhysicsWorld,
    robot: rapier3d_urdf::urdf_rs::Robot,
    config: &SimConfig,
) -> RobotInEngine {
    let options = UrdfLoaderOptions {
        make_roots_fixed: true,
        // Robot contacts: friction 1 and restitution 1, which the obstacles' `Multiply`
        // rule turns into exactly the obstacle's coefficients.
        collider_blueprint: ColliderBuilder::default()
            .density(0.0)
            .friction(1.0)
            .restitution(1.0),
        rigid_body_blueprint: RigidBodyBuilder::dynamic()
            .gravity_scale(0.0)
            .can_sleep(false),
        ..UrdfLoaderOptions::default()
    };
    // The engine's robot: links fixed to their parent are part of its body.
    let robot = if config.merge_fixed_links {
        crate::merge::merge_fixed_links(&robot, &config.base_link)
    } else {
        robot
    };
    let urdf_robot = UrdfRobot::from_robot(&robot, options, std::path::Path::new("."));
    let link_names: Vec<String> = urdf_robot
        .links
        .iter()
        .map(|l| robot.links[l.urdf_link_index].name.clone())
        .collect();
    let joint_names: Vec<String> = urdf_robot
        .joints
        .iter()
        .map(|j| robot.joints[j.source_urdf_joint_index()].name.clone())
        .collect();
    // All self-contacts off: neighbouring links overlap by construction, and the wrist's
    // primitives overlap across one link too; self-collision is not simulated.
    let handles = urdf_robot.insert_using_multibody_joints(
        &mut world.bodies,
        &mut world.colliders,
        &mut world.multibody_joints,
        UrdfMultibodyOptions::DISABLE_SELF_CONTACTS,
    );
    let link_bodies: Vec<RigidBodyHandle> = handles.links.iter().map(|l| l.body).collect();
    let mut collider_link = std::collections::HashMap::new();
    for (i, l) in handles.links.iter().enumerate() {
        for c in &l.colliders {
            collider_link.insert(c.handle, i);
        }
    }
    RobotInEngine {
        link_names,
        link_bodies,
        collider_link,
        joint_names,
        joint_handles: handles.joints.iter().map(|j| j.joint).collect(),
    }
}

/// Stage 2: the engine joints of the model's chain, in chain order.
fn engine_joints(
    world: &PhysicsWorld,
    model: &RobotModel,
    engine: &RobotInEngine,
) -> Result<Vec<EngineJoint>, SimError> {
    let mut joints = Vec::with_capacity(model.dof());
    for joint in model.joints() {
        let k = engine
            .joint_names
            .iter()
            .position(|name| *name == joint.name);
        let handle =
            k.and_then(|k| engine.joint_handles[k])
                .ok_or_else(|| SimError::MissingJoint {
                    joint: joint.name.clone(),
                })?;
        let (axis, coordinate) = match joint.kind {
            JointKind::Prismatic => (JointAxis::LinX, 0),
            _ => (JointAxis::AngX, 3),
        };
        let (mb, link_id) = world.multibody_joints.get(handle).expect("inserted above");
        let link = mb.link(link_id).expect("inserted above");
        let limited = link
            .joint
            .data
            .limit_axes
            .contains(JointAxesMask::from(axis));
        let child_body = link.rigid_body_handle();
        let parent_body = link
            .parent_id()
            .and_then(|p| mb.link(p))
            .map_or(child_body, |p| p.rigid_body_handle());
        let velocity = joint.limits.velocity;
        joints.push(EngineJoint {
            handle,
            link_id,
            axis,
            coordinate,
            effort: joint.limits.effort,
            limited,
            parent_body,
            child_body,
            runaway_velocity: if velocity.is_finite() && velocity > 0.0 {
                RUNAWAY_VELOCITY_FACTOR * velocity
            } else {
                RUNAWAY_VELOCITY_DEFAULT
            },
        });
    }
    Ok(joints)
}

/// Stage 3: the tool (every link of the body that carries the task frame) and the task frame
/// in the frame of an engine body it is rigidly attached to.
#[allow(clippy::type_complexity)]
fn tool_and_tip(
    model: &RobotModel,
    config: &SimConfig,
    engine: &RobotInEngine,
) -> Result<(Vec<bool>, (RigidBodyHandle, Isometry3<f64>)), SimError> {
    let tip_frame = model.frame(model.tip_frame());
    let tool_names: Vec<&String> = match tip_frame.parent {
        FrameParent::Body(b) => model.bodies()[b].links.iter().collect(),
        FrameParent::Base => Vec::new(),
    };
    let tool_links: Vec<bool> = engine
        .link_names
        .iter()
        .map(|name| tool_names.contains(&name))
        .collect();
    let (b, offset) = match tip_frame.parent {
        FrameParent::Body(b) => (b, tip_frame.offset),
        FrameParent::Base => (usize::MAX, tip_frame.offset),
    };
    let carrier = if b == usize::MAX {
        &config.base_link
    } else {
        &model.bodies()[b].links[0]
    };
    let i = engine
        .link_names
        .iter()
        .position(|name| name == carrier)
        .ok_or_else(|| SimError::MissingJoint {
            joint: format!("(body of link {carrier})"),
        })?;
    Ok((tool_links, (engine.link_bodies[i], offset)))
}

impl Simulation {
    /// Loads the URDF into the engine, attaches the IFC motors, builds the environment and sets
    /// `q0` exactly.
    pub fn new(config: SimConfig) -> Result<Simulation, SimError> {
        let text = std::fs::read_to_string(&config.urdf).map_err(|e| SimError::Urdf {
            path: config.urdf.clone(),
            message: e.to_string(),
        })?;
        let robot =
            rapier3d_urdf::urdf_rs::read_from_string(&text).map_err(|e| SimError::Urdf {
                path: config.urdf.clone(),
                message: e.to_string(),
            })?;
        Simulation::from_robot(config, &robot)
    }

    /// As [`Simulation::new`], from a URDF the caller has already parsed (`config.urdf` only
    /// names it in messages).
    pub fn from_robot(
        config: SimConfig,
        robot: &rapier3d_urdf::urdf_rs::Robot,
    ) -> Result<Simulation, SimError> {
        let robot = robot.clone();
        let model = RobotModel::from_urdf(&robot, &config.base_link, &config.tip_link)?;
        let n = model.dof();
        config.validate(n)?;
        model.check_joint_vector("q0", &config.q0)?;

        let mut world = stepping_world(
            config.dt,
            config.substeps,
            config.solver_iterations,
            config.friction_in_bias_pass,
        );
        world.gravity = Vector::new(0.0, 0.0, -9.81);

        let engine = insert_robot(&mut world, robot, &config);
        let joints = engine_joints(&world, &model, &engine)?;
        let (tool_links, tip) = tool_and_tip(&model, &config, &engine)?;
        let RobotInEngine {
            link_names,
            link_bodies,
            collider_link,
            ..
        } = engine;

        let substep = config.dt / config.substeps as f64;
        let obstacles = insert_obstacles(&mut world, &config.obstacles, substep);

        let controller = ControllerState::new(&config.ifc, config.dt, &config.q0);
        let mut sim = Simulation {
            world,
            model,
            q_v: config.q0.clone(),
            controller,
            stop: None,
            readout: Readout {
                time: 0.0,
                q: config.q0.clone(),
                qdot: vec![0.0; n],
                tau: vec![0.0; n],
                energy: vec![0.0; n],
                contacts: Vec::new(),
                tool_wrench_impulse: Vector6::zeros(),
                tool_wrench_impulse_from: vec![Vector6::zeros(); config.obstacles.len()],
                steps: 0,
                tool_contact_steps: 0,
            },
            config,
            joints,
            link_names,
            link_bodies,
            tool_links,
            collider_link,
            obstacles,
            tip,
        };
        sim.attach_motors();
        sim.set_configuration();
        sim.set_joint_parameters();
        Ok(sim)
    }

    fn attach_motors(&mut self) {
        for j in &self.joints {
            let data = motor_data(&mut self.world, j);
            data.set_motor_model(j.axis, MotorModel::ForceBased);
            let max = if j.effort.is_finite() {
                j.effort as f32
            } else {
                f32::MAX
            };
            data.set_motor_max_force(j.axis, max);
        }
        self.drive_joints();
    }

    /// The IFC's spring-damper `τ = K(q_v − q) − D q̇` on every joint for the coming step, as
    /// [`JointDrive`] says: the multibody's implicit joint spring and damping (then the torque over
    /// a substep is `K(q_v − q⁺) − D q̇⁺` at its end: with one substep exactly the torque
    /// [`Readout::tau`] reports), or the force-based motor, for every joint under
    /// [`JointDrive::Motor`] and for a joint whose torque at the step's start exceeds its effort
    /// limit, which the motor clamps.
    ///
    /// It also hands the engine a spring-driven joint's limit constraint only when the joint is
    /// near its limit ([`SimConfig::prune_idle_limits`]): rapier builds a limited joint's
    /// constraint every step (an inverse-mass solve and a row for every solver iteration), but
    /// one whose joint starts the step inside its limits is bounded to a zero impulse and does
    /// nothing.
    fn drive_joints(&mut self) {
        if matches!(self.config.ifc.law, Law::Discrete(_)) {
            self.apply_held_torques();
            return;
        }
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(self.joints[0].handle)
            .expect("valid handle");
        for (i, j) in self.joints.iter().enumerate() {
            let (k, d) = (self.config.stiffness[i], self.config.damping[i]);
            let viscous = RobotIfc::joint_value(&self.config.ifc.viscous, i);
            let q_v = self.controller.received[i];
            let start = k * (q_v - self.readout.q[i]) - d * self.readout.qdot[i];
            let clamped = self.config.drive == JointDrive::Motor || start.abs() > j.effort;
            let link = mb.link_mut(j.link_id).expect("valid link");
            let dof = link.assembly_id();
            let joint = &mut link.joint;
            // A motor-driven joint keeps its limit: the motor's target velocity is clamped by it.
            let keep = !self.config.prune_idle_limits || clamped;
            hand_over_limit(joint, j, self.readout.qdot[i], self.config.dt, keep);
            if clamped {
                joint.set_spring(j.coordinate, 0.0, 0.0);
                joint
                    .data
                    .set_motor_position(j.axis, q_v as f32, k as f32, d as f32);
            } else {
                joint.set_spring(j.coordinate, k as f32, q_v as f32);
                joint.data.motor_axes.remove(JointAxesMask::from(j.axis));
            }
            mb.damping_mut()[dof] = (if clamped { viscous } else { d + viscous }) as f32;
        }
    }

    /// A discrete law's held torques on the joints for the coming step: each joint's torque as
    /// a pure moment about its axis on the child body and the opposite one on the parent (a
    /// prismatic joint's force at the child's centre of mass, on both), which the multibody
    /// maps to exactly that generalized force. The engine's springs and motors stay off; the
    /// limits are handed over near them as for the spring drive.
    fn apply_held_torques(&mut self) {
        for j in &self.joints {
            for body in [j.child_body, j.parent_body] {
                let rb = &mut self.world.bodies[body];
                rb.reset_torques(false);
                rb.reset_forces(false);
            }
        }
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(self.joints[0].handle)
            .expect("valid handle");
        for (i, j) in self.joints.iter().enumerate() {
            let tau = self.controller.applied[i] as f32;
            let link = mb.link_mut(j.link_id).expect("valid link");
            let joint = &mut link.joint;
            joint.set_spring(j.coordinate, 0.0, 0.0);
            joint.data.motor_axes.remove(JointAxesMask::from(j.axis));
            let keep = !self.config.prune_idle_limits;
            hand_over_limit(joint, j, self.readout.qdot[i], self.config.dt, keep);
            let frame = joint.data.local_frame1;
            let parent = *self.world.bodies[j.parent_body].position();
            let axis_local = match j.axis {
                JointAxis::LinX | JointAxis::AngX => Vector::X,
                JointAxis::LinY | JointAxis::AngY => Vector::Y,
                _ => Vector::Z,
            };
            let axis = parent.rotation * (frame.rotation * axis_local);
            if j.coordinate < 3 {
                let at = self.world.bodies[j.child_body].center_of_mass();
                self.world.bodies[j.child_body].add_force_at_point(axis * tau, at, false);
                self.world.bodies[j.parent_body].add_force_at_point(-axis * tau, at, false);
            } else {
                self.world.bodies[j.child_body].add_torque(axis * tau, false);
                self.world.bodies[j.parent_body].add_torque(-axis * tau, false);
            }
            let dof = link.assembly_id();
            mb.damping_mut()[dof] = RobotIfc::joint_value(&self.config.ifc.viscous, i) as f32;
        }
    }

    /// The drives' rotor inertia and the joints' dry friction, in the engine.
    fn set_joint_parameters(&mut self) {
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(self.joints[0].handle)
            .expect("valid handle");
        for (i, j) in self.joints.iter().enumerate() {
            let dof = mb.link(j.link_id).expect("valid link").assembly_id();
            mb.armature_mut()[dof] = RobotIfc::joint_value(&self.config.ifc.armature, i) as f32;
            mb.frictions_mut()[dof] = RobotIfc::joint_value(&self.config.ifc.coulomb, i) as f32;
        }
    }

    /// Puts the joints at `q0` with zero velocity, exactly.
    fn set_configuration(&mut self) {
        let first = self.joints[0].handle;
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(first)
            .expect("valid handle");
        mb.forward_kinematics(&self.world.bodies, true);
        // The engine adds 0.1 Nms/rad to every angular DoF by default: the IFC's D is all.
        mb.damping_mut().fill(0.0);
        let mut disp = vec![0.0f32; mb.ndofs()];
        for (i, j) in self.joints.iter().enumerate() {
            let link = mb.link(j.link_id).expect("valid link");
            let current = link.joint().coords()[j.coordinate];
            disp[link.assembly_id()] = self.config.q0[i] as f32 - current;
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&self.world.bodies, true);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        self.read_joints();
    }

    /// The robot model built from the same URDF.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Names of the engine's robot links (URDF names), indexed like [`ContactReading::link`]: the
    /// URDF's links but those fixed to their parent, which are part of the parent's body.
    pub fn link_names(&self) -> &[String] {
        &self.link_names
    }

    /// The state after the last step.
    pub fn readout(&self) -> &Readout {
        &self.readout
    }

    /// The set-point last commanded.
    pub fn setpoint(&self) -> &[f64] {
        &self.q_v
    }

    /// The set-point the robot's controller holds: the last one it received (later than the
    /// one commanded by the set-point latency, older where packets were lost).
    pub fn received_setpoint(&self) -> &[f64] {
        &self.controller.received
    }

    /// Why the robot stopped itself, if it did: it then refuses to step.
    pub fn stopped(&self) -> Option<&RobotStop> {
        self.stop.as_ref()
    }

    /// Commands a new set-point `q_v`; it holds until the next call (zero-order hold), reaching
    /// the robot's controller after its set-point latency. Non-finite values or a wrong length
    /// are refused and the old set-point stays.
    pub fn set_setpoint(&mut self, q_v: &[f64]) -> Result<(), SimError> {
        self.model.check_joint_vector("set-point q_v", q_v)?;
        self.q_v.copy_from_slice(q_v);
        let latency = match &self.config.ifc.law {
            Law::Discrete(l) => l.setpoint_latency,
            Law::Implicit => 0.0,
        };
        self.controller.send(self.readout.time, latency, q_v);
        Ok(())
    }

    /// One physics step of `dt`; updates the readout. A robot that has stopped itself
    /// ([`Simulation::stopped`]) stays where it is.
    pub fn step(&mut self) -> &Readout {
        if self.stop.is_some() {
            return &self.readout;
        }
        self.step_engine_only();
        let dt = self.config.dt;
        self.readout.time += dt;
        self.read_joints();
        for i in 0..self.model.dof() {
            self.readout.energy[i] += self.readout.tau[i] * self.readout.qdot[i] * dt;
        }
        self.read_contacts();
        let r = &mut self.readout;
        r.steps += 1;
        r.tool_contact_steps += u64::from(r.contacts.iter().any(|c| c.on_tool));
        for c in r.contacts.iter().filter(|c| c.on_tool) {
            let mut w = Vector6::zeros();
            w.fixed_rows_mut::<3>(0).copy_from(&(c.force * dt));
            w.fixed_rows_mut::<3>(3).copy_from(&(c.moment_at_tip * dt));
            r.tool_wrench_impulse += w;
            r.tool_wrench_impulse_from[c.obstacle] += w;
        }
        self.check_runaway();
        &self.readout
    }

    /// Stops the robot when a joint runs away: a non-finite state, or a velocity past
    /// [`RUNAWAY_VELOCITY_FACTOR`] times its limit.
    fn check_runaway(&mut self) {
        let r = &self.readout;
        let runaway = self.joints.iter().enumerate().find(|(i, j)| {
            let (q, qdot) = (r.q[*i], r.qdot[*i]);
            !q.is_finite() || !qdot.is_finite() || qdot.abs() > j.runaway_velocity
        });
        if let Some((i, j)) = runaway {
            self.stop = Some(RobotStop {
                error: "joint_velocity_violation".into(),
                message: format!(
                    "joint {} ({}) at {:.3} rad/s, past {RUNAWAY_VELOCITY_FACTOR} × its velocity \
                     limit ({:.2}), at t = {:.3} s: the joint impedance loop went unstable (see \
                     `spg check`)",
                    i + 1,
                    self.model.joints()[i].name,
                    r.qdot[i],
                    j.runaway_velocity / RUNAWAY_VELOCITY_FACTOR,
                    r.time
                ),
            });
        }
    }

    /// The engine's part of [`Simulation::step`]: drives the joints and steps the world without
    /// updating the readout (which then lags the engine). What a step costs beyond this is the
    /// readouts' (the `sim_step` benches measure both).
    pub fn step_engine_only(&mut self) {
        if self.controller.step_in_cycle == 0 {
            let r = &self.readout;
            let joints = &self.joints;
            let cycle = self.controller.cycle(
                &self.config.ifc,
                r.time,
                (&r.q, &r.qdot),
                (&self.config.stiffness, &self.config.damping),
                |i| joints[i].effort,
            );
            if let Err(stop) = cycle {
                self.stop = Some(stop);
            }
        }
        self.controller.step_in_cycle =
            (self.controller.step_in_cycle + 1) % self.controller.cycle_steps;
        self.drive_joints();
        for obstacle in &self.obstacles {
            obstacle.apply_layer_force(&mut self.world);
        }
        self.world.step();
    }

    /// Holds `q_v` for one set-point period (several physics steps).
    pub fn run_setpoint(&mut self, q_v: &[f64]) -> Result<&Readout, SimError> {
        self.set_setpoint(q_v)?;
        for _ in 0..self.config.steps_per_setpoint() {
            self.step();
        }
        Ok(&self.readout)
    }

    fn read_joints(&mut self) {
        let (mb, _) = self
            .world
            .multibody_joints
            .get(self.joints[0].handle)
            .expect("valid handle");
        for (i, j) in self.joints.iter().enumerate() {
            let link = mb.link(j.link_id).expect("valid link");
            let q = link.joint().coords()[j.coordinate] as f64;
            let qdot = mb.joint_velocity(link)[0] as f64;
            self.readout.q[i] = q;
            self.readout.qdot[i] = qdot;
            self.readout.tau[i] = match self.config.ifc.law {
                // The implicit spring's torque over the step, at its end.
                Law::Implicit => {
                    let raw = self.config.stiffness[i] * (self.controller.received[i] - q)
                        - self.config.damping[i] * qdot;
                    raw.clamp(-j.effort, j.effort)
                }
                Law::Discrete(_) => self.controller.applied[i],
            };
        }
    }

    fn read_contacts(&mut self) {
        self.readout.contacts.clear();
        let dt = self.config.dt;
        let tip = self.tip_pose().translation.vector;
        for (k, obstacle) in self.obstacles.iter().map(|o| o.collider).enumerate() {
            for pair in self.world.narrow_phase.contact_pairs_with(obstacle) {
                let (robot_collider, robot_is_first) = if pair.collider1 == obstacle {
                    (pair.collider2, false)
                } else {
                    (pair.collider1, true)
                };
                let Some(&link) = self.collider_link.get(&robot_collider) else {
                    continue;
                };
                let collider1 = &self.world.colliders[pair.collider1];
                let pose1 = to_iso(collider1.position());
                let mut reading = ContactReading {
                    obstacle: k,
                    link,
                    on_tool: self.tool_links[link],
                    force: Vector3::zeros(),
                    moment_at_tip: Vector3::zeros(),
                    penetration: 0.0,
                    points: 0,
                };
                for manifold in pair.solver_manifolds() {
                    let fd1 = -manifold.data.normal;
                    let t1 = fd1.orthonormal_vector();
                    let t2 = fd1.cross(t1);
                    for point in &manifold.points {
                        let d = &point.data;
                        if d.impulse <= 0.0 {
                            continue;
                        }
                        let impulse1 =
                            fd1 * d.impulse + t1 * d.tangent_impulse.x + t2 * d.tangent_impulse.y;
                        let sign = if robot_is_first { 1.0 } else { -1.0 };
                        let force = to_na(impulse1) * (sign / dt);
                        let at = pose1 * nalgebra::Point3::from(to_na(point.local_p1));
                        reading.force += force;
                        reading.moment_at_tip += (at.coords - tip).cross(&force);
                        reading.penetration = reading.penetration.max(-point.dist as f64);
                        reading.points += 1;
                    }
                }
                if reading.points > 0 {
                    self.readout.contacts.push(reading);
                }
            }
        }
    }

    /// Pose of the task frame in the world frame.
    pub fn tip_pose(&self) -> Isometry3<f64> {
        let (body, offset) = &self.tip;
        to_iso(self.world.bodies[*body].position()) * offset
    }

    /// World pose of each engine link, indexed like [`Simulation::link_names`].
    pub fn link_poses(&self) -> impl Iterator<Item = Isometry3<f64>> + '_ {
        self.link_bodies
            .iter()
            .map(|h| to_iso(self.world.bodies[*h].position()))
    }

    /// Obstacle `k`'s pose (its anchor's: a surfaced obstacle's plate yields from it).
    pub fn obstacle_pose(&self, k: usize) -> (Vector3<f64>, UnitQuaternion<f64>) {
        self.obstacles[k].pose(&self.world)
    }

    /// Moves obstacle `k` to a new pose (the engine treats it as teleported; a move over time is
    /// one such step per physics step, [`crate::ObstacleEvent::duration`]).
    pub fn set_obstacle_pose(
        &mut self,
        k: usize,
        position: Vector3<f64>,
        rotation: UnitQuaternion<f64>,
    ) {
        let pose = to_pose(&Isometry3::from_parts(
            Translation3::from(position),
            rotation,
        ));
        self.obstacles[k].set_pose(&mut self.world, pose);
    }

    /// Disables (or re-enables) obstacle `k`'s collisions: it stays in the list but no longer
    /// touches anything.
    pub fn set_obstacle_enabled(&mut self, k: usize, enabled: bool) {
        self.world.colliders[self.obstacles[k].collider].set_enabled(enabled);
    }
}

/// An empty world stepped as the simulation steps: `dt` with `substeps` of `iterations`
/// contact-solver iterations, friction in both solver passes or not, contacts recomputed every
/// step (exact per-step contact readouts).
pub(crate) fn stepping_world(
    dt: f64,
    substeps: usize,
    iterations: usize,
    friction_in_bias_pass: bool,
) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    let p = &mut world.integration_parameters;
    p.dt = dt as f32;
    p.num_solver_iterations = substeps;
    p.num_internal_pgs_iterations = iterations;
    p.contact_recycling = false;
    p.friction_in_bias_pass = friction_in_bias_pass;
    world
}

/// Hands the engine a limited joint's limit constraint for the coming step only near the limit
/// (within twice a step's travel at velocity `qdot`), or always when `keep`
/// ([`SimConfig::prune_idle_limits`]).
fn hand_over_limit(joint: &mut MultibodyJoint, j: &EngineJoint, qdot: f64, dt: f64, keep: bool) {
    if !j.limited {
        return;
    }
    let at = joint.coords()[j.coordinate];
    let limits = joint.data.limits[j.axis as usize];
    let margin = 2.0 * (qdot.abs() * dt) as f32 + 1e-6;
    let mask = JointAxesMask::from(j.axis);
    if keep || at < limits.min + margin || at > limits.max - margin {
        joint.data.limit_axes.insert(mask);
    } else {
        joint.data.limit_axes.remove(mask);
    }
}

/// The joint data (motor, limits) of an engine joint.
fn motor_data<'a>(world: &'a mut PhysicsWorld, j: &EngineJoint) -> &'a mut GenericJoint {
    let (mb, _) = world
        .multibody_joints
        .get_mut(j.handle)
        .expect("valid handle");
    &mut mb.link_mut(j.link_id).expect("valid link").joint.data
}
