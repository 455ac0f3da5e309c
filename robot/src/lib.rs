//! The D-COACH robot app: what the `dcoach-robot` binary needs beyond the
//! agent — the `robot.toml` schema, the robot's episode monitor and run,
//! and the encoder's frame recorder.
//!
//! The default feature `desk` adds the desk runs on the simulated worlds;
//! the robot build (`--no-default-features --features drivers`) links the
//! drivers only, not `dcoach-sims`.
#![deny(missing_docs)]

pub mod config;
pub mod frames;
#[cfg(feature = "desk")]
pub mod recipe;
pub mod robot;
