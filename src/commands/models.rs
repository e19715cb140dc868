//! `upright models`: what is there to use.

use super::CliError;

/// Lists every generated model with its coordinates, inputs, outputs and parameters.
pub fn run() -> Result<(), CliError> {
    for name in generated::MODEL_NAMES {
        let Some(model) = generated::by_name(name) else {
            continue;
        };
        let info = model.info();
        println!("{name}  ({})", info.source);
        if let Some(first) = info.doc.lines().next() {
            println!("  {first}");
        }
        println!("  coordinates: {}", info.coordinates.join(", "));
        let inputs: Vec<String> = info
            .inputs
            .iter()
            .zip(info.actuated)
            .map(|(u, &c)| format!("{u} -> {}", info.coordinates[c]))
            .collect();
        println!("  inputs:      {}", inputs.join(", "));
        let outputs: Vec<&str> = info.outputs.iter().map(|&i| info.coordinates[i]).collect();
        println!("  outputs:     {}", outputs.join(", "));
        println!("  parameters:");
        for p in info.parameters {
            println!(
                "    {:<8} = {:<10} [{}]  {}",
                p.name, p.default, p.unit, p.description
            );
        }
        if !info.domain.is_empty() {
            println!("  domain:      {}", info.domain.join(", "));
        }
        println!();
    }
    Ok(())
}
