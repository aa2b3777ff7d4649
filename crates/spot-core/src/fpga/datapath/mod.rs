//! The fixed-point datapath of the streaming path, as an HDL engineer declares it:
//! the Q formats and their rounding, saturation and truncation ([`q`]), the table
//! of every signal and its format ([`signals`], mirrored by `docs/fpga-datapath.md`),
//! and the bit-width audit of the largest magnitude each signal reached ([`audit`]).

pub mod audit;
pub mod q;
pub mod signals;
