//! `sim_step/contact`: one 1 ms physics step (the default stepping: spring-driven joints, one
//! substep of 4 contact-solver iterations, friction in both solver passes, fixed links merged
//! into their parents' engine bodies) of the LBR-IV with the tool tip in sliding contact on the
//! table, readouts included (joint state, IFC torque and energy, contact wrenches). In the same
//! run: `…_engine_only`, the same world stepped by the engine alone (the readouts' share is the
//! difference); `…_separate_links`, the flange and tool as engine bodies of their own
//! (`SimConfig::merge_fixed_links` off); `…_relax_pass_friction`, friction in the relax pass
//! only (`SimConfig::friction_in_bias_pass` off, rapier's default: the stepping that chattered
//! on the FR3); `…_every_limit_row`, every limited joint's limit constraint handed to the engine
//! every step (`SimConfig::prune_idle_limits` off, rapier's way); `…_old_stepping`, the stepping
//! before all of these (motor-driven joints, 4 substeps of one iteration, separate links,
//! relax-pass friction, every limit row); `…_franka_preset`, the same arm as the `franka` IFC preset
//! has a robot (`assets/ifc/franka.toml`: its discrete 1 kHz law one cycle late and rate limited,
//! applied as held joint torques, its drives' rotor inertia and dry friction), against `contact`,
//! the ideal robot; `…_surface`, the table with a surface (the `table` material's 5·10⁴ N/m,
//! 60 N s/m: its collider on a plate on the layer) against `contact`'s engine contact.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use spg_robot::{RobotData, RobotModel, forward_kinematics};
use spg_sim::{JointDrive, Obstacle, RobotIfc, SimConfig, Simulation};

const URDF: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../assets/lbr4/lbr4.urdf");
/// Tool pointing straight down onto the table.
const Q_DOWN: [f64; 7] = [0.0, 0.6, 0.0, -1.6, 0.0, 0.9416, 0.0];

fn sim_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("sim_step");
    let default = Stepping::default();
    contact(&mut group, "contact", default.clone(), true);
    contact(&mut group, "contact_engine_only", default.clone(), false);
    let separate = Stepping {
        merge_fixed_links: false,
        ..default.clone()
    };
    contact(&mut group, "contact_separate_links", separate, true);
    let every_limit = Stepping {
        prune_idle_limits: false,
        ..default.clone()
    };
    contact(&mut group, "contact_every_limit_row", every_limit, true);
    let relax = Stepping {
        friction_in_bias_pass: false,
        ..default
    };
    contact(&mut group, "contact_relax_pass_friction", relax, true);
    let old = Stepping {
        ifc: None,
        drive: JointDrive::Motor,
        substeps: 4,
        iterations: 1,
        merge_fixed_links: false,
        friction_in_bias_pass: false,
        prune_idle_limits: false,
        surface: None,
    };
    contact(&mut group, "contact_old_stepping", old, true);
    let franka = Stepping {
        ifc: Some(spg_workbench::scene::ifc_preset("franka", 7).unwrap()),
        ..Stepping::default()
    };
    contact(&mut group, "contact_franka_preset", franka, true);
    let surface = Stepping {
        surface: Some(spg_sim::Surface {
            stiffness: 5.0e4,
            damping: 60.0,
        }),
        ..Stepping::default()
    };
    contact(&mut group, "contact_surface", surface, true);
    group.finish();
}

/// The simulator's stepping settings a bench varies.
#[derive(Clone)]
struct Stepping {
    /// The robot's own controller, drives and sensors (none: the ideal robot).
    ifc: Option<RobotIfc>,
    drive: JointDrive,
    substeps: usize,
    iterations: usize,
    merge_fixed_links: bool,
    friction_in_bias_pass: bool,
    prune_idle_limits: bool,
    /// The table's surface (none: the engine's own contact).
    surface: Option<spg_sim::Surface>,
}

impl Default for Stepping {
    fn default() -> Stepping {
        Stepping {
            ifc: None,
            drive: JointDrive::default(),
            substeps: SimConfig::DEFAULT_SUBSTEPS,
            iterations: SimConfig::DEFAULT_SOLVER_ITERATIONS,
            merge_fixed_links: SimConfig::DEFAULT_MERGE_FIXED_LINKS,
            friction_in_bias_pass: SimConfig::DEFAULT_FRICTION_IN_BIAS_PASS,
            prune_idle_limits: SimConfig::DEFAULT_PRUNE_IDLE_LIMITS,
            surface: None,
        }
    }
}

/// One bench of the sliding contact with a stepping, with or without the readouts.
fn contact(
    group: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    stepping: Stepping,
    readouts: bool,
) {
    let model = RobotModel::from_urdf_file(URDF, "base_link", "tool_tip").unwrap();
    let mut data = RobotData::new(&model);
    forward_kinematics(&model, &mut data, &Q_DOWN).unwrap();
    let tip = data.frame_pose(model.tip_frame()).translation.vector;
    let mut config = SimConfig::new(URDF, &model, "tool_tip", 200.0, 0.7, Q_DOWN.to_vec()).unwrap();
    config.substeps = stepping.substeps;
    config.solver_iterations = stepping.iterations;
    config.drive = stepping.drive;
    config.merge_fixed_links = stepping.merge_fixed_links;
    config.friction_in_bias_pass = stepping.friction_in_bias_pass;
    config.prune_idle_limits = stepping.prune_idle_limits;
    if let Some(ifc) = stepping.ifc {
        config.ifc = ifc;
    }
    let mut table = Obstacle::table(tip.x, tip.y, tip.z - 0.015, Vector3::new(0.6, 0.8, 0.1));
    table.friction = 0.3;
    table.surface = stepping.surface;
    config.obstacles.push(table);
    let mut sim = Simulation::new(config).unwrap();
    // Press down (A2 and A4 bend further) and start sliding sideways (A1 turns).
    // A1 swings back and forth between ±0.15 rad at 0.1 rad/s: the tip keeps sliding.
    let mut q_v = Q_DOWN;
    q_v[1] += 0.05;
    q_v[3] -= 0.05;
    let mut k: u64 = 0;
    let mut swing = move || {
        k += 1;
        let phase = (k % 6000) as f64 * 1e-4; // 0 … 0.6 rad of travel per cycle
        if phase < 0.3 {
            phase - 0.15
        } else {
            0.45 - phase
        }
    };
    for _ in 0..500 {
        q_v[0] = swing();
        sim.set_setpoint(&q_v).unwrap();
        sim.step();
    }
    assert!(sim.readout().tool_wrench()[2] > 1.0, "in contact");

    group.bench_function(name, |b| {
        b.iter(|| {
            q_v[0] = swing();
            sim.set_setpoint(black_box(&q_v)).unwrap();
            if readouts {
                black_box(sim.step().q[0]);
            } else {
                sim.step_engine_only();
            }
        })
    });
    sim.step();
    let r = sim.readout();
    eprintln!(
        "sim_step/{name}: still in contact: normal force {:.1} N, {} contact pairs",
        r.tool_wrench()[2],
        r.contacts.len()
    );
}

criterion_group!(benches, sim_step);
criterion_main!(benches);
