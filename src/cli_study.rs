//! The `study` and `bench` commands.

use crate::cli::Failure;

pub fn study(_args: &[String]) -> Result<(), Failure> {
    Err(Failure::Usage("study: not built yet".into()))
}

pub fn bench(_args: &[String]) -> Result<(), Failure> {
    Err(Failure::Usage("bench: not built yet".into()))
}
