//! Fixed-point values of declared formats ([`super::formats`]).
//!
//! Every value of a signal is built by [`Fx::narrow`] (or [`Fx::exact`]), which
//! applies the signal's declared rounding when fraction bits are dropped and
//! saturates when the value does not fit, counting the event in the
//! [`super::audit::Audit`] so no overflow is silent.

use crate::fpga::datapath::audit::Audit;
use crate::fpga::datapath::formats::{Round, Signal, rescale};
use std::marker::PhantomData;

/// A value of signal `S`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Fx<S: Signal> {
    raw: i64,
    _s: PhantomData<S>,
}

impl<S: Signal> Fx<S> {
    /// Zero.
    pub const ZERO: Self = Fx {
        raw: 0,
        _s: PhantomData,
    };

    /// Narrows a wide intermediate (`raw` with `frac` fraction bits) into the
    /// signal: the declared rounding, then saturation. Both are recorded.
    #[inline]
    pub fn narrow(raw: i128, frac: u32, audit: &mut Audit) -> Self {
        let (v, exact) = rescale(raw, frac, S::SPEC.format.frac, S::SPEC.round);
        Self::store(v, exact || S::SPEC.round != Round::Exact, audit)
    }

    /// A value already at the signal's precision (no rounding).
    #[inline]
    pub fn exact(raw: i128, audit: &mut Audit) -> Self {
        Self::store(raw, true, audit)
    }

    #[inline]
    fn store(v: i128, exact: bool, audit: &mut Audit) -> Self {
        let f = S::SPEC.format;
        let sat = v.clamp(f.min_raw(), f.max_raw());
        audit.record(S::INDEX, v, sat != v || !exact);
        Fx {
            raw: sat as i64,
            _s: PhantomData,
        }
    }

    /// The raw integer.
    #[inline]
    pub fn raw(self) -> i64 {
        self.raw
    }

    /// The raw integer widened for arithmetic.
    #[inline]
    pub fn wide(self) -> i128 {
        i128::from(self.raw)
    }

    /// The real value.
    #[inline]
    pub fn to_f64(self) -> f64 {
        self.raw as f64 / (S::SPEC.format.frac as f64).exp2()
    }

    /// Fraction bits.
    #[inline]
    pub const fn frac() -> u32 {
        S::SPEC.format.frac
    }
}
