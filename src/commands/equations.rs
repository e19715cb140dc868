//! `upright equations [MODEL]`: the derived equations, in the model file's own notation.

use codegen::Equations;

use super::{CliError, model_path};

/// Arguments of `upright equations`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A model name (see `upright models`) or the path of a model file.
    #[arg(default_value = "spherical_pendulum")]
    pub model: String,
}

impl Default for Args {
    fn default() -> Self {
        Args {
            model: "spherical_pendulum".into(),
        }
    }
}

/// Derives the model's equations of motion and prints them.
pub fn run(args: &Args) -> Result<(), CliError> {
    let path = model_path(&args.model)?;
    let source = std::fs::read_to_string(&path)
        .map_err(|e| CliError::Usage(format!("cannot read {}: {e}", path.display())))?;
    let model = model_dsl::parse_model(&source, &path.display().to_string())
        .map_err(codegen::Error::from)?;
    let eq = Equations::derive(&model).map_err(codegen::Error::from)?;
    let coords: Vec<&str> = model.coords.iter().map(|c| c.name.as_str()).collect();
    println!("Model `{}` from {}", model.name, path.display());
    println!("q = ({})", coords.join(", "));
    println!();
    println!("T = {}", eq.kinetic);
    println!("V = {}", eq.potential);
    println!();
    println!("Euler-Lagrange (18): D(q) q'' + C(q, q') q' + G(q) = Q");
    for (i, row) in eq.mass_matrix.iter().enumerate() {
        for (j, d) in row.iter().enumerate() {
            if j >= i {
                println!("  D[{},{}] = {d}", coords[i], coords[j]);
            }
        }
    }
    for (i, c) in coords.iter().enumerate() {
        println!("  G[{c}] = {}", eq.gravity[i]);
    }
    for (i, c) in coords.iter().enumerate() {
        println!("  (C q')[{c}] = {}", eq.coriolis[i]);
    }
    for (c, q) in coords.iter().zip(eq.forces()) {
        println!("  Q[{c}] = {q}");
    }
    println!();
    println!(
        "Actuated: {}; unactuated: {}. `upright codegen {}` prints the generated Rust.",
        eq.actuated
            .iter()
            .map(|&i| coords[i])
            .collect::<Vec<_>>()
            .join(", "),
        eq.unactuated
            .iter()
            .map(|&i| coords[i])
            .collect::<Vec<_>>()
            .join(", "),
        args.model
    );
    Ok(())
}
