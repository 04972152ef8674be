//! The closed-form check of the contact law in the engine: a mass dropped onto an obstacle.
//!
//! A ball of mass m on a vertical one-joint multibody (the robot's kind of body, so its contact
//! is the robot's kind of contact), without gravity, arrives at a speed on the top face of a box
//! with the obstacle's surface and is let go; the engine's steps give the contact force (the
//! ball's momentum change over each step: the contact is the only force on it), how long it lasts
//! and the speed the ball leaves with, for [`crate::Surface::touchdown`] to be compared with
//! (`tests/surface_drop.rs`).

use nalgebra::{UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use crate::config::SimConfig;
use crate::environment::{Obstacle, Shape};
use crate::obstacles::insert_obstacles;
use crate::sim::stepping_world;
use crate::surface::Surface;

/// The ball's height above the top at the start (m).
const GAP: f64 = 1e-4;

/// How the drop is stepped.
#[derive(Clone, Copy, Debug)]
pub struct DropSetup {
    /// The falling mass (kg).
    pub mass: f64,
    /// Its speed towards the surface (m/s).
    pub speed: f64,
    /// Physics step (s).
    pub dt: f64,
    /// Solver substeps per step.
    pub substeps: usize,
    /// Contact-solver iterations per substep.
    pub solver_iterations: usize,
}

/// What the engine did.
#[derive(Clone, Debug)]
pub struct DropMeasurement {
    /// The contact force on every step from the first contact on (N, positive pushing the ball
    /// back).
    pub forces: Vec<f64>,
    /// The largest of them (N).
    pub peak_force: f64,
    /// From the ball's arrival at the top to the force's return to zero (s; the forces' zero
    /// crossing interpolated between steps).
    pub duration: f64,
    /// The ball's speed away from the surface after the contact (m/s).
    pub rebound_speed: f64,
}

/// Drops `setup.mass` at `setup.speed` onto a box whose top has `surface` (`None`: the engine's
/// own contact) and friction 0.5, and measures the touchdown. The ball starts 0.1 mm above the
/// top; the run ends once the ball has left the surface for ten steps, or after 2 s.
pub fn drop_on(surface: Option<Surface>, setup: &DropSetup) -> DropMeasurement {
    let mut world = stepping_world(
        setup.dt,
        setup.substeps,
        setup.solver_iterations,
        SimConfig::DEFAULT_FRICTION_IN_BIAS_PASS,
    );
    world.gravity = Vector::ZERO;

    let table = Obstacle {
        surface,
        ..Obstacle::table(0.0, 0.0, 0.0, Vector3::new(0.4, 0.4, 0.1))
    };
    debug_assert!(matches!(table.shape, Shape::Box { .. }));
    debug_assert_eq!(table.rotation, UnitQuaternion::identity());
    let substep = setup.dt / setup.substeps as f64;
    let obstacles = insert_obstacles(&mut world, &[table], substep);

    let radius = 0.02f32;
    let start = Vector::new(0.0, 0.0, radius + GAP as f32);
    let root = world
        .bodies
        .insert(RigidBodyBuilder::fixed().translation(start));
    let ball = world.bodies.insert(
        RigidBodyBuilder::dynamic()
            .translation(start)
            .gravity_scale(0.0)
            .can_sleep(false),
    );
    world.colliders.insert_with_parent(
        ColliderBuilder::ball(radius)
            .mass(setup.mass as f32)
            .friction(1.0)
            .restitution(1.0),
        ball,
        &mut world.bodies,
    );
    let joint = world
        .multibody_joints
        .insert(root, ball, PrismaticJointBuilder::new(Vector::Z), true)
        .expect("a chain of one joint");
    {
        let (mb, _) = world.multibody_joints.get_mut(joint).expect("inserted");
        mb.damping_mut().fill(0.0);
        mb.generalized_velocity_mut().fill(-setup.speed as f32);
    }
    let velocity = |world: &PhysicsWorld| {
        let (mb, link) = world.multibody_joints.get(joint).expect("inserted");
        mb.joint_velocity(mb.link(link).expect("inserted"))[0] as f64
    };

    let mut forces = Vec::new();
    let mut touched = false;
    let mut away = 0;
    let steps = (2.0 / setup.dt).ceil() as usize;
    let mut first_step = 0;
    for step in 0..steps {
        let before = velocity(&world);
        for obstacle in &obstacles {
            obstacle.apply_layer_force(&mut world);
        }
        world.step();
        let after = velocity(&world);
        let force = setup.mass * (after - before) / setup.dt;
        if force > 0.0 && !touched {
            touched = true;
            first_step = step;
        }
        if touched {
            forces.push(force);
            away = if force > 1e-9 { 0 } else { away + 1 };
            if away >= 10 {
                break;
            }
        }
    }
    // Each force is a step's mean, taken at the step's middle; the contact begins when the ball
    // reaches the top (it moves freely until then) and ends where the force reaches zero: the
    // line through the last two steps in contact from start to end (the very last one ends
    // inside its step) continued to zero.
    let begin = GAP / setup.speed;
    let end = match forces.iter().rposition(|&f| f > 1e-9) {
        Some(j) if j >= 2 => {
            let (a, b) = (forces[j - 2], forces[j - 1]);
            let beyond = if a > b { b / (a - b) } else { 1.0 };
            (first_step + j - 1) as f64 + 0.5 + beyond.min(1.5)
        }
        _ => (first_step + forces.len()) as f64,
    } * setup.dt;
    DropMeasurement {
        peak_force: forces.iter().copied().fold(0.0, f64::max),
        duration: end - begin,
        rebound_speed: velocity(&world).max(0.0),
        forces,
    }
}
