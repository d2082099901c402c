//! `trackride`: the command-line face of the core. `simulate` rates one allocation, `study`
//! runs the paper's whole method, `bench` measures the evaluators.

#[cfg(not(target_arch = "wasm32"))]
fn main() -> std::process::ExitCode {
    use std::process::ExitCode;
    use trackride::cli;
    // A reader that stops early (`trackride bench | head`) closes the pipe. Rust ignores
    // SIGPIPE, so the next print would panic; the default action ends the process quietly,
    // as any Unix filter ends.
    #[cfg(unix)]
    // SAFETY: restoring a signal's default action, before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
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
