//! The input stage of the stream (paper 2 §2.1): how camera samples become
//! stream pixels of the declared width B.

use crate::error::Error;

/// How input pixels become stream pixels: the camera's significant bits are
/// shifted to the stream width (right shift = the LSBs are dropped, as an FPGA
/// input stage that keeps the top bits does; left shift = zeros appended).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StreamScale {
    /// Significant bits of the input samples (8 for `u8`, 8..=16 for `u16`).
    pub input_bits: u32,
    /// Width of a stream pixel, bits (1..=16).
    pub stream_bits: u32,
}

impl StreamScale {
    /// A scale, validated: both widths in `1..=16`.
    pub fn new(input_bits: u32, stream_bits: u32) -> Result<Self, Error> {
        if !(1..=16).contains(&input_bits) {
            return Err(Error::invalid(
                "input_bits",
                input_bits,
                "an integer in [1, 16]",
            ));
        }
        if !(1..=16).contains(&stream_bits) {
            return Err(Error::invalid(
                "stream_bits",
                stream_bits,
                "an integer in [1, 16]",
            ));
        }
        Ok(StreamScale {
            input_bits,
            stream_bits,
        })
    }

    /// Largest input value (`2^input_bits − 1`); larger samples are clamped to it.
    #[inline]
    pub fn input_max(&self) -> u32 {
        (1u32 << self.input_bits) - 1
    }

    /// Largest stream value (`2^stream_bits − 1`).
    #[inline]
    pub fn full_scale(&self) -> u32 {
        (1u32 << self.stream_bits) - 1
    }

    /// The stream value of an input sample (clamp to the input range, then shift).
    #[inline]
    pub fn to_stream(&self, v: u32) -> u32 {
        let v = v.min(self.input_max());
        if self.input_bits >= self.stream_bits {
            v >> (self.input_bits - self.stream_bits)
        } else {
            v << (self.stream_bits - self.input_bits)
        }
    }

    /// The smallest input sample whose stream value is `>= t`, or `None` when no
    /// input reaches `t`. Lets the fast path compare raw input pixels.
    pub fn input_threshold(&self, t: u32) -> Option<u32> {
        if t == 0 {
            return Some(0);
        }
        if t > self.full_scale() {
            return None;
        }
        let v = if self.input_bits >= self.stream_bits {
            t << (self.input_bits - self.stream_bits)
        } else {
            let s = self.stream_bits - self.input_bits;
            t.div_ceil(1 << s)
        };
        (v <= self.input_max()).then_some(v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_shifts_and_inverts() {
        let s = StreamScale::new(12, 8).unwrap();
        assert_eq!(s.to_stream(4095), 255);
        assert_eq!(s.to_stream(16), 1);
        assert_eq!(s.to_stream(15), 0);
        assert_eq!(s.to_stream(60000), 255, "clamped to the 12-bit range first");
        assert_eq!(s.input_threshold(1), Some(16));
        assert_eq!(s.input_threshold(256), None);
        let up = StreamScale::new(8, 12).unwrap();
        assert_eq!(up.to_stream(255), 4080);
        assert_eq!(up.input_threshold(4081), None);
        assert_eq!(up.input_threshold(17), Some(2));
        for t in 0..=4095 {
            if let Some(v) = up.input_threshold(t) {
                assert!(up.to_stream(v) >= t && (v == 0 || up.to_stream(v - 1) < t));
            }
        }
        assert!(StreamScale::new(0, 8).is_err() && StreamScale::new(8, 17).is_err());
    }
}
