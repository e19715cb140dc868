//! Tick labels: how many, and how they read.

use super::Scale;
use super::prepare::from_axis;

/// Formats tick values with as few digits as tell them apart at the axis's resolution.
#[derive(Debug, Clone, Copy)]
pub(super) struct Ticks {
    scale: Scale,
    /// A difference smaller than this is rounding noise, in data units (linear axes).
    resolution: f64,
    /// Whether values are large or small enough to read better in scientific notation.
    scientific: bool,
}

impl Ticks {
    /// The formatter for an axis showing `range` (axis space).
    pub(super) fn new(scale: Scale, range: (f64, f64)) -> Self {
        let (lo, hi) = (from_axis(range.0, scale), from_axis(range.1, scale));
        let mag = lo.abs().max(hi.abs());
        Ticks {
            scale,
            resolution: (hi - lo).abs() * 1e-4,
            scientific: scale == Scale::Linear && !(1e-3..1e5).contains(&mag),
        }
    }

    /// The label of the tick at data value `v`.
    pub(super) fn format(&self, v: f64) -> String {
        match self.scale {
            Scale::Linear if v.abs() < self.resolution => "0".to_string(),
            Scale::Linear => shortest(v, self.resolution, self.scientific),
            Scale::Log10 => {
                let e = v.log10();
                let k = e.round();
                if (e - k).abs() < 1e-6 {
                    if (-3.0..=4.0).contains(&k) {
                        shortest(10f64.powf(k), 10f64.powf(k) * 1e-6, false)
                    } else {
                        format!("1e{k}")
                    }
                } else {
                    shortest(v, v * 1e-6, !(1e-3..1e5).contains(&v))
                }
            }
        }
    }
}

/// `v` with the fewest digits that stay within `tolerance` of it.
fn shortest(v: f64, tolerance: f64, scientific: bool) -> String {
    let mut s = String::new();
    for digits in 0..=8 {
        s = if scientific {
            format!("{v:.digits$e}")
        } else {
            format!("{v:.digits$}")
        };
        if s.parse::<f64>()
            .is_ok_and(|back| (back - v).abs() <= tolerance)
        {
            break;
        }
    }
    s
}

/// How many tick labels an axis of `px` pixels gets: about one per `spacing` pixels on a linear
/// axis; on a log axis one per decade, so that plotters labels only the powers of ten (or every
/// n-th of them) and not the 2, 3, ... 9 in between.
pub(super) fn label_count(
    scale: Scale,
    range: (f64, f64),
    px: u32,
    spacing: u32,
    max: usize,
) -> usize {
    match scale {
        Scale::Linear => ((px / spacing) as usize).clamp(3, max),
        Scale::Log10 => (((range.1 - range.0).round() as usize) + 1).clamp(2, max),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_short() {
        let lin = |range, v| Ticks::new(Scale::Linear, range).format(v);
        assert_eq!(lin((0.0, 50.0), 12.5), "12.5");
        assert_eq!(lin((0.0, 50.0), 10.000000000000002), "10");
        assert_eq!(lin((0.0, 50.0), 1e-15), "0");
        assert_eq!(lin((-1.0, 1.0), -0.5), "-0.5");
        assert_eq!(lin((-1e-4, 1e-4), 5e-5), "5e-5");
        assert_eq!(lin((-1e-4, 1e-4), 0.0), "0");
        let log = |v| Ticks::new(Scale::Log10, (-6.0, 0.0)).format(v);
        assert_eq!(log(1e-6), "1e-6");
        assert_eq!(log(0.01), "0.01");
        assert_eq!(log(1.0), "1");
        assert_eq!(log(1e6), "1e6");
    }
}
