//! `spg`: the spg-workbench command-line program.

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};
mod commands;
mod interrupt;
mod summary_table;

/// Hierarchical set-point generation for a simulated joint-impedance LBR-IV.
#[derive(Debug, Parser)]
#[command(name = "spg", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print a URDF chain, the tip pose and the Jacobian at a joint vector.
    Model(commands::model::ModelArgs),
    /// Run scenes: simulate, summarise, record.
    Run(commands::run::RunArgs),
    /// Validate scenes without running them.
    Check(commands::check::CheckArgs),
    /// Explain one SPG step of a scene's stack at a given state.
    Step(commands::step::StepArgs),
    /// Parameter studies: run a sweep's points (or one shard), merge, plot, write a Slurm array.
    Sweep(commands::sweep::SweepArgs),
    /// Drive a real robot (a Franka arm over FCI, or any ROS 2 robot over DDS) through a scene,
    /// recorded like a run.
    Drive(commands::drive::DriveArgs),
    /// Replay a robot's run (`spg drive`) on the scene's simulated robot and compare them.
    Replay(commands::replay::ReplayArgs),
    /// Fit the simulated robot's drives (rotor inertia, friction) to runs of a robot, and write
    /// them as a preset file.
    Identify(commands::identify::IdentifyArgs),
    /// Receive a live recording: a headless rerun gRPC server saving what arrives to a file.
    Serve(commands::serve::ServeArgs),
    /// Look at a recording (or a live run) in the browser: rerun's web viewer, built in.
    View(commands::view::ViewArgs),
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // `{:#}` prints the whole cause chain on one line, without a backtrace.
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Some(Command::Model(args)) => commands::model::run(&args),
        Some(Command::Run(args)) => commands::run::run(&args),
        Some(Command::Check(args)) => commands::check::run(&args),
        Some(Command::Step(args)) => commands::step::run(&args),
        Some(Command::Sweep(args)) => commands::sweep::run(&args),
        Some(Command::Serve(args)) => commands::serve::run(&args),
        Some(Command::Drive(args)) => commands::drive::run(&args),
        Some(Command::Replay(args)) => commands::replay::run(&args),
        Some(Command::Identify(args)) => commands::identify::run(&args),
        Some(Command::View(args)) => commands::view::run(&args),
        // Without a subcommand: the paper's experiment, specification c, recorded.
        None => commands::run::run(&commands::run::RunArgs {
            scenes: vec![spg_workbench::DEFAULT_SCENE.into()],
            out: None,
            no_record: false,
            duration: None,
            csv: false,
            quiet: false,
            plot: false,
            jobs: None,
            connect: None,
            view: false,
        }),
    }
}
