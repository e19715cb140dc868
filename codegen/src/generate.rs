//! One model to one formatted Rust module: parameters, metadata, the equation functions, and the
//! implementation of `runtime::MechanicalModel`.

use proc_macro2::{Ident, Literal, Span, TokenStream};
use quote::quote;
use symbolic::{Expr, Symbol};

use crate::derive::{DeriveError, Equations};
use crate::emit::{Arg, FunctionSpec, OpStats, Output, doc_attrs, function};
use crate::program::Program;

/// The generated source of one model, and the operation counts of its functions.
#[derive(Clone, Debug)]
pub struct Generated {
    /// The model's name (the module's name).
    pub name: String,
    /// The formatted Rust source.
    pub code: String,
    /// Per-function operation counts before and after common-subexpression elimination.
    pub stats: Vec<OpStats>,
}

fn ident(s: &str) -> Ident {
    Ident::new(s, Span::call_site())
}

/// Generates the Rust module for `eq`; `source` names the model file in the header.
pub fn generate(eq: &Equations, source: &str) -> Result<Generated, DeriveError> {
    let model = &eq.model;
    let n = model.coords.len();
    let k = eq.actuated.len();
    let nu = eq.unactuated.len();
    let q = model.q();
    let qd = model.qd();
    let inputs: Vec<Symbol> = model.inputs.iter().map(|i| i.symbol).collect();
    let vf = disturbance_symbols(eq);
    let v = eq.v_symbols();
    let v_exprs: Vec<Expr> = v.iter().map(|s| s.expr()).collect();
    let zeta = eq.zeta_symbols();
    let xi = eq.xi_symbols();

    let arg = |name: &'static str, symbols: &[Symbol]| Arg {
        name,
        symbols: symbols.to_vec(),
    };
    let domain: Vec<(Expr, String)> = model
        .domain
        .iter()
        .map(|&d| (d, format!("{d} > 0")))
        .collect();
    let no_domain: Vec<(Expr, String)> = Vec::new();
    let (p_acc, acc) = eq.accelerations();
    let (p_h, h) = eq.h_blocks();
    let (p_in, u_for) = eq.input_for(&v_exprs);
    // One program serves both functions: emission keeps only the temporaries each output needs.
    let (p_s, s, [jz, jx, jv]) = eq.internal_jacobians(&v);
    let specs = vec![

    FunctionSpec {
        name: "kinetic_energy",
        doc: " Kinetic energy T(q, q') (eq. (15) for the pendulum).".into(),
        args: vec![arg("q", &q), arg("qd", &qd)],
        program: Program::default(),
        output: Output::Scalar(eq.kinetic),
        domain: domain.clone(),
    },
    FunctionSpec {
        name: "potential_energy",
        doc: " Potential energy V(q) (eq. (16) for the pendulum, up to a constant).".into(),
        args: vec![arg("q", &q)],
        program: Program::default(),
        output: Output::Scalar(eq.potential),
        domain: domain.clone(),
    },
    FunctionSpec {
        name: "mass_matrix",
        doc: " The mass matrix D(q) of (19): `D_ij = d^2 T / dq'_i dq'_j`.".into(),
        args: vec![arg("q", &q)],
        program: Program::default(),
        output: Output::Matrix(eq.mass_matrix.clone()),
        domain: domain.clone(),
    },
    FunctionSpec {
        name: "gravity",
        doc: " The gravity terms G(q) = dV/dq of (19).".into(),
        args: vec![arg("q", &q)],
        program: Program::default(),
        output: Output::Vector(eq.gravity.clone()),
        domain: domain.clone(),
    },
    FunctionSpec {
        name: "coriolis",
        doc: " The Coriolis and centrifugal terms C(q, q') q' of (19).".into(),
        args: vec![arg("q", &q), arg("qd", &qd)],
        program: Program::default(),
        output: Output::Vector(eq.coriolis.clone()),
        domain: domain.clone(),
    },
    FunctionSpec {
        name: "generalized_forces",
        doc:
            " The generalized forces Q of (19) and (46): inputs, friction and disturbance channels."
                .into(),
        args: vec![
            arg("q", &q),
            arg("qd", &qd),
            arg("u", &inputs),
            arg("vf", &vf),
        ],
        program: Program::default(),
        output: Output::Vector(eq.forces()),
        domain: no_domain.clone(),
    },
    FunctionSpec {
        name: "accelerations",
        doc: " The explicit accelerations q'' = D^-1 (Q - C q' - G) of (19) (Appendix A), by LDL^T\n elimination of D specialized to its structure.".into(),
        args: vec![arg("q", &q), arg("qd", &qd), arg("u", &inputs), arg("vf", &vf)],
        program: p_acc,
        output: Output::Vector(acc),
        domain: domain.clone(),
    },
    FunctionSpec {
        name: "h_blocks",
        doc: " The blocks of (21) (Appendix B, corrected by ERRATA items 1 and 9): `q''_a = H11 u + H12`,\n `q''_u = H21 u + H22`. Returns `(H11, H12, H21, H22)`.".into(),
        args: vec![arg("q", &q), arg("qd", &qd), arg("vf", &vf)],
        program: p_h,
        output: Output::Tuple(vec![
            Output::Matrix(h.h11),
            Output::Vector(h.h12),
            Output::Matrix(h.h21),
            Output::Vector(h.h22),
        ]),
        domain: domain.clone(),
    },
    FunctionSpec {
        name: "input_for",
        doc: " The inputs that make the actuated coordinates accelerate as `v`: the partial feedback\n linearization (23), `u = H11^-1 (v - H12)`, computed from the actuated rows of (18) as\n `u = D_aa v + D_au q''_u + b_a - Q0_a`.".into(),
        args: vec![arg("q", &q), arg("qd", &qd), arg("v", &v), arg("vf", &vf)],
        program: p_in,
        output: Output::Vector(u_for),
        domain: domain.clone(),
    },
    FunctionSpec {
        name: "internal_dynamics",
        doc: " The internal dynamics `zeta' = s(zeta, xi, v)` of (7) and (24)-(26): the unactuated\n coordinates with `q''_a = v` imposed, `q''_u = -D_uu^-1 (D_ua v + b_u - Q_u)`.".into(),
        args: vec![arg("zeta", &zeta), arg("xi", &xi), arg("v", &v), arg("vf", &vf)],
        program: p_s.clone(),
        output: Output::Vector(s),
        domain: domain.clone(),
    },
    FunctionSpec {
        name: "internal_jacobian",
        doc: " The Jacobians `(ds/dzeta, ds/dxi, ds/dv)` of the internal dynamics, everywhere; at the\n equilibrium `ds/dzeta` is A_zeta of (27).".into(),
        args: vec![arg("zeta", &zeta), arg("xi", &xi), arg("v", &v), arg("vf", &vf)],
        program: p_s,
        output: Output::Tuple(vec![Output::Matrix(jz), Output::Matrix(jx), Output::Matrix(jv)]),
        domain: domain.clone(),
    },

    ];
    let error_path = quote!(EvalError);
    let mut fns: Vec<syn::Item> = vec![syn::Item::Fn(in_domain_item(eq, &q))];
    let mut stats = Vec::new();
    for spec in &specs {
        let (f, s) = function(spec, &error_path);
        fns.push(syn::Item::Fn(f));
        stats.push(s);
    }

    let params_struct = params_tokens(eq);
    let info = info_tokens(eq, source);
    let trait_impl = trait_tokens(n, k, nu);
    let mod_name = ident(&model.name);
    let doc = doc_attrs(&if model.doc.is_empty() {
        format!("The `{}` model.", model.name)
    } else {
        model.doc.clone()
    });
    let n_lit = Literal::usize_unsuffixed(n);
    let k_lit = Literal::usize_unsuffixed(k);
    let u_lit = Literal::usize_unsuffixed(nu);
    let file: TokenStream = quote! {
        #doc
        #[allow(non_snake_case, unused_parens, clippy::all)]
        pub mod #mod_name {
            use runtime::model::glue;
            use runtime::{EvalError, MechanicalModel, ModelInfo, ParameterInfo, UnknownParameter};

            /// Number of generalized coordinates.
            pub const N: usize = #n_lit;
            /// Number of inputs (actuated coordinates).
            pub const K: usize = #k_lit;
            /// Number of unactuated coordinates.
            pub const U: usize = #u_lit;

            #params_struct
            #info
        }
    };
    // The scaffolding is parsed; the functions, the bulk of the module, were built as syntax trees.
    let internal = |e: syn::Error| DeriveError::Unsupported {
        model: model.name.clone(),
        reason: format!("internal error: emitted code does not parse: {e}"),
    };
    let mut syntax: syn::File = syn::parse2(file).map_err(internal)?;
    let tail: syn::File = syn::parse2(trait_impl).map_err(internal)?;
    if let Some(syn::Item::Mod(m)) = syntax.items.first_mut()
        && let Some((_, items)) = m.content.as_mut()
    {
        items.extend(fns);
        items.extend(tail.items);
    }
    let header = format!(
        "// @generated by upright-codegen {} from {source}.\n// Do not edit: edit the model file and run `cargo build`; `cargo test` refreshes the readable copy.\n\n",
        env!("CARGO_PKG_VERSION")
    );
    let code = format!(
        "{header}{}",
        separate_items(&prettyplease::unparse(&syntax))
    );
    Ok(Generated {
        name: model.name.clone(),
        code,
        stats,
    })
}

/// Puts a blank line between items, which the formatter does not: a line that opens an item (its
/// doc comment or attribute) after a line that closes one.
fn separate_items(code: &str) -> String {
    let mut out = String::with_capacity(code.len() + code.len() / 20);
    let mut prev = "";
    for line in code.lines() {
        let t = line.trim_start();
        let opens = t.starts_with("///")
            || t.starts_with("#[")
            || t.starts_with("pub ")
            || t.starts_with("impl ")
            || t.starts_with("fn ");
        let prev_t = prev.trim();
        let closed = prev_t == "}"
            || prev_t == "};"
            || (prev_t.ends_with(';')
                && !prev_t.starts_with("let ")
                && prev.starts_with("    pub"));
        if opens && closed && !prev_t.is_empty() {
            out.push('\n');
        }
        out.push_str(line);
        out.push('\n');
        prev = line;
    }
    out
}

/// The disturbance channel of each coordinate (a symbol that is never set where a coordinate has none).
fn disturbance_symbols(eq: &Equations) -> Vec<Symbol> {
    let model = &eq.model;
    model
        .coords
        .iter()
        .enumerate()
        .map(|(i, c)| {
            model
                .disturbances
                .iter()
                .find(|d| d.coordinate == i)
                .map(|d| d.symbol)
                .unwrap_or_else(|| Symbol::disturbance(&format!("v_{}_unused", c.name)))
        })
        .collect()
}

fn params_tokens(eq: &Equations) -> TokenStream {
    let ps = &eq.model.params;
    let fields = ps.iter().map(|p| {
        let name = ident(&p.name);
        let doc = format!(" {} [{}]", p.description, p.unit);
        quote!(#[doc = #doc] pub #name: f64,)
    });
    let defaults = ps.iter().map(|p| {
        let name = ident(&p.name);
        let v = Literal::f64_unsuffixed(p.default.to_f64());
        quote!(#name: #v,)
    });
    let get_arms = ps.iter().map(|p| {
        let (name, s) = (ident(&p.name), p.name.as_str());
        quote!(#s => Some(self.#name),)
    });
    let set_arms = ps.iter().map(|p| {
        let (name, s) = (ident(&p.name), p.name.as_str());
        quote!(#s => self.#name = value,)
    });
    quote! {
        /// The model's parameters; `Default` gives the values of the model file.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct Params { #(#fields)* }

        impl Default for Params {
            fn default() -> Self {
                Params { #(#defaults)* }
            }
        }

        impl Params {
            /// The parameter called `name`, if there is one.
            pub fn get(&self, name: &str) -> Option<f64> {
                match name {
                    #(#get_arms)*
                    _ => None,
                }
            }

            /// Sets the parameter called `name`; `false` if there is none.
            pub fn set(&mut self, name: &str, value: f64) -> bool {
                match name {
                    #(#set_arms)*
                    _ => return false,
                }
                true
            }
        }
    }
}

fn info_tokens(eq: &Equations, source: &str) -> TokenStream {
    let m = &eq.model;
    let name = m.name.as_str();
    let doc = m.doc.trim();
    let coords = m.coords.iter().map(|c| c.name.as_str());
    let coordinate_units = m.coords.iter().map(|c| c.unit.as_str());
    let inputs = m.inputs.iter().map(|c| c.name.as_str());
    let input_units = m.inputs.iter().map(|c| c.unit.as_str());
    let outputs = m.outputs.iter().map(|&i| Literal::usize_unsuffixed(i));
    let actuated = eq.actuated.iter().map(|&i| Literal::usize_unsuffixed(i));
    let unactuated = eq.unactuated.iter().map(|&i| Literal::usize_unsuffixed(i));
    let params = m.params.iter().map(|p| {
        let (n, u, d) = (p.name.as_str(), p.unit.as_str(), p.description.as_str());
        let v = Literal::f64_unsuffixed(p.default.to_f64());
        quote!(ParameterInfo { name: #n, default: #v, unit: #u, description: #d },)
    });
    let domain = m.domain.iter().map(|d| format!("{d} > 0"));
    quote! {
        /// Names, dimensions and structure of the model.
        pub static INFO: ModelInfo = ModelInfo {
            name: #name,
            source: #source,
            doc: #doc,
            coordinates: &[#(#coords),*],
            coordinate_units: &[#(#coordinate_units),*],
            inputs: &[#(#inputs),*],
            input_units: &[#(#input_units),*],
            outputs: &[#(#outputs),*],
            actuated: &[#(#actuated),*],
            unactuated: &[#(#unactuated),*],
            parameters: &[#(#params)*],
            domain: &[#(#domain),*],
        };
    }
}

fn in_domain_item(eq: &Equations, q: &[Symbol]) -> syn::ItemFn {
    let spec = FunctionSpec {
        name: "check_domain",
        doc: " Checks that `q` satisfies every domain constraint of the model.".into(),
        args: vec![Arg {
            name: "q",
            symbols: q.to_vec(),
        }],
        program: Program::default(),
        output: Output::Tuple(vec![]),
        domain: eq
            .model
            .domain
            .iter()
            .map(|&d| (d, format!("{d} > 0")))
            .collect(),
    };
    function(&spec, &quote!(EvalError)).0
}

fn trait_tokens(n: usize, k: usize, nu: usize) -> TokenStream {
    let lit = Literal::usize_unsuffixed;
    let (z, x) = (lit(2 * nu), lit(2 * k));
    let (n, k) = (lit(n), lit(k));
    quote! {
        /// The model with its parameters, as `runtime` sees it.
        #[derive(Clone, Copy, Debug, Default, PartialEq)]
        pub struct Model {
            /// The parameter values in use.
            pub params: Params,
        }

        impl MechanicalModel for Model {
            fn info(&self) -> &'static ModelInfo {
                &INFO
            }

            fn parameter(&self, name: &str) -> Result<f64, UnknownParameter> {
                self.params.get(name).ok_or_else(|| unknown(name))
            }

            fn set_parameter(&mut self, name: &str, value: f64) -> Result<(), UnknownParameter> {
                if self.params.set(name, value) { Ok(()) } else { Err(unknown(name)) }
            }

            fn in_domain(&self, q: &[f64]) -> bool {
                glue::array::<#n>(q, "q").is_ok_and(|q| check_domain(&self.params, q).is_ok())
            }

            fn energy(&self, q: &[f64], qd: &[f64]) -> Result<(f64, f64), EvalError> {
                let (q, qd) = (glue::array::<#n>(q, "q")?, glue::array::<#n>(qd, "qd")?);
                Ok((kinetic_energy(&self.params, q, qd)?, potential_energy(&self.params, q)?))
            }

            fn mass_matrix(&self, q: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
                let d = mass_matrix(&self.params, glue::array::<#n>(q, "q")?)?;
                glue::write_matrix(&d, out, "out")
            }

            fn accelerations(&self, q: &[f64], qd: &[f64], u: &[f64], vf: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
                let a = accelerations(
                    &self.params,
                    glue::array::<#n>(q, "q")?,
                    glue::array::<#n>(qd, "qd")?,
                    glue::array::<#k>(u, "u")?,
                    glue::array::<#n>(vf, "vf")?,
                )?;
                glue::write_vector(&a, out, "out")
            }

            fn h_blocks(
                &self,
                q: &[f64],
                qd: &[f64],
                vf: &[f64],
                h11: &mut [f64],
                h12: &mut [f64],
                h21: &mut [f64],
                h22: &mut [f64],
            ) -> Result<(), EvalError> {
                let (a11, a12, a21, a22) = h_blocks(
                    &self.params,
                    glue::array::<#n>(q, "q")?,
                    glue::array::<#n>(qd, "qd")?,
                    glue::array::<#n>(vf, "vf")?,
                )?;
                glue::write_matrix(&a11, h11, "h11")?;
                glue::write_vector(&a12, h12, "h12")?;
                glue::write_matrix(&a21, h21, "h21")?;
                glue::write_vector(&a22, h22, "h22")
            }

            fn input_for(&self, q: &[f64], qd: &[f64], v: &[f64], vf: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
                let u = input_for(
                    &self.params,
                    glue::array::<#n>(q, "q")?,
                    glue::array::<#n>(qd, "qd")?,
                    glue::array::<#k>(v, "v")?,
                    glue::array::<#n>(vf, "vf")?,
                )?;
                glue::write_vector(&u, out, "out")
            }

            fn internal_dynamics(&self, zeta: &[f64], xi: &[f64], v: &[f64], vf: &[f64], out: &mut [f64]) -> Result<(), EvalError> {
                let s = internal_dynamics(
                    &self.params,
                    glue::array::<#z>(zeta, "zeta")?,
                    glue::array::<#x>(xi, "xi")?,
                    glue::array::<#k>(v, "v")?,
                    glue::array::<#n>(vf, "vf")?,
                )?;
                glue::write_vector(&s, out, "out")
            }

            fn internal_jacobian(
                &self,
                zeta: &[f64],
                xi: &[f64],
                v: &[f64],
                vf: &[f64],
                d_zeta: &mut [f64],
                d_xi: &mut [f64],
                d_v: &mut [f64],
            ) -> Result<(), EvalError> {
                let (jz, jx, jv) = internal_jacobian(
                    &self.params,
                    glue::array::<#z>(zeta, "zeta")?,
                    glue::array::<#x>(xi, "xi")?,
                    glue::array::<#k>(v, "v")?,
                    glue::array::<#n>(vf, "vf")?,
                )?;
                glue::write_matrix(&jz, d_zeta, "d_zeta")?;
                glue::write_matrix(&jx, d_xi, "d_xi")?;
                glue::write_matrix(&jv, d_v, "d_v")
            }
        }

        fn unknown(name: &str) -> UnknownParameter {
            UnknownParameter {
                model: INFO.name,
                name: name.to_string(),
                known: INFO.parameters.iter().map(|p| p.name).collect::<Vec<_>>().join(", "),
            }
        }
    }
}
