//! The cycle model: clocks per stage, pipeline latency, and the frame-rate bound
//! of paper 2 eq. (20).
//!
//! Eq. (20), `T = W·H / (f_clk · N_pix)`, is the **pixel-stream bound**: the time
//! to clock a frame's pixels in at N per clock, nothing else (NOTES paper-2 item 7:
//! the paper's 6.2 ms is this bound, not a measured latency). For 2432×2048 at
//! 100 MHz and 8 px/clk it gives 6.23 ms, i.e. 160 complete frames per second.
//! The model adds what the bound leaves out:
//!
//! * **Blanking**: `h_blank` clocks per row (the detector's one flush clock per
//!   row hides there) and `v_blank` rows per frame.
//! * **Detector latency**: a window centred on row `M − 1` is complete when group
//!   `g + 1` of row `M` arrives, then a compare/AND tree of `compare_stages`
//!   registers: one row plus two groups plus the tree.
//! * **The fit engine** (slow clock `fit_clock_hz`, `fit_engines` copies): per
//!   ROI it reads `n²` samples (ln LUT, pipelined), then per pass evaluates
//!   `2n` separable weights (exp LUT, pipelined), accumulates `n²` pixels into the
//!   21 accumulators (one pixel per clock, 21 DSP48E1 MACs), runs the LDLᵀ solve
//!   on one 35×35 multiplier (`SOLVE_MACS` multiply-accumulates) with six
//!   dependent reciprocals on a divider of latency `divider_latency`, and the
//!   eq. (15) centre (two divisions, pipelined). Cycles per fit bound how many
//!   spots a frame can hold before the fit, not the stream, limits the frame rate.

use crate::error::{Error, check};

/// Largest frame side the model accepts, px: the datapath's coordinates
/// (`pos` s(24,10), `kal_p`) hold ±8192 px.
pub const MAX_SIDE: usize = 8192;

/// Largest blanking (clocks per row, rows per frame), fit load (spots per
/// frame) and pipeline constant the model accepts: beyond any real sensor, and
/// small enough that every product below fits a u64 with room to spare.
pub const MAX_COUNT: u64 = 1 << 20;

/// Multiply-accumulates of the 6×6 LDLᵀ solve (E columns, L, forward and back
/// substitution, scaling) plus the six of the eq. (15) centre.
pub const SOLVE_MACS: u64 = 50 + 15 + 6 + 15 + 6;

/// Parameters of the cycle model.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default))]
pub struct CycleParams {
    /// Pixel-domain clock, Hz (paper §3.2: 100 MHz on a Kintex-7).
    pub clock_hz: f64,
    /// Pixels per clock N (paper: 8).
    pub lanes: usize,
    /// Line blanking, clocks per row (0 = the eq. 20 bound).
    pub h_blank: u64,
    /// Vertical blanking, rows per frame.
    pub v_blank: u64,
    /// Register stages of the 3×3 compare / AND tree.
    pub compare_stages: u64,
    /// Fit-domain clock, Hz (the "slow clock" behind the asynchronous FIFO).
    pub fit_clock_hz: f64,
    /// Parallel fit engines.
    pub fit_engines: u64,
    /// Latency of one division (radix-2 divider, one quotient bit per clock).
    pub divider_latency: u64,
    /// Pipeline fill of the sample / weight / MAC pipelines, clocks.
    pub pipeline_fill: u64,
    /// Clock-domain crossing of the ROI FIFO (write-to-read), fit clocks.
    pub cdc_latency: u64,
}

impl Default for CycleParams {
    fn default() -> Self {
        CycleParams {
            clock_hz: 100e6,
            lanes: 8,
            h_blank: 0,
            v_blank: 0,
            compare_stages: 3,
            fit_clock_hz: 50e6,
            fit_engines: 1,
            divider_latency: 48,
            pipeline_fill: 6,
            cdc_latency: 4,
        }
    }
}

impl CycleParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), Error> {
        check::positive("cycles.clock_hz", self.clock_hz)?;
        check::positive("cycles.fit_clock_hz", self.fit_clock_hz)?;
        check::int_in_range("cycles.lanes", self.lanes, 1, 64)?;
        check::int_in_range("cycles.fit_engines", self.fit_engines as usize, 1, 1024)?;
        check::int_in_range(
            "cycles.divider_latency",
            self.divider_latency as usize,
            1,
            1024,
        )?;
        for (name, v) in [
            ("cycles.h_blank", self.h_blank),
            ("cycles.v_blank", self.v_blank),
        ] {
            if v > MAX_COUNT {
                return Err(Error::invalid(name, v, "at most 1048576 (2^20)"));
            }
        }
        for (name, v) in [
            ("cycles.compare_stages", self.compare_stages),
            ("cycles.pipeline_fill", self.pipeline_fill),
            ("cycles.cdc_latency", self.cdc_latency),
        ] {
            if v > 1024 {
                return Err(Error::invalid(name, v, "at most 1024 clocks"));
            }
        }
        Ok(())
    }
}

/// The fit's clock budget for one ROI, fit clocks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct FitCycles {
    /// Reading the ROI from the FIFO through the ln LUT, plus eq. (19) / second-moment sums.
    pub samples_clocks: u64,
    /// The initial σ (one division).
    pub sigma_clocks: u64,
    /// One pass: weights, accumulation, solve, centre.
    pub per_pass_clocks: u64,
    /// Passes.
    pub passes: u64,
    /// Total per fit.
    pub total_clocks: u64,
}

/// Clocks of one fit of an `n × n` ROI with `passes` passes.
pub fn fit_cycles(params: &CycleParams, n: u64, passes: u64) -> FitCycles {
    let px = n * n;
    let samples = px + params.pipeline_fill;
    let sigma = params.divider_latency;
    let weights = 2 * n + params.pipeline_fill;
    let accumulate = px + params.pipeline_fill;
    let solve = SOLVE_MACS + 6 * params.divider_latency;
    let centre = params.divider_latency + 1;
    let per_pass = weights + accumulate + solve + centre;
    FitCycles {
        samples_clocks: samples,
        sigma_clocks: sigma,
        per_pass_clocks: per_pass,
        passes,
        total_clocks: samples + sigma + passes * per_pass,
    }
}

/// The report for one frame geometry and fit load: the one schema of the cycle
/// report (`spot fpga report --json` and Python's `spot.fpga.cycle_report` are
/// this struct serialised). Every quantity's name carries its unit.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CycleReport {
    /// Frame width, pixels.
    pub width: usize,
    /// Frame height, pixels.
    pub height: usize,
    /// Pixel-domain clock, Hz ([`CycleParams::clock_hz`]).
    pub clock_hz: f64,
    /// Pixels per clock N ([`CycleParams::lanes`]).
    pub lanes: usize,
    /// Fit-domain clock, Hz ([`CycleParams::fit_clock_hz`]).
    pub fit_clock_hz: f64,
    /// Parallel fit engines ([`CycleParams::fit_engines`]).
    pub fit_engines: u64,
    /// Eq. (20): `W·H / (f·N)`, milliseconds.
    pub stream_bound_ms: f64,
    /// The frame rate of the eq. (20) bound, frames per second.
    pub stream_bound_fps: f64,
    /// Clocks per frame including blanking: `(⌈W/N⌉ + h_blank)·(H + v_blank)`.
    pub clocks_per_frame: u64,
    /// `clocks_per_frame / f`, milliseconds.
    pub frame_time_ms: f64,
    /// Detector latency: pixel in → candidate decision, pixel clocks.
    pub detector_latency_clocks: u64,
    /// The fit's budget, fit clocks.
    pub fit: FitCycles,
    /// One fit, microseconds.
    pub fit_time_us: f64,
    /// Last ROI pixel → fit result (CDC + one fit), microseconds.
    pub roi_to_result_us: f64,
    /// Fits the engines complete in one frame time.
    pub fits_per_frame: u64,
    /// Spots to fit per frame (the load the report was asked for).
    pub spots: u64,
    /// Frame rate with that load (the stream or the fit, whichever is slower),
    /// frames per second.
    pub fps: f64,
    /// Whether the fit, not the stream, limits the frame rate.
    pub fit_limited: bool,
}

/// The cycle report for a `width × height` frame, `spots` fits per frame of an
/// `n × n` ROI with `passes` passes.
///
/// Every size is bounded (sides `1 ..= MAX_SIDE`, `spots ≤ MAX_COUNT`, ROI
/// side `2 ..= 64`, `1 ..= 64` passes, the [`CycleParams::validate`] limits) and
/// the clock counts are computed with checked arithmetic: out-of-range input is
/// an [`Error::InvalidParameter`], never a wrapped count.
///
/// ```
/// use spot_core::fpga::cycles::{CycleParams, report};
/// let r = report(&CycleParams::default(), 2432, 2048, 12, 6, 3).unwrap();
/// assert_eq!(r.clocks_per_frame, 304 * 2048);
/// let huge = CycleParams { h_blank: u64::MAX, ..CycleParams::default() };
/// assert!(report(&huge, 2432, 2048, 12, 6, 3).is_err());
/// ```
pub fn report(
    params: &CycleParams,
    width: usize,
    height: usize,
    spots: u64,
    n: u64,
    passes: u64,
) -> Result<CycleReport, Error> {
    params.validate()?;
    check::int_in_range("width", width, 1, MAX_SIDE)?;
    check::int_in_range("height", height, 1, MAX_SIDE)?;
    if spots > MAX_COUNT {
        return Err(Error::invalid("spots", spots, "at most 1048576 (2^20)"));
    }
    check::int_in_range("roi", n as usize, 2, 64)?;
    check::int_in_range("passes", passes as usize, 1, 64)?;
    let overflow = || Error::invalid("cycle model", "clock count", "a count that fits 64 bits");
    let lanes = params.lanes.max(1) as u64;
    let (w, h) = (width as u64, height as u64);
    let stream_bound_s = (w * h) as f64 / (params.clock_hz * lanes as f64);
    let clocks_per_frame = (w.div_ceil(lanes) + params.h_blank)
        .checked_mul(h + params.v_blank)
        .ok_or_else(overflow)?;
    let frame_time_s = clocks_per_frame as f64 / params.clock_hz;
    let fit = fit_cycles(params, n, passes);
    let fit_time_s = fit.total_clocks as f64 / params.fit_clock_hz;
    let fits_per_frame = ((frame_time_s * params.fit_clock_hz) as u64 / fit.total_clocks.max(1))
        * params.fit_engines;
    let fit_frame_s = spots.div_ceil(params.fit_engines) as f64 * fit_time_s;
    let fit_limited = fit_frame_s > frame_time_s;
    let roi_to_result_s = (params.cdc_latency + fit.total_clocks) as f64 / params.fit_clock_hz;
    Ok(CycleReport {
        width,
        height,
        clock_hz: params.clock_hz,
        lanes: params.lanes,
        fit_clock_hz: params.fit_clock_hz,
        fit_engines: params.fit_engines,
        stream_bound_ms: stream_bound_s * 1e3,
        stream_bound_fps: 1.0 / stream_bound_s,
        clocks_per_frame,
        frame_time_ms: frame_time_s * 1e3,
        detector_latency_clocks: w.div_ceil(lanes) + params.h_blank + 2 + params.compare_stages,
        fit,
        fit_time_us: fit_time_s * 1e6,
        roi_to_result_us: roi_to_result_s * 1e6,
        fits_per_frame,
        spots,
        fps: 1.0 / frame_time_s.max(fit_frame_s),
        fit_limited,
    })
}

impl std::fmt::Display for CycleReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "frame {}x{}", self.width, self.height)?;
        writeln!(
            f,
            "  eq. (20) stream bound: {:.2} ms = {:.1} fps ({} complete frames/s)",
            self.stream_bound_ms,
            self.stream_bound_fps,
            self.stream_bound_fps.floor()
        )?;
        writeln!(
            f,
            "  with blanking: {} clocks/frame = {:.3} ms",
            self.clocks_per_frame, self.frame_time_ms
        )?;
        writeln!(
            f,
            "  detector latency: {} clocks (one row + 2 groups + compare tree)",
            self.detector_latency_clocks
        )?;
        writeln!(
            f,
            "  fit: {} clocks ({} samples + {} sigma + {} passes x {}) = {:.1} us; ROI -> result {:.1} us",
            self.fit.total_clocks,
            self.fit.samples_clocks,
            self.fit.sigma_clocks,
            self.fit.passes,
            self.fit.per_pass_clocks,
            self.fit_time_us,
            self.roi_to_result_us
        )?;
        writeln!(
            f,
            "  fit capacity: {} spots/frame; load {} spots -> {:.1} fps ({})",
            self.fits_per_frame,
            self.spots,
            self.fps,
            if self.fit_limited {
                "fit-limited"
            } else {
                "stream-limited"
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq20_paper_numbers() {
        let r = report(&CycleParams::default(), 2432, 2048, 12, 6, 3).unwrap();
        assert!(
            (r.stream_bound_ms - 6.23).abs() < 0.005,
            "{}",
            r.stream_bound_ms
        );
        assert_eq!(r.stream_bound_fps.floor(), 160.0);
        assert_eq!(r.clocks_per_frame, 304 * 2048);
        assert!(!r.fit_limited);
        println!("{r}");
    }

    #[test]
    fn blanking_and_fit_load() {
        let p = CycleParams {
            h_blank: 16,
            v_blank: 20,
            ..CycleParams::default()
        };
        let r = report(&p, 2432, 2048, 12, 6, 3).unwrap();
        assert_eq!(r.clocks_per_frame, (304 + 16) * 2068);
        let f = fit_cycles(&p, 6, 3);
        assert_eq!(
            f.total_clocks,
            f.samples_clocks + f.sigma_clocks + 3 * f.per_pass_clocks
        );
        // Enough spots make the fit the bottleneck.
        let heavy = report(&p, 2432, 2048, 10 * r.fits_per_frame, 6, 3).unwrap();
        assert!(heavy.fit_limited && heavy.fps < 1e3 / heavy.frame_time_ms);
        // Partial last group: ⌈W/N⌉.
        assert_eq!(
            report(&CycleParams::default(), 21, 3, 0, 6, 1)
                .unwrap()
                .clocks_per_frame,
            9
        );
    }

    /// Issue 13 item 5: a blanking of u64::MAX reported fewer clocks than no
    /// blanking, a width of u64::MAX 0 clocks per frame (wrapped products).
    #[test]
    fn huge_sizes_are_errors_not_wrapped_counts() {
        let d = CycleParams::default();
        let blank = CycleParams {
            h_blank: u64::MAX,
            ..CycleParams::default()
        };
        let e = report(&blank, 2432, 2048, 12, 6, 3)
            .unwrap_err()
            .to_string();
        assert!(e.contains("h_blank"), "{e}");
        let e = report(&d, usize::MAX, 2048, 12, 6, 3)
            .unwrap_err()
            .to_string();
        assert!(e.contains("width"), "{e}");
        assert!(report(&d, 2432, 0, 12, 6, 3).is_err());
        assert!(report(&d, 2432, 2048, u64::MAX, 6, 3).is_err());
        assert!(report(&d, 2432, 2048, 12, 1 << 40, 3).is_err());
        // At the limits every count is monotone in its inputs (nothing wraps).
        let max = CycleParams {
            h_blank: MAX_COUNT,
            v_blank: MAX_COUNT,
            lanes: 1,
            ..CycleParams::default()
        };
        let big = report(&max, MAX_SIDE, MAX_SIDE, MAX_COUNT, 64, 64).unwrap();
        let base = report(&d, MAX_SIDE, MAX_SIDE, 0, 6, 3).unwrap();
        assert!(big.clocks_per_frame > base.clocks_per_frame);
        assert_eq!(
            big.clocks_per_frame,
            (MAX_SIDE as u64 + MAX_COUNT) * (MAX_SIDE as u64 + MAX_COUNT)
        );
    }
}
