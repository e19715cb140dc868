//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::collections::HashMap;

use model_dsl::Model;
use symbolic::{Expr, Symbol, SymbolKind};

/// SplitMix64: a tiny deterministic generator, so that the numeric checks are reproducible
/// without a dependency.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        let u = (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * u
    }
}

/// Numeric values for a model's symbols: parameters at their defaults unless overridden, and
/// coordinates, velocities given by name.
pub struct Values(pub HashMap<Symbol, f64>);

impl Values {
    pub fn defaults(model: &Model) -> Values {
        Values(
            model
                .params
                .iter()
                .map(|p| (p.symbol, p.default.to_f64()))
                .collect(),
        )
    }

    pub fn param(&mut self, name: &str, v: f64) {
        self.0.insert(Symbol::parameter(name), v);
    }

    pub fn get_param(&self, name: &str) -> f64 {
        self.0[&Symbol::parameter(name)]
    }

    pub fn coord(&mut self, name: &str, q: f64, qd: f64) {
        self.0.insert(Symbol::coordinate(name), q);
        self.0
            .insert(Symbol::new(name, SymbolKind::Coordinate { order: 1 }), qd);
    }

    pub fn eval(&self, roots: &[Expr]) -> Vec<f64> {
        symbolic::eval_many(roots, &|s| self.0.get(&s).copied()).expect("every symbol has a value")
    }
}

/// |a - b| / max(|a|, |b|, 1e-300): relative error that is zero for equal values.
pub fn rel_err(a: f64, b: f64) -> f64 {
    if a == b {
        return 0.0;
    }
    (a - b).abs() / a.abs().max(b.abs()).max(1e-300)
}

pub fn load(name: &str) -> Model {
    let path = format!("{}/models/{name}.model", env!("CARGO_MANIFEST_DIR"));
    model_dsl::load_model(&path).unwrap_or_else(|e| panic!("{e}"))
}
