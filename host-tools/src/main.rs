//! `dcoach`: the workstation command (experiments, evaluation, tools).
//!
//! A thin dispatcher: each subcommand lives in its own module.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod experiment;

#[global_allocator]
static ALLOC: dcoach_agent::alloc_count::CountingAllocator = dcoach_agent::alloc_count::CountingAllocator;

#[derive(Parser)]
#[command(name = "dcoach", version, about = "D-COACH workstation tools")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Teach over many seeds with the simulated teacher and print the learning curve.
    Experiment(experiment::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Experiment(a) => experiment::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dcoach: {e}");
            ExitCode::FAILURE
        }
    }
}
