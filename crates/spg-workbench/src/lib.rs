//! The workbench library: scenes, the closed-loop runner on any `spg-ifc` robot, summaries,
//! recordings and a run's outputs, sweeps — what the `spg` program (`crates/spg-cli`), the
//! Python package (`crates/spg-py`) and the benchmarks share.
//!
//! It may depend on the robot model, the SPG core, the simulator and the recorder. It must not
//! depend on a command line (no clap, progress bars or signal handlers: the program parses,
//! prints and installs the interrupt handler that sets [`interrupt::STOP`]), nor on a robot
//! backend unless asked: the ROS 2 view of a run is the feature `ros2`. Running a scene and
//! writing its outputs is [`output`].

pub mod deferred;
pub mod error;
pub mod interrupt;
pub mod output;
pub mod plot;
pub mod realtime;
pub mod record;
pub mod replay;
#[cfg(feature = "ros2")]
pub mod ros2_view;
pub mod runner;
pub mod scene;
pub mod skill;
pub mod step_bound;
pub mod summary;
pub mod sweep;
pub mod touchdown;

/// The scene `cargo run --release` runs when no subcommand is given.
pub const DEFAULT_SCENE: &str = "scenes/table1_c.toml";

/// The robot description used when none is given, relative to the repository root.
pub const DEFAULT_URDF: &str = "assets/lbr4/lbr4.urdf";
/// The default base link of the default robot.
pub const DEFAULT_BASE: &str = "base_link";
/// The default task frame of the default robot.
pub const DEFAULT_TIP: &str = "tool_tip";
