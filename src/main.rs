//! The `qcar` binary: parses the command line and dispatches to the library.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = qcar::cli::Cli::parse();
    match qcar::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", qcar::cli::explain(&e));
            ExitCode::from(qcar::cli::exit_code(&e))
        }
    }
}
