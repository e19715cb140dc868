//! The `upright` command line: the paper's simulation study (the default job), scenario runs,
//! and the derived equations of the models under `model-dsl/models/`.

mod commands;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

// Code generation allocates many small expression nodes; mimalloc, as in `generated/build.rs`.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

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
    /// Redoes the paper's Section 5 into out/: Figures 3-12 (SVG, PNG, CSV), an animation, and
    /// report.md/report.html beside the paper's numbers. The default job.
    ///
    /// Example: `upright report --out results`
    Report(commands::report::Args),
    /// Runs one scenario: inversion, closed loop, CSV of every signal, a figure, a JSON summary.
    ///
    /// Example: `upright simulate scenarios/case1.toml --law feedback-only`
    Simulate(commands::simulate::Args),
    /// Inverts a scenario's trajectory and writes z_d, v_ff and u_ff as CSV.
    ///
    /// Example: `upright invert scenarios/case1.toml --dt 0.005`
    Invert(commands::invert::Args),
    /// Runs a scenario's robustness sweep (Figure 12) in parallel.
    ///
    /// Example: `upright sweep scenarios/sweep.toml --out sweep-results`
    Sweep(commands::sweep::Args),
    /// Prints the LQR gain of a model's linearization (40) and its closed-loop eigenvalues as JSON.
    ///
    /// Example: `upright lqr spherical_pendulum --q 100,20,100,20,100,20,100,20 --r 1,1`
    Lqr(commands::lqr::Args),
    /// Prints the derived equations of a model.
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
    ///
    /// Example: `upright models`
    Models,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        None => commands::report::run(&commands::report::Args::default()),
        Some(Command::Report(a)) => commands::report::run(&a),
        Some(Command::Simulate(a)) => commands::simulate::run(&a),
        Some(Command::Invert(a)) => commands::invert::run(&a),
        Some(Command::Sweep(a)) => commands::sweep::run(&a),
        Some(Command::Lqr(a)) => commands::lqr::run(&a),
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
