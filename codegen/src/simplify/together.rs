//! A sum brought over a common denominator, and the count, on exponent lists, of its numerator's
//! distinct terms that turns most sums down before anything is built.

use symbolic::{Expr, LinearMap, Node, Rational, num, pow, product};

use super::Monomial;
use super::horner::gcd;

/// The expanded sum brought over a common denominator in each sum-valued base that appears with
/// negative integer powers: `a / h^2 + b / h^4 = (a h^2 + b) / h^4` with `h^2` multiplied out, so
/// that numerators can cancel (the Coriolis terms of a pendulum written by its points' positions
/// collapse this way). With `whole`, terms without a base take part too (`1 + X^2 / h2 = (h2 +
/// X^2) / h2`), which is slower and for emission rarely pays; the determinant of a pivot block
/// asks for it. `None` when there is no such base, or when nothing cancels.
pub(crate) fn together(e: Expr, whole: bool) -> Option<Expr> {
    let terms = e.with_node(|n| match n {
        Node::Add(ts) => Some(ts.to_vec()),
        _ => None,
    })?;
    together_terms(&terms, &symbolic::monomials(&terms), whole)
}

/// [`together`] of the sum of `terms`, whose [`monomial`](super::monomial)s are `monomials`.
pub(super) fn together_terms(terms: &[Expr], monomials: &[Monomial], whole: bool) -> Option<Expr> {
    // Per sum-valued base: the smallest and largest negative power among the terms, and how
    // many terms carry it. A list: a sum has few distinct denominators.
    let mut denominators: Vec<(Expr, (i128, i128, usize))> = Vec::new();
    for (_, powers) in monomials {
        for &(b, x) in powers {
            // The exponent first: it is at hand, the base is looked up in the arena.
            if let Some(k) = x.as_integer()
                && k < 0
                && b.is_sum()
            {
                match denominators.iter_mut().find(|d| d.0 == b) {
                    Some((_, entry)) => *entry = (entry.0.min(-k), entry.1.max(-k), entry.2 + 1),
                    None => denominators.push((b, (-k, -k, 1))),
                }
            }
        }
    }
    if whole {
        // A term without the base has it to the power zero (`1 + X^2 / h2` is `(h2 + X^2) / h2`).
        for (_, entry) in &mut denominators {
            if entry.2 < terms.len() {
                entry.0 = 0;
            }
        }
    }
    // Only where a base appears to different powers can numerators cancel; elsewhere multiplying
    // out would only cost time.
    if !denominators.iter().any(|&(_, (lo, hi, _))| lo != hi) {
        return None;
    }
    let mut bases: Vec<(Expr, i128)> = denominators
        .into_iter()
        .map(|(b, (_, hi, _))| (b, hi))
        .collect();
    bases.sort_by(|a, b| symbolic::order::cmp_exprs(a.0, b.0));
    // Most sums do not cancel over the denominator: counted on exponent lists, they are turned
    // down before a product is built or a term interned.
    if numerator_terms(monomials, &bases, terms.len()).is_some_and(|n| n >= terms.len()) {
        return None;
    }
    let scale: Vec<Expr> = bases
        .iter()
        .map(|&(b, k)| pow(b, num(Rational::int(k))))
        .collect();
    let numerators: Vec<Expr> = terms
        .iter()
        .map(|&t| product(std::iter::once(t).chain(scale.iter().copied())))
        .collect();
    // Without cancellation the combined form only costs more (and factoring it, time).
    let numerator = symbolic::expanded_sum_below(&numerators, terms.len())?;
    let denominator = bases.iter().map(|&(b, k)| pow(b, num(Rational::int(-k))));
    Some(product(denominator.chain([numerator])))
}

/// The most distinct bases [`numerator_terms`] keeps exponents of.
const LANES: usize = 16;

/// A monomial's exponents, twice each (so that square roots are integers), by base: the base of
/// each lane is kept by [`Lanes`]. Exponents enter below 128 in magnitude and at most a few dozen
/// are added up (see [`Magnitudes::safe`]), so the lanes cannot overflow.
type Exponents = [i16; LANES];

/// The bases of the exponent lists of one [`numerator_terms`], and the terms of the sums that it
/// multiplies out, as exponent lists with their coefficients.
#[derive(Default)]
struct Lanes {
    bases: Vec<Expr>,
    /// Which lanes hold a sum, whose integer powers the expansion would multiply out.
    sums: u16,
    expanded: Vec<(Expr, Vec<(Exponents, Rational)>)>,
}

impl Lanes {
    /// Adds `base^e` to `exponents`; `None` for a base or exponent this count does not model.
    fn add(&mut self, exponents: &mut Exponents, base: Expr, e: Rational) -> Option<()> {
        let lane = match self.bases.iter().position(|&b| b == base) {
            Some(i) => i,
            None if self.bases.len() < LANES => {
                // Only bases that no product rewrites: the expansion only adds their exponents.
                let sum = base.with_node(|n| match n {
                    Node::Sym(_) | Node::Call(..) | Node::Atan2(..) => Some(false),
                    Node::Add(_) => Some(true),
                    Node::Num(_) | Node::Mul(_) | Node::Pow(..) => None,
                })?;
                self.sums |= u16::from(sum) << self.bases.len();
                self.bases.push(base);
                self.bases.len() - 1
            }
            None => return None,
        };
        let twice = match e.denom() {
            1 => e.numer().checked_mul(2)?,
            2 => e.numer(),
            _ => return None,
        };
        exponents[lane] += i16::try_from(twice).ok().filter(|t| t.abs() < 128)?;
        Some(())
    }

    /// Whether a sum came to an integer power that the expansion would multiply out (`sqrt(s)
    /// sqrt(s)`): its terms would then join the others, which this count does not follow.
    fn recombined(&self, exponents: &Exponents) -> bool {
        let mut sums = self.sums;
        while sums != 0 {
            let twice = exponents[sums.trailing_zeros() as usize];
            if twice % 2 == 0 && (2..=32).contains(&twice) {
                return true;
            }
            sums &= sums - 1;
        }
        false
    }

    /// The index in `expanded` of the terms of the expanded sum `s`.
    fn terms_of(&mut self, s: Expr) -> Option<usize> {
        if let Some(i) = self.expanded.iter().position(|(b, _)| *b == s) {
            return Some(i);
        }
        // All terms taken apart in one borrow of the arena.
        let terms = s.with_node(|n| match n {
            Node::Add(ts) => Some(symbolic::monomials(ts)),
            _ => None,
        })?;
        let mut out = Vec::with_capacity(terms.len());
        for (c, powers) in terms {
            let mut exponents = [0; LANES];
            for (b, e) in powers {
                self.add(&mut exponents, b, e)?;
            }
            if self.recombined(&exponents) {
                return None;
            }
            out.push((exponents, c));
        }
        self.expanded.push((s, out));
        Some(self.expanded.len() - 1)
    }
}

/// A bound on the numbers of one [`numerator_terms`] under which no exact sum or product of them,
/// in any order and grouping, overflows: the largest numerator, the lcm of the denominators, the
/// most numbers multiplied together, and how many products are added.
struct Magnitudes {
    numerator: u128,
    denominators: i128,
    factors: u32,
    products: u128,
}

impl Magnitudes {
    /// Counts `c` among the numbers multiplied; `None` if the lcm overflows.
    fn add(&mut self, c: Rational) -> Option<()> {
        self.numerator = self.numerator.max(c.numer().unsigned_abs());
        let d = c.denom();
        if d != 1 && self.denominators % d != 0 {
            self.denominators = (self.denominators / gcd(self.denominators, d)).checked_mul(d)?;
        }
        Some(())
    }

    /// Whether every number the expansion makes is far from overflowing: a product of `F`
    /// numbers has a numerator below `n^F` and a denominator dividing `d^F`, a sum of `P` of them
    /// a numerator below `P n^F d^F`, and adding two such multiplies a numerator by at most
    /// `d^F` once more. Then the constructors fold every constant, whatever their order, and
    /// the count's own integers (each product times `d^F`) fit too. It also bounds `F` by 40.
    fn safe(&self) -> bool {
        let bits = |x: u128| 128 - x.leading_zeros();
        let per_factor = bits(self.numerator.max(1)) + 2 * bits(self.denominators.unsigned_abs());
        2 * bits(self.products) + self.factors * per_factor <= 120
    }
}

/// Exponent lists with integer coefficients, collected.
struct Tally(LinearMap<Exponents, i128>);

impl Default for Tally {
    fn default() -> Tally {
        // Exponent lists are 32 bytes: comparing them against every entry soon costs more than
        // hashing one, so the index starts earlier than for small keys.
        Tally(LinearMap::with_capacity(8, 16))
    }
}

impl Tally {
    fn add(&mut self, e: Exponents, c: i128) -> Option<()> {
        self.0.add(e, c, |acc, c| {
            *acc = acc.checked_add(c)?;
            Some(())
        })
    }

    fn terms(&self) -> &[(Exponents, i128)] {
        self.0.entries()
    }

    fn clear(&mut self) {
        self.0.clear();
    }
}

/// A term of [`numerator_terms`] scaled by the denominator: its exponents and coefficient, the
/// range of the sums it multiplies out (by their index in [`Lanes::expanded`], with their powers),
/// and how many numbers each of its products multiplies.
struct Plan {
    exponents: Exponents,
    coefficient: Rational,
    sums: std::ops::Range<usize>,
    factors: u32,
    /// The exponents in the lanes that no multiplied-out term touches, by which plans are
    /// grouped: all zero until the lanes are known.
    group: Exponents,
}

/// How many terms the expanded sum of the terms with `monomials`, each multiplied by every
/// `b^k` of `scale`, has, as [`symbolic::expanded_sum_below`] counts them; counted on exponent
/// lists, without interning a product. `None` where this cannot tell: a base that a product
/// rewrites (numbers, symbolic exponents), a sum that comes to a power the expansion multiplies
/// out, roots other than square roots, or numbers large enough for an overflow to leave constants
/// unfolded. Under that bound the coefficients are integers over one common denominator, added
/// exactly in `i128`. Once the count is known to reach `limit`, it may stop there: the number is
/// then at least `limit`, not the whole count.
fn numerator_terms(monomials: &[Monomial], scale: &[(Expr, i128)], limit: usize) -> Option<usize> {
    let mut lanes = Lanes::default();
    let mut magnitudes = Magnitudes {
        numerator: 0,
        denominators: 1,
        factors: 0,
        products: 0,
    };
    let mut plans: Vec<Plan> = Vec::with_capacity(monomials.len());
    let mut multiplied: Vec<(usize, u32)> = Vec::new();
    for (c, powers) in monomials {
        let mut exponents = [0; LANES];
        let start = multiplied.len();
        let mut factors = 1;
        let mut paths: u128 = 1;
        let mut take = |lanes: &mut Lanes, b: Expr, e: Rational| -> Option<()> {
            match e.as_integer() {
                Some(0) => {}
                Some(n) if (1..=16).contains(&n) && b.is_sum() => {
                    let s = lanes.terms_of(b)?;
                    let n = n as u32;
                    multiplied.push((s, n));
                    factors += n;
                    paths = paths.saturating_mul((lanes.expanded[s].1.len() as u128).pow(n));
                }
                _ => lanes.add(&mut exponents, b, e)?,
            }
            Some(())
        };
        for &(b, k) in scale {
            let e = powers
                .iter()
                .find(|p| p.0 == b)
                .map_or(Rational::ZERO, |p| p.1);
            take(&mut lanes, b, e.checked_add(Rational::int(k))?)?;
        }
        for &(b, e) in powers {
            if scale.iter().all(|s| s.0 != b) {
                take(&mut lanes, b, e)?;
            }
        }
        if lanes.recombined(&exponents) {
            return None;
        }
        magnitudes.add(*c)?;
        magnitudes.factors = magnitudes.factors.max(factors);
        magnitudes.products = magnitudes.products.saturating_add(paths);
        plans.push(Plan {
            exponents,
            coefficient: *c,
            sums: start..multiplied.len(),
            factors,
            group: [0; LANES],
        });
    }
    for (_, terms) in &lanes.expanded {
        for &(_, c) in terms {
            magnitudes.add(c)?;
        }
    }
    if !magnitudes.safe() {
        return None;
    }
    // Every product times `d^F`, `F` the most numbers in one: an integer.
    let d = magnitudes.denominators;
    let integer = |c: Rational| c.numer().checked_mul(d / c.denom());
    let expanded: Vec<Vec<(Exponents, i128, bool)>> = lanes
        .expanded
        .iter()
        .map(|(_, terms)| {
            terms
                .iter()
                .map(|&(e, c)| {
                    let has_sum = (0..LANES).any(|i| lanes.sums & (1 << i) != 0 && e[i] != 0);
                    Some((e, integer(c)?, has_sum))
                })
                .collect::<Option<Vec<_>>>()
        })
        .collect::<Option<_>>()?;
    // Lanes that no multiplied-out term touches keep a plan's exponents in all its products, so
    // plans that differ there make distinct terms: such groups are counted apart, and the count
    // stops once it reaches `limit`. A multiplied-out term with a sum in it could recombine,
    // which only the whole count notices: then all plans are one group.
    let mut touched = [false; LANES];
    let mut recombines = false;
    for &(e, _, has_sum) in expanded.iter().flatten() {
        recombines |= has_sum;
        for (t, x) in touched.iter_mut().zip(e) {
            *t |= x != 0;
        }
    }
    if !recombines {
        for plan in &mut plans {
            for ((g, &x), &t) in plan.group.iter_mut().zip(&plan.exponents).zip(&touched) {
                if !t {
                    *g = x;
                }
            }
        }
    }
    // Sorted by reference: a plan is large to move (sorting the plans themselves measured 14 000
    // instructions more over the pendulum).
    let mut plans: Vec<&Plan> = plans.iter().collect();
    if !recombines {
        // Comparing in place: the key copied out for each comparison (`sort_by_key`) measured
        // 28 000 instructions more over the pendulum.
        #[allow(clippy::unnecessary_sort_by)]
        plans.sort_by(|a, b| a.group.cmp(&b.group));
    }
    // A plan's products, collected in `stage` (`next` is scratch).
    let expand = |plan: &Plan, stage: &mut Tally, next: &mut Tally| -> Option<()> {
        let c = (plan.factors..magnitudes.factors)
            .try_fold(integer(plan.coefficient)?, |c, _| c.checked_mul(d))?;
        stage.clear();
        stage.add(plan.exponents, c)?;
        for &(s, n) in &multiplied[plan.sums.clone()] {
            for _ in 0..n {
                next.clear();
                for &(a, ca) in stage.terms() {
                    for &(b, cb, has_sum) in &expanded[s] {
                        let mut e = a;
                        for (x, y) in e.iter_mut().zip(b) {
                            *x += y;
                        }
                        if has_sum && lanes.recombined(&e) {
                            return None;
                        }
                        next.add(e, ca.checked_mul(cb)?)?;
                    }
                }
                std::mem::swap(stage, next);
            }
        }
        Some(())
    };
    let nonzero = |t: &Tally| t.terms().iter().filter(|t| t.1 != 0).count();
    // A plan alone in its group has as many terms as the product of the sums it multiplies out
    // (multiplying by its monomial only moves them): one count for each such product.
    let mut alone: Vec<(&[(usize, u32)], usize)> = Vec::new();
    let mut collected = Tally::default();
    let (mut stage, mut next) = (Tally::default(), Tally::default());
    let mut count = 0;
    for group in plans.chunk_by(|a, b| a.group == b.group) {
        count += match group {
            [plan] => {
                let sums = &multiplied[plan.sums.clone()];
                match alone.iter().find(|a| a.0 == sums) {
                    Some(&(_, n)) => n,
                    None => {
                        expand(plan, &mut stage, &mut next)?;
                        alone.push((sums, nonzero(&stage)));
                        nonzero(&stage)
                    }
                }
            }
            _ => {
                collected.clear();
                for &plan in group {
                    expand(plan, &mut stage, &mut next)?;
                    for &(e, c) in stage.terms() {
                        collected.add(e, c)?;
                    }
                }
                nonzero(&collected)
            }
        };
        if count >= limit {
            break;
        }
    }
    Some(count)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::simplify::monomial;
    use crate::simplify::tests::vars;
    use symbolic::{Func, expand, sum};

    #[test]
    fn numerators_counted_on_exponent_lists_are_those_multiplied_out() {
        // Sums over powers of one or two denominators, with square roots of them, other roots,
        // symbolic exponents and large coefficients among the terms: wherever `numerator_terms`
        // tells, it tells the length of the sum `expanded_sum_below` builds.
        let (a, b, c) = vars();
        let h = a.powi(2) - b.powi(2);
        let k = c.powi(2) - 2 * a + 1;
        // Its square multiplied out holds `sqrt(k)^2 = k`, a sum to multiply out again.
        let r = a + k.sqrt();
        let mut state = 41u64;
        let mut below = |n: u64| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 33) % n
        };
        let (mut told, mut cancelled, mut stopped_early) = (0, 0, 0);
        for _ in 0..1000 {
            let mut terms: Vec<Expr> = (0..2 + below(5))
                .map(|_| {
                    let coefficient = [1, -1, 2, 3, -4, i128::MAX / 5][below(6) as usize];
                    let d = [1, 1, 3, 2][below(4) as usize];
                    let mut f = vec![num(Rational::new(coefficient, d).unwrap_or(Rational::ONE))];
                    for _ in 0..below(4) {
                        f.push(match below(11) {
                            0 => a,
                            1 => b.powi(2),
                            2 => c,
                            3 => symbolic::call(Func::Sin, a),
                            4 => h.recip(),
                            5 => h.powi(-2),
                            6 => h.sqrt().recip(),
                            7 => k.powi(-1 - below(2) as i64),
                            8 => r.powi(-1 - below(2) as i64),
                            9 => k.sqrt(),
                            _ => [
                                h.pow(num(Rational::new(1, 3).unwrap_or(Rational::ONE))),
                                a.pow(c),
                                h.sqrt(),
                            ][below(3) as usize],
                        });
                    }
                    product(f)
                })
                .collect();
            // `m (1 + b^2 / h - a^2 / h)` is zero over `h`.
            if below(3) == 0 {
                terms.truncate(1);
                let m = [a, c, 2 * a * c, symbolic::call(Func::Sin, a) * b][below(4) as usize];
                terms.extend([m, m * b.powi(2) / h, -(m * a.powi(2) / h)]);
            }
            let e = expand(sum(terms));
            let Node::Add(terms) = e.node() else { continue };
            let monomials: Vec<_> = terms.iter().map(|&t| monomial(t)).collect();
            let mut bases: Vec<(Expr, i128)> = Vec::new();
            for (_, powers) in &monomials {
                for &(base, x) in powers {
                    if let (true, Some(k)) = (base.is_sum(), x.as_integer())
                        && k < 0
                    {
                        match bases.iter_mut().find(|p| p.0 == base) {
                            Some(p) => p.1 = p.1.max(-k),
                            None => bases.push((base, -k)),
                        }
                    }
                }
            }
            if bases.is_empty() {
                continue;
            }
            let numerators: Vec<Expr> = terms
                .iter()
                .map(|&t| {
                    product(std::iter::once(t).chain(bases.iter().map(|&(b, k)| b.powi(k as i64))))
                })
                .collect();
            let built = symbolic::expanded_sum_below(&numerators, usize::MAX).map(|s| {
                s.with_node(|n| match n {
                    Node::Add(ts) => ts.len(),
                    Node::Num(r) if r.is_zero() => 0,
                    _ => 1,
                })
            });
            let whole = numerator_terms(&monomials, &bases, usize::MAX);
            // Stopping at the number of terms decides as the whole count does.
            let len = terms.len();
            let stopped = numerator_terms(&monomials, &bases, len);
            assert_eq!(
                stopped.map(|n| n >= len),
                whole.map(|n| n >= len),
                "{e} over {bases:?}"
            );
            assert!(stopped.is_none_or(|n| n >= len || Some(n) == whole));
            stopped_early += usize::from(stopped != whole);
            if let Some(n) = whole {
                assert_eq!(Some(n), built, "{e} over {bases:?}");
                told += 1;
                cancelled += usize::from(n < len);
            }
        }
        assert!(
            told > 200 && cancelled > 50 && stopped_early > 20,
            "{told} {cancelled} {stopped_early}"
        );
    }
}
