//! Command-line parsing and printing, kept out of `main.rs` so the tests can drive it.
//! This file dispatches to one module per command and holds what they share: `Failure`
//! and the value parsers.

mod bench;
mod front;
mod help;
mod ride;
mod simulate;
mod study;

pub use simulate::simulate_json;

use crate::road::Spectrum;
use crate::InputError;

#[derive(Debug)]
pub enum Failure {
    /// Bad command line or input: exit code 2.
    Usage(String),
    /// Could not write an output file: exit code 1.
    Io(String),
}

impl From<InputError> for Failure {
    fn from(e: InputError) -> Self {
        Failure::Usage(e.to_string())
    }
}

impl From<lexopt::Error> for Failure {
    fn from(e: lexopt::Error) -> Self {
        Failure::Usage(e.to_string())
    }
}

pub fn run(args: &[String]) -> Result<(), Failure> {
    let Some((cmd, rest)) = args.split_first() else {
        return Err(Failure::Usage(format!(
            "missing command: {} (`trackride help` says more)",
            command_list()
        )));
    };
    let cmd = cmd.as_str();
    match cmd {
        "-h" | "--help" | "help" => {
            match rest.first() {
                None => print!("{}", help::overview()),
                Some(c) => print!("{}", command_help(c)?),
            }
            return Ok(());
        }
        "-V" | "--version" | "version" => {
            println!("trackride {}", help::version());
            return Ok(());
        }
        _ => {}
    }
    // `--help` anywhere after a command is a request for help, whatever else is given.
    if rest.iter().any(|a| a == "--help" || a == "-h") {
        print!("{}", command_help(cmd)?);
        return Ok(());
    }
    match cmd {
        "simulate" => simulate::simulate(rest),
        "study" => study::study(rest),
        "bench" => bench::bench(rest),
        "front" => front::front(rest),
        "ride-limit" => ride::ride_limit(rest),
        "shock" => ride::shock(rest),
        other => Err(Failure::Usage(format!(
            "unknown command '{other}': {} (`trackride help` says more)",
            command_list()
        ))),
    }
}

fn command_help(cmd: &str) -> Result<String, Failure> {
    help::command_help(cmd)
        .ok_or_else(|| Failure::Usage(format!("unknown command '{cmd}': {}", command_list())))
}

fn command_list() -> String {
    let names: Vec<&str> = help::COMMANDS.iter().map(|(c, _)| *c).collect();
    format!("the commands are {}", names.join(", "))
}

pub(crate) fn parse_f64(flag: &str, s: &str, unit: &str) -> Result<f64, Failure> {
    s.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| Failure::Usage(format!("{flag}: expected a number ({unit}), got '{s}'")))
}

pub(crate) fn parse_u64(flag: &str, s: &str, max: u64) -> Result<u64, Failure> {
    s.trim()
        .parse::<u64>()
        .ok()
        .filter(|v| *v <= max)
        .ok_or_else(|| {
            Failure::Usage(format!(
                "{flag}: expected a whole number from 0 to {max}, got '{s}'"
            ))
        })
}

/// The value of `--ks` (`stiffness`) or `--cs` into `alloc` (see [`parse_per_wheel`]):
/// every command that rates one allocation takes these two the same way, through an arm
/// `Long(flag @ ("ks" | "cs")) => allocation_value(flag == "ks", ..)`.
pub(crate) fn allocation_value(
    stiffness: bool,
    value: &str,
    groups: &[Vec<usize>],
    alloc: &mut crate::vehicle::Allocation,
) -> Result<(), Failure> {
    if stiffness {
        alloc.ks_n_per_m = parse_per_wheel("--ks", value, groups, "N/m")?;
    } else {
        alloc.cs_ns_per_m = parse_per_wheel("--cs", value, groups, "N s/m")?;
    }
    Ok(())
}

/// `--threads N`: 1 to [`help::MAX_THREADS`]; 0 is refused rather than read as 1.
pub(crate) fn parse_threads(s: &str) -> Result<usize, Failure> {
    match s.trim().parse::<u64>() {
        Ok(n) if (1..=help::MAX_THREADS).contains(&n) => Ok(n as usize),
        _ => Err(Failure::Usage(format!(
            "--threads: expected a whole number from 1 to {}, got '{s}'",
            help::MAX_THREADS
        ))),
    }
}

/// `V` (every wheel), `V1,..,Vg` (one per allocation group, in `groups` order: per axle
/// from the front in symmetric mode) or `V1,..,Vn` (one per wheel).
pub(crate) fn parse_per_wheel(
    flag: &str,
    s: &str,
    groups: &[Vec<usize>],
    unit: &str,
) -> Result<Vec<f64>, Failure> {
    let wheels: usize = groups.iter().map(Vec::len).sum();
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 1 && parts.len() != groups.len() && parts.len() != wheels {
        return Err(Failure::Usage(format!(
            "{flag}: expected 1, {} (one per axle, front to rear) or {wheels} (one per wheel) comma-separated numbers ({unit}), got {}",
            groups.len(),
            parts.len()
        )));
    }
    let values = parts
        .iter()
        .map(|p| parse_f64(flag, p, unit))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(match values.len() {
        1 => vec![values[0]; wheels],
        n if n == wheels => values,
        _ => {
            let mut out = vec![0.0; wheels];
            for (g, v) in groups.iter().zip(&values) {
                for &i in g {
                    out[i] = *v;
                }
            }
            out
        }
    })
}

/// The allocation groups `--ks`/`--cs` lists of group values follow: the default design's
/// (symmetric: one per axle, front to rear).
pub(crate) fn default_groups(vehicle: &crate::vehicle::Vehicle) -> Vec<Vec<usize>> {
    crate::objective::Design::default().groups(vehicle)
}

/// A road name exactly as listed: `iso-iso-a` and the like are refused.
pub(crate) fn parse_road(s: &str) -> Result<Spectrum, Failure> {
    Spectrum::parse(&s.to_ascii_lowercase()).ok_or_else(|| {
        Failure::Usage(format!(
            "--road: unknown road '{s}'; use paved, gobi, rough, gravel or iso-a .. iso-h"
        ))
    })
}
