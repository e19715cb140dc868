//! `upright invert SCENARIO.toml`: the stable inversion of a scenario's trajectory, written as
//! CSV (`z_d`, `v_ff`, `u_ff`), with the convergence report as JSON.

use std::path::PathBuf;

use runtime::trajectory::Side;
use serde_json::json;
use upright::study::StudyError;
use upright::study::figs::generic_labels;
use upright::table::Table;

use super::CliError;
use super::simulate::prepare;

/// Arguments of `upright invert`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The scenario file (TOML), e.g. scenarios/case1.toml.
    pub scenario: PathBuf,
    /// The output folder (default: out/<scenario name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Sample spacing of the CSV (s).
    #[arg(long, default_value_t = 0.01)]
    pub dt: f64,
}

/// Inverts, writes `inversion.csv` and prints the convergence report.
pub fn run(args: &Args) -> Result<(), CliError> {
    if !(args.dt.is_finite() && args.dt > 0.0) {
        return Err(CliError::Usage(format!(
            "--dt {}: must be a positive number of seconds",
            args.dt
        )));
    }
    let (out, setup, inversion) = prepare(&args.scenario, &args.out)?;
    let scenario = &setup.scenario;
    let (t0, t1) = inversion.window();
    let steps = ((t1 - t0) / args.dt).ceil().max(1.0) as usize;
    let t: Vec<f64> = (0..=steps)
        .map(|i| t0 + (t1 - t0) * i as f64 / steps as f64)
        .collect();
    let (dim, k) = (inversion.state_dim(), inversion.input_dim());
    let mut cols = vec![Vec::with_capacity(t.len()); dim + 2 * k];
    let (mut z, mut v, mut u) = (vec![0.0; dim], vec![0.0; k], vec![0.0; k]);
    for &s in &t {
        let at = |e| CliError::Usage(format!("inversion at t = {s}: {e}"));
        inversion
            .desired_into(s, Side::After, &mut z, &mut v)
            .map_err(at)?;
        inversion
            .feedforward_input(setup.design.as_ref(), s, Side::After, &mut u)
            .map_err(at)?;
        for (c, x) in z.iter().chain(&v).chain(&u).enumerate() {
            cols[c].push(*x);
        }
    }
    let info = setup.design.info();
    let mut table = Table::new().col("t (s)", t);
    let mut cols = cols.into_iter();
    for (name, unit) in generic_labels(info) {
        table = table.col(
            &format!("{name}_d ({unit})"),
            cols.next().unwrap_or_default(),
        );
    }
    for &a in info.actuated {
        table = table.col(
            &format!("v_ff {} (SI/s^2)", info.coordinates[a]),
            cols.next().unwrap_or_default(),
        );
    }
    for name in info.inputs {
        table = table.col(&format!("{name}_ff (SI)"), cols.next().unwrap_or_default());
    }
    let csv = table.write(&out, "inversion").map_err(StudyError::from)?;
    let r = inversion.report();
    let report = json!({
        "scenario": scenario.name,
        "model": info.name,
        "window": [t0, t1],
        "nodes": r.nodes,
        "iterations": r.iterations,
        "coarse_iterations": r.coarse_iterations,
        "rate": r.rate,
        "change": r.change,
        "error_estimate": r.error_estimate,
        "residual": r.residual,
        "internal_eigenvalues": inversion.split().eigenvalues,
        "file": csv.display().to_string(),
    });
    println!(
        "{}",
        serde_json::to_string_pretty(&report).unwrap_or_default()
    );
    Ok(())
}
