//! Contact stress: random environments, speeds, frictions, stiffnesses and forces (fixed seed),
//! contact loss and gain, and an aggressive stack with and without the energy tank. Every case
//! is a short run through the same runner `spg run` uses, without recording.

mod common;

use common::*;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use spg_workbench::runner::{self, Observer, RunStats, Sample};
use spg_workbench::scene::Scene;
use spg_workbench::scene::surface::SurfaceVerdict;

/// What every case must satisfy, gathered step by step.
#[derive(Default)]
struct Invariants {
    all_finite: bool,
    min_tank: f64,
    max_tau_s: f64,
    limit_violation: f64,
    lower: Vec<f64>,
    upper: Vec<f64>,
    /// (t, virtual in-plane error, physical in-plane error, normal force) per step.
    trace: Vec<(f64, f64, f64, f64)>,
    circle: Option<(f64, f64, f64, f64, f64)>,
    /// The lowest base y the physical tip reached.
    min_tip_y: f64,
    /// Steps on which a robot link touched the obstacle (index 1; the table is 0).
    obstacle_contact_steps: usize,
    /// (t, z of the tool's accumulated contact impulse) per step (N·s).
    impulse_z: Vec<(f64, f64)>,
}

impl Invariants {
    fn new(scene: &Scene) -> Invariants {
        Invariants {
            all_finite: true,
            min_tank: f64::INFINITY,
            min_tip_y: f64::INFINITY,
            lower: scene.model.lower_limits(),
            upper: scene.model.upper_limits(),
            ..Invariants::default()
        }
    }
}

impl Observer for Invariants {
    fn observe(&mut self, s: &Sample<'_>) {
        let r = s.report;
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        self.all_finite &= finite(&readout(s).q)
            && finite(&readout(s).qdot)
            && finite(&r.q_v)
            && finite(&r.tank_energy)
            && finite(s.h_s.as_slice());
        self.min_tank = r.tank_energy.iter().copied().fold(self.min_tank, f64::min);
        self.min_tip_y = self.min_tip_y.min(s.tip_physical.translation.y);
        self.obstacle_contact_steps +=
            usize::from(readout(s).contacts.iter().any(|c| c.obstacle == 1));
        self.max_tau_s = r.tau_s.iter().fold(self.max_tau_s, |m, t| m.max(t.abs()));
        for (i, q) in readout(s).q.iter().enumerate() {
            self.limit_violation = self
                .limit_violation
                .max(q - self.upper[i])
                .max(self.lower[i] - q);
        }
        self.impulse_z
            .push((s.t, readout(s).tool_wrench_impulse[2]));
        if let Some((cx, cy, radius, f, t0)) = self.circle {
            let th = 2.0 * std::f64::consts::PI * f * (s.t - t0).max(0.0);
            let (dx, dy) = (cx - radius * th.sin(), cy + radius * th.cos());
            let v = s.tip_virtual.translation.vector;
            let p = s.tip_physical.translation.vector;
            self.trace.push((
                s.t,
                (v.x - dx).hypot(v.y - dy),
                (p.x - dx).hypot(p.y - dy),
                -s.contact[2],
            ));
        }
    }
}

impl Invariants {
    /// The tool's normal force as 10 ms means (its impulse over 5 SPG steps): `(t, N)`.
    fn normal_means(&self) -> Vec<(f64, f64)> {
        self.impulse_z
            .windows(6)
            .map(|w| (w[5].0, (w[5].1 - w[0].1) / (w[5].0 - w[0].0)))
            .collect()
    }

    /// The largest 10 ms mean normal force (N).
    fn peak_normal(&self) -> f64 {
        self.normal_means().iter().map(|m| m.1).fold(0.0, f64::max)
    }
}

/// The robots every random case runs on: the ideal one and the LBR-IV's preset.
const ROBOTS: [&str; 2] = ["ideal", "lbr"];

/// How much more energy than the tank's bound a robot whose law lags (sampled, late, its
/// set-point arriving late) may deliver, as a fraction of the bound: the tank accounts for the
/// law of eq. 1 at the SPG's samples (Sec. V); a lagging law applies the same spring a little
/// later and delivers a little more or less (measured: 0.6 % over, joint 1 of the aggressive
/// stack on the lbr preset). The ideal robot gets none.
const LAGGING_LAW_ENERGY_SLACK: f64 = 0.02;

fn run(dir: &std::path::Path, name: &str, text: &str) -> (Scene, Invariants, RunStats) {
    let path = write_scene(dir, &format!("{name}.toml"), text);
    let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let mut inv = Invariants::new(&scene);
    inv.circle = Some((0.464810, -0.08, 0.08, 0.04, 2.0));
    let stats = runner::run(&scene, None, &mut [&mut inv], |_, _| {}).unwrap();
    (scene, inv, stats)
}

/// The invariants of every case (the tank's only when it is on).
fn check(name: &str, scene: &Scene, inv: &Invariants, stats: &RunStats, max_penetration: f64) {
    assert!(inv.all_finite, "{name}: NaN or inf");
    assert_eq!(stats.held, 0, "{name}: held steps");
    assert_eq!(
        stats.fallbacks > 0,
        stats.first_problem.is_some(),
        "{name}: every fallback is reported"
    );
    assert!(
        inv.limit_violation <= 1e-3,
        "{name}: joint limits exceeded by {}",
        inv.limit_violation
    );
    assert!(
        stats.max_penetration <= max_penetration,
        "{name}: penetration {} m",
        stats.max_penetration
    );
    if scene.spg.tank.enabled {
        assert!(inv.min_tank >= 0.0, "{name}: tank at {}", inv.min_tank);
        // Passivity (Sec. V), per joint: the IFC delivers at most the tank's initial energy, the
        // shuffle inflow and the spring energy at the start (0: q_v starts at q).
        let slack = match scene.sim.ifc.law {
            spg_sim::Law::Implicit => 0.0,
            spg_sim::Law::Discrete(_) => LAGGING_LAW_ENERGY_SLACK,
        };
        for (i, e) in stats.energy.iter().enumerate() {
            let bound = (scene.spg.tank.initial[i]
                + scene.spg.tank.shuffle_power[i] * stats.duration)
                * (1.0 + slack);
            assert!(
                *e <= bound + 1e-6,
                "{name}: joint {i} received {e} J, bound {bound} J"
            );
        }
    }
}

/// A variant of Table I a with the given environment and gains.
fn variant(
    obstacle: ([f64; 3], [f64; 3]),
    speed: f64,
    friction: f64,
    stiffness: f64,
    force: f64,
    duration: f64,
) -> String {
    let (size, centre) = obstacle;
    let frequency = speed / (2.0 * std::f64::consts::PI * 0.08);
    let edited = scene_text("table1_a.toml")
        .edit(
            "size = [0.3, 0.06, 0.08]\nposition = [0.46, -0.16, 0.2568]",
            &format!("size = {size:?}\nposition = {centre:?}"),
        )
        .edit(
            "friction 0.3\n\n# The obstacle",
            &format!("friction 0.3\nfriction = {friction}\n\n# The obstacle"),
        )
        .edit("stiffness = 200.0", &format!("stiffness = {stiffness}"))
        .edit("target = [10.0]", &format!("target = [{force}]"))
        .edit("frequency = 0.04", &format!("frequency = {frequency}"));
    let edited = with_duration(&edited, duration);
    for must in [
        format!("{centre:?}"),
        format!("stiffness = {stiffness}"),
        format!("target = [{force}]"),
        format!("frequency = {frequency}"),
        format!("friction = {friction}"),
    ] {
        assert!(edited.contains(&must), "the variant sets {must}");
    }
    edited
}

fn obstacles() -> impl Strategy<Value = ([f64; 3], [f64; 3])> {
    (
        0.02..0.1f64,
        0.02..0.1f64,
        0.02..0.1f64,
        0.35..0.55f64,
        -0.2..0.05f64,
    )
        .prop_map(|(sx, sy, sz, x, y)| {
            // Standing on the table (top at z = 0.2168) somewhere on or around the path.
            ([sx, sy, sz], [x, y, 0.2168 + sz / 2.0])
        })
}

proptest! {
    #![proptest_config(Config {
        cases: 10,
        rng_seed: RngSeed::Fixed(20261212),
        failure_persistence: None,
        ..Config::default()
    })]
    #[test]
    fn random_contacts_keep_every_invariant(
        obstacle in obstacles(),
        speed in 0.05..0.5f64,
        friction in 0.0..1.0f64,
        stiffness in 50.0..1000.0f64,
        force in 5.0..50.0f64,
    ) {
        let dir = temp_dir("stress");
        let text = variant(obstacle, speed, friction, stiffness, force, 3.0);
        // On the ideal robot, and on the LBR-IV's preset (rotor inertia, friction, its 3 kHz law
        // one cycle late, FRI's latency): the invariants on both.
        for robot in ROBOTS {
            let (scene, inv, stats) = run(&dir, robot, &with_preset(&text, robot));
            check(&format!("random case, {robot} robot"), &scene, &inv, &stats, 5e-3);
            // Torque limits (±50 Nm, the top level) hold within 2 %.
            prop_assert!(inv.max_tau_s <= 51.0, "{robot}: |τ_s| reached {}", inv.max_tau_s);
            // Blows (the touchdown, an obstacle) as 10 ms mean forces, on the ideal robot: within
            // twice the task's force plus 40 N (the largest measured over these cases: 69 N at a
            // 38 N task). The preset's rotor inertia makes the arm heavier at the tool and its
            // blows harder; they are printed.
            let peak = inv.peak_normal();
            eprintln!("{robot}: 10 ms mean normal force {peak:.1} N at a {force:.1} N task");
            if robot == "ideal" {
                prop_assert!(peak <= 2.0 * force + 40.0, "10 ms mean normal force {peak} N at a {force} N task");
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

/// The circle of Table I a (centre (0.4648, −0.08), radius 0.08, from the tip at t0 = 2 s towards
/// −y) at arc length `s` from its start: base x, y.
fn on_arc(s: f64) -> (f64, f64) {
    let theta = s / 0.08;
    (0.464810 - 0.08 * theta.sin(), -0.08 + 0.08 * theta.cos())
}

proptest! {
    #![proptest_config(Config {
        cases: 8,
        rng_seed: RngSeed::Fixed(20261214),
        failure_persistence: None,
        ..Config::default()
    })]
    /// Obstacles placed on the arc that the first second of circling covers, with the scene's
    /// own robot (K = 200, μ = 0.3, 10 N): every one is touched, and the invariants hold. (The
    /// broad random cases above also vary the robot; there a soft arm on a frictionless table
    /// can slide off the path before it reaches anything.)
    #[test]
    fn obstacles_on_the_path_are_touched(
        size in (0.02..0.06f64, 0.02..0.06f64, 0.02..0.08f64),
        along in 0.35..0.85f64,
        speed in 0.05..0.3f64,
    ) {
        let (sx, sy, sz) = size;
        let arc = (speed * 1.0).min(2.0 * std::f64::consts::PI * 0.08 * 0.9);
        let (x, y) = on_arc(along * arc);
        // Clear of the tool at the start.
        let start_gap = ((x - 0.464810).powi(2) + y.powi(2)).sqrt();
        prop_assume!(start_gap > 0.015 + 0.5 * sx.hypot(sy) + 0.005);
        let dir = temp_dir("on_path");
        let text = variant(
            ([sx, sy, sz], [x, y, 0.2168 + sz / 2.0]),
            speed,
            0.3,
            200.0,
            10.0,
            4.0,
        );
        for robot in ROBOTS {
            let (scene, inv, stats) = run(&dir, robot, &with_preset(&text, robot));
            check(&format!("obstacle on the path, {robot} robot"), &scene, &inv, &stats, 5e-3);
            prop_assert!(
                inv.obstacle_contact_steps > 0,
                "{robot}: the obstacle at ({x:.3}, {y:.3}) was never touched"
            );
            prop_assert_eq!(stats.fallbacks, 0);
            // Running into the obstacle at up to 0.3 m/s, the ideal robot: the blow, as a 10 ms
            // mean normal force, stays within 6 × the 10 N task (48.5 N the largest measured
            // over these cases). The preset's heavier arm hits harder (printed).
            let peak = inv.peak_normal();
            eprintln!("{robot}: obstacle on the path, 10 ms mean normal force {peak:.1} N");
            if robot == "ideal" {
                prop_assert!(peak <= 60.0, "10 ms mean normal force {peak} N");
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn tracking_resumes_when_the_obstacle_is_removed() {
    let dir = temp_dir("removed");
    let text = scene_text("table1_a.toml").edit(
        "[run]",
        "[[events]]\nt = 13.0\nobstacle = \"obstacle\"\nremove = true\n\n[run]",
    );
    let text = with_duration(&text, 17.0);
    let (scene, inv, stats) = run(&dir, "removed", &text);
    check("obstacle removed", &scene, &inv, &stats, 2e-3);
    let worst = |a: f64, b: f64, k: usize| {
        inv.trace
            .iter()
            .filter(|r| r.0 >= a && r.0 <= b)
            .map(|r| if k == 1 { r.1 } else { r.2 })
            .fold(0.0, f64::max)
    };
    let before = worst(2.5, 9.5, 2);
    assert!(
        worst(11.0, 13.0, 2) > 0.02,
        "blocked: the physical tip is far off the path"
    );
    assert!(
        worst(14.0, 17.0, 2) <= before + 2e-3,
        "the physical tip is back on the path as before ({before} m)"
    );
    assert!(worst(14.0, 17.0, 1) < 1e-3, "the virtual tip tracks");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_table_raised_into_the_tip_is_met_with_bounded_force() {
    let dir = temp_dir("raised");
    let raise = "[[events]]\nt = 3.0\nobstacle = \"table\"\nposition = [0.5, -0.1, 0.1718]\n";
    // On the table's surface, the table rising 5 mm in 50 ms (0.1 m/s): the surface's layer
    // takes the blow, and the stack's 10 N holds on average once it has passed.
    let surfaced =
        scene_text("table1_a.toml").edit("[run]", &format!("{raise}speed = 0.1\n\n[run]"));
    let surfaced = with_preset(&with_duration(&surfaced, 6.0), "ideal");
    let (scene, inv, stats) = run(&dir, "raised_surface", &surfaced);
    check("table raised, its surface", &scene, &inv, &stats, 5.5e-3);
    // The blow is the law's: the tool (its mass along the normal, `spg check`'s) met at
    // 0.1 m/s by the 5·10⁴ N/m layer, on top of the 10 N the stack presses with — 54.32 N
    // measured (10 ms means) against 53.86 N predicted.
    let verdict = &SurfaceVerdict::of(&scene.model, &scene.sim)[0];
    let predicted = 10.0 + verdict.peak_per_speed * 0.1;
    let peak = inv.peak_normal();
    let after: Vec<f64> = inv
        .trace
        .iter()
        .filter(|r| r.0 > 4.5)
        .map(|r| r.3)
        .collect();
    let mean = after.iter().sum::<f64>() / after.len() as f64;
    println!(
        "raised table, its surface: peak 10 ms mean normal force {peak:.2} N (predicted \
         {predicted:.2} N), mean {mean:.3} N after 4.5 s"
    );
    assert!(
        (peak - predicted).abs() <= 0.15 * predicted,
        "peak 10 ms mean normal force {peak} N against {predicted} N predicted"
    );
    // Back to the stack's 10 N (on h_s; the true force reads 0.6 N above it while the ideal
    // robot slides: the damper's share, scenes/README.md).
    assert!(
        (mean - 10.0).abs() < 1.0,
        "back to 10 N on average: {mean} N"
    );
    // The rest on the engine's own contact (near-rigid: the blow the bound below was measured
    // with), the table jumping 5 mm at once, on the ideal robot (the lbr preset's rotor inertia
    // makes the arm heavier at the tool: 30.3 N there).
    let text = scene_text("table1_a.toml")
        .edit("material = \"table\"", "friction = 0.3 #")
        .edit("[run]", &format!("{raise}speed = 5.0\n\n[run]"));
    let text = with_preset(&with_duration(&text, 6.0), "ideal");
    let (scene, inv, stats) = run(&dir, "raised", &text);
    // The table jumps 5 mm into the tip: that much penetration, then pushed out.
    check("table raised", &scene, &inv, &stats, 5.5e-3);
    let settled: Vec<f64> = inv
        .trace
        .iter()
        .filter(|r| r.0 > 4.5)
        .map(|r| r.3)
        .collect();
    assert!(
        settled.len() >= 700,
        "{} samples after 4.5 s",
        settled.len()
    );
    let worst = settled.iter().map(|f| (f - 10.0).abs()).fold(0.0, f64::max);
    assert!(worst < 1.0, "back to 10 N: {worst} N off");
    // The jump is met with a bounded blow: the normal force as its mean over 10 ms (the tool's
    // impulse over the window: what an impact is, whatever the physics step) stays within 3 ×
    // the task's 10 N — the contact pushes the tip 5 mm out within a few milliseconds while the
    // springs keep pressing (26.3 N measured with the scenes' stepping, 26.8 N with the
    // motor-driven one before it).
    let means = inv.normal_means();
    let jump: Vec<f64> = means
        .iter()
        .filter(|(t, _)| (3.0..3.5).contains(t))
        .map(|m| m.1)
        .collect();
    assert_eq!(jump.len(), 250, "10 ms means from 3.0 to 3.5 s");
    let peak = inv.peak_normal();
    println!("raised table: peak 10 ms mean normal force {peak:.2} N");
    assert!(peak <= 30.0, "peak 10 ms mean normal force {peak} N");
    assert!(
        jump.iter().any(|f| *f > 11.0),
        "the jump was felt: {jump:?}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn sliding_off_the_table_edge_keeps_the_invariants() {
    let dir = temp_dir("edge");
    // A narrow table: the circle leaves it at x < 0.42 m.
    let text = scene_text("table1_a.toml").edit(
        "size = [0.6, 0.8, 0.1]\nposition = [0.5, -0.1, 0.1668]",
        "size = [0.2, 0.8, 0.1]\nposition = [0.52, -0.1, 0.1668]",
    );
    let text = with_duration(&text, 9.0);
    let (scene, inv, stats) = run(&dir, "edge", &text);
    check("off the edge", &scene, &inv, &stats, 5e-3);
    let lost = inv
        .trace
        .iter()
        .find(|r| r.0 > 3.0 && r.3.abs() < 0.1)
        .expect("contact is lost");
    // In the plane, the virtual tip keeps to the path after the loss.
    let after = inv
        .trace
        .iter()
        .filter(|r| r.0 > lost.0 + 0.5)
        .map(|r| r.1)
        .fold(0.0, f64::max);
    assert!(
        after < 5e-3,
        "the virtual tip tracks after contact loss (off by {after} m)"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Gains of 1000/s and a small circle at 1.5 Hz, near the arm's natural frequency, pressed and
/// sliding on the table.
fn aggressive(tank: bool) -> String {
    let text = scene_text("table1_c.toml")
        .edit(
            "target = { circle = { center = [-0.08, 0.464810], u = [1.0, 0.0], v = [0.0, -1.0], \
             radius = 0.08, frequency = 0.04, phase_deg = 0.0, t0 = 2.0 } }\ngain = 10.0",
            "target = { circle = { center = [-0.03, 0.464810], u = [1.0, 0.0], v = [0.0, -1.0], \
             radius = 0.03, frequency = 1.5, phase_deg = 0.0, t0 = 0.5 } }\ngain = 1000.0",
        )
        .edit(
            "lower = [10.0, -10.0, -10.0]\nupper = [10.0, 10.0, 10.0]",
            "lower = [10.0, -1000.0, -1000.0]\nupper = [10.0, 1000.0, 1000.0]",
        )
        .edit("enabled = true", &format!("enabled = {tank}"));
    with_duration(&text, 5.0)
}

#[test]
fn the_tank_keeps_an_aggressive_stack_passive_and_without_it_the_bound_breaks() {
    let dir = temp_dir("aggressive");
    // With the tank on the preset's robot too (within the lagging law's slack).
    let (scene, inv, stats) = run(&dir, "with_tank_lbr", &aggressive(true));
    check("aggressive, tank on, lbr robot", &scene, &inv, &stats, 5e-3);
    // The rest on the ideal robot, whose bound the tank guarantees exactly.
    let ideal = |text: String| with_preset(&text, "ideal");
    let (scene, inv, stats) = run(&dir, "with_tank", &ideal(aggressive(true)));
    check("aggressive, tank on", &scene, &inv, &stats, 5e-3);
    let bound = |scene: &Scene, i: usize, t: f64| {
        scene.spg.tank.initial[i] + scene.spg.tank.shuffle_power[i] * t
    };
    // Without the tank on the table's surface (lightly damped: ζ ≈ 0.05 for the LBR-IV's tool)
    // the pumped energy has nowhere to go: the arm runs away and the robot stops itself.
    let path = write_scene(&dir, "without_tank_surface.toml", &ideal(aggressive(false)));
    let err = Scene::load(&path)
        .and_then(|scene| runner::run(&scene, None, &mut [], |_, _| {}).map(|_| ()))
        .expect_err("without the tank the arm runs away on the table's surface");
    assert!(
        err.to_string().contains("joint_velocity_violation"),
        "{err}"
    );
    // On the engine's own contact (near-rigid, heavily damped) it does not run away but pours
    // energy into the joints past the tank's bound.
    let engine_contact = aggressive(false).edit("material = \"table\"", "friction = 0.3");
    let (scene_off, inv_off, stats_off) = run(&dir, "without_tank", &ideal(engine_contact));
    check(
        "aggressive, tank off",
        &scene_off,
        &inv_off,
        &stats_off,
        1e-2,
    );
    let exceeded: Vec<usize> = (0..7)
        .filter(|&i| stats_off.energy[i] > bound(&scene_off, i, stats_off.duration))
        .collect();
    // Near the arm's resonance the run is chaotic: how far the energy overshoots depends on
    // rounding (12.1 J against a bound of 2.75 J on joint 4 with the current level solver, more
    // than 5 times the bound with the one before it). What is tested is that it breaks the bound
    // on several joints, on one by a multiple of it.
    assert!(
        exceeded.len() >= 2
            && exceeded
                .iter()
                .any(|&i| stats_off.energy[i] > 3.0 * bound(&scene_off, i, stats_off.duration)),
        "without the tank the IFC pours in energy: {:?}",
        stats_off.energy
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_capsule_obstacle_blocks_the_tool_like_the_box() {
    let dir = temp_dir("capsule");
    // The box in the circle's way replaced by a capsule (r 3 cm) lying along x on the table.
    let text = scene_text("table1_a.toml").edit(
        "shape = \"box\"\nsize = [0.3, 0.06, 0.08]\nposition = [0.46, -0.16, 0.2568]",
        "shape = \"capsule\"\nradius = 0.03\nlength = 0.24\nposition = [0.46, -0.16, 0.2468]\nrpy_deg = [0.0, 90.0, 0.0]",
    );
    let text = with_duration(&text, 17.0);
    let (scene, inv, stats) = run(&dir, "capsule", &text);
    check("capsule", &scene, &inv, &stats, 5e-3);
    // The tip sphere (r 0.015, centre 1.5 cm below the capsule's axis) stops where it touches
    // the capsule's round side: its centre sqrt(0.045² − 0.015²) from the axis.
    let stop = -0.16 + (0.045f64.powi(2) - 0.015f64.powi(2)).sqrt();
    assert!(
        inv.min_tip_y >= stop - 2e-3,
        "the tip passed the capsule: {} vs {stop}",
        inv.min_tip_y
    );
    assert!(
        inv.min_tip_y < stop + 5e-3,
        "and reached it: {} vs {stop}",
        inv.min_tip_y
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
