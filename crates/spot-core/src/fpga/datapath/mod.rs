//! The fixed-point datapath of the streaming path, as an HDL engineer declares it:
//! the Q formats and their rounding ([`formats`]), the table of every signal and
//! its format ([`signals`], mirrored by `docs/fpga-datapath.md`), the bit-width
//! audit of the largest magnitude each signal reached ([`audit`]), and the values
//! themselves, narrowed with saturation and recorded by the audit ([`q`]).

pub mod audit;
pub mod formats;
pub mod q;
pub mod signals;
