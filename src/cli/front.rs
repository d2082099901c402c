//! The `front` command: the trade-off front of two indexes, on one condition or a duty cycle.

use super::{parse_u64, Failure};
use crate::front::{run_native, FrontDriver, FrontReport, FrontSettings, ModelRater};
use crate::indexes::{NAMES, UNITS};
use crate::setup::Setup;
use std::fmt::Write as _;
use std::time::Instant;

fn parse_index(flag: &str, s: &str) -> Result<usize, Failure> {
    let t = s.trim().to_ascii_uppercase();
    let digits = t.strip_prefix("PI").unwrap_or(&t);
    match digits.parse::<usize>() {
        Ok(j) if (1..=5).contains(&j) => Ok(j),
        _ => Err(Failure::Usage(format!(
            "{flag}: expected an index PI1 .. PI5, got '{s}'"
        ))),
    }
}

/// The front's own flags; everything else goes to the study's set-up parser.
struct FrontArgs {
    settings: FrontSettings,
    csv: Option<String>,
    rest: Vec<String>,
}

fn split_args(args: &[String]) -> Result<FrontArgs, Failure> {
    let mut out = FrontArgs {
        settings: FrontSettings::default(),
        csv: None,
        rest: Vec::new(),
    };
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let (flag, inline) = match a.split_once('=') {
            Some((f, v)) if f.starts_with("--") => (f, Some(v.to_string())),
            _ => (a.as_str(), None),
        };
        let mut value = |inline: Option<String>| -> Result<String, Failure> {
            match inline {
                Some(v) => Ok(v),
                None => it
                    .next()
                    .cloned()
                    .ok_or_else(|| Failure::Usage(format!("missing value for option '{flag}'"))),
            }
        };
        match flag {
            "--x" => out.settings.x_pi = parse_index("--x", &value(inline)?)?,
            "--y" => out.settings.y_pi = parse_index("--y", &value(inline)?)?,
            "--points" => {
                out.settings.points = parse_u64("--points", &value(inline)?, 1000)? as usize
            }
            "--csv" => out.csv = Some(value(inline)?),
            "--weights" | "--sweep" => {
                return Err(Failure::Usage(format!(
                    "{flag} is a study option; a front has no weights and no sweep (`trackride help front` lists its flags)"
                )))
            }
            "--extra" | "--limit" => {
                return Err(Failure::Usage(format!(
                    "{flag} is a study option; a front rates the five indexes only, without ride metrics (`trackride help front` lists its flags)"
                )))
            }
            _ => out.rest.push(a.clone()),
        }
    }
    out.settings
        .validate()
        .map_err(|e| Failure::Usage(format!("--{}: {}", flag_of(&e.field), e.message)))?;
    Ok(out)
}

fn flag_of(field: &str) -> &str {
    match field {
        "front.x_pi" => "x",
        "front.y_pi" => "y",
        "front.points" => "points",
        other => other,
    }
}

/// Computes a front for a setup: the library call the CLI makes. The front rates every
/// point as the study of the same set-up would (its sized window, its duty cycle), so its
/// ends are that study's single-index optima.
pub fn compute_front(
    setup: &Setup,
    settings: &FrontSettings,
    threads: usize,
) -> Result<FrontReport, Failure> {
    let rater = ModelRater::for_setup(setup)?;
    let mut driver = FrontDriver::for_setup(setup, settings, &rater, [&[], &[]])?;
    run_native(&mut driver, &rater, threads)?;
    Ok(driver.report(|x| rater.allocation(x)))
}

pub fn front(args: &[String]) -> Result<(), Failure> {
    let fa = split_args(args)?;
    // `--csv` never reaches the study parser here: split_args takes it (a file of points).
    // `--duty` does: it is a set-up flag, as for the study.
    let super::study::StudyArgs {
        mut setup,
        threads,
        json,
        ..
    } = super::study::parse_study(&fa.rest)?;
    setup.front = Some(fa.settings.clone());
    let t = Instant::now();
    let report = compute_front(&setup, &fa.settings, threads)?;
    let secs = t.elapsed().as_secs_f64();
    if let Some(path) = json {
        let text = serde_json::to_string(&report)
            .map_err(|e| Failure::Io(format!("cannot encode the front: {e}")))?;
        std::fs::write(&path, text)
            .map_err(|e| Failure::Io(format!("cannot write {path}: {e}")))?;
    }
    if let Some(path) = &fa.csv {
        std::fs::write(path, crate::share::front_csv(&report))
            .map_err(|e| Failure::Io(format!("cannot write {path}: {e}")))?;
    }
    print!("{}", front_text(&report, &setup));
    println!("\nwall time {secs:.2} s on {threads} thread(s)");
    Ok(())
}

fn front_text(r: &FrontReport, setup: &Setup) -> String {
    let mut s = String::new();
    let (x, y) = (r.x_pi - 1, r.y_pi - 1);
    let c = &setup.conditions;
    let on = match &setup.duty {
        Some(d) => format!("duty cycle of {} conditions", d.conditions.len()),
        None => format!("road {} at {} km/h", c.road.spectrum.label(), c.speed_kmh),
    };
    let _ = writeln!(
        s,
        "front {} vs {}: {on}, seed {}, {:?} allocation, {} particles",
        NAMES[x], NAMES[y], c.seed, setup.design.mode, setup.pso.particles
    );
    let _ = writeln!(
        s,
        "{} points, {} evaluations; hypervolume {:.6} ({} × {}) against the baseline ({:.5}, {:.5})",
        r.points.len(),
        r.evaluations,
        r.hypervolume,
        UNITS[x],
        UNITS[y],
        r.reference[0],
        r.reference[1]
    );
    let opt = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.5}"));
    let _ = writeln!(
        s,
        "anchors: min PI{} = {}, min PI{} = {}",
        r.x_pi,
        opt(r.e0_x),
        r.y_pi,
        opt(r.e0_y)
    );
    let _ = writeln!(
        s,
        "\n{:>3} {:>10} {:>10} {:>10} {:>10} {:>10} {:>10}",
        "#", "PI1", "PI2", "PI3", "PI4", "PI5", "violation"
    );
    for (k, p) in r.points.iter().enumerate() {
        let _ = writeln!(
            s,
            "{:>3} {:>10.5} {:>10.5} {:>10.5} {:>10.5} {:>10.5} {:>10.2e}",
            k + 1,
            p.pi[0],
            p.pi[1],
            p.pi[2],
            p.pi[3],
            p.pi[4],
            p.violation
        );
    }
    s
}
