//! How the model's symbols are spelled in generated Rust.

use symbolic::{Symbol, SymbolKind};

/// The Rust identifier for a symbol: the model's own name for coordinates, parameters and inputs,
/// `x_dot` and `x_ddot` for a coordinate's velocity and acceleration, `v_x` for the disturbance
/// channel of coordinate `x`.
pub fn rust_name(s: Symbol) -> String {
    let suffix = match s.kind() {
        SymbolKind::Coordinate { order: 0 } => "",
        SymbolKind::Coordinate { order: 1 } => "_dot",
        SymbolKind::Coordinate { .. } => "_ddot",
        _ => "",
    };
    let mut name = s.name();
    name.push_str(suffix);
    name
}

/// Appends the decimal digits of `n`: temporaries (`s12`, `u_y1_2`), array lengths and integer
/// literals are written for most nodes, and the formatting machinery costs more than the digits.
pub(crate) fn push_decimal(out: &mut String, n: u64) {
    out.push_str(itoa::Buffer::new().format(n));
}
