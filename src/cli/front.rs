//! The `front` command: the trade-off front of two indexes, on one condition or a duty cycle.

use super::{parse_u64, Failure};
use crate::duty::{parse_duty_json, DutyEvaluator};
use crate::front::{run_native, FrontDriver, FrontReport, FrontSettings, ModelRater, Rater};
use crate::indexes::{NAMES, UNITS};
use crate::response::Evaluator;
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
    duty: Option<String>,
    csv: Option<String>,
    rest: Vec<String>,
}

fn split_args(args: &[String]) -> Result<FrontArgs, Failure> {
    let mut out = FrontArgs {
        settings: FrontSettings::default(),
        duty: None,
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
            "--duty" => out.duty = Some(value(inline)?),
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

/// Builds the rater (one condition, or the duty cycle over the setup's conditions).
fn rater(setup: &Setup, duty_path: Option<&str>) -> Result<ModelRater, Failure> {
    Ok(match duty_path {
        None => ModelRater::Single {
            evaluator: Box::new(Evaluator::new(
                &setup.vehicle,
                &setup.conditions,
                &setup.constraints,
            )?),
            design: setup.design.clone(),
        },
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| Failure::Usage(format!("--duty: cannot read {path}: {e}")))?;
            let duty = parse_duty_json(&text)
                .map_err(|e| Failure::Usage(format!("--duty {path}: {e}")))?;
            let ev =
                DutyEvaluator::new(&setup.vehicle, &setup.conditions, &duty, &setup.constraints)
                    .map_err(|e| Failure::Usage(format!("--duty {path}: {e}")))?;
            ModelRater::Duty {
                evaluator: Box::new(ev),
                design: setup.design.clone(),
                vehicle: Box::new(setup.vehicle.clone()),
            }
        }
    })
}

/// Computes a front for a setup: the library call the CLI makes.
pub fn compute_front(
    setup: &Setup,
    settings: &FrontSettings,
    rater: &ModelRater,
    threads: usize,
) -> Result<FrontReport, Failure> {
    let base_alloc = setup.design.baseline(&setup.vehicle);
    let base_pos = setup.design.position(&setup.vehicle, &base_alloc);
    let base_rating = rater.rate(&base_pos);
    let mut driver = FrontDriver::new(
        settings,
        &setup.pso,
        &setup.design.bounds(&setup.vehicle),
        setup.conditions.seed,
        &base_pos,
        base_rating,
        [&[], &[]],
    )?;
    run_native(&mut driver, rater, threads)?;
    Ok(driver.report(|x| rater.allocation(x)))
}

pub fn front(args: &[String]) -> Result<(), Failure> {
    let fa = split_args(args)?;
    // `--csv` never reaches the study parser here: split_args takes it (a file of points).
    let super::study::StudyArgs {
        setup,
        threads,
        json,
        ..
    } = super::study::parse_study(&fa.rest)?;
    let rater = rater(&setup, fa.duty.as_deref())?;
    let t = Instant::now();
    let report = compute_front(&setup, &fa.settings, &rater, threads)?;
    let secs = t.elapsed().as_secs_f64();
    if let Some(path) = json {
        let text = serde_json::to_string(&report)
            .map_err(|e| Failure::Io(format!("cannot encode the front: {e}")))?;
        std::fs::write(&path, text)
            .map_err(|e| Failure::Io(format!("cannot write {path}: {e}")))?;
    }
    if let Some(path) = &fa.csv {
        std::fs::write(path, front_csv(&report))
            .map_err(|e| Failure::Io(format!("cannot write {path}: {e}")))?;
    }
    print!("{}", front_text(&report, &setup, fa.duty.as_deref()));
    println!("\nwall time {secs:.2} s on {threads} thread(s)");
    Ok(())
}

/// The front as CSV: one row per point, the five indexes then the allocation.
pub fn front_csv(r: &FrontReport) -> String {
    let mut s = String::new();
    let wheels = r.points.first().map_or(0, |p| p.ks.len());
    let mut head: Vec<String> = (0..5)
        .map(|j| format!("PI{} ({})", j + 1, UNITS[j]))
        .collect();
    head.push("violation (m)".into());
    head.extend((1..=wheels).map(|i| format!("ks{i} (N/m)")));
    head.extend((1..=wheels).map(|i| format!("cs{i} (N s/m)")));
    let _ = writeln!(s, "{}", head.join(","));
    for p in &r.points {
        let mut row: Vec<String> = p.pi.iter().map(|v| format!("{v}")).collect();
        row.push(format!("{}", p.violation));
        row.extend(p.ks.iter().map(|v| format!("{v}")));
        row.extend(p.cs.iter().map(|v| format!("{v}")));
        let _ = writeln!(s, "{}", row.join(","));
    }
    s
}

fn front_text(r: &FrontReport, setup: &Setup, duty: Option<&str>) -> String {
    let mut s = String::new();
    let (x, y) = (r.x_pi - 1, r.y_pi - 1);
    let c = &setup.conditions;
    let on = match duty {
        Some(path) => format!("duty cycle {path}"),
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
