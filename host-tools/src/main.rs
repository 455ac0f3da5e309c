//! `dcoach`: the workstation command (experiments, evaluation, tools).
//!
//! A thin dispatcher: each subcommand lives in its own module.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod envs;
mod eval;
mod experiment;
mod png_io;
mod render;
mod teach;
mod track;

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
    /// Score a driver over many tracks (mean, s.d., min, max, count >= 900).
    Eval(eval::Args),
    /// Print one seed's track (centreline, kerbs, tiles, start pose).
    Track(track::Args),
    /// Write observation PNGs, or compare with Gymnasium's golden ones.
    Render(render::Args),
    /// Teach a simulated world yourself: a window, arrow keys (or a gamepad) as corrections.
    Teach(teach::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Experiment(a) => experiment::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Track(a) => track::run(a),
        Command::Render(a) => render::run(a),
        Command::Teach(a) => teach::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dcoach: {e}");
            ExitCode::FAILURE
        }
    }
}
