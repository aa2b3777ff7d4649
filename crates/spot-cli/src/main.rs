//! `spot` — find bright compact spots in camera frames and locate their centres
//! to hundredths of a pixel; simulate the papers' scenes; score results against
//! ground truth and the Cramér–Rao bound; report on the FPGA model.
//!
//! The binary is a thin layer over `spot-core`: it parses and validates the
//! command line, turns files into frames, calls the library and writes what it
//! returns. Exit codes: 0 success, 1 some frames failed (reported, skipped) or
//! a check failed (`spot fpga audit`: a signal overflowed),
//! 2 usage or fatal error (including a write error: the rows written before it
//! are whole), 130 `spot detect` stopped by SIGINT/SIGTERM (output closed).
//! A reader that closes the pipe early (`spot detect … | head`) ends the run
//! quietly with 0.

mod args;
mod detect;
mod evaluate;
mod fpga;
mod inputs;
mod output;
mod run;
mod signals;
mod simulate;
mod status;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = args::Cli::parse();
    let result = match cli.command {
        args::Command::Detect(a) => detect::run(a),
        args::Command::Simulate(a) => simulate::run(a),
        args::Command::Eval(a) => evaluate::run(a),
        args::Command::Methods => detect::list_methods(),
        args::Command::Params(a) => detect::print_params(a),
        args::Command::Fpga(a) => fpga::run(a),
    };
    status::exit_code(result)
}
