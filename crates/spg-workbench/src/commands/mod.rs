//! One module per `spg` subcommand.

pub mod model;
pub mod run;
