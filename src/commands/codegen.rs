//! `upright codegen MODEL [--stats]`.

use super::{CliError, model_path, print_lines, print_text};

pub use codegen::Error as CodegenError;

/// Arguments of `upright codegen`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A model name (see `upright models`) or the path of a model file.
    pub model: String,
    /// Print, for each emitted function, node and operation counts before and after
    /// common-subexpression elimination instead of the source.
    #[arg(long)]
    pub stats: bool,
}

/// Generates the model's Rust source and prints it, or its statistics.
pub fn run(args: &Args) -> Result<(), CliError> {
    let mut lines = Vec::new();
    let path = model_path(&args.model)?;
    let generated = codegen::generate_from_file(&path, &path.display().to_string())?;
    if !args.stats {
        return print_text(&generated.code);
    }
    lines.push(format!(
        "{:<20} {:>10} {:>10} {:>8} {:>8} {:>6}",
        "function", "ops(tree)", "ops(CSE)", "checks", "nodes", "lets"
    ));
    for s in &generated.stats {
        lines.push(format!(
            "{:<20} {:>10} {:>10} {:>8} {:>8} {:>6}",
            s.function, s.ops_tree, s.ops_emitted, s.checks, s.nodes, s.lets
        ));
    }
    lines.push(
        "\nops(tree): arithmetic operations with every expression written out; ops(CSE): in the\n\
         emitted code, each shared value once; checks: the comparisons of domain and pivot checks,\n\
         made besides."
            .to_string(),
    );
    print_lines(&lines)
}
