//! `dcoach`: the workstation command (experiments, evaluation, tools).
//!
//! A thin dispatcher: each subcommand lives in its own module.

use clap::{Parser, Subcommand};
use std::process::ExitCode;

mod deploy;
mod envs;
mod eval;
mod experiment;
mod explore;
mod inspect;
mod log_cmd;
mod plot;
mod png_io;
mod policy_eval;
mod progress;
mod render;
mod replay;
mod teach;
mod track;
mod train_encoder;

#[global_allocator]
static ALLOC: dcoach_agent::alloc_count::CountingAllocator =
    dcoach_agent::alloc_count::CountingAllocator;

#[derive(Parser)]
#[command(name = "dcoach", version, about = "D-COACH workstation tools")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// `dcoach bench`.
#[derive(clap::Args)]
struct BenchArgs {
    /// Also write the figures as JSON to this file.
    #[arg(long)]
    json: Option<std::path::PathBuf>,
    /// Fewer repeats (noisier figures, a few seconds).
    #[arg(long)]
    quick: bool,
    /// Time only this measure (e.g. duckie_tick).
    #[arg(long)]
    only: Option<String>,
    /// Call each timed measure exactly N times (for instruction counts).
    #[arg(long, value_name = "N")]
    calls: Option<u32>,
}

#[derive(Subcommand)]
enum Command {
    /// Teach over many seeds with the simulated teacher and print the learning curve.
    Experiment(experiment::Args),
    /// Build, bundle and install the robot binary on a robot over ssh.
    Deploy(deploy::Args),
    /// Re-run the learner on a session log and check the weights bit for bit.
    Replay(replay::Args),
    /// Session log tools (export as CSV or JSON lines).
    Log(log_cmd::Args),
    /// Plot a session's learning curve (return or track %, corrections per minute) to PNG.
    Plot(plot::Args),
    /// Print what a model, checkpoint or session log holds.
    Inspect(inspect::Args),
    /// Record encoder training frames while a noisy teacher drives (.npy).
    Explore(explore::Args),
    /// Train the authors' autoencoder on explored frames; export its encoder.
    TrainEncoder(train_encoder::Args),
    /// Score a driver over many tracks (mean, s.d., min, max, count >= 900).
    Eval(eval::Args),
    /// Print one seed's track (centreline, kerbs, tiles, start pose).
    Track(track::Args),
    /// Write observation PNGs, or compare with Gymnasium's golden ones.
    Render(render::Args),
    /// Time each preset's inference and learning steps on this CPU (stable names, µs).
    Bench(BenchArgs),
    /// Teach a simulated world yourself: a window, arrow keys (or a gamepad) as corrections.
    Teach(teach::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Experiment(a) => experiment::run(a),
        Command::Deploy(a) => deploy::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Log(a) => log_cmd::run(a),
        Command::Plot(a) => plot::run(a),
        Command::Inspect(a) => inspect::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Explore(a) => explore::run(a),
        Command::TrainEncoder(a) => train_encoder::run(a),
        Command::Track(a) => track::run(a),
        Command::Render(a) => render::run(a),
        Command::Teach(a) => teach::run(a),
        Command::Bench(a) => {
            let total = if a.only.is_some() {
                1
            } else {
                dcoach_agent::bench::NAMES.len()
            };
            let bar = progress::bar(total as u64, "measures");
            let moved = bar.clone();
            dcoach_agent::bench::report_with(
                a.json.as_deref(),
                &dcoach_agent::bench::Plan {
                    quick: a.quick,
                    only: a.only,
                    calls: a.calls,
                    rates: dcoach_agent::bench::ControlRates::of_worlds(),
                    on_measure: dcoach_agent::bench::OnMeasure(Some(std::sync::Arc::new(
                        move |name: &str| {
                            moved.set_message(name.to_string());
                            moved.inc(1);
                        },
                    ))),
                },
                || bar.finish_and_clear(),
            )
        }
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("dcoach: {e}");
            ExitCode::FAILURE
        }
    }
}
