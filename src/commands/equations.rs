//! `upright equations [MODEL]`: the derived equations, in the model file's own notation, in the
//! simplified form the generated code computes them in.

use codegen::{Equations, simplified};

use super::{CliError, model_path, print_lines};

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
    let mut lines = Vec::new();
    let path = model_path(&args.model)?;
    let source = std::fs::read_to_string(&path)
        .map_err(|e| CliError::Usage(format!("cannot read {}: {e}", path.display())))?;
    let model = model_dsl::parse_model(&source, &path.display().to_string())
        .map_err(codegen::Error::from)?;
    let eq = Equations::derive(&model).map_err(codegen::Error::from)?;
    let coords: Vec<&str> = model.coords.iter().map(|c| c.name.as_str()).collect();
    lines.push(format!("Model `{}` from {}", model.name, path.display()));
    lines.push(format!("q = ({})", coords.join(", ")));
    lines.push(String::new());
    lines.push(format!("T = {}", simplified(eq.kinetic)));
    lines.push(format!("V = {}", simplified(eq.potential)));
    lines.push(String::new());
    lines.push("Euler-Lagrange (18): D(q) q'' + C(q, q') q' + G(q) = Q".to_string());
    for (i, row) in eq.mass_matrix.iter().enumerate() {
        for (j, d) in row.iter().enumerate() {
            if j >= i {
                lines.push(format!(
                    "  D[{},{}] = {}",
                    coords[i],
                    coords[j],
                    simplified(*d)
                ));
            }
        }
    }
    for (i, c) in coords.iter().enumerate() {
        lines.push(format!("  G[{c}] = {}", simplified(eq.gravity[i])));
    }
    for (i, c) in coords.iter().enumerate() {
        lines.push(format!("  (C q')[{c}] = {}", simplified(eq.coriolis[i])));
    }
    for (c, &q) in coords.iter().zip(eq.forces()) {
        lines.push(format!("  Q[{c}] = {}", simplified(q)));
    }
    lines.push(String::new());
    lines.push(format!(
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
    ));
    print_lines(&lines)
}
