//! The `simulate` command: one allocation rated on one condition.

use super::{parse_f64, parse_road, parse_u64, Failure};
use crate::indexes::{Constraints, NAMES, UNITS};
use crate::response::{Conditions, Evaluator, Method, Report};
use crate::vehicle::{Allocation, Vehicle};
use lexopt::prelude::*;
use std::fmt::Write as _;

pub fn simulate(args: &[String]) -> Result<(), Failure> {
    let vehicle = Vehicle::default();
    let groups = super::default_groups(&vehicle);
    let mut conditions = Conditions::default();
    let mut alloc = Allocation::baseline(&vehicle);
    let mut method = Method::Steady;
    let mut json = false;
    let mut p = lexopt::Parser::from_args(args.iter().cloned());
    while let Some(arg) = p.next()? {
        match arg {
            Long(flag @ ("ks" | "cs")) => {
                let stiffness = flag == "ks";
                super::allocation_value(stiffness, &p.value()?.string()?, &groups, &mut alloc)?
            }
            Long("road") => conditions.road.spectrum = parse_road(&p.value()?.string()?)?,
            Long("speed") => {
                conditions.speed_kmh = parse_f64("--speed", &p.value()?.string()?, "km/h")?
            }
            Long("seed") => {
                conditions.seed =
                    parse_u64("--seed", &p.value()?.string()?, crate::response::MAX_SEED)?
            }
            Long("method") => {
                method = match p.value()?.string()?.as_str() {
                    "steady" => Method::Steady,
                    "time" => Method::Time,
                    other => {
                        return Err(Failure::Usage(format!(
                            "--method: expected steady or time, got '{other}'"
                        )))
                    }
                }
            }
            Long("json") => json = true,
            _ => return Err(Failure::Usage(arg.unexpected().to_string())),
        }
    }
    // The window of the default design box (SPEC §3.3), as a study of this setup uses.
    let setup = crate::setup::Setup {
        vehicle: vehicle.clone(),
        conditions,
        ..Default::default()
    };
    let conditions = setup.run_conditions()?;
    let ev = Evaluator::new(&vehicle, &conditions, &Constraints::default())?;
    let report = ev.report(&alloc, method)?;
    let ride = super::ride::simulate_metrics(&vehicle, &alloc, &conditions)?;
    if json {
        let base = simulate_json(&report);
        println!("{}", super::ride::simulate_json(base, &ride));
    } else {
        print!("{}", simulate_text(&report, &setup.conditions, &ev));
        print!("{}", super::ride::simulate_text(&ride));
    }
    Ok(())
}

pub fn simulate_json(r: &Report) -> String {
    serde_json::json!({
        "pi": r.indexes.pi,
        "max_disp": r.indexes.max_disp,
        "violation": r.indexes.violation,
        "limit_hits": r.indexes.limit_hits,
        "static_load": r.static_load,
        "cg_acc_rms": r.indexes.cg_acc_rms,
        "modes": r.modes,
        "method": r.method,
    })
    .to_string()
}

fn simulate_text(r: &Report, c: &Conditions, ev: &Evaluator) -> String {
    let mut s = String::new();
    let w = ev.window();
    let _ = writeln!(
        s,
        "road {} at {} km/h, seed {}, {} harmonics; window {:.2} s ({} road periods) from t = {:.2} s; method {:?}",
        c.road.spectrum.label(),
        c.speed_kmh,
        c.seed,
        c.road.harmonics,
        w.duration_s(),
        w.periods,
        w.t0_s,
        r.method
    );
    let run = &ev.conditions;
    if run.settle_s > c.settle_s {
        let _ = writeln!(
            s,
            "settling {:.1} s: sized to the least-damped mode at the low-damping corner of the design box (set: {} s)",
            run.settle_s, c.settle_s
        );
    }
    if r.method == Method::Time && w.time_step_refined(run) {
        let _ = writeln!(
            s,
            "time step {:.3e} s, refined from {} s: the band needs {} steps per cycle of its highest harmonic",
            w.time_step_s(),
            run.time_step_s,
            crate::response::STEPS_PER_SHORTEST_CYCLE
        );
    }
    let _ = writeln!(s, "\n{:<26} {:>12}  unit", "index", "value");
    for j in 0..5 {
        let _ = writeln!(
            s,
            "{:<26} {:>12.5}  {}",
            NAMES[j], r.indexes.pi[j], UNITS[j]
        );
    }
    let _ = writeln!(
        s,
        "{:<26} {:>12.5}  m/s²",
        "body-centre RMS acc.", r.indexes.cg_acc_rms
    );
    let _ = writeln!(
        s,
        "{:<26} {:>12.6}  m{}",
        "constraint violation",
        r.indexes.violation,
        if r.indexes.violation > 0.0 {
            "  (infeasible)"
        } else {
            "  (feasible)"
        }
    );
    let _ = writeln!(
        s,
        "\n{:>5} {:>14} {:>16}",
        "wheel", "max disp (m)", "static load (N)"
    );
    for (i, (d, l)) in r.indexes.max_disp.iter().zip(&r.static_load).enumerate() {
        let _ = writeln!(s, "{:>5} {:>14.5} {:>16.1}", i + 1, d, l);
    }
    let _ = writeln!(
        s,
        "\n{:<28} {:>10} {:>14}",
        "mode", "freq (Hz)", "damping ratio"
    );
    for m in &r.modes {
        let _ = writeln!(
            s,
            "{:<28} {:>10.3} {:>14.3}",
            m.label, m.freq_hz, m.damping_ratio
        );
    }
    s
}
