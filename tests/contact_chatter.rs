//! Contact forces a user can trust, on two arms.
//!
//! - No step-rate chatter: while the SPG presses the tool on the table and slides it, the tool
//!   stays in contact on every physics step — on the LBR-IV (Table I c) and on the FR3
//!   (`scenes/fr3/press_circle.toml`), at the scenes' stepping and at 0.5 ms physics steps
//!   (counted with the readout's `steps` and `tool_contact_steps`, which see every physics step
//!   however rarely the SPG samples).
//! - On the FR3, pressing and sliding in both directions of the circle at both physics steps, the
//!   period-mean contact force is the static estimate h_s less the damper's share J⁺ᵀ D q̇ — on
//!   the ideal robot to a twentieth of a newton; on the `franka` preset's robot within the force
//!   its residual joint friction can hide in the estimate (`J⁺ᵀ τ_f` with `|τ_f,i|` up to the
//!   joint's dry friction), which is how much friction enters h_s there.
//! - Both on the ideal robots and on their presets (the scenes' own); the chatter the detector is
//!   shown to see is the ideal FR3's.

mod common;

use common::*;
use spg_workbench::runner::{self, Observer, Sample};
use spg_workbench::scene::Scene;
use spg_workbench::summary::SummaryObserver;

/// Physics steps of the sliding phase, and those after which the tool touched nothing, counted
/// over the SPG periods in which the SPG pressed (its static estimate's normal force above
/// `pressing` N) after `from` seconds.
struct Chatter {
    from: f64,
    pressing: f64,
    /// The table normal in base axes the estimate is read along (the force the tool exerts).
    normal: [f64; 3],
    last: Option<(u64, u64)>,
    steps: u64,
    out_of_contact: u64,
    pressed_periods: usize,
    /// The run summary's own count: physics steps without contact inside the periods that
    /// began and ended in contact, of those periods' steps.
    summary_lost: u64,
    summary_held: u64,
}

impl Observer for Chatter {
    fn observe(&mut self, s: &Sample<'_>) {
        let now = (readout(s).steps, readout(s).tool_contact_steps);
        let pressing: f64 = (0..3).map(|i| s.h_s[i] * self.normal[i]).sum();
        if let Some((steps, touching)) = self.last
            && s.t >= self.from
            && pressing > self.pressing
        {
            let period = now.0 - steps;
            self.steps += period;
            self.out_of_contact += period - (now.1 - touching);
            self.pressed_periods += 1;
        }
        self.last = Some(now);
    }
}

fn chatter(scene_file: &str, duration: f64, physics_dt: Option<f64>) -> Chatter {
    chatter_with(scene_file, duration, physics_dt, true, None)
}

/// [`chatter`] on the ideal robot rather than the scene's preset.
fn chatter_ideal(scene_file: &str, duration: f64) -> Chatter {
    chatter_with(scene_file, duration, None, true, Some("ideal"))
}

/// The FR3 press with its table on the engine's own contact instead of its surface.
const ENGINE_CONTACT_PRESS: &str = "fr3/press_circle.toml, the engine contact";

/// [`chatter`] with friction solved in both contact-solver passes or (`false`) in the relax pass
/// only.
fn chatter_with(
    scene_file: &str,
    duration: f64,
    physics_dt: Option<f64>,
    friction_in_bias_pass: bool,
    preset: Option<&str>,
) -> Chatter {
    let dir = temp_dir(&format!(
        "chatter-{}-{}-{friction_in_bias_pass}-{}",
        scene_file.replace('/', "-"),
        physics_dt.map_or(0.0, |d| d * 1e4),
        preset.unwrap_or("scene")
    ));
    let mut text = if scene_file == ENGINE_CONTACT_PRESS {
        scene_text("fr3/press_circle.toml").edit("material = \"table\"", "friction = 0.3")
    } else {
        scene_text(scene_file)
    };
    text = with_duration(&text, duration);
    if let Some(dt) = physics_dt {
        text = with_physics_dt(&text, dt);
    }
    if let Some(p) = preset {
        text = with_preset(&text, p);
    }
    let path = write_scene(&dir, "scene.toml", &text);
    let mut scene = Scene::load(&path).unwrap();
    scene.sim.friction_in_bias_pass = friction_in_bias_pass;
    let mut observer = Chatter {
        from: 3.0,
        pressing: 5.0,
        normal: [0.0, 0.0, -1.0],
        last: None,
        steps: 0,
        out_of_contact: 0,
        pressed_periods: 0,
        summary_lost: 0,
        summary_held: 0,
    };
    let mut summary = SummaryObserver::new(scene.spg.dt, &scene.spg.tank.initial);
    let stats = runner::run(&scene, None, &mut [&mut observer, &mut summary], |_, _| {}).unwrap();
    let s = summary.finish(&scene.name, scene.spg.solver.kind, &stats, 0);
    observer.summary_lost = s.contact_lost_steps.expect("a simulated robot counts them");
    observer.summary_held = s.contact_held_steps.expect("a simulated robot counts them");
    std::fs::remove_dir_all(&dir).unwrap();
    eprintln!(
        "{scene_file} (physics dt {physics_dt:?}, friction in the bias pass: \
         {friction_in_bias_pass}): {} of {} physics steps out of contact over {} pressed SPG \
         periods",
        observer.out_of_contact, observer.steps, observer.pressed_periods
    );
    observer
}

fn check(c: &Chatter, what: &str) {
    // Pressing and sliding for most of the run: the count covers real contact.
    assert!(
        c.pressed_periods > 1000,
        "{what}: {} periods",
        c.pressed_periods
    );
    assert_eq!(
        c.out_of_contact, 0,
        "{what}: {} of {} physics steps out of contact while pressing",
        c.out_of_contact, c.steps
    );
    // The summary's count agrees, over as many steps as the detector saw at least: none lost
    // but at the touchdown, which the summary counts too (the whole run) and the detector does
    // not (from 3 s on): on the table's lightly damped surface (ζ ≈ 0.06 for the FR3's tool) the
    // tool may rebound off it for a step, as the law says it does.
    assert!(
        c.summary_lost <= 2,
        "{what}: the summary counts chatter ({} steps)",
        c.summary_lost
    );
    assert!(
        c.summary_held >= c.steps,
        "{what}: {} < {}",
        c.summary_held,
        c.steps
    );
}

#[test]
fn the_lbr4_stays_in_contact_while_sliding() {
    check(&chatter("table1_c.toml", 10.0, None), "LBR-IV");
}

#[test]
fn the_ideal_lbr4_stays_in_contact_while_sliding_at_half_millisecond_steps() {
    check(
        // On the ideal robot (at half the lbr preset's 1/3000 s step, its tool leaves the table
        // on 69 of 42 000 physics steps: not yet explained, see tests/README.md).
        &chatter_with("table1_c.toml", 10.0, Some(0.0005), true, Some("ideal")),
        "ideal LBR-IV, 0.5 ms",
    );
}

#[test]
fn the_ideal_robots_stay_in_contact_while_sliding() {
    check(&chatter_ideal("table1_c.toml", 10.0), "ideal LBR-IV");
    check(&chatter_ideal("fr3/press_circle.toml", 22.0), "ideal FR3");
}

#[test]
fn the_fr3_stays_in_contact_while_sliding() {
    check(&chatter("fr3/press_circle.toml", 22.0, None), "FR3");
}

#[test]
fn the_fr3_stays_in_contact_while_sliding_at_half_millisecond_steps() {
    check(
        &chatter("fr3/press_circle.toml", 22.0, Some(0.0005)),
        "FR3, 0.5 ms",
    );
}

/// The detector sees the chatter it is there for: with friction solved in the relax pass only
/// (rapier's default), the FR3's tool leaves the table on many physics steps while sliding.
#[test]
fn the_detector_sees_the_fr3_chatter_with_relax_pass_friction() {
    // On the engine's own contact, where the chatter was (on the table's surface the tool stays
    // in contact with relax-pass friction as well: 0 of 19 000 steps out).
    let c = chatter_with(ENGINE_CONTACT_PRESS, 22.0, None, false, Some("ideal"));
    assert!(
        c.out_of_contact >= 20,
        "{} of {} physics steps out of contact",
        c.out_of_contact,
        c.steps
    );
    // And so does the run's summary (`contact_lost_steps`), which every run reports.
    assert!(
        c.summary_lost >= 20,
        "the summary: {} of {}",
        c.summary_lost,
        c.summary_held
    );
    eprintln!(
        "relax-pass friction: the detector {} of {}, the summary {} of {} physics steps",
        c.out_of_contact, c.steps, c.summary_lost, c.summary_held
    );
}

/// The mean over the sliding phase of |f − (h_s − J⁺ᵀ D q̇)| (N): the period-mean contact force
/// `f` the tool exerts against the static estimate with the damper's torque taken out of it —
/// what h_s leaves out by definition (`τ = K(q_v − q) − D q̇` is what the joints exert; h_s maps
/// the spring part alone). Also the largest normal-force gap, and the mean normal force.
struct Estimate {
    model: spg_robot::RobotModel,
    data: spg_robot::RobotData,
    jacobian: spg_robot::Jacobian,
    damping: Vec<f64>,
    /// The joints' dry friction (N m; empty on the ideal robot).
    coulomb: Vec<f64>,
    from: f64,
    samples: usize,
    sum_gap: f64,
    max_normal_gap: f64,
    sum_normal: f64,
    /// The samples' times and period-mean normal forces (N).
    times: Vec<f64>,
    normal: Vec<f64>,
    /// The largest force the joints' dry friction can put into the estimate, over the samples,
    /// and the largest amount by which a sample's gap exceeded its own such bound.
    max_friction_bound: f64,
    max_excess: f64,
}

impl Observer for Estimate {
    fn observe(&mut self, s: &Sample<'_>) {
        if s.t < self.from {
            return;
        }
        let q = &readout(s).q;
        spg_robot::forward_kinematics(&self.model, &mut self.data, q).unwrap();
        spg_robot::frame_jacobian(
            &self.model,
            &self.data,
            self.model.tip_frame(),
            &mut self.jacobian,
        )
        .unwrap();
        let damper = nalgebra::DVector::from_iterator(
            q.len(),
            (0..q.len()).map(|i| self.damping[i] * readout(s).qdot[i]),
        );
        let pinv = self.jacobian.transpose().pseudo_inverse(1e-9).unwrap();
        let wrench = &pinv * damper;
        let expected: Vec<f64> = (0..3).map(|i| s.h_s[i] - wrench[i]).collect();
        let gap = (0..3)
            .map(|i| (s.contact[i] - expected[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let friction_bound = friction_force_bound(&pinv, &self.coulomb, None);
        self.max_friction_bound = self.max_friction_bound.max(friction_bound);
        self.max_excess = self.max_excess.max(gap - friction_bound);
        self.samples += 1;
        self.sum_gap += gap;
        self.max_normal_gap = self.max_normal_gap.max((s.contact[2] - expected[2]).abs());
        self.sum_normal += -s.contact[2];
        self.times.push(s.t);
        self.normal.push(-s.contact[2]);
    }
}

/// Measured (both directions, 1 ms and 0.5 ms physics steps): mean gap 0.049–0.052 N, largest
/// normal gap 0.035–0.061 N. What is left is the arm's own dynamics (h_s is static) and the
/// half-period between a period's mean and the sample after it; the bounds leave four times the
/// measured room for a change of platform.
const GAP_MEAN: f64 = 0.2;
const GAP_MAX: f64 = 0.25;

fn estimate(direction: f64, physics_dt: f64, preset: &str) -> Estimate {
    let dir = temp_dir(&format!(
        "estimate-{direction}-{}-{preset}",
        physics_dt * 1e4
    ));
    let text = scene_text("fr3/press_circle.toml")
        .edit("v = [0.0, -1.0]", &format!("v = [0.0, {:.1}]", -direction));
    let text = with_preset(&with_physics_dt(&text, physics_dt), preset);
    let scene = Scene::load(write_scene(&dir, "scene.toml", &text)).unwrap();
    let model = scene.model.clone();
    let mut observer = Estimate {
        data: spg_robot::RobotData::new(&model),
        jacobian: spg_robot::Jacobian::zeros(model.dof()),
        model,
        damping: scene.spg.damping.clone(),
        coulomb: scene.sim.ifc.coulomb.clone(),
        max_friction_bound: 0.0,
        max_excess: f64::NEG_INFINITY,
        from: 3.0,
        samples: 0,
        sum_gap: 0.0,
        max_normal_gap: 0.0,
        sum_normal: 0.0,
        times: Vec::new(),
        normal: Vec::new(),
    };
    runner::run(&scene, None, &mut [&mut observer], |_, _| {}).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    eprintln!(
        "FR3, circle direction {direction}, physics dt {physics_dt}: mean |f − (h_s − J⁺ᵀDq̇)| \
         {:.3} N, largest normal gap {:.3} N, mean normal force {:.3} N over {} samples",
        observer.sum_gap / observer.samples as f64,
        observer.max_normal_gap,
        observer.sum_normal / observer.samples as f64,
        observer.samples
    );
    observer
}

#[test]
fn the_fr3_period_mean_contact_force_is_the_static_estimate_less_the_damper() {
    for direction in [1.0, -1.0] {
        for physics_dt in [0.001, 0.0005] {
            let e = estimate(direction, physics_dt, "ideal");
            let what = format!("ideal FR3, direction {direction}, physics dt {physics_dt}");
            let n = e.samples as f64;
            assert!(e.samples > 9000, "{what}");
            // Pressing 10 N: the wrench task holds h_s's normal row at 10 N.
            assert!(
                (e.sum_normal / n - 10.0).abs() < 0.5,
                "{what}: mean normal force"
            );
            assert!(
                e.sum_gap / n < GAP_MEAN,
                "{what}: mean gap {}",
                e.sum_gap / n
            );
            assert!(
                e.max_normal_gap < GAP_MAX,
                "{what}: normal gap {}",
                e.max_normal_gap
            );
        }
    }
}

/// On the `franka` preset's robot the joints' residual friction enters the estimate: every
/// sample's gap stays within the force that friction can hide in it (plus the ideal robot's
/// room, [`GAP_MAX`]), and the gap is far larger than on the ideal robot.
#[test]
fn on_the_franka_preset_joint_friction_enters_the_estimate_within_its_bound() {
    for direction in [1.0, -1.0] {
        let e = estimate(direction, 0.001, "franka");
        let what = format!("franka FR3, direction {direction}");
        let n = e.samples as f64;
        eprintln!(
            "{what}: mean gap {:.3} N, largest normal gap {:.3} N, friction can hide up to {:.3} \
             N, largest excess over it {:.3} N",
            e.sum_gap / n,
            e.max_normal_gap,
            e.max_friction_bound,
            e.max_excess
        );
        assert!(e.samples > 9000, "{what}");
        assert!(
            (e.sum_normal / n - 10.0).abs() < e.max_friction_bound,
            "{what}: mean normal force {}",
            e.sum_normal / n
        );
        assert!(e.max_excess < GAP_MAX, "{what}: excess {}", e.max_excess);
        // The true normal force holds inside every half second of the slide (the robot's
        // friction and delayed law make no stick-slip of it).
        let end = *e.times.last().unwrap();
        let (std, at) = worst_window_std(&e.times, &e.normal, e.from, end, 0.5);
        eprintln!(
            "{what}: normal force std at most {std:.3} N inside 0.5 s windows (at {at:.1} s)"
        );
        assert!(
            std <= SLIDE_STD_BOUND_N,
            "{what}: normal force std {std:.2} N inside [{at:.1}, {:.1}) s",
            at + 0.5
        );
        assert!(
            e.sum_gap / n > 2.0 * GAP_MEAN,
            "{what}: friction shows in the gap"
        );
    }
}
