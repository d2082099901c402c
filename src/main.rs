//! `trackride`: the command-line face of the core. `simulate` rates one allocation, `study`
//! runs the paper's whole method, `bench` measures the evaluators.

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    use std::process::ExitCode;
    use trackride::cli;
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

/// The CLI is native only; the wasm build of this crate is the library the page loads.
#[cfg(target_arch = "wasm32")]
fn main() {}
