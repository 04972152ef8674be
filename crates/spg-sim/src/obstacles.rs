//! The static environment in the engine: each obstacle a fixed anchor at its pose carrying its
//! collider, or, for an obstacle with a surface, a plate on the surface's Kelvin–Voigt layer
//! carrying it (the crate documentation, "Surfaces").

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;

use crate::convert::{to_iso, to_pose};
use crate::environment::{Obstacle, Shape};
use crate::surface::Surface;

/// One obstacle in the engine.
pub(crate) struct EngineObstacle {
    /// Its collider (on the anchor, or on the plate).
    pub(crate) collider: ColliderHandle,
    /// The fixed body at the obstacle's pose.
    anchor: RigidBodyHandle,
    /// The plate on its layer, for an obstacle with a surface.
    plate: Option<Plate>,
}

impl EngineObstacle {
    /// The obstacle's pose (its anchor's: a plate yields from it).
    pub(crate) fn pose(&self, world: &PhysicsWorld) -> (Vector3<f64>, UnitQuaternion<f64>) {
        let pose = to_iso(world.bodies[self.anchor].position());
        (pose.translation.vector, pose.rotation)
    }

    /// Moves the obstacle to `pose` at once (the engine treats it as teleported), its plate with
    /// it.
    pub(crate) fn set_pose(&self, world: &mut PhysicsWorld, pose: Pose) {
        world.bodies[self.anchor].set_position(pose, true);
        if let Some(plate) = &self.plate {
            plate.follow_anchor(world);
        }
    }

    /// A surfaced obstacle's layer force on its plate for the coming step (nothing without a
    /// surface).
    pub(crate) fn apply_layer_force(&self, world: &mut PhysicsWorld) {
        if let Some(plate) = &self.plate {
            plate.apply_layer_force(world, self.anchor);
        }
    }
}

/// The obstacles in the engine (in order). Where any obstacle has a surface, contacts between
/// two moving bodies (the robot's and a plate, the only such contacts: self-contacts are off)
/// are made rigid, so that the layer alone yields.
pub(crate) fn insert_obstacles(
    world: &mut PhysicsWorld,
    obstacles: &[Obstacle],
    substep: f64,
) -> Vec<EngineObstacle> {
    let inserted: Vec<EngineObstacle> = obstacles
        .iter()
        .map(|o| {
            let pose = to_pose(&Isometry3::from_parts(
                Translation3::from(o.position),
                o.rotation,
            ));
            let anchor = world.bodies.insert(RigidBodyBuilder::fixed().pose(pose));
            let plate = o
                .surface
                .map(|surface| Plate::insert(world, anchor, pose, &surface, substep));
            let parent = plate.as_ref().map_or(anchor, |p| p.body);
            let collider =
                world
                    .colliders
                    .insert_with_parent(obstacle_collider(o), parent, &mut world.bodies);
            EngineObstacle {
                collider,
                anchor,
                plate,
            }
        })
        .collect();
    if inserted.iter().any(|o| o.plate.is_some()) {
        world.integration_parameters.contact_softness = RIGID_CONTACT;
    }
    inserted
}

/// The softness of a contact between two moving bodies where obstacles have surfaces: stiff
/// enough that the contact corrects its whole penetration in one step and barely softens its
/// impulses (rapier's own default for joints, 10⁶ Hz at ζ = 1), so that a tool on a plate moves
/// with it and the plate's layer is the contact's only compliance.
const RIGID_CONTACT: SpringCoefficients<Real> = SpringCoefficients {
    natural_frequency: 1.0e6,
    damping_ratio: 1.0,
};

/// An obstacle with a surface in the engine: its collider on a plate of mass
/// [`Surface::plate_mass`], free to move along the obstacle's normal on a one-joint multibody
/// from a fixed anchor at the obstacle's pose. The layer's stiffness is a force on the plate from
/// the displacement at each step's start, explicit, which keeps the layer's oscillation undamped
/// by the integration; half its damping is the joint's (implicit in the multibody's dynamics, so
/// a tool on the plate is damped with it), half a force from the plate's velocity at the step's
/// start: the trapezoidal rule (the crate documentation, "Surfaces").
struct Plate {
    joint: MultibodyJointHandle,
    body: RigidBodyHandle,
    stiffness: f64,
    /// The layer's damping c (N s/m): half of it the joint's, half [`Plate::apply_layer_force`]'s.
    damping: f64,
}

impl Plate {
    fn insert(
        world: &mut PhysicsWorld,
        anchor: RigidBodyHandle,
        pose: Pose,
        surface: &Surface,
        substep: f64,
    ) -> Plate {
        let mass = surface.plate_mass(substep) as f32;
        let body = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(pose)
                .gravity_scale(0.0)
                .can_sleep(false)
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    mass,
                    Vector::splat(mass * 1e-2),
                )),
        );
        let joint = world
            .multibody_joints
            .insert(anchor, body, PrismaticJointBuilder::new(Vector::Z), true)
            .expect("a plate's joint closes no loop");
        let (mb, link) = world
            .multibody_joints
            .get_mut(joint)
            .expect("inserted above");
        let dof = mb.link(link).expect("inserted above").assembly_id();
        mb.damping_mut()[dof] = (surface.damping / 2.0) as f32;
        Plate {
            joint,
            body,
            stiffness: surface.stiffness,
            damping: surface.damping,
        }
    }

    /// The plate's displacement along the normal, into the obstacle (m).
    fn depth(&self, world: &PhysicsWorld) -> f64 {
        let (mb, link) = world
            .multibody_joints
            .get(self.joint)
            .expect("valid handle");
        -(mb.link(link).expect("valid link").joint().coords()[0] as f64)
    }

    /// The layer's explicit part on the plate for the coming step: `k δ + (c/2) δ̇` back out
    /// along the normal (the anchor's z axis); the joint's damper adds the implicit `c/2`.
    fn apply_layer_force(&self, world: &mut PhysicsWorld, anchor: RigidBodyHandle) {
        let depth = self.depth(world);
        let rate = {
            let (mb, link) = world
                .multibody_joints
                .get(self.joint)
                .expect("valid handle");
            -(mb.joint_velocity(mb.link(link).expect("valid link"))[0] as f64)
        };
        let normal = world.bodies[anchor].position().rotation * Vector::Z;
        let rb = &mut world.bodies[self.body];
        rb.reset_forces(false);
        let force = self.stiffness * depth + 0.5 * self.damping * rate;
        rb.add_force(normal * force as f32, false);
    }

    /// Places the plate where its anchor now is (after the anchor moved).
    fn follow_anchor(&self, world: &mut PhysicsWorld) {
        let (mb, _) = world
            .multibody_joints
            .get_mut(self.joint)
            .expect("valid handle");
        mb.forward_kinematics(&world.bodies, true);
        mb.update_rigid_bodies(&mut world.bodies, true);
    }
}

/// An obstacle's collider; friction and restitution combine by `Multiply` with the robot's 1.0,
/// so the obstacle's own values apply.
fn obstacle_collider(o: &Obstacle) -> Collider {
    let builder = match o.shape {
        Shape::Box { size } => ColliderBuilder::cuboid(
            size.x as f32 / 2.0,
            size.y as f32 / 2.0,
            size.z as f32 / 2.0,
        ),
        // The engine's cylinders stand along y; the project's along z.
        Shape::Cylinder { radius, length } => ColliderBuilder::cylinder(
            length as f32 / 2.0,
            radius as f32,
        )
        .rotation(Vector::new(std::f32::consts::FRAC_PI_2, 0.0, 0.0)),
        Shape::Sphere { radius } => ColliderBuilder::ball(radius as f32),
        Shape::Capsule { radius, length } => {
            ColliderBuilder::capsule_z(length as f32 / 2.0, radius as f32)
        }
    };
    builder
        .density(0.0)
        // Obstacles touch the robot, not one another: a surfaced obstacle's plate moves, and an
        // obstacle resting on it must not push it.
        .collision_groups(InteractionGroups::new(
            Group::GROUP_1,
            Group::GROUP_1.complement(),
            InteractionTestMode::And,
        ))
        .friction(o.friction as f32)
        .friction_combine_rule(CoefficientCombineRule::Multiply)
        .restitution(o.restitution as f32)
        .restitution_combine_rule(CoefficientCombineRule::Multiply)
        .build()
}
