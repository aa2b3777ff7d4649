//! Declared formats of datapath signals, named as an HDL engineer names them.
//!
//! A signal's format is `s(W,F)` (signed two's complement, W bits in total,
//! F of them fraction bits) or `u(W,F)` (unsigned). Its raw value is an integer
//! `raw` standing for `raw · 2^−F`; the legal raw range is `[−2^(W−1), 2^(W−1) − 1]`
//! or `[0, 2^W − 1]`. [`rescale`] drops fraction bits with a declared [`Round`];
//! the values themselves are [`super::q::Fx`].

/// How fraction bits are dropped at a narrowing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Round {
    /// Arithmetic shift right: rounds towards −∞ ("truncate" in HDL terms).
    Floor,
    /// Add half an LSB, then shift: round half up.
    HalfUp,
    /// Integer division semantics: towards zero (what a divider IP delivers).
    TowardZero,
    /// No fraction bits may be lost (the model asserts the value is representable
    /// at the target precision; a violation is counted as an overflow).
    Exact,
}

impl Round {
    /// The name used in `docs/fpga-datapath.md`.
    pub const fn name(self) -> &'static str {
        match self {
            Round::Floor => "truncate",
            Round::HalfUp => "round-half-up",
            Round::TowardZero => "truncate-to-zero",
            Round::Exact => "exact",
        }
    }
}

/// The declared format of a signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct QFormat {
    /// Two's complement when true.
    pub signed: bool,
    /// Total bits (including the sign bit).
    pub width: u32,
    /// Fraction bits.
    pub frac: u32,
}

impl QFormat {
    /// Largest raw value.
    pub const fn max_raw(&self) -> i128 {
        if self.signed {
            (1i128 << (self.width - 1)) - 1
        } else {
            (1i128 << self.width) - 1
        }
    }

    /// Smallest raw value.
    pub const fn min_raw(&self) -> i128 {
        if self.signed {
            -(1i128 << (self.width - 1))
        } else {
            0
        }
    }

    /// Integer bits (excluding the sign).
    pub const fn int_bits(&self) -> i32 {
        self.width as i32 - self.frac as i32 - if self.signed { 1 } else { 0 }
    }

    /// Largest magnitude as a real number.
    pub fn max_value(&self) -> f64 {
        self.max_raw() as f64 / (self.frac as f64).exp2()
    }
}

impl std::fmt::Display for QFormat {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}({},{})",
            if self.signed { "s" } else { "u" },
            self.width,
            self.frac
        )
    }
}

/// A signal of the datapath: its name, format and narrowing, as listed in the
/// table of `docs/fpga-datapath.md`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SignalSpec {
    /// Name (as in the docs table and in error messages).
    pub name: &'static str,
    /// Format.
    pub format: QFormat,
    /// How the signal is narrowed from its wider source.
    pub round: Round,
    /// Pipeline stage it belongs to.
    pub stage: &'static str,
    /// What it is.
    pub doc: &'static str,
}

/// A marker type for one declared signal.
pub trait Signal: Copy + std::fmt::Debug {
    /// The declaration.
    const SPEC: SignalSpec;
    /// Index into [`super::signals::SIGNALS`] and the audit arrays.
    const INDEX: usize;
}

/// Shifts `raw` (with `from` fraction bits) to `to` fraction bits with rounding
/// `round`; returns the shifted value and whether it was exact.
#[inline]
pub fn rescale(raw: i128, from: u32, to: u32, round: Round) -> (i128, bool) {
    if to >= from {
        let s = to - from;
        return (raw << s, true);
    }
    let s = from - to;
    let lost = raw & ((1i128 << s) - 1);
    let v = match round {
        Round::Floor | Round::Exact => raw >> s,
        Round::HalfUp => (raw + (1i128 << (s - 1))) >> s,
        Round::TowardZero => {
            if raw < 0 {
                -((-raw) >> s)
            } else {
                raw >> s
            }
        }
    };
    (v, lost == 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rescale_rounding_modes() {
        // 5.75 with 2 fraction bits (raw 23) to 0 fraction bits.
        assert_eq!(rescale(23, 2, 0, Round::Floor), (5, false));
        assert_eq!(rescale(23, 2, 0, Round::HalfUp), (6, false));
        assert_eq!(rescale(-23, 2, 0, Round::Floor), (-6, false));
        assert_eq!(rescale(-23, 2, 0, Round::HalfUp), (-6, false));
        assert_eq!(
            rescale(-22, 2, 0, Round::HalfUp),
            (-5, false),
            "−5.5 rounds up to −5"
        );
        assert_eq!(rescale(-23, 2, 0, Round::TowardZero), (-5, false));
        assert_eq!(rescale(20, 2, 0, Round::Exact), (5, true));
        assert_eq!(rescale(3, 0, 4, Round::Floor), (48, true));
    }

    #[test]
    fn formats() {
        let f = QFormat {
            signed: true,
            width: 18,
            frac: 7,
        };
        assert_eq!(
            (f.min_raw(), f.max_raw(), f.int_bits()),
            (-131072, 131071, 10)
        );
        assert_eq!(f.to_string(), "s(18,7)");
        let u = QFormat {
            signed: false,
            width: 17,
            frac: 16,
        };
        assert_eq!((u.max_raw(), u.int_bits()), (131071, 1));
        assert!((u.max_value() - 2.0).abs() < 1e-4);
    }
}
