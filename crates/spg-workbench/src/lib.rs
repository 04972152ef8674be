//! The spg-workbench program: the `spg` command line and the pieces behind its subcommands.
//!
//! This is the one crate that may depend on everything else (robot model, SPG core, simulator,
//! recorder); only the Python package (`crates/spg-py`), which exposes the same scenes and runs,
//! depends on it. The library modules never call into `commands/` (the program's arguments and
//! printing): running a scene and writing its outputs is [`output`], the interrupt flag
//! [`interrupt`].

pub mod commands;
pub mod deferred;
pub mod error;
pub mod interrupt;
pub mod output;
pub mod plot;
pub mod realtime;
pub mod record;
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
