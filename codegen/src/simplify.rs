//! Simplification for emission: expand so that like terms meet and cancel, then pull common
//! factors out of every sum (`a x / h^4 + b x^3 / h^4 = x (a + b x^2) / h^4`), which is what a person
//! deriving Appendix A by hand does, and what keeps the operation count of the emitted code low.

use rustc_hash::FxHashMap;
use symbolic::{Expr, Func, Node, Rational, expand, num, pow, product, sum};

/// The form in which an expression is emitted: expanded (like terms cancel), then factored
/// (common factors out of every sum, `sin^2 + cos^2 = 1`, binomial squares); what a person would
/// write by hand.
pub fn for_emission(e: Expr) -> Expr {
    // The functions of one model share most of their expressions (the same pivots, the same
    // forces), so the result is cached for the thread, like the arena it refers to.
    thread_local! {
        static CACHE: std::cell::RefCell<FxHashMap<Expr, Expr>> = std::cell::RefCell::new(FxHashMap::default());
    }
    if let Some(r) = CACHE.with(|c| c.borrow().get(&e).copied()) {
        return r;
    }
    let expanded = expand(e);
    let plain = factor(expanded);
    let r = match together(expanded, false) {
        Some(t) => {
            let t = factor(t);
            if op_count(t) < op_count(plain) {
                t
            } else {
                plain
            }
        }
        None => plain,
    };
    CACHE.with(|c| c.borrow_mut().insert(e, r));
    r
}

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
    // Per sum-valued base: the smallest and largest negative power among the terms, and how
    // many terms carry it. A list: a sum has few distinct denominators.
    let mut denominators: Vec<(Expr, (i128, i128, usize))> = Vec::new();
    let monomials = symbolic::monomials(&terms);
    for (_, powers) in &monomials {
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
    if numerator_terms(&monomials, &bases).is_some_and(|n| n >= terms.len()) {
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
        let terms = s.with_node(|n| match n {
            Node::Add(ts) => Some(ts.to_vec()),
            _ => None,
        })?;
        let mut out = Vec::with_capacity(terms.len());
        for t in terms {
            let (c, powers) = monomial(t);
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

/// Exponent lists with integer coefficients, collected; searched linearly while small.
#[derive(Default)]
struct Tally {
    terms: Vec<(Exponents, i128)>,
    index: Option<FxHashMap<Exponents, usize>>,
}

impl Tally {
    const LINEAR: usize = 24;

    fn add(&mut self, e: Exponents, c: i128) -> Option<()> {
        let found = match &self.index {
            Some(m) => m.get(&e).copied(),
            None => self.terms.iter().position(|t| t.0 == e),
        };
        if let Some(i) = found {
            self.terms[i].1 = self.terms[i].1.checked_add(c)?;
            return Some(());
        }
        self.terms.push((e, c));
        match &mut self.index {
            Some(m) => {
                m.insert(e, self.terms.len() - 1);
            }
            None if self.terms.len() > Self::LINEAR => {
                self.index = Some(
                    self.terms
                        .iter()
                        .enumerate()
                        .map(|(i, t)| (t.0, i))
                        .collect(),
                );
            }
            None => {}
        }
        Some(())
    }

    fn clear(&mut self) {
        self.terms.clear();
        self.index = None;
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
}

/// How many terms the expanded sum of the terms with `monomials`, each multiplied by every
/// `b^k` of `scale`, has, as [`symbolic::expanded_sum_below`] counts them; counted on exponent
/// lists, without interning a product. `None` where this cannot tell: a base that a product
/// rewrites (numbers, symbolic exponents), a sum that comes to a power the expansion multiplies
/// out, roots other than square roots, or numbers large enough for an overflow to leave constants
/// unfolded. Under that bound the coefficients are integers over one common denominator, added
/// exactly in `i128`.
fn numerator_terms(
    monomials: &[(Rational, Vec<(Expr, Rational)>)],
    scale: &[(Expr, i128)],
) -> Option<usize> {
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
    let mut collected = Tally::default();
    let (mut stage, mut next) = (Tally::default(), Tally::default());
    for plan in plans {
        let c = (plan.factors..magnitudes.factors)
            .try_fold(integer(plan.coefficient)?, |c, _| c.checked_mul(d))?;
        stage.clear();
        stage.add(plan.exponents, c)?;
        for &(s, n) in &multiplied[plan.sums] {
            for _ in 0..n {
                next.clear();
                for &(a, ca) in &stage.terms {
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
                std::mem::swap(&mut stage, &mut next);
            }
        }
        for &(e, c) in &stage.terms {
            collected.add(e, c)?;
        }
    }
    Some(collected.terms.iter().filter(|t| t.1 != 0).count())
}

/// Arithmetic operations of `e` with sharing (what the emitted code costs).
fn op_count(e: Expr) -> usize {
    symbolic::post_order(&[e])
        .into_iter()
        .map(|x| {
            x.with_node(|n| match n {
                Node::Add(ts) => ts.len() - 1,
                Node::Mul(fs) => fs.len() - 1,
                Node::Pow(..) | Node::Call(..) | Node::Atan2(..) => 1,
                Node::Num(_) | Node::Sym(_) => 0,
            })
        })
        .sum()
}

/// A term as its coefficient and its factors' exponents.
pub(crate) use symbolic::monomial;

fn gcd(a: i128, b: i128) -> i128 {
    let (mut a, mut b) = (a.abs(), b.abs());
    // 128-bit division is a library call; coefficients nearly always fit 64 bits.
    if let (Ok(mut x), Ok(mut y)) = (u64::try_from(a), u64::try_from(b)) {
        while y != 0 {
            (x, y) = (y, x % y);
        }
        return i128::from(x);
    }
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// The rational gcd of the coefficients (negative if all are), so that `6a + 9b = 3 (2a + 3b)`.
pub(crate) fn coefficient_gcd(coefficients: impl IntoIterator<Item = Rational>) -> Rational {
    let (mut num_gcd, mut den_lcm, mut all_negative) = (0i128, 1i128, true);
    for c in coefficients {
        num_gcd = gcd(num_gcd, c.numer());
        // An integer leaves the lcm as it is (and 128-bit division is a library call).
        if !c.is_integer() {
            let g = gcd(den_lcm, c.denom());
            den_lcm = den_lcm / g * c.denom();
        }
        all_negative &= c.is_negative();
    }
    let g = Rational::new(num_gcd.max(1), den_lcm.max(1)).unwrap_or(Rational::ONE);
    if all_negative {
        g.checked_neg().unwrap_or(g)
    } else {
        g
    }
}

/// A term as Horner's rule works on it: its coefficient and its factors' exponents. Dividing a
/// factor out or scaling the coefficient edits the lists; the term is interned only once, when
/// it leaves the rule.
#[derive(Clone, Debug)]
struct Term {
    coefficient: Rational,
    factors: Vec<(Expr, Rational)>,
    /// The interned term the lists were read from, while they are unchanged: most terms leave
    /// the rule as they came, and rebuilding them would only make the same node again.
    interned: Option<Expr>,
}

impl Term {
    fn of(t: Expr) -> Term {
        let (coefficient, factors) = monomial(t);
        Term {
            coefficient,
            factors,
            interned: Some(t),
        }
    }

    /// A term built from its lists, with no interned form yet.
    fn new(coefficient: Rational, factors: Vec<(Expr, Rational)>) -> Term {
        Term {
            coefficient,
            factors,
            interned: None,
        }
    }

    fn expr(&self) -> Expr {
        self.interned
            .unwrap_or_else(|| symbolic::from_monomial(self.coefficient, &self.factors))
    }

    /// The term times `base^e`.
    fn times(mut self, base: Expr, e: Rational) -> Option<Term> {
        match self.factors.iter().position(|f| f.0 == base) {
            Some(i) => {
                let sum = self.factors[i].1.checked_add(e)?;
                if sum.is_zero() {
                    self.factors.remove(i);
                } else {
                    self.factors[i].1 = sum;
                }
            }
            None => self.factors.push((base, e)),
        }
        self.interned = None;
        Some(self)
    }

    /// Whether the two terms have the same factors to the same exponents, in whatever order
    /// (each base appears once in a term, and terms have a handful of factors).
    fn same_monomial(&self, other: &Term) -> bool {
        self.factors.len() == other.factors.len()
            && self.factors.iter().all(|f| other.factors.contains(f))
    }
}

/// The first move of Horner's rule on a sum's terms.
enum Step {
    /// A Pythagorean pair or a binomial square collapsed: fewer terms, to factor again.
    Fewer(Vec<Term>),
    /// A coefficient the terms share, and the terms divided by it.
    Scale(Rational, Vec<Term>),
    /// The power of a base that the most terms share, to pull out of them.
    Factor(Expr, Rational),
    /// Nothing to pull out: the sum stays as it is.
    Keep,
}

/// Greedy multivariate Horner form of a sum: pull out the factor shared by the most terms, recurse
/// on the terms that had it and on the others. Only integer powers are pulled out (a fractional
/// one would assume its base non-negative), and only powers of one sign, so that nothing is divided
/// by what was a numerator.
fn horner_terms(terms: Vec<Term>) -> Expr {
    let step = first_step(&terms);
    horner_from(terms, step)
}

/// [`horner_terms`] with its first step chosen.
fn horner_from(mut terms: Vec<Term>, step: Step) -> Expr {
    let (base, exponent) = match step {
        Step::Keep => return sum(terms.iter().map(Term::expr)),
        Step::Fewer(fewer) => return horner_terms(fewer),
        Step::Scale(g, scaled) => return product([num(g), horner_terms(scaled)]),
        Step::Factor(base, exponent) => (base, exponent),
    };
    let has = |t: &Term| {
        t.factors
            .iter()
            .any(|&(b, e)| b == base && e.is_integer() && e.is_negative() == exponent.is_negative())
    };
    let (group, rest): (Vec<Term>, Vec<Term>) = terms.drain(..).partition(has);
    let divide = exponent.checked_neg().unwrap_or(exponent);
    let inner: Vec<Term> = group
        .into_iter()
        .filter_map(|t| t.times(base, divide))
        .collect();
    let factored = product([pow(base, num(exponent)), horner_terms(inner)]);
    if rest.is_empty() {
        factored
    } else {
        sum([factored, horner_terms(rest)])
    }
}

/// What [`horner_terms`] does first with `terms`.
fn first_step(terms: &[Term]) -> Step {
    if terms.len() < 2 {
        return Step::Keep;
    }
    if let Some(fewer) = pythagorean(terms).or_else(|| binomial_square(terms)) {
        return Step::Fewer(fewer);
    }
    // A coefficient the terms share comes out first when that leaves fewer multiplications by
    // numbers: `-4 a / 3 - 4 b / 3` costs one as `-4 (a + b) / 3` and one per term otherwise,
    // however the rest factors; `a + 4 b / 3` stays as it is.
    let g = coefficient_gcd(terms.iter().map(|t| t.coefficient));
    // The coefficients that stay numbers to multiply by once `scale` is divided out: all but
    // `scale` and `-scale` (exact rationals, so a quotient is one or minus one only for these).
    let scaled_numbers = |scale: Rational| {
        let minus = scale.checked_neg();
        terms
            .iter()
            .filter(|t| t.coefficient != scale && Some(t.coefficient) != minus)
            .count()
    };
    // Dividing by one or minus one leaves as many of them.
    let unit = g.is_one() || g == Rational::MINUS_ONE;
    if !unit
        && scaled_numbers(g) + 1 < scaled_numbers(Rational::ONE)
        && let Some(inv) = g.recip()
    {
        let scaled: Option<Vec<Term>> = terms
            .iter()
            .map(|t| {
                t.coefficient
                    .checked_mul(inv)
                    .map(|c| Term::new(c, t.factors.clone()))
            })
            .collect();
        if let Some(scaled) = scaled {
            return Step::Scale(g, scaled);
        }
    }
    // For each (base, sign of exponent): how many terms have it, and the smallest |exponent|. A
    // list: a sum has few distinct bases, and the choice below does not depend on the order.
    // Counted on machine integers: only integer exponents are pulled out.
    let mut counts: Vec<((Expr, bool), (usize, i128))> = Vec::new();
    for t in terms {
        for &(b, e) in &t.factors {
            let Some(k) = e.as_integer().filter(|&k| k != 0) else {
                continue;
            };
            let key = (b, k < 0);
            let magnitude = k.checked_abs().unwrap_or(k);
            let i = match counts.iter().position(|c| c.0 == key) {
                Some(i) => i,
                None => {
                    counts.push((key, (0, magnitude)));
                    counts.len() - 1
                }
            };
            let entry = &mut counts[i].1;
            entry.0 += 1;
            entry.1 = entry.1.min(magnitude);
        }
    }
    let best = counts
        .iter()
        .filter(|(_, (n, _))| *n >= 2)
        .max_by(|a, b| {
            (a.1.0)
                .cmp(&b.1.0)
                .then_with(|| symbolic::order::cmp_exprs(b.0.0, a.0.0))
                .then_with(|| b.0.1.cmp(&a.0.1))
        })
        .map(|&((b, negative), (_, magnitude))| {
            let k = if negative {
                magnitude.checked_neg().unwrap_or(magnitude)
            } else {
                magnitude
            };
            (b, Rational::int(k))
        });
    match best {
        Some((base, exponent)) => Step::Factor(base, exponent),
        None => Step::Keep,
    }
}

/// The terms with one pair `c R sin(u)^2 + c R cos(u)^2` among them written as `c R` (a rod's
/// kinetic energy, `(l θ' cos θ)^2 + (l θ' sin θ)^2`, has one). `None` if there is no such pair.
fn pythagorean(terms: &[Term]) -> Option<Vec<Term>> {
    // Each term holding `f(u)^k`, `k >= 2`, `f` sine or cosine, divided by `f(u)^2`.
    let reduced = |t: &Term, func: Func| -> Vec<(Expr, Term)> {
        t.factors
            .iter()
            .filter_map(|&(b, e)| {
                // The exponent first: it is at hand, the call is looked up in the arena.
                if e.as_integer().is_none_or(|k| k < 2) {
                    return None;
                }
                let arg = b.as_call().filter(|c| c.0 == func)?.1;
                Some((arg, t.clone().times(b, Rational::int(-2))?))
            })
            .collect()
    };
    let cosines: Vec<(usize, Expr, Term)> = terms
        .iter()
        .enumerate()
        .flat_map(|(j, t)| {
            reduced(t, Func::Cos)
                .into_iter()
                .map(move |(u, r)| (j, u, r))
        })
        .collect();
    if cosines.is_empty() {
        return None;
    }
    for (i, t) in terms.iter().enumerate() {
        for (u, rest) in reduced(t, Func::Sin) {
            let partner = cosines.iter().find(|(j, v, r)| {
                *j != i && *v == u && r.coefficient == rest.coefficient && r.same_monomial(&rest)
            });
            if let Some(&(j, _, _)) = partner {
                let mut fewer: Vec<Term> = terms
                    .iter()
                    .enumerate()
                    .filter(|&(k, _)| k != i && k != j)
                    .map(|(_, t)| t.clone())
                    .collect();
                fewer.push(rest);
                return Some(fewer);
            }
        }
    }
    None
}

/// The terms with one `c A^2 + c B^2 ± 2 c A B` among them (`A`, `B` monomials) written as
/// `c G^2 (a ± b)^2`, `G` the monomial `A` and `B` share: three terms and their products become
/// one square, which no choice of common factors finds (the Coriolis terms of Appendix A hold
/// `(X X' + Y Y')^2 / h^4`). `None` if there is no such triple.
fn binomial_square(terms: &[Term]) -> Option<Vec<Term>> {
    // Counted before any root is built: most sums hold fewer than two squares.
    let square = |t: &&Term| {
        t.factors
            .iter()
            .all(|&(_, e)| e.as_integer().is_some_and(|k| k % 2 == 0))
    };
    if terms.iter().filter(square).count() < 2 {
        return None;
    }
    // The square roots of the terms that are squares: every exponent an even integer.
    let roots: Vec<(usize, Term)> = terms
        .iter()
        .enumerate()
        .filter_map(|(i, t)| {
            let factors = t
                .factors
                .iter()
                .map(|&(b, e)| {
                    // Half of a fraction is never an integer.
                    let k = e.as_integer().filter(|k| k % 2 == 0)?;
                    Some((b, Rational::int(k / 2)))
                })
                .collect::<Option<Vec<_>>>()?;
            Some((i, Term::new(Rational::ONE, factors)))
        })
        .collect();
    if roots.len() < 2 {
        return None;
    }
    for (n, (i, a)) in roots.iter().enumerate() {
        for (j, b) in &roots[n + 1..] {
            let c = terms[*i].coefficient;
            if terms[*j].coefficient != c {
                continue;
            }
            let cross = b
                .factors
                .iter()
                .try_fold(a.clone(), |acc, &(base, e)| acc.times(base, e))?;
            let twice = c.checked_mul(Rational::int(2))?;
            let Some((k, sign)) = (0..terms.len()).find_map(|k| {
                if k == *i || k == *j || !terms[k].same_monomial(&cross) {
                    return None;
                }
                let ck = terms[k].coefficient;
                if ck == twice {
                    Some((k, Rational::ONE))
                } else if twice.checked_neg() == Some(ck) {
                    Some((k, Rational::MINUS_ONE))
                } else {
                    None
                }
            }) else {
                continue;
            };
            // The shared monomial: each common base to the exponent nearer zero, when both have
            // the same sign.
            let shared: Vec<(Expr, Rational)> = a
                .factors
                .iter()
                .filter_map(|&(base, ea)| {
                    let &(_, eb) = b.factors.iter().find(|f| f.0 == base)?;
                    (ea.is_negative() == eb.is_negative()).then_some((
                        base,
                        if ea.is_negative() {
                            ea.max(eb)
                        } else {
                            ea.min(eb)
                        },
                    ))
                })
                .collect();
            let g = Term::new(Rational::ONE, shared).expr();
            let g_inv = g.recip();
            let inner = sum([
                product([a.expr(), g_inv]),
                product([num(sign), b.expr(), g_inv]),
            ]);
            let square = product([num(c), g.powi(2), inner.powi(2)]);
            let mut fewer: Vec<Term> = terms
                .iter()
                .enumerate()
                .filter(|&(t, _)| t != *i && t != *j && t != k)
                .map(|(_, t)| t.clone())
                .collect();
            fewer.push(Term::of(square));
            return Some(fewer);
        }
    }
    None
}

/// Pulls common factors out of one sum, if that changes anything.
fn factor_sum(terms: &[Expr]) -> Option<Expr> {
    let len = terms.len();
    let terms: Vec<Term> = symbolic::monomials(terms)
        .into_iter()
        .zip(terms)
        .map(|((coefficient, factors), &t)| Term {
            coefficient,
            factors,
            interned: Some(t),
        })
        .collect();
    // Nothing to pull out of the whole sum: it stays, without being rebuilt to find that out.
    let step = match first_step(&terms) {
        Step::Keep => return None,
        step => step,
    };
    let h = horner_from(terms, step);
    h.with_node(|n| !matches!(n, Node::Add(ts) if ts.len() == len))
        .then_some(h)
}

/// Factors every sum in `e`, innermost first.
pub fn factor(e: Expr) -> Expr {
    // Like `for_emission`'s cache: the functions of a model share subexpressions, so the memo
    // lives with the thread's arena.
    thread_local! {
        static MEMO: std::cell::RefCell<FxHashMap<Expr, Expr>> = std::cell::RefCell::new(FxHashMap::default());
    }
    let mut memo = MEMO.with(|m| std::mem::take(&mut *m.borrow_mut()));
    let r = factor_in(e, &mut memo);
    MEMO.with(|m| *m.borrow_mut() = memo);
    r
}

fn factor_in(e: Expr, memo: &mut FxHashMap<Expr, Expr>) -> Expr {
    if let Some(&r) = memo.get(&e) {
        return r;
    }
    let r = e.with_node(|n| match n {
        Node::Num(_) | Node::Sym(_) => e,
        Node::Add(ts) => {
            let parts: Vec<Expr> = ts.iter().map(|&t| factor_in(t, memo)).collect();
            // Canonical terms that factoring leaves as they are make the same sum again.
            let rebuilt = if parts[..] == ts[..] { e } else { sum(parts) };
            rebuilt
                .with_node(|n| match n {
                    Node::Add(rs) => factor_sum(rs),
                    _ => None,
                })
                .unwrap_or(rebuilt)
        }
        Node::Mul(fs) => {
            let parts: Vec<Expr> = fs.iter().map(|&f| factor_in(f, memo)).collect();
            if parts[..] == fs[..] {
                e
            } else {
                product(parts)
            }
        }
        Node::Pow(b, x) => pow(factor_in(*b, memo), factor_in(*x, memo)),
        Node::Call(f, x) => symbolic::call(*f, factor_in(*x, memo)),
        Node::Atan2(y, x) => symbolic::atan2(factor_in(*y, memo), factor_in(*x, memo)),
    });
    memo.insert(e, r);
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use symbolic::Symbol;

    fn vars() -> (Expr, Expr, Expr) {
        (
            Symbol::free("a").expr(),
            Symbol::free("b").expr(),
            Symbol::free("c").expr(),
        )
    }

    #[test]
    fn a_shared_coefficient_comes_out() {
        let (a, b, c) = vars();
        let k = num(Rational::new(-4, 3).unwrap_or(Rational::ONE));
        let e = expand(k * a * c + k * b * c * c + 2 * k * a * b);
        let f = factor(e);
        assert!(op_count(f) < op_count(e), "{e} -> {f}");
        let point: FxHashMap<Symbol, f64> = [("a", 0.7), ("b", -1.3), ("c", 2.1)]
            .into_iter()
            .map(|(n, v)| (Symbol::free(n), v))
            .collect();
        let (ve, vf) = (
            symbolic::eval(e, &point).unwrap(),
            symbolic::eval(f, &point).unwrap(),
        );
        assert!((ve - vf).abs() < 1e-14 * ve.abs(), "{ve} vs {vf}");
    }

    fn value(e: Expr, point: &[(&str, f64)]) -> f64 {
        let env: FxHashMap<Symbol, f64> =
            point.iter().map(|&(n, v)| (Symbol::free(n), v)).collect();
        symbolic::eval(e, &env).unwrap()
    }

    #[test]
    fn binomial_squares_are_found_with_either_sign() {
        let (a, b, c) = vars();
        let k = num(Rational::new(-4, 3).unwrap_or(Rational::ONE));
        let point = [("a", 0.7), ("b", -1.3), ("c", 2.1)];
        for sign in [1, -1] {
            // k c^2 (a^2 b^2 ± 2 a b c + c^2) + a: a square of (a b ± c) times k c^2, plus a.
            let e = expand(
                k * c.powi(2) * (a.powi(2) * b.powi(2) + 2 * sign * a * b * c + c.powi(2)) + a,
            );
            let f = factor(e);
            // Either orientation: the canonical order may write `(c - a b)^2`.
            let nodes = symbolic::post_order(&[f]);
            let holds_square = [a * b + sign * c, -(a * b) - sign * c]
                .iter()
                .any(|inner| nodes.contains(&inner.powi(2)));
            assert!(holds_square, "{e} -> {f}");
            assert!(op_count(f) < op_count(e), "{e} -> {f}");
            let (ve, vf) = (value(e, &point), value(f, &point));
            assert!((ve - vf).abs() < 1e-13 * ve.abs(), "{ve} vs {vf}");
        }
        // Not a square: the cross term's coefficient is off.
        let e = expand(a.powi(2) + 3 * a * b + b.powi(2));
        assert!(
            !symbolic::post_order(&[factor(e)])
                .iter()
                .any(|x| *x == (a + b).powi(2))
        );
    }

    #[test]
    fn sine_squared_plus_cosine_squared_is_one() {
        let (a, b, c) = vars();
        let (s, co) = (symbolic::call(Func::Sin, c), symbolic::call(Func::Cos, c));
        let e = expand(
            3 * a * b.powi(2) * (s.powi(2) + co.powi(2)) + a * s.powi(3) + a * s * co.powi(2),
        );
        let f = factor(e);
        // 3 a b^2 + a sin(c): both pairs collapse.
        assert_eq!(f, factor(expand(3 * a * b.powi(2) + a * s)), "{e} -> {f}");
        // Different arguments or coefficients stay.
        let kept = expand(a * s.powi(2) + 2 * a * co.powi(2));
        assert!(symbolic::post_order(&[factor(kept)]).contains(&co.powi(2)));
    }

    #[test]
    fn sums_and_products_are_their_rebuilt_operands() {
        // `factor_in` keeps a sum or product whose operands factoring leaves unchanged as it is:
        // the constructors would make the same node again.
        let (a, b, c) = vars();
        let k = num(Rational::new(-4, 3).unwrap_or(Rational::ONE));
        let h = (a.powi(2) - b.powi(2)).sqrt();
        let e = expand(
            k * a * c / h + (b + c).powi(2) * a.sin() / (a - c).powi(3) - 2 * a * b.pow(h) + c / 7,
        );
        for node in symbolic::post_order(&[e, factor(e)]) {
            match node.node() {
                Node::Add(ts) => assert_eq!(sum(ts.to_vec()), node, "{node}"),
                Node::Mul(fs) => assert_eq!(product(fs.to_vec()), node, "{node}"),
                _ => {}
            }
        }
    }

    #[test]
    fn numbers_an_overflow_left_unfolded_are_kept() {
        // `3/2 * N` does not fit i128, so such a term is a product of two numbers: both must
        // survive expansion, factoring and the common denominator.
        let (a, b, c) = vars();
        let n = num(Rational::int(i128::MAX / 2));
        let k = num(Rational::new(3, 2).unwrap_or(Rational::ONE));
        let h = a + b;
        let point = [("a", 0.7), ("b", -1.3), ("c", 2.1)];
        let cases = [
            k * n * a * c.powi(4) + k * n * b * c.powi(2),
            k * n * a * c.powi(4) + 3 * a * c.powi(2) + n * b * c,
            (k * n * a + b) * (c + 1) / h.powi(2) + k * n * c / h.powi(4),
            k * n * (a * c + b * c).powi(2) - n * a * c,
        ];
        for e in cases {
            let f = for_emission(e);
            let (ve, vf) = (value(e, &point), value(f, &point));
            assert!(
                (ve - vf).abs() <= 1e-12 * ve.abs(),
                "{e} -> {f}: {ve} vs {vf}"
            );
        }
    }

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
        let (mut told, mut cancelled) = (0, 0);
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
            if let Some(n) = numerator_terms(&monomials, &bases) {
                assert_eq!(Some(n), built, "{e} over {bases:?}");
                told += 1;
                cancelled += usize::from(n < terms.len());
            }
        }
        assert!(told > 200 && cancelled > 50, "{told} {cancelled}");
    }

    #[test]
    fn mixed_coefficients_stay() {
        let (a, b, _) = vars();
        let e = expand(a + num(Rational::new(4, 3).unwrap_or(Rational::ONE)) * b);
        assert_eq!(factor(e), e);
    }
}
