//! The interface every generated model implements. `runtime` knows models only through it.
//!
//! Vectors are slices; matrices are row-major slices. Ordering conventions follow the paper:
//! `q = (q_a..., q_u...)` in the model's coordinate order; `zeta` holds the unactuated coordinates
//! interleaved with their velocities (`X, X', Y, Y'`: `z5..z8` of (25)), `xi` the actuated ones
//! (`x, x', y, y'`: `z1..z4`), and `v` the commanded accelerations of the actuated coordinates.

/// A parameter of a model, with its default (Table 1 of the paper for the pendulum).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ParameterInfo {
    /// The parameter's name in the model file.
    pub name: &'static str,
    /// Its default value.
    pub default: f64,
    /// Its unit, as written in the model file.
    pub unit: &'static str,
    /// A one-line description.
    pub description: &'static str,
}

/// What a model is: names, dimensions and structure, fixed at generation time.
#[derive(Clone, Copy, Debug)]
pub struct ModelInfo {
    /// The model's name.
    pub name: &'static str,
    /// The model file it was generated from, relative to the repository root.
    pub source: &'static str,
    /// The model's documentation.
    pub doc: &'static str,
    /// Generalized coordinates, in order.
    pub coordinates: &'static [&'static str],
    /// Their units as the model file gives them (`coords { x [m] }`), empty where it gives
    /// none; velocities are in these per second.
    pub coordinate_units: &'static [&'static str],
    /// Inputs, in order.
    pub inputs: &'static [&'static str],
    /// Their units as the model file gives them (`inputs { F [N] -> x }`), empty where it
    /// gives none.
    pub input_units: &'static [&'static str],
    /// Tracked outputs (indices into `coordinates`).
    pub outputs: &'static [usize],
    /// Actuated coordinates (the outputs): in input order where the inputs are collocated (input
    /// j drives `actuated[j]`), in output order otherwise.
    pub actuated: &'static [usize],
    /// Whether each input drives its own actuated coordinate and nothing else; otherwise the
    /// inputs act through generalized forces (a thrust that turns with the body) and the
    /// linearization inverts H11 of (21).
    pub collocated: bool,
    /// Unactuated coordinates, in coordinate order.
    pub unactuated: &'static [usize],
    /// Parameters, in order.
    pub parameters: &'static [ParameterInfo],
    /// The domain constraints, as written (each expression must stay positive).
    pub domain: &'static [&'static str],
    /// The parameters only the dissipation uses (the friction coefficients): zero, they leave the
    /// model frictionless and otherwise unchanged, as the design model (20) is.
    pub dissipation: &'static [&'static str],
}

impl ModelInfo {
    /// Number of generalized coordinates n.
    pub fn n(&self) -> usize {
        self.coordinates.len()
    }
    /// Number of inputs (= actuated coordinates) k.
    pub fn k(&self) -> usize {
        self.inputs.len()
    }
    /// Number of unactuated coordinates n - k.
    pub fn u(&self) -> usize {
        self.unactuated.len()
    }
}

/// Why a model function could not be evaluated at a point.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EvalError {
    /// The point is outside the model's domain (for the pendulum: outside U).
    #[error("the state is outside the model's domain: `{constraint}` does not hold")]
    OutOfDomain {
        /// The violated constraint, as written in the model file.
        constraint: &'static str,
    },
    /// The mass matrix (or its unactuated block) is not positive definite here.
    #[error("the mass matrix is singular or not positive definite here (pivot `{pivot}`)")]
    Singular {
        /// The pivot that was not positive.
        pivot: &'static str,
    },
    /// A slice had the wrong length.
    #[error("argument `{argument}` has length {got}, expected {expected}")]
    Dimension {
        /// The argument's name.
        argument: &'static str,
        /// The length the model needs.
        expected: usize,
        /// The length given.
        got: usize,
    },
}

/// An unknown parameter name.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("model `{model}` has no parameter `{name}` (it has: {known})")]
pub struct UnknownParameter {
    /// The model's name.
    pub model: &'static str,
    /// The name asked for.
    pub name: String,
    /// The model's parameter names, comma-separated.
    pub known: String,
}

/// A mechanical model's equations, as generated from its model file.
pub trait MechanicalModel: Send + Sync {
    /// Names, dimensions and structure.
    fn info(&self) -> &'static ModelInfo;
    /// The current value of a parameter.
    fn parameter(&self, name: &str) -> Result<f64, UnknownParameter>;
    /// Sets a parameter (friction coefficients are parameters: zero them for the design model (20)).
    fn set_parameter(&mut self, name: &str, value: f64) -> Result<(), UnknownParameter>;
    /// Whether `q` satisfies every domain constraint.
    fn in_domain(&self, q: &[f64]) -> bool;
    /// Kinetic and potential energy (T, V) at `(q, q')`.
    fn energy(&self, q: &[f64], qd: &[f64]) -> Result<(f64, f64), EvalError>;
    /// The mass matrix D(q) of (19), row-major into `out` (n x n).
    fn mass_matrix(&self, q: &[f64], out: &mut [f64]) -> Result<(), EvalError>;
    /// The explicit accelerations q'' = D^-1 (Q - C q' - G) of (19), with inputs `u` and
    /// disturbance channels `vf` (one per coordinate; zeros for none).
    fn accelerations(
        &self,
        q: &[f64],
        qd: &[f64],
        u: &[f64],
        vf: &[f64],
        out: &mut [f64],
    ) -> Result<(), EvalError>;
    /// The blocks of (21): `q''_a = H11 u + H12`, `q''_u = H21 u + H22` (row-major; H11 k x k,
    /// H12 k, H21 (n-k) x k, H22 n-k).
    #[allow(clippy::too_many_arguments)]
    fn h_blocks(
        &self,
        q: &[f64],
        qd: &[f64],
        vf: &[f64],
        h11: &mut [f64],
        h12: &mut [f64],
        h21: &mut [f64],
        h22: &mut [f64],
    ) -> Result<(), EvalError>;
    /// The inputs that realize the actuated accelerations `v` (the partial feedback linearization
    /// (23), `u = H11^-1 (v - H12)`).
    fn input_for(
        &self,
        q: &[f64],
        qd: &[f64],
        v: &[f64],
        vf: &[f64],
        out: &mut [f64],
    ) -> Result<(), EvalError>;
    /// The internal dynamics `zeta' = s(zeta, xi, v)` of (7), (24)-(26) (2(n-k) entries).
    ///
    /// Contract: every domain constraint is checked on the `q` that `xi` and `zeta` make (the
    /// positions among them), and a violated one is [`EvalError::OutOfDomain`] naming it, exactly
    /// where [`in_domain`](Self::in_domain) is false (the generator emits every constraint in
    /// every function). Stable inversion relies on it: it does not call `in_domain` besides.
    fn internal_dynamics(
        &self,
        zeta: &[f64],
        xi: &[f64],
        v: &[f64],
        vf: &[f64],
        out: &mut [f64],
    ) -> Result<(), EvalError>;
    /// The Jacobians of the internal dynamics with respect to `zeta`, `xi` and `v`, row-major
    /// (`d_zeta`: 2(n-k) x 2(n-k), `d_xi`: 2(n-k) x 2k, `d_v`: 2(n-k) x k).
    #[allow(clippy::too_many_arguments)]
    fn internal_jacobian(
        &self,
        zeta: &[f64],
        xi: &[f64],
        v: &[f64],
        vf: &[f64],
        d_zeta: &mut [f64],
        d_xi: &mut [f64],
        d_v: &mut [f64],
    ) -> Result<(), EvalError>;
}

/// Implements [`MechanicalModel`] for a generated module's `Model` (a struct with a `params:
/// Params` field) through the module's array-typed functions (`check_domain`, `kinetic_energy`,
/// `accelerations`, ...), checking every slice's length against the model's dimensions: `n`
/// coordinates, `k` inputs, `zeta` internal states and `xi` output states. The glue is the same for
/// every model, so it lives here rather than in each generated file, which keeps to the equations.
#[macro_export]
macro_rules! mechanical_model {
    (n = $n:literal, k = $k:literal, zeta = $z:literal, xi = $x:literal) => {
        impl $crate::MechanicalModel for Model {
            fn info(&self) -> &'static $crate::ModelInfo {
                &INFO
            }

            fn parameter(&self, name: &str) -> Result<f64, $crate::UnknownParameter> {
                self.params
                    .get(name)
                    .ok_or_else(|| $crate::model::glue::unknown(&INFO, name))
            }

            fn set_parameter(
                &mut self,
                name: &str,
                value: f64,
            ) -> Result<(), $crate::UnknownParameter> {
                if self.params.set(name, value) {
                    Ok(())
                } else {
                    Err($crate::model::glue::unknown(&INFO, name))
                }
            }

            fn in_domain(&self, q: &[f64]) -> bool {
                $crate::model::glue::array::<$n>(q, "q")
                    .is_ok_and(|q| check_domain(&self.params, q).is_ok())
            }

            fn energy(&self, q: &[f64], qd: &[f64]) -> Result<(f64, f64), $crate::EvalError> {
                use $crate::model::glue::array;
                let (q, qd) = (array::<$n>(q, "q")?, array::<$n>(qd, "qd")?);
                Ok((
                    kinetic_energy(&self.params, q, qd)?,
                    potential_energy(&self.params, q)?,
                ))
            }

            fn mass_matrix(&self, q: &[f64], out: &mut [f64]) -> Result<(), $crate::EvalError> {
                use $crate::model::glue::{array, write_matrix};
                let d = mass_matrix(&self.params, array::<$n>(q, "q")?)?;
                write_matrix(&d, out, "out")
            }

            fn accelerations(
                &self,
                q: &[f64],
                qd: &[f64],
                u: &[f64],
                vf: &[f64],
                out: &mut [f64],
            ) -> Result<(), $crate::EvalError> {
                use $crate::model::glue::{array, write_vector};
                let a = accelerations(
                    &self.params,
                    array::<$n>(q, "q")?,
                    array::<$n>(qd, "qd")?,
                    array::<$k>(u, "u")?,
                    array::<$n>(vf, "vf")?,
                )?;
                write_vector(&a, out, "out")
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
            ) -> Result<(), $crate::EvalError> {
                use $crate::model::glue::{array, write_matrix, write_vector};
                let (a11, a12, a21, a22) = h_blocks(
                    &self.params,
                    array::<$n>(q, "q")?,
                    array::<$n>(qd, "qd")?,
                    array::<$n>(vf, "vf")?,
                )?;
                write_matrix(&a11, h11, "h11")?;
                write_vector(&a12, h12, "h12")?;
                write_matrix(&a21, h21, "h21")?;
                write_vector(&a22, h22, "h22")
            }

            fn input_for(
                &self,
                q: &[f64],
                qd: &[f64],
                v: &[f64],
                vf: &[f64],
                out: &mut [f64],
            ) -> Result<(), $crate::EvalError> {
                use $crate::model::glue::{array, write_vector};
                let u = input_for(
                    &self.params,
                    array::<$n>(q, "q")?,
                    array::<$n>(qd, "qd")?,
                    array::<$k>(v, "v")?,
                    array::<$n>(vf, "vf")?,
                )?;
                write_vector(&u, out, "out")
            }

            // Inlinable into the inversion's loops, where the slices' lengths are constants and
            // their checks fold away.
            #[inline]
            fn internal_dynamics(
                &self,
                zeta: &[f64],
                xi: &[f64],
                v: &[f64],
                vf: &[f64],
                out: &mut [f64],
            ) -> Result<(), $crate::EvalError> {
                use $crate::model::glue::{array, write_vector};
                let s = internal_dynamics(
                    &self.params,
                    array::<$z>(zeta, "zeta")?,
                    array::<$x>(xi, "xi")?,
                    array::<$k>(v, "v")?,
                    array::<$n>(vf, "vf")?,
                )?;
                write_vector(&s, out, "out")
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
            ) -> Result<(), $crate::EvalError> {
                use $crate::model::glue::{array, write_matrix};
                let (jz, jx, jv) = internal_jacobian(
                    &self.params,
                    array::<$z>(zeta, "zeta")?,
                    array::<$x>(xi, "xi")?,
                    array::<$k>(v, "v")?,
                    array::<$n>(vf, "vf")?,
                )?;
                write_matrix(&jz, d_zeta, "d_zeta")?;
                write_matrix(&jx, d_xi, "d_xi")?;
                write_matrix(&jv, d_v, "d_v")
            }
        }
    };
}

/// Helpers the generated trait implementations ([`mechanical_model!`](crate::mechanical_model))
/// use to move between slices and fixed arrays.
pub mod glue {
    use super::{EvalError, ModelInfo, UnknownParameter};

    /// The error for a parameter `name` that the model of `info` does not have, listing those it has.
    pub fn unknown(info: &ModelInfo, name: &str) -> UnknownParameter {
        UnknownParameter {
            model: info.name,
            name: name.to_string(),
            known: info
                .parameters
                .iter()
                .map(|p| p.name)
                .collect::<Vec<_>>()
                .join(", "),
        }
    }

    /// Borrows a slice as a fixed-size array, or reports its length.
    pub fn array<'a, const N: usize>(
        s: &'a [f64],
        argument: &'static str,
    ) -> Result<&'a [f64; N], EvalError> {
        s.try_into().map_err(|_| EvalError::Dimension {
            argument,
            expected: N,
            got: s.len(),
        })
    }

    /// Copies a vector into `out`, checking its length.
    pub fn write_vector<const N: usize>(
        v: &[f64; N],
        out: &mut [f64],
        argument: &'static str,
    ) -> Result<(), EvalError> {
        if out.len() != N {
            return Err(EvalError::Dimension {
                argument,
                expected: N,
                got: out.len(),
            });
        }
        out.copy_from_slice(v);
        Ok(())
    }

    /// Copies a matrix into `out` row-major, checking its length.
    pub fn write_matrix<const R: usize, const C: usize>(
        m: &[[f64; C]; R],
        out: &mut [f64],
        argument: &'static str,
    ) -> Result<(), EvalError> {
        if out.len() != R * C {
            return Err(EvalError::Dimension {
                argument,
                expected: R * C,
                got: out.len(),
            });
        }
        for (dst, row) in out.chunks_exact_mut(C.max(1)).zip(m) {
            dst.copy_from_slice(row);
        }
        Ok(())
    }
}
