//! `trackride`: the command-line face of the core. `simulate` rates one allocation, `study`
//! runs the paper's whole method, `bench` measures the evaluators.

use std::process::ExitCode;
use trackride::cli;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match cli::run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(cli::Failure::Usage(msg)) => {
            eprintln!("trackride: {msg}");
            ExitCode::from(2)
        }
        Err(cli::Failure::Io(msg)) => {
            eprintln!("trackride: {msg}");
            ExitCode::from(1)
        }
    }
}
