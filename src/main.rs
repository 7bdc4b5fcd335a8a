//! The `qcar` binary: parses the command line and dispatches to the library.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = qcar::cli::Cli::parse();
    match qcar::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // Bad input exits with status 2, like a clap usage error.
            let code = if e.is_input_error() { 2 } else { 1 };
            eprintln!("error: {:#}", anyhow::Error::from(e));
            ExitCode::from(code)
        }
    }
}
