//! The `upright` command line: derive, inspect and evaluate the equations of the models under
//! `model-dsl/models/`.

mod commands;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// From a Lagrangian model file to fast Rust equations of motion, and exact output tracking by
/// stable inversion.
#[derive(Parser, Debug)]
#[command(name = "upright", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Prints the derived equations of a model (the default job, for the spherical pendulum).
    ///
    /// Example: `upright equations cart_pole`
    Equations(commands::equations::Args),
    /// Prints the generated Rust source of a model; `--stats` prints operation counts instead.
    ///
    /// Example: `upright codegen spherical_pendulum --stats`
    Codegen(commands::codegen::Args),
    /// Evaluates the generated functions of a model at a point and prints one JSON object.
    ///
    /// Example: `upright eval spherical_pendulum --q 0,0,0.1,0 --qd 0,0,0,0 --u 1,0`
    Eval(commands::eval::Args),
    /// Lists the models with their coordinates, inputs, outputs and parameters.
    Models,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => commands::equations::run(&commands::equations::Args::default()),
        Some(Command::Equations(a)) => commands::equations::run(&a),
        Some(Command::Codegen(a)) => commands::codegen::run(&a),
        Some(Command::Eval(a)) => commands::eval::run(&a),
        Some(Command::Models) => commands::models::run(),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
