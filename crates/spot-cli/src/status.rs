//! How a command ended, and the process exit code that reports it.

use std::process::ExitCode;

/// Exit status of a command that ran to completion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// Everything worked.
    Ok,
    /// Some frames failed and were skipped.
    Partial,
    /// The command ran, but what it checks failed (a `spot fpga audit` overflow).
    Failed,
    /// SIGINT or SIGTERM stopped it after closing its output.
    Interrupted,
}

/// The exit code of a command's result: 0 success, 1 partial or failed check,
/// 2 usage or fatal error (printed to stderr), 130 interrupted (SIGINT/SIGTERM).
pub fn exit_code(result: Result<Status, String>) -> ExitCode {
    match result {
        Ok(Status::Ok) => ExitCode::SUCCESS,
        Ok(Status::Partial | Status::Failed) => ExitCode::from(1),
        Ok(Status::Interrupted) => ExitCode::from(crate::signals::INTERRUPTED_EXIT as u8),
        Err(msg) => {
            eprintln!("spot: error: {msg}");
            ExitCode::from(2)
        }
    }
}
