//! `--help`, `help [command]` and `--version`. Every range is read from the validators'
//! constants, so the help cannot drift from what the core accepts.

use crate::front::{FrontSettings, MAX_POINTS, MIN_POINTS};
use crate::objective::Design;
use crate::pso::{MAX_ITERATIONS, PARTICLES, RESTARTS};
use crate::response::{Conditions, MAX_SEED, SPEED_KMH};
use crate::ride::ride_limit::{self, RideLimit, MAX_ABSORBED_POWER_W, MAX_AW_M_PER_S2};
use crate::ride::shock::{self, ShockSetup};
use crate::setup::Setup;
use crate::vehicle::{Vehicle, SUSPENSION_DAMPING_NS_PER_M, SUSPENSION_STIFFNESS_N_PER_M};
use std::fmt::Write as _;

/// Most worker threads `--threads` accepts.
pub const MAX_THREADS: u64 = 256;
/// Largest `bench --optima --factor`.
pub const MAX_FACTOR: u64 = 64;

/// Every command, in the order the help lists them, with its one-line purpose.
pub const COMMANDS: [(&str, &str); 6] = [
    ("simulate", "rate one allocation on one road and speed: indexes, wheel travel, static loads, modes, ride"),
    ("study", "the paper's whole method: single-index optima e0, equal and expert fused optima, Table 3"),
    ("front", "the trade-off front of two indexes, on one condition or a duty cycle"),
    ("ride-limit", "the highest speed at which a comfort limit holds, per road"),
    ("shock", "the driver's peak acceleration over a half-round obstacle, or the speed for a peak"),
    ("bench", "evaluator rates and the default study's wall time (performance targets)"),
];

struct Flag {
    usage: &'static str,
    text: String,
}

fn flag(usage: &'static str, text: impl Into<String>) -> Flag {
    Flag {
        usage,
        text: text.into(),
    }
}

fn road() -> Flag {
    flag(
        "--road NAME",
        format!(
            "road: paved, gobi, rough, gravel (GJB classes, calibrated: see docs/MODEL.md) or iso-a .. iso-h (ISO 8608); default {}",
            Conditions::default().road.spectrum.label()
        ),
    )
}

fn speed() -> Flag {
    flag(
        "--speed KMH",
        format!(
            "vehicle speed, km/h, {} to {}; default {}",
            SPEED_KMH.0,
            SPEED_KMH.1,
            Conditions::default().speed_kmh
        ),
    )
}

fn seed() -> Flag {
    flag(
        "--seed N",
        format!(
            "seed of the road's random phases, a whole number 0 to {MAX_SEED}; default {}",
            Conditions::default().seed
        ),
    )
}

/// `--ks` / `--cs`: one value, one per allocation group (symmetric mode) or one per wheel.
fn per_wheel(usage: &'static str, what: &str, unit: &str, range: (f64, f64), default: f64) -> Flag {
    let vehicle = Vehicle::default();
    let groups = Design::default().groups(&vehicle).len();
    flag(
        usage,
        format!(
            "suspension {what}, {unit}, {} to {}: one value for every wheel, {groups} (one per axle, front to rear, left and right alike) or {} (one per wheel, in wheel order); default {default:e} on every wheel",
            number(range.0),
            number(range.1),
            vehicle.wheel_count()
        ),
    )
}

/// `0`, or scientific notation (`1e3`) for the wide ranges of ks and cs.
fn number(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        format!("{v:e}")
    }
}

fn ks() -> Flag {
    per_wheel(
        "--ks V|V1,..,Vn",
        "stiffness",
        "N/m",
        SUSPENSION_STIFFNESS_N_PER_M,
        crate::vehicle::BASELINE_KS_N_PER_M,
    )
}

fn cs() -> Flag {
    per_wheel(
        "--cs V|V1,..,Vn",
        "damping",
        "N s/m",
        SUSPENSION_DAMPING_NS_PER_M,
        crate::vehicle::BASELINE_CS_NS_PER_M,
    )
}

fn threads() -> Flag {
    flag(
        "--threads N",
        format!(
            "worker threads, 1 to {MAX_THREADS}; default every core ({}); results do not depend on it",
            super::study::threads_available()
        ),
    )
}

/// The study set-up flags, which `front` shares.
fn setup_flags() -> Vec<Flag> {
    let setup = Setup::default();
    vec![
        road(),
        speed(),
        seed(),
        flag(
            "--mode MODE",
            "allocation: symmetric (one ks and cs per axle; default), free (one per wheel) or uniform (one for all)",
        ),
        flag(
            "--particles N",
            format!(
                "swarm size, {} to {}; default {}",
                PARTICLES.0, PARTICLES.1, setup.pso.particles
            ),
        ),
        flag(
            "--iterations N",
            format!(
                "generation cap of a swarm, {} to {}; default {}",
                MAX_ITERATIONS.0, MAX_ITERATIONS.1, setup.pso.max_iterations
            ),
        ),
        flag(
            "--search METHOD",
            "robust (restarts from Latin-hypercube and corner starts, each polished; default) or paper (the paper's one swarm)",
        ),
        flag(
            "--restarts N",
            format!(
                "restarts of the robust search, {} to {}; default 3 up to {} design variables (symmetric, uniform), 2 beyond (free)",
                RESTARTS.0,
                RESTARTS.1,
                crate::pso::AUTO_RESTARTS_MAX_VARIABLES
            ),
        ),
        flag(
            "--length N",
            format!(
                "search length of the robust search, {} to {}: every swarm runs N times as long and the study may spend N × {} evaluations; default 1",
                crate::pso::SEARCH_LENGTH.0,
                crate::pso::SEARCH_LENGTH.1,
                setup.search.budget_evaluations
            ),
        ),
        threads(),
    ]
}

fn flags(command: &str) -> Vec<Flag> {
    match command {
        "simulate" => vec![
            road(),
            speed(),
            seed(),
            ks(),
            cs(),
            flag(
                "--method METHOD",
                "steady (exact steady state; default) or time (time-domain simulation, for the maxima)",
            ),
            flag("--json", "print one JSON object instead of text"),
        ],
        "study" => {
            let mut v = setup_flags();
            v.extend([
                flag(
                    "--weights W",
                    "the second fused run's weights: expert (the paper's expert table; default), equal, or W1,..,W5 then one per --extra index (5 + m numbers ≥ 0, not all 0, normalised to sum 1)",
                ),
                flag(
                    "--extra LIST",
                    "ride metrics added to the five indexes, comma-separated: aw (ISO 2631 weighted seat acceleration, m/s²) and/or power (absorbed power, W); each gets its own single-index run and a term in the fused objective",
                ),
                flag(
                    "--limit M=V",
                    "a ride limit at the study's road and speed, power=W or aw=m/s² (repeatable); a design above it counts as violating the constraints",
                ),
                flag(
                    "--sweep",
                    "also rate the baseline, equal and expert allocations over the road × speed sweep",
                ),
                flag(
                    "--json FILE",
                    "also write the whole report as JSON to FILE (checked before the study runs)",
                ),
                flag(
                    "--csv DIR",
                    "also write table3.csv, allocation.csv and (with --sweep) sweep.csv into the directory DIR (checked before the study runs)",
                ),
                flag(
                    "--duty FILE",
                    "run the whole study on a duty cycle: a JSON list of {road, speed_kmh, share} (road: a --road name or a spectrum object; 1 to 16 conditions; shares normalised)",
                ),
                flag(
                    "--starts FILE",
                    "continue a study: every search also starts from the optima of the report in FILE (written by --json), so with the same set-up each optimum is at least as good as that report's; with --length 2 this is the page's Search again, longer",
                ),
            ]);
            v
        }
        "front" => {
            let d = FrontSettings::default();
            let mut v = vec![
                flag(
                    "--x PI",
                    format!("index on the x axis, PI1 to PI5; default PI{}", d.x_pi),
                ),
                flag(
                    "--y PI",
                    format!("index on the y axis, PI1 to PI5 (not the x one); default PI{}", d.y_pi),
                ),
                flag(
                    "--points N",
                    format!("points on the front, {MIN_POINTS} to {MAX_POINTS}; default {}", d.points),
                ),
                flag(
                    "--duty FILE",
                    format!(
                        "rate every point on the duty cycle in FILE (JSON: up to {} conditions of road, speed and share) instead of one condition",
                        crate::duty::MAX_CONDITIONS
                    ),
                ),
                flag(
                    "--starts FILE",
                    "the anchor searches also start from the optima of the study report in FILE (written by study --json), as that study's own searches would",
                ),
                flag("--json FILE", "also write the front as JSON to FILE"),
                flag("--csv FILE", "also write the points (indexes, then ks and cs per wheel) as CSV to FILE"),
            ];
            v.extend(setup_flags());
            v
        }
        "ride-limit" => vec![
            flag(
                "--road NAME|all",
                "a road as for simulate, or all four GJB roads; default gobi",
            ),
            flag(
                "--limit LIMIT",
                format!(
                    "comfort limit at the driver: an absorbed power such as 6W (W, above 0 up to {MAX_ABSORBED_POWER_W}) or an a_w such as aw=1.0 (m/s², above 0 up to {MAX_AW_M_PER_S2}); default {}; speeds {} to {} km/h are searched",
                    RideLimit::default().label(),
                    ride_limit::MIN_SPEED_KMH,
                    ride_limit::MAX_SPEED_KMH
                ),
            ),
            seed(),
            ks(),
            cs(),
            flag("--json", "print one JSON object instead of text"),
        ],
        "shock" => {
            let d = ShockSetup::default();
            vec![
                flag(
                    "--height-in IN",
                    format!(
                        "half-round obstacle height, in, {} to {}; default {}",
                        shock::HEIGHT_IN.0,
                        shock::HEIGHT_IN.1,
                        d.height_in
                    ),
                ),
                flag(
                    "--speed KMH",
                    format!(
                        "speed over the obstacle, km/h, {} to {}; default {}",
                        shock::SPEED_KMH.0,
                        shock::SPEED_KMH.1,
                        d.speed_kmh
                    ),
                ),
                flag(
                    "--find-limit G",
                    format!(
                        "instead of one speed, find the speed at which the driver's peak ({} Hz low-pass) reaches G g, above 0 up to {}, such as 2.5g; not with --speed",
                        shock::LOWPASS_HZ,
                        shock::MAX_LIMIT_G
                    ),
                ),
                flag("--one-track", "the obstacle under the left track only (default: both tracks)"),
                flag(
                    "--wheel-radius M",
                    format!(
                        "road wheel radius rolling over the obstacle, m, {} to {} (0: a point follower); default {}",
                        shock::WHEEL_RADIUS_M.0,
                        shock::WHEEL_RADIUS_M.1,
                        d.wheel_radius_m
                    ),
                ),
                ks(),
                cs(),
                flag("--json", "print one JSON object instead of text"),
            ]
        }
        "bench" => vec![
            flag("--quick", "the evaluator rates only, without the default study's wall time"),
            flag(
                "--wall",
                "rates per wall second instead of per CPU second of the thread, as the page times its wasm (scripts/bench-web compares the two on this clock)",
            ),
            flag(
                "--optima",
                "instead: every optimum of the default search against a search --factor times longer, on four roads in symmetric and free mode",
            ),
            flag(
                "--factor N",
                format!("with --optima: how much longer the reference search is, 1 to {MAX_FACTOR}; default 20"),
            ),
            flag(
                "--continued",
                "with --optima: each study at --length N continues a ×1 study of its case from that study's optima (study --starts, the page's Search again), as a designer who follows a warning runs it",
            ),
            flag(
                "--only TAG",
                "with --optima: only the cases whose tag (road-speed-mode, such as gobi-50-symmetric) contains TAG",
            ),
            flag(
                "--reference-dir DIR",
                "with --optima: where the reference runs are read back from, and a missing one is saved after it runs; default the repository's tests/optima (tests/optima.rs checks that each still rates as saved)",
            ),
            flag(
                "--refresh",
                "with --optima: run the reference searches again even where saved, and keep for each optimum the better of the saved and the new one",
            ),
            flag(
                "--length N",
                format!(
                    "with --optima: the studies' search length, {} to {}; default 1. The reference searches are as many times longer (saved apart, as <case>-x<factor>-l<N>.json), and the studies are held to the best of every reference saved for the case, whatever its length",
                    crate::pso::SEARCH_LENGTH.0,
                    crate::pso::SEARCH_LENGTH.1
                ),
            ),
            flag("--threads N", format!("with --optima: worker threads, 1 to {MAX_THREADS}; default every core")),
        ],
        _ => Vec::new(),
    }
}

/// The help of one command: what it does, then every flag with its unit and range.
pub fn command_help(command: &str) -> Option<String> {
    let (_, what) = COMMANDS.iter().find(|(c, _)| *c == command)?;
    let mut s = String::new();
    let _ = writeln!(s, "trackride {command}: {what}\n");
    let _ = writeln!(s, "usage: trackride {command} [FLAGS]\n");
    for f in flags(command) {
        let _ = writeln!(s, "  {:<20} {}", f.usage, f.text);
    }
    Some(s)
}

/// `trackride --help`: the commands, then every command's flags.
pub fn overview() -> String {
    let mut s = format!(
        "trackride {}: suspension stiffness and damping allocation for a tracked vehicle's road wheels\n\nusage: trackride <command> [FLAGS]\n       trackride help [command]   this help, or one command's\n       trackride --version\n\ncommands:\n",
        version()
    );
    for (c, what) in COMMANDS {
        let _ = writeln!(s, "  {c:<12} {what}");
    }
    for (c, _) in COMMANDS {
        s.push('\n');
        s.push_str(&command_help(c).unwrap_or_default());
    }
    s
}

pub fn version() -> &'static str {
    env!("CARGO_PKG_VERSION")
}
