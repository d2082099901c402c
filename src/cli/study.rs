//! The `study` command, and the study set-up flags `front` shares.

use super::{parse_road, parse_u64, Failure};
use crate::indexes::{ExtraIndex, RideLimit, NAMES, UNITS};
use crate::objective::Mode;
use crate::setup::Setup;
use crate::study::{run_native, StudyReport};
use lexopt::prelude::*;
use std::fmt::Write as _;
use std::time::Instant;

fn parse_weights(s: &str, setup: &mut Setup) -> Result<(), Failure> {
    let m = setup.extra.indexes.len();
    match s {
        "equal" => setup.weights.custom = Some([0.2; 5]),
        "expert" => setup.weights.custom = None,
        list => {
            let mut v: Vec<f64> = list
                .split(',')
                .map(|p| super::parse_f64("--weights", p, "weight"))
                .collect::<Result<_, _>>()?;
            if v.len() != 5 + m {
                return Err(Failure::Usage(format!("--weights: expected equal, expert or {} comma-separated weights (PI1..PI5 then the --extra indexes), got {} numbers", 5 + m, v.len())));
            }
            let extra = v.split_off(5);
            setup.weights.custom = Some([v[0], v[1], v[2], v[3], v[4]]);
            setup.extra.expert_weights = extra;
        }
    }
    Ok(())
}

/// `--extra aw,power`: ride metrics added to the five indexes.
fn parse_extra(s: &str) -> Result<Vec<ExtraIndex>, Failure> {
    s.split(',')
        .map(|k| {
            ExtraIndex::parse(k.trim()).ok_or_else(|| {
                Failure::Usage(format!(
                    "--extra: expected aw or power (comma-separated), got '{k}'"
                ))
            })
        })
        .collect()
}

/// `--limit power=6` or `--limit aw=1.0`: a ride limit at the study's road and speed.
fn parse_limit(s: &str) -> Result<RideLimit, Failure> {
    let bad = || Failure::Usage(format!("--limit: expected power=W or aw=m/s², got '{s}'"));
    let (k, v) = s.split_once('=').ok_or_else(bad)?;
    let metric = ExtraIndex::parse(k.trim()).ok_or_else(bad)?;
    let unit = metric.unit();
    let max = super::parse_f64("--limit", v.trim().trim_end_matches('W'), unit)?;
    Ok(RideLimit { metric, max })
}

pub fn threads_available() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The study flags, parsed.
pub struct StudyArgs {
    pub setup: Setup,
    pub threads: usize,
    /// Where to write the report as JSON.
    pub json: Option<String>,
    /// The directory to write the CSV tables into.
    pub csv: Option<String>,
}

/// Parses the study flags into a setup, the thread count and the output paths.
pub fn parse_study(args: &[String]) -> Result<StudyArgs, Failure> {
    let mut setup = Setup::default();
    let mut threads = threads_available();
    let mut json = None;
    let mut csv = None;
    let mut weights = None;
    let mut starts = None;
    let mut p = lexopt::Parser::from_args(args.iter().cloned());
    while let Some(arg) = p.next()? {
        match arg {
            Long("road") => setup.conditions.road.spectrum = parse_road(&p.value()?.string()?)?,
            Long("speed") => {
                setup.conditions.speed_kmh =
                    super::parse_f64("--speed", &p.value()?.string()?, "km/h")?
            }
            Long("seed") => {
                setup.conditions.seed =
                    parse_u64("--seed", &p.value()?.string()?, crate::response::MAX_SEED)?
            }
            Long("mode") => {
                let m = p.value()?.string()?;
                setup.design.mode = Mode::parse(&m).ok_or_else(|| {
                    Failure::Usage(format!(
                        "--mode: expected symmetric, free or uniform, got '{m}'"
                    ))
                })?;
            }
            Long("weights") => weights = Some(p.value()?.string()?),
            Long("extra") => setup.extra.indexes = parse_extra(&p.value()?.string()?)?,
            Long("limit") => {
                let l = parse_limit(&p.value()?.string()?)?;
                setup.constraints.ride_limits.push(l);
            }
            Long("particles") => {
                setup.pso.particles = parse_u64(
                    "--particles",
                    &p.value()?.string()?,
                    crate::pso::PARTICLES.1 as u64,
                )? as usize
            }
            Long("iterations") => {
                setup.pso.max_iterations = parse_u64(
                    "--iterations",
                    &p.value()?.string()?,
                    crate::pso::MAX_ITERATIONS.1 as u64,
                )? as usize
            }
            Long("search") => {
                let m = p.value()?.string()?;
                setup.search.method = crate::pso::SearchMethod::parse(&m).ok_or_else(|| {
                    Failure::Usage(format!("--search: expected robust or paper, got '{m}'"))
                })?;
            }
            Long("restarts") => {
                setup.search.restarts = parse_u64(
                    "--restarts",
                    &p.value()?.string()?,
                    crate::pso::RESTARTS.1 as u64,
                )? as usize
            }
            Long("length") => {
                setup.search.length = parse_u64(
                    "--length",
                    &p.value()?.string()?,
                    crate::pso::SEARCH_LENGTH.1 as u64,
                )? as usize
            }
            Long("sweep") => setup.study.sweep = true,
            Long("threads") => threads = super::parse_threads(&p.value()?.string()?)?,
            Long("json") => json = Some(p.value()?.string()?),
            Long("duty") => {
                let path = p.value()?.string()?;
                let text = std::fs::read_to_string(&path)
                    .map_err(|e| Failure::Usage(format!("--duty: cannot read {path}: {e}")))?;
                setup.duty = Some(
                    crate::duty::parse_duty_json(&text)
                        .map_err(|e| Failure::Usage(format!("--duty {path}: {e}")))?,
                );
            }
            Long("csv") => csv = Some(p.value()?.string()?),
            Long("starts") => starts = Some(p.value()?.string()?),
            _ => return Err(Failure::Usage(arg.unexpected().to_string())),
        }
    }
    // After --extra, wherever it stood: the weights count depends on it.
    if let Some(w) = weights {
        parse_weights(&w, &mut setup)?;
    }
    if let Some(path) = starts {
        setup.search.starts = read_starts(&path)?;
    }
    setup.settle_version();
    setup.validate()?;
    Ok(StudyArgs {
        setup,
        threads,
        json,
        csv,
    })
}

/// `--starts FILE`: the optima of a study report (`study --json`) as the new study's starts.
fn read_starts(path: &str) -> Result<Vec<crate::vehicle::Allocation>, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::Usage(format!("--starts: cannot read {path}: {e}")))?;
    let report: crate::study::StudyReport = serde_json::from_str(&text).map_err(|e| {
        Failure::Usage(format!(
            "--starts {path}: not a study report (study --json): {e}"
        ))
    })?;
    let starts = report.optimum_allocations();
    if starts.is_empty() {
        return Err(Failure::Usage(format!(
            "--starts {path}: the report holds no optimum to start from"
        )));
    }
    Ok(starts)
}

/// Fails now, not after the whole study, if the report file cannot be written. A file this
/// creates is removed again; an existing one is left as it was until the study is done.
fn check_writable(path: &str) -> Result<(), Failure> {
    let existed = std::path::Path::new(path).exists();
    std::fs::OpenOptions::new()
        .append(true)
        .create(true)
        .open(path)
        .map_err(|e| Failure::Io(format!("cannot write {path}: {e}")))?;
    if !existed {
        let _ = std::fs::remove_file(path);
    }
    Ok(())
}

/// Fails now, not after the whole study, if CSV files cannot be written into `dir`: it must
/// be an existing directory, and a probe file is created in it and removed again.
fn check_dir_writable(dir: &str) -> Result<(), Failure> {
    let path = std::path::Path::new(dir);
    if !path.is_dir() {
        return Err(Failure::Io(format!(
            "--csv: {dir} is not an existing directory"
        )));
    }
    let probe = path.join(".trackride-write-check");
    std::fs::write(&probe, b"")
        .map_err(|e| Failure::Io(format!("--csv: cannot write into {dir}: {e}")))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// The CSV names `study --csv DIR` writes: Table 3, the allocations, the sweep.
pub const CSV_FILES: [&str; 3] = ["table3.csv", "allocation.csv", "sweep.csv"];

/// Writes every table the report holds into `dir` (the sweep only if the study swept).
fn write_csv(dir: &str, report: &StudyReport) -> Result<(), Failure> {
    use crate::share::csv;
    for (name, text) in CSV_FILES.iter().zip([
        csv::table3_csv(report),
        Some(csv::allocation_csv(report)),
        csv::sweep_csv(report),
    ]) {
        let Some(text) = text else { continue };
        let path = std::path::Path::new(dir).join(name);
        std::fs::write(&path, text)
            .map_err(|e| Failure::Io(format!("cannot write {}: {e}", path.display())))?;
    }
    Ok(())
}

pub fn study(args: &[String]) -> Result<(), Failure> {
    let StudyArgs {
        setup,
        threads,
        json,
        csv,
    } = parse_study(args)?;
    if let Some(path) = &json {
        check_writable(path)?;
    }
    if let Some(dir) = &csv {
        check_dir_writable(dir)?;
    }
    let t = Instant::now();
    let report = run_native(&setup, threads)?;
    let secs = t.elapsed().as_secs_f64();
    if let Some(path) = json {
        let text = serde_json::to_string(&report)
            .map_err(|e| Failure::Io(format!("cannot encode the report: {e}")))?;
        std::fs::write(&path, text)
            .map_err(|e| Failure::Io(format!("cannot write {path}: {e}")))?;
    }
    if let Some(dir) = &csv {
        write_csv(dir, &report)?;
    }
    print!("{}", study_text(&report));
    println!("\nwall time {secs:.2} s on {threads} thread(s)");
    Ok(())
}

pub fn study_text(r: &StudyReport) -> String {
    let mut s = String::new();
    let c = &r.setup.conditions;
    let d = r.setup.design.bounds(&r.setup.vehicle).dimension();
    let _ = writeln!(
        s,
        "study: road {} at {} km/h, seed {}, {:?} allocation, {} particles × up to {} iterations, search {}",
        c.road.spectrum.label(),
        c.speed_kmh,
        c.seed,
        r.setup.design.mode,
        r.setup.pso.particles,
        r.setup.pso.max_iterations,
        match r.setup.search.method {
            crate::pso::SearchMethod::Paper => "paper (one swarm)".to_string(),
            crate::pso::SearchMethod::Robust => format!(
                "robust ({} restarts of ≤ {} iterations, each polished)",
                r.setup.search.restarts_for(d),
                r.setup.search.restart_settings(&r.setup.pso, d).max_iterations
            ),
        }
    );
    let w = |v: &[f64; 5]| {
        v.iter()
            .map(|x| format!("{x:.3}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let _ = writeln!(
        s,
        "weights: equal {}; expert {}{}",
        w(&r.weights_equal.w),
        w(&r.weights_expert.w),
        if r.weights_expert.normalised {
            " (normalised to sum 1)"
        } else {
            ""
        }
    );
    if let Some(t) = &r.table3 {
        let _ = writeln!(s, "\nTable 3");
        let _ = writeln!(
            s,
            "{:<26} {:>10} {:>10} {:>10} {:>9} {:>10} {:>10} {:>9}",
            "index", "initial", "equal", "diff", "reduct.", "expert", "diff", "reduct."
        );
        for j in 0..5 {
            let _ = writeln!(
                s,
                "{:<26} {:>10.4} {:>10.4} {:>10.4} {:>8.2}% {:>10.4} {:>10.4} {:>8.2}%   {}",
                NAMES[j],
                t.initial[j],
                t.equal[j],
                t.equal_difference[j],
                100.0 * t.equal_reduction[j],
                t.expert[j],
                t.expert_difference[j],
                100.0 * t.expert_reduction[j],
                UNITS[j]
            );
        }
        for x in &t.extra {
            let _ = writeln!(
                s,
                "{:<26} {:>10.4} {:>10.4} {:>10.4} {:>8.2}% {:>10.4} {:>10.4} {:>8.2}%   {}",
                x.index.name().chars().take(26).collect::<String>(),
                x.initial,
                x.equal,
                x.equal_difference,
                100.0 * x.equal_reduction,
                x.expert,
                x.expert_difference,
                100.0 * x.expert_reduction,
                x.index.unit()
            );
        }
    }
    if let Some(e0) = &r.e0 {
        let _ = writeln!(s, "\ne0 (single-index optima): {}", w(e0));
    }
    if !r.extra_indexes.is_empty() {
        let keys: Vec<&str> = r.extra_indexes.iter().map(|x| x.key()).collect();
        let _ = writeln!(
            s,
            "extra-index weights ({}): equal {:.3?}; expert {:.3?}",
            keys.join(","),
            r.weights_equal.extra,
            r.weights_expert.extra
        );
    }
    if let Some(e0) = &r.e0_extra {
        for (x, v) in r.extra_indexes.iter().zip(e0) {
            let _ = writeln!(s, "e0 {}: {v:.5} {}", x.key(), x.unit());
        }
    }
    for l in &r.setup.constraints.ride_limits {
        let at = |o: &Option<crate::study::Optimum>| {
            o.as_ref()
                .and_then(|o| o.ride)
                .map_or("-".to_string(), |x| format!("{:.4}", l.metric.value(&x)))
        };
        let _ = writeln!(
            s,
            "ride limit {} ≤ {} {}: equal {}, expert {}",
            l.metric.key(),
            l.max,
            l.metric.unit(),
            at(&r.equal),
            at(&r.expert)
        );
    }
    let _ = writeln!(
        s,
        "\n{:<8} {:>7} {:>12} {:>10}  ks per axle (kN/m) | cs per axle (kN s/m)",
        "run", "iters", "value", "stop"
    );
    let axle_list = |o: &crate::study::Optimum| {
        let groups = r.setup.design.groups(&r.setup.vehicle);
        let ks: Vec<String> = groups
            .iter()
            .map(|g| format!("{:.1}", o.ks[g[0]] / 1e3))
            .collect();
        let cs: Vec<String> = groups
            .iter()
            .map(|g| format!("{:.2}", o.cs[g[0]] / 1e3))
            .collect();
        format!("{} | {}", ks.join(" "), cs.join(" "))
    };
    for o in r
        .singles
        .iter()
        .flatten()
        .chain(r.extra_singles.iter().flatten())
        .chain(r.equal.iter())
        .chain(r.expert.iter())
    {
        let stop = o.stop_reason.map_or("-".to_string(), |x| format!("{x:?}"));
        let _ = writeln!(
            s,
            "{:<8} {:>7} {:>12.5} {:>10}  {}",
            o.name,
            o.iterations,
            o.value,
            stop,
            axle_list(o)
        );
    }
    for rep in &r.repairs {
        let _ = writeln!(
            s,
            "self-check: {} beat e0_{} ({:.5} < {:.5}); that search re-ran from the better point: e0_{} = {}",
            rep.found_by,
            rep.index,
            rep.beaten_by,
            rep.e0_before,
            rep.index,
            rep.e0_after.map_or("-".into(), |v| format!("{v:.5}"))
        );
    }
    let _ = writeln!(
        s,
        "\ncertificate: each restart's final value; spread = (worst − best)/best"
    );
    let starts = r.setup.search.starts.len();
    if starts > 0 {
        let which = match r.setup.search.method {
            crate::pso::SearchMethod::Paper => "its one swarm",
            crate::pso::SearchMethod::Robust => "the last restart of every search",
        };
        let _ = writeln!(
            s,
            "continued study: {which} started from the {starts} optima of the study it continues (--starts); the other restarts are independent"
        );
    }
    let _ = writeln!(
        s,
        "{:<8} {:>12} {:>12} {:>9} {:>8} {:>8}  polish",
        "run", "best", "worst", "spread", "search", "polish"
    );
    for o in r.optima() {
        let Some(c) = &o.certificate else { continue };
        let warn = if c.agrees {
            ""
        } else if c.restart_feasible.iter().all(|&f| f) {
            "  WARNING: restarts disagree by more than 0.5 %"
        } else {
            "  WARNING: a restart ended infeasible"
        };
        let _ = writeln!(
            s,
            "{:<8} {:>12.5} {:>12.5} {:>8.3}% {:>8} {:>8}  {}{}",
            o.name,
            c.best,
            c.worst,
            c.spread_percent,
            c.search_evaluations,
            c.polish_evaluations,
            if c.polish_improved {
                format!("improved {:.3}%", c.polish_gain_percent)
            } else {
                "no gain".to_string()
            } + &c
                .continued_from
                .map(|v| format!(", continued with the budget left from {v:.5}"))
                .unwrap_or_default(),
            warn
        );
    }
    let total: usize = r.optima().map(|o| o.evaluations).sum();
    let search = &r.setup.search;
    let length = if search.length > 1 && search.method == crate::pso::SearchMethod::Robust {
        format!(
            " (search length ×{}: at most {})",
            search.length,
            search.budget()
        )
    } else {
        String::new()
    };
    let _ = writeln!(s, "evaluations in all searches: {total}{length}");
    let warned = r
        .optima()
        .any(|o| o.certificate.as_ref().is_some_and(|c| !c.agrees));
    if warned
        && search.method == crate::pso::SearchMethod::Robust
        && search.length < crate::pso::SEARCH_LENGTH.1
    {
        let _ = writeln!(
            s,
            "an optimum with a WARNING may improve with a longer search: --length {} (with --starts and this study's --json report it continues this study, no optimum worse; docs/MODEL.md §7)",
            (2 * search.length).min(crate::pso::SEARCH_LENGTH.1)
        );
    }
    if let Some(ok) = r.check_passed {
        let _ = writeln!(
            s,
            "self-check (every fused PI_j ≥ e0_j): {}",
            if ok { "passed" } else { "FAILED" }
        );
    }
    if let Some(sweep) = &r.sweep {
        let _ = writeln!(
            s,
            "\nsweep: {} points (road × speed), PI1 baseline / equal / expert (m/s²)",
            sweep.len()
        );
        for p in sweep {
            let _ = writeln!(
                s,
                "  {:<7} {:>5} km/h  {:.3} / {:.3} / {:.3}",
                p.road.name(),
                p.speed_kmh,
                p.baseline[0],
                p.equal[0],
                p.expert[0]
            );
        }
    }
    s.push_str(&duty_text(r));
    s
}

/// The duty-cycle part: per condition, PI1..PI5 of the baseline, the robust (equal) design
/// and the condition's own optimum, and U under the condition's own e0.
fn duty_text(r: &StudyReport) -> String {
    let mut s = String::new();
    let Some(d) = &r.duty else { return s };
    let _ = writeln!(
        s,
        "
duty cycle: {} conditions{}; per condition PI1..PI5: baseline / robust (equal) / single-condition optimum",
        d.shares.share.len(),
        if d.shares.normalised { " (shares normalised)" } else { "" }
    );
    for c in &d.conditions {
        let pis = |p: &[f64; 5]| p.map(|x| format!("{x:.4}")).join(" ");
        let _ = writeln!(
            s,
            "  {} at {} km/h, share {:.3}\n    baseline {}\n    robust   {}  U_c {:.4}\n    single   {}  U_c {:.4}",
            c.road.0.label(),
            c.speed_kmh,
            c.share,
            pis(&c.table3.initial),
            pis(&c.table3.equal),
            c.robust_u,
            pis(&c.single.pi),
            c.single.u
        );
    }
    s
}
