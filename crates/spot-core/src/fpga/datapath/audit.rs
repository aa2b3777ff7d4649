//! The bit-width audit: per signal, how many values were produced, the largest
//! magnitude reached, and how many did not fit the declared format.

use crate::fpga::datapath::formats::QFormat;
use crate::fpga::datapath::signals::{SIGNAL_COUNT, SIGNALS};

/// Running record of every signal's values (see [`super::q::Fx::narrow`]).
#[derive(Clone, Debug)]
pub struct Audit {
    events: [u64; SIGNAL_COUNT],
    min: [i128; SIGNAL_COUNT],
    max: [i128; SIGNAL_COUNT],
    overflows: [u64; SIGNAL_COUNT],
    total_overflows: u64,
    /// The first value that did not fit since [`Audit::begin_frame`]: signal
    /// index and value.
    frame_first: Option<(usize, i128)>,
}

impl Default for Audit {
    fn default() -> Self {
        Audit {
            events: [0; SIGNAL_COUNT],
            min: [i128::MAX; SIGNAL_COUNT],
            max: [i128::MIN; SIGNAL_COUNT],
            overflows: [0; SIGNAL_COUNT],
            total_overflows: 0,
            frame_first: None,
        }
    }
}

impl Audit {
    /// An empty audit.
    pub fn new() -> Self {
        Audit::default()
    }

    /// Records one value (before saturation) of signal `index`; `clipped` when it
    /// did not fit (or an exact signal lost bits).
    #[inline]
    pub fn record(&mut self, index: usize, value: i128, clipped: bool) {
        self.events[index] += 1;
        self.min[index] = self.min[index].min(value);
        self.max[index] = self.max[index].max(value);
        if clipped {
            self.overflows[index] += 1;
            self.total_overflows += 1;
            self.frame_first.get_or_insert((index, value));
        }
    }

    /// Starts a frame: [`Audit::first_overflow_in_frame`] forgets earlier frames.
    pub fn begin_frame(&mut self) {
        self.frame_first = None;
    }

    /// The first value of this frame (since [`Audit::begin_frame`]) that did not
    /// fit its signal: the signal, that value and the format.
    pub fn first_overflow_in_frame(&self) -> Option<(&'static str, i128, QFormat)> {
        self.frame_first
            .map(|(i, v)| (SIGNALS[i].name, v, SIGNALS[i].format))
    }

    /// Overflows so far, all signals together (compare before/after a spot to flag it).
    pub fn total_overflows(&self) -> u64 {
        self.total_overflows
    }

    /// The first signal that overflowed, with its worst value, if any.
    pub fn first_overflow(&self) -> Option<(&'static str, i128, QFormat)> {
        (0..SIGNAL_COUNT).find(|&i| self.overflows[i] > 0).map(|i| {
            let f = SIGNALS[i].format;
            let v = if self.max[i] > f.max_raw() {
                self.max[i]
            } else {
                self.min[i]
            };
            (SIGNALS[i].name, v, f)
        })
    }

    /// Adds another audit's records.
    pub fn merge(&mut self, other: &Audit) {
        for i in 0..SIGNAL_COUNT {
            self.events[i] += other.events[i];
            self.min[i] = self.min[i].min(other.min[i]);
            self.max[i] = self.max[i].max(other.max[i]);
            self.overflows[i] += other.overflows[i];
        }
        self.total_overflows += other.total_overflows;
    }

    /// Forgets everything.
    pub fn clear(&mut self) {
        *self = Audit::default();
    }

    /// The report, one row per declared signal.
    pub fn report(&self) -> AuditReport {
        let rows = SIGNALS
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let seen = self.events[i] > 0;
                let (lo, hi) = if seen {
                    (self.min[i], self.max[i])
                } else {
                    (0, 0)
                };
                let max_abs = lo.unsigned_abs().max(hi.unsigned_abs());
                // Bits a format needs to hold [lo, hi] (two's complement when lo < 0).
                let mag_bits = 128 - max_abs.leading_zeros();
                let needed = if lo < 0 { mag_bits + 1 } else { mag_bits };
                AuditRow {
                    signal: s.name,
                    format: s.format,
                    events: self.events[i],
                    min_raw: lo,
                    max_raw: hi,
                    max_abs: max_abs as f64 / (s.format.frac as f64).exp2(),
                    needed_bits: needed,
                    headroom_bits: s.format.width as i32 - needed as i32,
                    overflows: self.overflows[i],
                }
            })
            .collect();
        AuditReport { rows }
    }
}

/// One signal's audit line.
#[derive(Clone, Debug, PartialEq)]
pub struct AuditRow {
    /// Signal name.
    pub signal: &'static str,
    /// Declared format.
    pub format: QFormat,
    /// Values produced.
    pub events: u64,
    /// Smallest raw value (before saturation).
    pub min_raw: i128,
    /// Largest raw value (before saturation).
    pub max_raw: i128,
    /// Largest magnitude as a real number.
    pub max_abs: f64,
    /// Bits needed for the observed range (sign included when negative values occurred).
    pub needed_bits: u32,
    /// Declared width minus needed bits (negative = overflow).
    pub headroom_bits: i32,
    /// Values that did not fit.
    pub overflows: u64,
}

/// The audit of a scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct AuditReport {
    /// One row per declared signal, in table order.
    pub rows: Vec<AuditRow>,
}

impl AuditReport {
    /// Total overflows.
    pub fn overflows(&self) -> u64 {
        self.rows.iter().map(|r| r.overflows).sum()
    }

    /// The row of a signal.
    pub fn row(&self, name: &str) -> Option<&AuditRow> {
        self.rows.iter().find(|r| r.signal == name)
    }
}

impl std::fmt::Display for AuditReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "{:<14} {:>9} {:>12} {:>14} {:>6} {:>8} {:>9}",
            "signal", "format", "values", "max |value|", "bits", "headroom", "overflows"
        )?;
        for r in &self.rows {
            writeln!(
                f,
                "{:<14} {:>9} {:>12} {:>14.6} {:>6} {:>8} {:>9}",
                r.signal,
                r.format.to_string(),
                r.events,
                r.max_abs,
                r.needed_bits,
                if r.events > 0 {
                    r.headroom_bits.to_string()
                } else {
                    "-".into()
                },
                r.overflows
            )?;
        }
        Ok(())
    }
}
