//! One module per `spg` subcommand.

pub mod check;
pub mod drive;
pub mod identify;
pub mod model;
pub mod replay;
pub mod run;
pub mod serve;
pub mod step;
pub mod sweep;
pub mod view;
