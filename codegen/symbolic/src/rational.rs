//! Exact rational constants, so that `4 m / 3` stays `4 m / 3` through every derivation.

use std::cmp::Ordering;
use std::fmt;

/// A normalized fraction `num / den` with `den > 0` and `gcd(num, den) = 1`.
///
/// Arithmetic is checked: every operation returns `None` on overflow instead of wrapping, and the
/// expression constructors then leave the operands unfolded (still exact, merely less simplified).
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub struct Rational {
    num: i128,
    den: i128,
}

/// The gcd of `|a|` and `|b|`, in `u128` because `|i128::MIN|` does not fit an `i128`.
pub fn gcd(a: i128, b: i128) -> u128 {
    let (mut a, mut b) = (a.unsigned_abs(), b.unsigned_abs());
    // 128-bit division is a library call; nearly every constant of a model fits 64 bits.
    if let (Ok(mut x), Ok(mut y)) = (u64::try_from(a), u64::try_from(b)) {
        while y != 0 {
            let r = x % y;
            x = y;
            y = r;
        }
        return u128::from(x);
    }
    while b != 0 {
        let r = a % b;
        a = b;
        b = r;
    }
    a
}

/// `a / b` for a `b` that divides `a` and is not zero, in 64 bits where both fit: 128-bit division
/// is a library call, and nearly every constant of a model fits 64 bits.
fn div(a: i128, b: i128) -> i128 {
    match (i64::try_from(a), i64::try_from(b)) {
        // `i64::MIN / -1` is the one quotient of 64-bit operands that does not fit 64 bits.
        (Ok(x), Ok(y)) if y != -1 => i128::from(x / y),
        _ => a / b,
    }
}

/// `a % b` for a `b` that is not zero, in 64 bits where both fit (as [`div`]).
fn rem(a: i128, b: i128) -> i128 {
    match (i64::try_from(a), i64::try_from(b)) {
        (Ok(x), Ok(y)) if y != -1 => i128::from(x % y),
        _ => a % b,
    }
}

/// `a * b`, `None` on overflow; in 64 bits where both fit, where it cannot overflow (a checked
/// 128-bit product is a library call).
fn mul(a: i128, b: i128) -> Option<i128> {
    match (i64::try_from(a), i64::try_from(b)) {
        (Ok(x), Ok(y)) => Some(i128::from(x) * i128::from(y)),
        _ => a.checked_mul(b),
    }
}

/// The gcd as a divisor of `i128`s; `None` only for `2^127`, when both are `i128::MIN` or zero.
fn gcd_i(a: i128, b: i128) -> Option<i128> {
    i128::try_from(gcd(a, b)).ok()
}

/// The full 256-bit product of two `u128`, as `(high, low)`.
fn wide_mul(a: u128, b: u128) -> (u128, u128) {
    let (a1, a0) = (a >> 64, a & u64::MAX as u128);
    let (b1, b0) = (b >> 64, b & u64::MAX as u128);
    let (p00, p01, p10, p11) = (a0 * b0, a0 * b1, a1 * b0, a1 * b1);
    let mid = (p00 >> 64) + (p01 & u64::MAX as u128) + (p10 & u64::MAX as u128);
    let low = (p00 & u64::MAX as u128) | (mid << 64);
    let high = p11 + (p01 >> 64) + (p10 >> 64) + (mid >> 64);
    (high, low)
}

/// A bound showing that adding up some rationals cannot overflow in any order: a partial sum's
/// denominator divides the lcm `L` of all denominators and its magnitude is at most `N`, the sum
/// of the numerators' magnitudes, so every intermediate of [`Rational::checked_add`] stays below
/// `2 N L`. Where the constructors add the same numbers in an order of their own (and would leave
/// a sum that overflows unfolded), a fast path that checks this bound folds exactly what they fold.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Headroom {
    lcm: i128,
    numerators: u128,
}

impl Default for Headroom {
    fn default() -> Self {
        Headroom {
            lcm: 1,
            numerators: 0,
        }
    }
}

impl Headroom {
    /// Counts `r` among the numbers added; `None` once the bound is lost.
    pub(crate) fn add(&mut self, r: Rational) -> Option<()> {
        // Most numbers are integers, or share the denominators met before.
        if r.den != 1 && r.den != self.lcm && rem(self.lcm, r.den) != 0 {
            self.lcm = div(self.lcm, gcd_i(self.lcm, r.den)?).checked_mul(r.den)?;
        }
        self.numerators = self.numerators.checked_add(r.num.unsigned_abs())?;
        let bits = |x: u128| 128 - x.leading_zeros();
        (bits(self.numerators) + bits(self.lcm.unsigned_abs()) <= 126).then_some(())
    }
}

impl Rational {
    /// Zero.
    pub const ZERO: Rational = Rational { num: 0, den: 1 };
    /// One.
    pub const ONE: Rational = Rational { num: 1, den: 1 };
    /// Minus one.
    pub const MINUS_ONE: Rational = Rational { num: -1, den: 1 };
    /// One half, the exponent of a square root.
    pub const HALF: Rational = Rational { num: 1, den: 2 };

    /// The fraction `num / den`, normalized; `None` when `den` is zero.
    pub fn new(num: i128, den: i128) -> Option<Rational> {
        if den == 0 {
            return None;
        }
        if den == 1 {
            return Some(Rational { num, den });
        }
        let (mut n, mut d) = match gcd_i(num, den) {
            Some(g) => (div(num, g), div(den, g)),
            // Both are multiples of 2^127: `den` is `i128::MIN` and `num` is zero or the same.
            None => (num.signum(), -1),
        };
        if d < 0 {
            n = n.checked_neg()?;
            d = d.checked_neg()?;
        }
        Some(Rational { num: n, den: d })
    }

    /// The integer `n`.
    pub const fn int(n: i128) -> Rational {
        Rational { num: n, den: 1 }
    }

    /// The numerator (carries the sign).
    pub fn numer(self) -> i128 {
        self.num
    }

    /// The denominator (always positive).
    pub fn denom(self) -> i128 {
        self.den
    }

    /// Whether this is an integer.
    pub fn is_integer(self) -> bool {
        self.den == 1
    }

    /// The value as an integer, if it is one.
    pub fn as_integer(self) -> Option<i128> {
        self.is_integer().then_some(self.num)
    }

    /// Whether this is zero.
    pub fn is_zero(self) -> bool {
        self.num == 0
    }

    /// Whether this is one.
    pub fn is_one(self) -> bool {
        self.num == 1 && self.den == 1
    }

    /// Whether this is strictly negative.
    pub fn is_negative(self) -> bool {
        self.num < 0
    }

    /// Sum, `None` on overflow.
    #[inline]
    pub fn checked_add(self, o: Rational) -> Option<Rational> {
        if self.den == 1 && o.den == 1 {
            return Some(Rational::int(self.num.checked_add(o.num)?));
        }
        self.add_fractions(o)
    }

    /// [`Rational::checked_add`] of operands not both integers: apart, so that the sum of two
    /// integers, the common case, does not pay for this path's registers.
    #[inline(never)]
    fn add_fractions(self, o: Rational) -> Option<Rational> {
        let g = gcd_i(self.den, o.den)?;
        let l = mul(div(self.den, g), o.den)?;
        let a = mul(self.num, div(l, self.den))?;
        let b = mul(o.num, div(l, o.den))?;
        Rational::new(a.checked_add(b)?, l)
    }

    /// Product, `None` on overflow.
    #[inline]
    pub fn checked_mul(self, o: Rational) -> Option<Rational> {
        if self.den == 1 && o.den == 1 {
            return Some(Rational::int(mul(self.num, o.num)?));
        }
        self.mul_fractions(o)
    }

    /// [`Rational::checked_mul`] of operands not both integers: apart, as
    /// [`Rational::add_fractions`].
    #[inline(never)]
    fn mul_fractions(self, o: Rational) -> Option<Rational> {
        if self.is_one() {
            return Some(o);
        }
        if o.is_one() {
            return Some(self);
        }
        if self.num == 0 || o.num == 0 {
            return Some(Rational::ZERO);
        }
        let g1 = gcd_i(self.num, o.den)?;
        let g2 = gcd_i(o.num, self.den)?;
        let n = mul(div(self.num, g1), div(o.num, g2))?;
        let d = mul(div(self.den, g2), div(o.den, g1))?;
        // Already in lowest terms, with `d > 0`: each operand was, and what the numerator shares
        // with the other denominator was just cancelled.
        Some(Rational { num: n, den: d })
    }

    /// Negation, `None` on overflow.
    pub fn checked_neg(self) -> Option<Rational> {
        Some(Rational {
            num: self.num.checked_neg()?,
            den: self.den,
        })
    }

    /// Reciprocal; `None` for zero.
    pub fn recip(self) -> Option<Rational> {
        Rational::new(self.den, self.num)
    }

    /// Integer power, `None` on overflow or for `0^negative`.
    pub fn checked_powi(self, e: i128) -> Option<Rational> {
        let base = if e < 0 { self.recip()? } else { self };
        let mut e = e.unsigned_abs();
        if e > 256 {
            return None;
        }
        let mut acc = Rational::ONE;
        let mut b = base;
        while e > 0 {
            if e & 1 == 1 {
                acc = acc.checked_mul(b)?;
            }
            e >>= 1;
            if e > 0 {
                b = b.checked_mul(b)?;
            }
        }
        Some(acc)
    }

    /// The exact `q`-th root of a non-negative rational, if it has one.
    pub fn exact_root(self, q: u32) -> Option<Rational> {
        if self.num < 0 || q == 0 {
            return None;
        }
        Some(Rational {
            num: int_root(self.num, q)?,
            den: int_root(self.den, q)?,
        })
    }

    /// The nearest `f64`.
    pub fn to_f64(self) -> f64 {
        self.num as f64 / self.den as f64
    }

    /// Parses a Rust numeric literal's text (`2`, `0.35`, `1e-3`, `9.8_f64`) exactly, as a decimal.
    pub fn from_decimal_str(text: &str) -> Option<Rational> {
        let text: String = text.chars().filter(|&c| c != '_').collect();
        let text = text.trim_end_matches("f64").trim_end_matches("f32");
        let (mantissa, exponent) = match text.find(['e', 'E']) {
            Some(i) => (&text[..i], text[i + 1..].parse::<i32>().ok()?),
            None => (text, 0),
        };
        let (int_part, frac_part) = match mantissa.find('.') {
            Some(i) => (&mantissa[..i], &mantissa[i + 1..]),
            None => (mantissa, ""),
        };
        if int_part.is_empty() && frac_part.is_empty() {
            return None;
        }
        let digits = format!("{int_part}{frac_part}");
        if !digits.chars().all(|c| c.is_ascii_digit()) || digits.len() > 30 {
            return None;
        }
        let n: i128 = digits.parse().ok()?;
        let scale = exponent.checked_sub(i32::try_from(frac_part.len()).ok()?)?;
        let ten = Rational::int(10);
        Rational::int(n).checked_mul(ten.checked_powi(scale as i128)?)
    }
}

/// The exact integer `q`-th root of `n >= 0`, if it has one: a binary search on integers, since
/// an `f64` estimate is off by more than one past 2^53.
fn int_root(n: i128, q: u32) -> Option<i128> {
    if n < 2 || q == 1 {
        return Some(n);
    }
    let bits = 128 - n.leading_zeros();
    let (mut lo, mut hi) = (1i128, 1i128 << (bits / q + 1).min(126));
    while lo < hi {
        let mid = lo + (hi - lo + 1) / 2;
        match mid.checked_pow(q) {
            Some(p) if p <= n => lo = mid,
            _ => hi = mid - 1,
        }
    }
    (lo.checked_pow(q) == Some(n)).then_some(lo)
}

impl Ord for Rational {
    fn cmp(&self, o: &Self) -> Ordering {
        // Most comparisons are of integers, or of fractions over one denominator.
        if self.den == o.den {
            return self.num.cmp(&o.num);
        }
        match (self.num.checked_mul(o.den), o.num.checked_mul(self.den)) {
            (Some(a), Some(b)) => a.cmp(&b),
            // Cross-multiplication overflowed: compare the exact 256-bit products, so that distinct
            // values never compare equal (an f64 comparison would, and the canonical order would
            // then depend on the order of construction).
            _ => {
                let sign = |r: &Rational| r.num.signum();
                match sign(self).cmp(&sign(o)) {
                    Ordering::Equal => {}
                    unequal => return unequal,
                }
                let a = wide_mul(self.num.unsigned_abs(), o.den.unsigned_abs());
                let b = wide_mul(o.num.unsigned_abs(), self.den.unsigned_abs());
                if sign(self) < 0 { b.cmp(&a) } else { a.cmp(&b) }
            }
        }
    }
}

impl PartialOrd for Rational {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}

impl fmt::Display for Rational {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.den == 1 {
            write!(f, "{}", self.num)
        } else {
            write!(f, "{}/{}", self.num, self.den)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimal_literals_are_exact() {
        assert_eq!(Rational::from_decimal_str("0.35"), Rational::new(7, 20));
        assert_eq!(Rational::from_decimal_str("9.8"), Rational::new(49, 5));
        assert_eq!(Rational::from_decimal_str("1e-3"), Rational::new(1, 1000));
        assert_eq!(Rational::from_decimal_str("2.5E2"), Rational::new(250, 1));
        assert_eq!(Rational::from_decimal_str("1_000"), Rational::new(1000, 1));
        assert_eq!(Rational::from_decimal_str("abc"), None);
    }

    #[test]
    fn arithmetic_normalizes() {
        let a = Rational::new(2, -4).unwrap();
        assert_eq!((a.numer(), a.denom()), (-1, 2));
        let b = Rational::new(1, 3).unwrap();
        assert_eq!(a.checked_add(b), Rational::new(-1, 6));
        assert_eq!(a.checked_mul(b), Rational::new(-1, 6));
        assert_eq!(
            Rational::new(4, 9).unwrap().exact_root(2),
            Rational::new(2, 3)
        );
        assert_eq!(Rational::int(2).exact_root(2), None);
        assert_eq!(Rational::int(2).checked_powi(-3), Rational::new(1, 8));
        assert_eq!(Rational::int(i128::MAX).checked_add(Rational::ONE), None);
    }

    #[test]
    fn products_and_sums_are_the_normalized_cross_products() {
        // Integers and fractions, one and zero among them, through both paths of each operation.
        let parts = [-7, -3, -1, 0, 1, 2, 3, 6, 10, 1 << 40];
        let values: Vec<Rational> = parts
            .iter()
            .flat_map(|&n| [1, 2, 3, 9, 1 << 20].map(|d| Rational::new(n, d).unwrap()))
            .collect();
        for &a in &values {
            for &b in &values {
                let (n, d) = (a.num * b.num, a.den * b.den);
                assert_eq!(a.checked_mul(b), Rational::new(n, d), "{a} * {b}");
                let n = a.num * b.den + b.num * a.den;
                assert_eq!(a.checked_add(b), Rational::new(n, d), "{a} + {b}");
            }
        }
    }

    #[test]
    fn extremes_do_not_panic() {
        let min = Rational::new(i128::MIN, 1).unwrap();
        assert_eq!(min.numer(), i128::MIN);
        assert_eq!(Rational::new(i128::MIN, i128::MIN), Some(Rational::ONE));
        assert_eq!(Rational::new(0, i128::MIN), Some(Rational::ZERO));
        assert_eq!(Rational::new(1, i128::MIN), None);
        assert_eq!(Rational::new(i128::MIN, -2), Rational::new(1 << 126, 1));
        assert_eq!(min.checked_neg(), None);
        assert_eq!(min.recip(), None);
        assert_eq!(Rational::int(-2).checked_powi(127), Some(min));
        assert_eq!(
            min.checked_mul(Rational::new(1, 3).unwrap()),
            Rational::new(i128::MIN, 3)
        );
        assert_eq!(min.checked_add(min), None);
        assert_eq!(
            Rational::int(i128::MAX).exact_root(1),
            Some(Rational::int(i128::MAX))
        );
        assert_eq!(Rational::int(i128::MAX).exact_root(2), None);
        let big = 10_000_000_000_000_000_019i128;
        assert_eq!(
            Rational::int(big * big).exact_root(2),
            Some(Rational::int(big))
        );
        assert_eq!(Rational::int(big * big - 1).exact_root(2), None);
        assert_eq!(
            Rational::int(1 << 126).exact_root(126),
            Some(Rational::int(2))
        );
        assert_eq!(
            Rational::int(3i128.pow(80)).exact_root(80),
            Some(Rational::int(3))
        );
        assert_eq!(Rational::from_decimal_str("1e-2147483648"), None);
        assert_eq!(Rational::from_decimal_str("1e2147483647"), None);
    }

    #[test]
    fn order_is_exact_for_huge_values() {
        let big = i128::MAX;
        let a = Rational::new(big, big - 1).unwrap();
        let b = Rational::new(big - 1, big - 2).unwrap();
        assert!(a < b, "1 + 1/(n-1) < 1 + 1/(n-2)");
        assert!(a.checked_neg().unwrap() > b.checked_neg().unwrap());
        assert_eq!(a.cmp(&a), Ordering::Equal);
        assert!(Rational::int(i128::MIN) < Rational::new(i128::MIN + 1, big).unwrap());
        let (h, l) = wide_mul(u128::MAX, u128::MAX);
        assert_eq!((h, l), (u128::MAX - 1, 1));
    }
}
