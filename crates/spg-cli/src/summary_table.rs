//! A run's summary as the table `spg run` and `spg drive` print: one function per part of the
//! summary (the run, its tasks, the wrenches and contact, the tanks, the solving, the robot),
//! each appending its lines.

use std::fmt::Write as _;

use spg_core::SolverKind;
use spg_workbench::summary::{CONTACT_WINDOW, Summary};

/// The summary as a table.
pub fn format_summary(s: &Summary) -> String {
    let mut out = String::new();
    for part in [run, tasks, wrenches, tanks, solving, robot] {
        part(s, &mut out);
    }
    out
}

fn fmt_vec(v: &[f64], digits: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.digits$}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The run in one line, and the application's phases.
fn run(s: &Summary, out: &mut String) {
    let _ = writeln!(
        out,
        "scene {}: {:.1} s {} in {:.1} s ({:.1}x real time), {} SPG steps, {} fallbacks, {} held, {} relaxed",
        s.scene,
        s.duration,
        // A robot with a real-time cycle runs in its own (real) time.
        if s.cycle_p50.is_some() {
            "on the robot"
        } else {
            "simulated"
        },
        s.wall_seconds,
        s.real_time_factor,
        s.steps,
        s.fallbacks,
        s.held,
        s.relaxed
    );
    if s.phases.is_empty() {
        return;
    }
    let sequence: Vec<String> = s
        .phases
        .iter()
        .map(|p| {
            format!(
                "{} ({:.2}–{:.2} s{})",
                p.name,
                p.start,
                p.end,
                p.outcome
                    .as_ref()
                    .map_or(", cut by the run's end".to_string(), |o| format!(": {o}"))
            )
        })
        .collect();
    let _ = writeln!(
        out,
        "  phases: {}\n  outcome: {}",
        sequence.join(" → "),
        s.application_outcome
            .as_deref()
            .unwrap_or("none: the application had not ended")
    );
}

/// Each task's errors per row.
fn tasks(s: &Summary, out: &mut String) {
    let _ = writeln!(
        out,
        "  {:<14} {:<15} {:>5}  {:<34} max error per row",
        "task", "type", "level", "rms error per row"
    );
    for t in &s.tasks {
        let _ = writeln!(
            out,
            "  {:<14} {:<15} {:>5}  {:<34} {}{}",
            t.name,
            t.kind,
            t.level + 1,
            fmt_vec(&t.rms_error, 4),
            fmt_vec(&t.max_error, 4),
            if t.crossed_steps > 0 {
                format!("  (bounds crossed on {} steps)", t.crossed_steps)
            } else {
                String::new()
            }
        );
    }
}

/// The springs' torques, the estimate and its band, and the contact where it was measured.
fn wrenches(s: &Summary, out: &mut String) {
    let _ = writeln!(
        out,
        "  max |tau_s| (Nm)     {}",
        fmt_vec(&s.max_abs_tau_s, 2)
    );
    let _ = writeln!(out, "  max |h_s| (N, Nm)    {}", fmt_vec(&s.max_abs_h_s, 2));
    if s.max_h_s_band.iter().any(|b| *b > 0.0) {
        let _ = writeln!(
            out,
            "  h_s friction band    {}  (the robot's joint friction through J⁺ᵀ, largest)",
            fmt_vec(&s.max_h_s_band, 2)
        );
    }
    if !s.contact_measured {
        out.push_str(
            "  contact              not measured by this robot (h_s above is the SPG's estimate)\n",
        );
        return;
    }
    let _ = writeln!(
        out,
        "  max |contact| (N,Nm) {}",
        fmt_vec(&s.max_abs_contact, 2)
    );
    let _ = writeln!(
        out,
        "  peak contact         {:.2} N mean, {:.4} N·s over {:.0} ms ending at t = {:.3} s (step-size independent; the line above is per SPG period)",
        s.peak_contact_force,
        s.peak_contact_impulse,
        CONTACT_WINDOW * 1e3,
        s.peak_contact_time
    );
    for d in &s.touchdowns {
        let _ = writeln!(out, "  {}", d.describe());
    }
    if s.contact_seconds > 0.0 {
        let _ = writeln!(
            out,
            "  estimate vs contact  {:.2} N RMS; beyond its friction band by at most {} N (fx fy fz; ≤ 0: within)",
            s.estimate_error_rms,
            fmt_vec(&s.estimate_beyond_band_max, 2)
        );
    }
}

/// The energy tanks, and what the robot's IFC delivered.
fn tanks(s: &Summary, out: &mut String) {
    let _ = writeln!(
        out,
        "  min tank energy (J)  {}",
        fmt_vec(&s.min_tank_energy, 3)
    );
    let limited: Vec<String> = s.tank_limited_steps.iter().map(|k| k.to_string()).collect();
    let _ = writeln!(out, "  tank-limited steps   {}", limited.join(" "));
    let _ = writeln!(
        out,
        "  tank < 1 % (s)       {}",
        fmt_vec(&s.tank_low_seconds, 2)
    );
    if !s.ifc_energy.is_empty() {
        let _ = writeln!(out, "  IFC energy (J)       {}", fmt_vec(&s.ifc_energy, 3));
    }
}

/// The SPG's start and steps, its level solver, the contact's depth and chatter.
fn solving(s: &Summary, out: &mut String) {
    let _ = writeln!(
        out,
        "  start-up {:.1} ms (building the SPG, the robot's start), first SPG step {:.0} us",
        s.startup_seconds * 1e3,
        s.first_step * 1e6,
    );
    let _ = writeln!(
        out,
        "  SPG step ({}) after the first: p50 {:.0} us, p99 {:.0} us, max {:.0} us; of it QP: p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        s.solver,
        s.step_p50 * 1e6,
        s.step_p99 * 1e6,
        s.step_max * 1e6,
        s.qp_p50 * 1e6,
        s.qp_p99 * 1e6,
        s.qp_max * 1e6,
    );
    if s.solver == SolverKind::ActiveSet.name() {
        let _ = writeln!(
            out,
            "  active set: {:.1} % of level solves hot-started, at most {} iterations, {} handed to Clarabel{}",
            100.0 * s.hot_start_fraction,
            s.active_set_max_iterations,
            s.clarabel_fallbacks,
            if s.clarabel_fallback_reasons.is_empty() {
                String::new()
            } else {
                format!(" ({:?})", s.clarabel_fallback_reasons)
            }
        );
    }
    let _ = writeln!(
        out,
        "  max penetration {:.2} mm; output {} bytes",
        s.max_penetration * 1e3,
        s.output_bytes
    );
    if let (Some(held), Some(lost)) = (s.contact_held_steps, s.contact_lost_steps)
        && held > 0
    {
        let _ = writeln!(
            out,
            "  contact chatter: the tool touched nothing on {lost} of the {held} physics steps \
             inside periods that began and ended in contact"
        );
    }
    if let Some(p) = &s.first_problem {
        let _ = writeln!(out, "  first problem: {p}");
    }
}

/// The robot's own loop: its cycle, its states' period and freshness, its errors.
fn robot(s: &Summary, out: &mut String) {
    if let (Some(p50), Some(p99), Some(max), Some(over)) =
        (s.cycle_p50, s.cycle_p99, s.cycle_max, s.cycle_overruns)
    {
        let _ = writeln!(
            out,
            "  robot cycle ({}): p50 {:.0} us, p99 {:.0} us, max {:.0} us; {over} overruns",
            s.cycle_timed.as_deref().unwrap_or("controller + IFC law"),
            p50 * 1e6,
            p99 * 1e6,
            max * 1e6
        );
    }
    if let Some(period) = s.robot_state_period {
        let _ = writeln!(
            out,
            "  robot's joint states every {:.2} ms{}",
            period * 1e3,
            if s.at_robot_rate {
                ": the SPG ran at that period (--at-robot-rate)"
            } else {
                ""
            }
        );
    }
    if let Some(stale) = s.stale_periods {
        let _ = write!(
            out,
            "  periods without a fresh joint state: {stale} of {}",
            s.steps as u64 + stale
        );
        if let Some(late) = s.late_states {
            let _ = write!(
                out,
                " ({late} late joint states; the SPG stepped over the periods they let pass, its \
                 time the robot's)"
            );
        }
        out.push('\n');
    }
    if let Some(rate) = s.command_success_rate {
        let _ = writeln!(out, "  command success rate {rate:.3}");
    }
    if s.dropped_samples > 0 {
        let _ = writeln!(
            out,
            "  {} samples not observed (the recorder fell behind the robot)",
            s.dropped_samples
        );
    }
    if let Some(e) = &s.robot_error {
        let _ = writeln!(out, "  robot error: {e}");
    }
}
