//! The subcommands, one module each.

pub mod convert;
pub mod eval_broad;
pub mod monitor;
pub mod ports;
pub mod record;
pub mod recover;
pub mod resolve;
pub mod simulate;
