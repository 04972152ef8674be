//! `spg drive`: a scene on a real robot — a Franka arm over FCI (`--robot franka://HOST[:PORT]`)
//! or any robot on ROS 2 (`--robot ros2://DOMAIN/NAMESPACE?…`, its joint states in, the
//! set-point out, over DDS). The scene is checked against the robot before anything moves; the
//! arm is brought to the scene's `q0` with a bounded-velocity joint move; then the scene runs in
//! the robot's time — the SPG stepped in the robot's 1 kHz callback, or on each joint state
//! that starts a period — the recorder and the summary fed from another thread. Outputs as
//! `spg run`'s; a run cut short (Ctrl-C, or a robot error) writes what it recorded as
//! `<scene>.interrupted.*` and leaves the last complete outputs alone.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use spg_franka::{CYCLE, Franka, FrankaOptions, JOINTS, Mode, Stall};
use spg_ifc::{IfcRobot, RobotError};
use spg_ros2::{Ros2Options, Ros2Robot};

use crate::interrupt::{INTERRUPTED_EXIT_CODE, STOP};
use crate::summary_table::format_summary;
use spg_workbench::deferred;
use spg_workbench::output::{Staged, final_path, finish_recording, write_summary};
use spg_workbench::record::RunRecorder;
use spg_workbench::ros2_view::Ros2View;
use spg_workbench::runner::{self, Observer};
use spg_workbench::scene::Scene;
use spg_workbench::summary::SummaryObserver;

/// Arguments of `spg drive`.
#[derive(Debug, clap::Args)]
pub struct DriveArgs {
    /// The scene (its robot must be the robot driven: its joints, limits that hold its state).
    pub scene: PathBuf,
    /// The robot: `franka://HOST[:PORT]` (FCI, port 1337 by default) or
    /// `ros2://DOMAIN/NAMESPACE?key=value&…` (ROS 2 over DDS; keys in
    /// `crates/spg-ros2/README.md`).
    #[arg(long)]
    pub robot: String,
    /// A Franka's IFC: `torque` (τ = K(q_v − q) − D q̇ in the robot's callback with the
    /// scene's K and D) or `position` (q_v as the robot's joint-position command).
    #[arg(long, default_value = "torque")]
    pub mode: String,
    /// Output folder (default: the scene's `run.output`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run this long instead of the scene's duration (s).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Connect, check and print the plan, without moving the robot or writing anything.
    #[arg(long)]
    pub dry_run: bool,
    /// The fastest joint's peak velocity on the move to `q0` (rad/s).
    #[arg(long, default_value_t = 0.3)]
    pub move_velocity: f64,
    /// Prepare the loop's thread for real time before the motion: lock the process's memory,
    /// pre-fault the stack, pin it to `--cpu`, put it on SCHED_FIFO; what the system refuses is
    /// a warning, and the run goes on without it.
    #[arg(long)]
    pub realtime: bool,
    /// The core the loop's thread is pinned to (with `--realtime`).
    #[arg(long, requires = "realtime", value_name = "CPU")]
    pub cpu: Option<usize>,
    /// Refuse to run when the stack's worst-case step, measured on this machine before
    /// connecting, exceeds this budget (`500us`, `0.5ms` or seconds); without it, a bound above
    /// the robot's cycle (FCI's 1 kHz; on ROS 2 the SPG's period) is stated, not refused.
    #[arg(long, value_name = "TIME", value_parser = parse_budget)]
    pub step_budget: Option<f64>,
    /// On a ROS 2 robot whose joint states come slower than the scene's SPG period: run the SPG
    /// at the robot's measured state period instead of refusing (the scene checked again at
    /// that period; the summary says so).
    #[arg(long)]
    pub at_robot_rate: bool,
    /// If the robot is stopped by a reflex, clear it with its automatic error recovery before
    /// moving (without, a stopped robot is an error).
    #[arg(long)]
    pub recover: bool,
    /// Do not write a recording.
    #[arg(long)]
    pub no_record: bool,
    /// Print only the summary.
    #[arg(long)]
    pub quiet: bool,
    /// Test only: make the callback sleep once, at cycle N for MS milliseconds (`N:MS`), as a
    /// client that misses cycles does.
    #[arg(long, hide = true)]
    pub test_stall: Option<String>,
}

/// A time budget: a number of seconds, or one with the unit `s`, `ms` or `us` (`µs`).
fn parse_budget(text: &str) -> Result<f64, String> {
    let t = text.trim();
    let (number, scale) = if let Some(v) = t.strip_suffix("us").or(t.strip_suffix("µs")) {
        (v, 1e-6)
    } else if let Some(v) = t.strip_suffix("ms") {
        (v, 1e-3)
    } else {
        (t.strip_suffix('s').unwrap_or(t), 1.0)
    };
    match number.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v * scale),
        _ => Err(format!(
            "expected a positive time such as 500us, 0.5ms or 0.0005, got '{text}'"
        )),
    }
}

/// The robot of a `--robot` address.
fn franka_address(robot: &str) -> Result<String> {
    let Some(address) = robot.strip_prefix("franka://") else {
        bail!("--robot {robot}: expected franka://HOST[:PORT]");
    };
    let address = address.trim_end_matches('/');
    if address.is_empty() {
        bail!("--robot {robot}: no host");
    }
    Ok(address.to_string())
}

fn joints<const N: usize>(scene: &Scene, what: &str, v: &[f64]) -> Result<[f64; N]> {
    <[f64; N]>::try_from(v).map_err(|_| {
        anyhow::anyhow!(
            "{}: {what} has {} values, the arm {N} joints",
            scene.path.display(),
            v.len()
        )
    })
}

/// Checks the scene against the robot's reported joint state: every joint inside the scene's
/// URDF limits (a robot outside them is not the scene's robot, or is in a pose the scene
/// cannot start from).
fn check_state(scene: &Scene, robot: &str, q: &[f64]) -> Result<(), RobotError> {
    for (i, (j, q)) in scene.model.joints().iter().zip(q).enumerate() {
        let margin = 1e-3;
        if *q < j.limits.lower - margin || *q > j.limits.upper + margin {
            return Err(RobotError::Mismatch {
                robot: robot.to_string(),
                what: format!("joint {} ({}) position", i + 1, j.name),
                expected: format!("within [{:.4}, {:.4}] rad", j.limits.lower, j.limits.upper),
                found: format!("{q:.4} rad"),
            });
        }
    }
    Ok(())
}

/// The robot a `--robot` address names.
enum Address {
    Franka(String),
    Ros2(Box<Ros2Options>),
}

fn address(robot: &str) -> Result<Address> {
    if robot.starts_with("ros2://") {
        return Ok(Address::Ros2(Box::new(Ros2Options::parse(robot)?)));
    }
    if !robot.starts_with("franka://") {
        bail!("--robot {robot}: expected franka://HOST[:PORT] or ros2://DOMAIN/NAMESPACE?…");
    }
    Ok(Address::Franka(franka_address(robot)?))
}

/// Before the move to q0: Ctrl-C caught from here on (it ends the run, keeping its record), and
/// the move said.
fn about_to_move(args: &DriveArgs, robot: &str, distance: f64) {
    crate::interrupt::install_interrupt_handler();
    if !args.quiet {
        println!(
            "{robot}: moving to q0 ({distance:.3} rad at most, {} rad/s peak)",
            args.move_velocity
        );
    }
}

/// The largest joint change between two configurations (rad).
fn largest_change(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max)
}

/// Runs `spg drive`.
pub fn run(args: &DriveArgs) -> Result<()> {
    let scene = Scene::load(&args.scene)?;
    // The scene's model of the robot's own law (its preset): unstable joints said before anything
    // moves.
    eprint!("{}", super::check::ifc_report(&scene));
    let robot = address(&args.robot)?;
    if let Address::Ros2(_) = robot {
        for (given, flag) in [
            (args.mode != "torque", "--mode"),
            (args.recover, "--recover"),
            (args.test_stall.is_some(), "--test-stall"),
        ] {
            if given {
                bail!("{flag}: a franka:// option; a ROS 2 robot's controller is its own");
            }
        }
    }
    let mode = match args.mode.as_str() {
        "torque" => Mode::Torque,
        "position" => Mode::JointPosition,
        other => bail!("--mode {other}: expected torque or position"),
    };
    if let Some(d) = args.duration {
        anyhow::ensure!(
            d.is_finite() && d > 0.0,
            "--duration: must be positive, got {d}"
        );
    }
    anyhow::ensure!(
        args.move_velocity.is_finite() && args.move_velocity > 0.0,
        "--move-velocity: must be positive, got {}",
        args.move_velocity
    );
    // The stack's worst case against the robot's cycle and the user's budget, before
    // connecting; the generator measured gives the observers' sample layout.
    let cycle = match robot {
        Address::Franka(_) => CYCLE,
        // A ROS 2 robot's states start the periods: the SPG's period is the cycle.
        Address::Ros2(_) => scene.spg.dt,
    };
    let mut probe = scene.spg_generator()?;
    let bound = spg_workbench::step_bound::measure_on(&scene, &mut probe).for_robot_cycle(cycle);
    if !args.quiet {
        print!("{}", bound.describe());
    }
    let cycle_name = match robot {
        Address::Franka(_) => "the robot's 1 kHz cycle".to_string(),
        Address::Ros2(_) => format!("the SPG's period of {:.3} ms", cycle * 1e3),
    };
    if let Some(budget) = args.step_budget
        && let Some(why) = bound.over(budget, "--step-budget")
    {
        bail!("{}: refused: {why}", scene.path.display());
    }
    // What the steps cost here: the bound is a worst case that no step may reach; a warning is
    // for steps that will miss cycles.
    match spg_workbench::step_bound::dry_run(&scene) {
        Ok(dry) => {
            if !args.quiet {
                print!("{}", dry.describe(cycle));
            }
            if let Some(warning) = dry.misses(cycle, &cycle_name) {
                eprintln!("warning: {warning}");
            } else if args.step_budget.is_none()
                && !args.quiet
                && let Some(why) = bound.over(cycle, &cycle_name)
            {
                println!(
                    "  note: {why}; the steps measured above stay within it (--step-budget \
                     refuses such a stack)"
                );
            }
        }
        // The simulated robot is the scene's, not the robot driven: a scene it cannot run is
        // no reason to refuse the robot.
        Err(e) => eprintln!("warning: no dry run of the steps on the simulated robot: {e}"),
    }
    let template = probe.report().clone();
    match robot {
        Address::Franka(address) => drive_franka(args, &scene, &address, mode, &template),
        Address::Ros2(options) => drive_ros2(args, &scene, &options, &template),
    }
}

/// A Franka over FCI: connect, check, move to q0, run.
fn drive_franka(
    args: &DriveArgs,
    scene: &Scene,
    address: &str,
    mode: Mode,
    template: &spg_core::StepReport,
) -> Result<()> {
    // The scene against the arm, before connecting: its joint count and its numbers.
    let n = scene.model.dof();
    if n != JOINTS {
        return Err(RobotError::Mismatch {
            robot: format!("franka://{address}"),
            what: "joints".into(),
            expected: format!("{n} (robot.urdf of {})", scene.path.display()),
            found: JOINTS.to_string(),
        }
        .into());
    }
    let stall = match &args.test_stall {
        None => None,
        Some(s) => {
            let (cycle, ms) = s
                .split_once(':')
                .and_then(|(c, m)| Some((c.parse().ok()?, m.parse().ok()?)))
                .with_context(|| format!("--test-stall {s}: expected CYCLE:MS"))?;
            Some(Stall {
                cycle,
                duration: Duration::from_millis(ms),
            })
        }
    };
    let options = FrankaOptions {
        address: address.to_string(),
        mode,
        stiffness: joints(scene, "robot.stiffness", &scene.sim.stiffness)?,
        damping: joints(scene, "the robot's damping", &scene.sim.damping)?,
        torque_limit: joints(
            scene,
            "the URDF's effort limits",
            &scene
                .model
                .joints()
                .iter()
                .map(|j| j.limits.effort)
                .collect::<Vec<_>>(),
        )?,
        // The robot's client library would refuse to run where SCHED_FIFO is refused; the
        // loop's thread is prepared here instead (`--realtime`), each refusal a warning.
        realtime: false,
        stall,
    };
    let mut robot = Franka::connect(options)?;
    let (q, _) = robot.read()?;
    if !args.dry_run {
        robot.ensure_ready(args.recover)?;
    }
    check_state(scene, &robot.describe(), &q)?;
    let q0 = &scene.file.robot.q0;
    let distance = largest_change(q0, &q);
    if args.dry_run {
        let ready = match robot.ensure_ready(false) {
            Ok(()) => "ready".to_string(),
            Err(e) => e.to_string(),
        };
        println!("dry run: {}: {ready}", robot.describe());
        println!(
            "dry run: {} ({} mode), {} joints; the arm is at q = {q:.4?}\n  would move to q0 = \
             {q0:.4?} (largest joint change {distance:.3} rad, at most {} rad/s), then run {} \
             for {:.1} s; nothing moved, nothing written",
            robot.describe(),
            args.mode,
            JOINTS,
            args.move_velocity,
            scene.name,
            args.duration.unwrap_or(scene.file.run.duration)
        );
        return Ok(());
    }
    about_to_move(args, &robot.describe(), distance);
    robot.move_to(q0, args.move_velocity)?;
    drive(args, scene, &mut robot, template, None, None)
}

/// A robot on ROS 2: join its domain, wait for its joint states, check them, move to q0, run.
fn drive_ros2(
    args: &DriveArgs,
    scene: &Scene,
    options: &Ros2Options,
    template: &spg_core::StepReport,
) -> Result<()> {
    let joints: Vec<String> = scene
        .model
        .joints()
        .iter()
        .map(|j| j.name.clone())
        .collect();
    let mut robot = Ros2Robot::connect(options, &joints, &scene.sim.stiffness, &scene.sim.damping)?;
    let q = robot.first_state()?;
    check_state(scene, &robot.describe(), &q)?;
    // The robot's clock against the SPG's, before anything moves.
    let measured = robot.state_period(RATE_STATES)?;
    let rescaled = at_robot_rate(args, scene, &robot.describe(), &measured)?;
    let scene = rescaled.as_ref().unwrap_or(scene);
    let q0 = &scene.file.robot.q0;
    let distance = largest_change(q0, &q);
    if args.dry_run {
        println!(
            "dry run: {}: joint states on {}{}; the arm is at q = {q:.4?}\n  would move to q0 = \
             {q0:.4?} (largest joint change {distance:.3} rad, at most {} rad/s), then run {} \
             for {:.1} s, commands on {}; nothing moved, nothing written",
            robot.describe(),
            options.joint_states,
            if robot.velocities_estimated() {
                " (no velocities: estimated)"
            } else {
                ""
            },
            args.move_velocity,
            scene.name,
            args.duration.unwrap_or(scene.file.run.duration),
            options.command,
        );
        return Ok(());
    }
    about_to_move(args, &robot.describe(), distance);
    robot.move_to(q0, args.move_velocity)?;
    let tasks: Vec<String> = template.tasks.iter().map(|t| t.name.clone()).collect();
    let mut view = if options.view {
        Some(Ros2View::open(options, scene, &tasks)?)
    } else {
        None
    };
    let ran = drive(
        args,
        scene,
        &mut robot,
        template,
        view.as_mut().map(|v| v as &mut (dyn Observer + Send)),
        Some(RobotClock {
            state_period: measured.period,
            at_robot_rate: rescaled.is_some(),
        }),
    );
    if let Some(failures) = view.as_ref().map(Ros2View::failures)
        && failures > 0
    {
        eprintln!(
            "warning: the SPG's view: the middleware refused some topic's sample on {failures} \
             steps"
        );
    }
    ran
}

/// The robot's clock as measured before the run.
#[derive(Clone, Copy, Debug)]
struct RobotClock {
    /// Its joint states' period (s).
    state_period: f64,
    /// Whether the SPG runs at it (`--at-robot-rate`) rather than at the scene's period.
    at_robot_rate: bool,
}

/// Joint states measured for their rate before the robot moves (0.2 s at 100 Hz).
const RATE_STATES: usize = 21;

/// A robot whose states come this much slower than the SPG's period is slower than the SPG:
/// each state would start a period of the scene's time while more of the robot's passed.
const SLOWER: f64 = 1.25;

/// The robot's state period against the scene's SPG period, said in the plan: a robot slower
/// than the SPG is refused, or with `--at-robot-rate` the scene is checked again at the robot's
/// period and returned to run at it.
fn at_robot_rate(
    args: &DriveArgs,
    scene: &Scene,
    robot: &str,
    measured: &spg_ifc::rate::StatePeriod,
) -> Result<Option<Scene>> {
    let dt = scene.spg.dt;
    let ms = |s: f64| s * 1e3;
    if !args.quiet {
        println!(
            "{robot}: joint states every {:.2} ms ({:.0} Hz, jitter {:.2} ms over {} states); \
             the SPG's period {:.2} ms ({:.0} Hz)",
            ms(measured.period),
            measured.rate(),
            ms(measured.jitter),
            measured.states,
            ms(dt),
            1.0 / dt
        );
    }
    if measured.period <= SLOWER * dt {
        return Ok(None);
    }
    if !args.at_robot_rate {
        bail!(
            "{robot}: refused: its joint states come every {:.2} ms ({:.0} Hz), slower than the \
             SPG's period of {:.2} ms ({:.0} Hz) in {}: each state would start one SPG period, \
             and the scene would run {:.1} times slower than written. Set spg.dt to at least \
             {:.4} s in the scene, or publish the joint states faster (joint_state_broadcaster's \
             publish_rate), or pass --at-robot-rate to run the SPG at the robot's period",
            ms(measured.period),
            measured.rate(),
            ms(dt),
            1.0 / dt,
            scene.path.display(),
            measured.period / dt,
            measured.period
        );
    }
    let at_rate = Scene::load_at_spg_period(&scene.path, measured.period)?;
    if !args.quiet {
        println!(
            "  --at-robot-rate: the SPG steps every {:.2} ms; the scene checked again at that \
             period:",
            ms(measured.period)
        );
        // A ROS 2 robot's states start the periods: the SPG's period is the cycle.
        let bound = spg_workbench::step_bound::measure(&at_rate)?.for_robot_cycle(measured.period);
        print!("{}", bound.describe());
    }
    eprint!("{}", super::check::ifc_report(&at_rate));
    Ok(Some(at_rate))
}

/// The shared run: stage the outputs, observers on their own thread, the loop on the robot,
/// then the summary and the staged files committed (as `.interrupted.*` when cut short).
/// `clock` is what was measured of the robot's clock before, where its states come on it.
fn drive(
    args: &DriveArgs,
    scene: &Scene,
    robot: &mut dyn IfcRobot,
    template: &spg_core::StepReport,
    extra: Option<&mut (dyn Observer + Send)>,
    clock: Option<RobotClock>,
) -> Result<()> {
    let n = scene.model.dof();
    if !args.quiet {
        println!("{}: running {} in real time", robot.describe(), scene.name);
    }
    let out = args.out.clone().unwrap_or_else(|| scene.output_dir());
    std::fs::create_dir_all(&out)
        .with_context(|| format!("{}: cannot create the output folder", out.display()))?;
    let mut staged = Staged::new(&out, &scene.name);
    let rrd = (!args.no_record).then(|| staged.temp("rrd"));
    let mut recorder = match &rrd {
        Some(rrd) => Some(RunRecorder::create(Some(rrd), None, scene)?),
        None => None,
    };
    let mut summary = SummaryObserver::for_scene(scene);
    // Two seconds of samples in flight at 500 Hz.
    let leaves = scene.application.as_ref().map_or(0, |a| a.leaves.len());
    let (mut forward, receive) = deferred::channel(n, 1024, template, leaves);
    let (stats, dropped) = std::thread::scope(|threads| {
        let observer = threads.spawn(|| {
            let mut observers: Vec<&mut dyn Observer> = vec![&mut summary];
            if let Some(r) = recorder.as_mut() {
                observers.push(r);
            }
            if let Some(e) = extra {
                observers.push(e);
            }
            receive.run(&scene.model, scene.application.as_ref(), &mut observers)
        });
        // After the observer thread is spawned: it must not inherit the loop's scheduling.
        if args.realtime {
            report_realtime(
                &spg_workbench::realtime::prepare_current_thread(args.cpu),
                args.quiet,
            );
        }
        let stats = runner::run_robot(
            robot,
            scene,
            args.duration,
            &mut [&mut forward],
            |_, _| {},
            &STOP,
        );
        forward.close();
        let dropped = observer.join().expect("the observer thread does not panic");
        (stats, dropped)
    });
    let stats = stats?;
    let mut summary = summary.finish(&scene.name, scene.spg.solver.kind, &stats, 0);
    summary.dropped_samples = dropped;
    if let Some(clock) = clock {
        summary.robot_state_period = Some(clock.state_period);
        summary.at_robot_rate = clock.at_robot_rate;
    }
    let cut_short = stats.interrupted || stats.robot_error.is_some();
    if let Some(r) = recorder {
        finish_recording(r, &mut staged, scene, &mut summary)?;
    }
    write_summary(&mut staged, &summary)?;
    let written = staged.commit(cut_short)?;
    let mut report = format_summary(&summary);
    for path in &written {
        report += &format!("  wrote {}\n", path.display());
    }
    if !args.no_record {
        report += &super::view::hint(&final_path(&out, &scene.name, "rrd", cut_short));
    }
    print!("{report}");
    if let Some(e) = stats.robot_error {
        return Err(anyhow::Error::new(e).context(format!(
            "{}: the run stopped at t = {:.3} s; what it recorded is kept",
            scene.name, summary.duration
        )));
    }
    if stats.interrupted {
        std::process::exit(INTERRUPTED_EXIT_CODE);
    }
    Ok(())
}

/// Prints what the real-time preparation did (unless `quiet`) and, always, what it could not.
fn report_realtime(steps: &[spg_workbench::realtime::Step], quiet: bool) {
    for step in steps {
        match step {
            spg_workbench::realtime::Step::Done(what) if !quiet => println!("realtime: {what}"),
            spg_workbench::realtime::Step::Done(_) => {}
            spg_workbench::realtime::Step::Refused(why) => eprintln!("warning: realtime: {why}"),
        }
    }
}
