//! `upright models`: what is there to use.

use super::{CliError, print_lines};

/// Lists every generated model with its coordinates, inputs, outputs and parameters.
pub fn run() -> Result<(), CliError> {
    let mut lines = Vec::new();
    for name in generated::MODEL_NAMES {
        let Some(model) = generated::by_name(name) else {
            continue;
        };
        let info = model.info();
        lines.push(format!("{name}  ({})", info.source));
        if let Some(first) = info.doc.lines().next() {
            lines.push(format!("  {first}"));
        }
        lines.push(format!("  coordinates: {}", info.coordinates.join(", ")));
        let inputs = if info.collocated {
            let driven: Vec<String> = info
                .inputs
                .iter()
                .zip(info.actuated)
                .map(|(u, &c)| format!("{u} -> {}", info.coordinates[c]))
                .collect();
            driven.join(", ")
        } else {
            format!(
                "{} (through the generalized forces)",
                info.inputs.join(", ")
            )
        };
        lines.push(format!("  inputs:      {inputs}"));
        let outputs: Vec<&str> = info.outputs.iter().map(|&i| info.coordinates[i]).collect();
        lines.push(format!("  outputs:     {}", outputs.join(", ")));
        lines.push("  parameters:".to_string());
        for p in info.parameters {
            lines.push(format!(
                "    {:<8} = {:<10} [{}]  {}",
                p.name, p.default, p.unit, p.description
            ));
        }
        if !info.domain.is_empty() {
            lines.push(format!("  domain:      {}", info.domain.join(", ")));
        }
        lines.push(String::new());
    }
    print_lines(&lines)
}
