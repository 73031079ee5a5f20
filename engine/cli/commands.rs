//! Subcommands. Each returns `Err(message)`; `main` prints it once and exits non-zero.

use crate::{import, map, plan, session_cmds};

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "touvigation", version, about = "Touvigation engine: replay, inspect, simulate and import sessions")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Replay a session through the engine and print its output transcript, one line per output.
    Replay(session_cmds::ReplayArgs),
    /// Summarise a session: source, config, duration, inputs by kind, truncation.
    Info(session_cmds::InfoArgs),
    /// Simulate a walk to a target in a modelled room and write it as a session.
    Simulate(crate::simulate::SimulateArgs),
    /// Import a phone LiDAR capture (Stray Scanner or Record3D export) into a session.
    #[command(subcommand)]
    Import(import::ImportCommand),
    /// Replay a session and draw its final traversability grid and camera trail as a PNG.
    Map(map::MapArgs),
    /// Run the grid planner on Moving AI benchmark files; one JSON line per scenario.
    Plan(plan::PlanArgs),
    /// Simulated sessions in every room and target position: how often the locked target is right.
    GroundingEval(crate::grounding_eval::GroundingEvalArgs),
    /// The paper's user study in simulation: every room, target position and condition.
    Study(crate::study::StudyArgs),
    /// Seeded fuzzing of the session reader and the engine's inputs (a million cases each by
    /// default), with memory measured; non-zero exit on any broken property.
    Fuzz(crate::fuzz::FuzzArgs),
}

pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Replay(a) => session_cmds::replay(a),
        Command::Info(a) => session_cmds::info(a),
        Command::Simulate(a) => crate::simulate::run(a),
        Command::Import(c) => import::run(c),
        Command::Plan(a) => plan::run(a),
        Command::GroundingEval(a) => crate::grounding_eval::run(a),
        Command::Study(a) => crate::study::run(a),
        Command::Map(a) => map::run(a),
        Command::Fuzz(a) => crate::fuzz::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("touvigation: {message}");
            ExitCode::FAILURE
        }
    }
}
