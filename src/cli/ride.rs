//! Ride-metric commands: `ride-limit` and `shock`, and the ride block that `simulate` prints.

use super::{parse_f64, parse_road, parse_u64, Failure};
use crate::response::Conditions;
use crate::ride::ride_limit::{self, RideLimit};
use crate::ride::shock::{self, ShockSetup};
use crate::ride::RideMetrics;
use crate::road::{GjbRoad, Spectrum};
use crate::vehicle::{Allocation, Vehicle};
use lexopt::prelude::*;
use std::fmt::Write as _;

/// The ride metrics of a `simulate` run (steady state, whatever `--method` says: they are
/// exact per harmonic).
pub fn simulate_metrics(
    vehicle: &Vehicle,
    alloc: &Allocation,
    conditions: &Conditions,
) -> Result<RideMetrics, Failure> {
    Ok(RideMetrics::evaluate(vehicle, alloc, conditions)?)
}

pub fn simulate_text(m: &RideMetrics) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "\nride (driver, over wheel 1; steady state)");
    let _ = writeln!(
        s,
        "{:<26} {:>12.4}  m/s²  ({})",
        "a_w (ISO 2631-1 Wk)",
        m.aw_m_per_s2,
        m.comfort_label()
    );
    let _ = writeln!(
        s,
        "{:<26} {:>12.4}  W  (Pradko–Lee vertical)",
        "absorbed power", m.absorbed_power_w
    );
    let _ = writeln!(
        s,
        "{:<26} {:>12.4}  m/s^1.75  (over {:.2} s)",
        "VDV", m.vdv_m_per_s175, m.window_s
    );
    let _ = writeln!(s, "{:<26} {:>12.3}  –", "crest factor", m.crest_factor);
    s
}

/// `simulate --json` with a `ride` member added.
pub fn simulate_json(base: String, m: &RideMetrics) -> String {
    let mut v: serde_json::Value = serde_json::from_str(&base).unwrap_or_default();
    if let Some(obj) = v.as_object_mut() {
        let mut ride = serde_json::to_value(m).unwrap_or_default();
        if let Some(r) = ride.as_object_mut() {
            r.insert("comfort".into(), m.comfort_label().into());
        }
        obj.insert("ride".into(), ride);
    }
    v.to_string()
}

fn parse_limit(s: &str) -> Result<RideLimit, Failure> {
    let t = s.trim().to_ascii_lowercase();
    let bad = || {
        Failure::Usage(format!(
            "--limit: expected an absorbed power such as 6W or an a_w such as aw=1.0, got '{s}'"
        ))
    };
    let limit = if let Some(a) = t.strip_prefix("aw=") {
        RideLimit::WeightedAccelMPerS2(a.trim().parse().map_err(|_| bad())?)
    } else if let Some(w) = t.strip_suffix('w') {
        RideLimit::AbsorbedPowerW(w.trim().parse().map_err(|_| bad())?)
    } else {
        return Err(bad());
    };
    limit.validate()?;
    Ok(limit)
}

pub fn ride_limit(args: &[String]) -> Result<(), Failure> {
    let vehicle = Vehicle::default();
    let groups = super::default_groups(&vehicle);
    let mut alloc = Allocation::baseline(&vehicle);
    let mut conditions = Conditions::default();
    let mut roads = vec![conditions.road.spectrum.clone()];
    let mut limit = RideLimit::default();
    let mut json = false;
    let mut p = lexopt::Parser::from_args(args.iter().cloned());
    while let Some(arg) = p.next()? {
        match arg {
            Long(flag @ ("ks" | "cs")) => {
                let stiffness = flag == "ks";
                super::allocation_value(stiffness, &p.value()?.string()?, &groups, &mut alloc)?
            }
            Long("road") => {
                let r = p.value()?.string()?;
                roads = if r.eq_ignore_ascii_case("all") {
                    [
                        GjbRoad::Paved,
                        GjbRoad::Gobi,
                        GjbRoad::Rough,
                        GjbRoad::Gravel,
                    ]
                    .map(|road| Spectrum::Gjb { road })
                    .to_vec()
                } else {
                    vec![parse_road(&r)?]
                }
            }
            Long("limit") => limit = parse_limit(&p.value()?.string()?)?,
            Long("seed") => {
                conditions.seed =
                    parse_u64("--seed", &p.value()?.string()?, crate::response::MAX_SEED)?
            }
            Long("json") => json = true,
            _ => return Err(Failure::Usage(arg.unexpected().to_string())),
        }
    }
    let mut results = Vec::new();
    for road in roads {
        let mut c = conditions.clone();
        c.road.spectrum = road;
        let r = ride_limit::ride_limited_speed(&vehicle, &alloc, &c, limit)?;
        results.push((c.road.spectrum.label(), r));
    }
    if json {
        let rows: Vec<_> = results
            .iter()
            .map(|(road, r)| {
                serde_json::json!({
                    "road": road,
                    "result": r,
                    "text": r.describe(),
                })
            })
            .collect();
        println!("{}", serde_json::json!({ "limit": limit, "roads": rows }));
    } else {
        println!(
            "ride-limited speed: {} at the driver, seed {}, speeds {}–{} km/h solved to {} km/h",
            limit.label(),
            conditions.seed,
            ride_limit::MIN_SPEED_KMH,
            ride_limit::MAX_SPEED_KMH,
            ride_limit::TOLERANCE_KMH
        );
        println!("\n{:<28} {:>30} {:>14}", "road", "speed", "value there");
        for (road, r) in &results {
            println!(
                "{:<28} {:>30} {:>14.4}",
                road,
                r.describe(),
                r.metric_at_speed
            );
        }
    }
    Ok(())
}

fn parse_g(flag: &str, s: &str) -> Result<f64, Failure> {
    let t = s.trim().to_ascii_lowercase();
    parse_f64(flag, t.strip_suffix('g').unwrap_or(&t), "g")
}

pub fn shock(args: &[String]) -> Result<(), Failure> {
    let vehicle = Vehicle::default();
    let groups = super::default_groups(&vehicle);
    let mut alloc = Allocation::baseline(&vehicle);
    let mut setup = ShockSetup::default();
    let mut find_limit: Option<f64> = None;
    let mut speed_given = false;
    let mut json = false;
    let mut p = lexopt::Parser::from_args(args.iter().cloned());
    while let Some(arg) = p.next()? {
        match arg {
            Long(flag @ ("ks" | "cs")) => {
                let stiffness = flag == "ks";
                super::allocation_value(stiffness, &p.value()?.string()?, &groups, &mut alloc)?
            }
            Long("height-in") => {
                setup.height_in = parse_f64("--height-in", &p.value()?.string()?, "in")?
            }
            Long("speed") => {
                setup.speed_kmh = parse_f64("--speed", &p.value()?.string()?, "km/h")?;
                speed_given = true;
            }
            Long("find-limit") => {
                find_limit = Some(parse_g("--find-limit", &p.value()?.string()?)?)
            }
            Long("one-track") => setup.one_track = true,
            Long("wheel-radius") => {
                setup.wheel_radius_m = parse_f64("--wheel-radius", &p.value()?.string()?, "m")?
            }
            Long("json") => json = true,
            _ => return Err(Failure::Usage(arg.unexpected().to_string())),
        }
    }
    if speed_given && find_limit.is_some() {
        return Err(Failure::Usage(
            "shock: give --speed or --find-limit, not both".into(),
        ));
    }
    let tracks = if setup.one_track {
        "left track only"
    } else {
        "both tracks"
    };
    if let Some(limit_g) = find_limit {
        let r = shock::shock_limited_speed(&vehicle, &alloc, &setup, limit_g)?;
        if json {
            println!(
                "{}",
                serde_json::json!({ "find_limit": r, "text": r.describe() })
            );
        } else {
            println!(
                "{} in half-round, {tracks}, road wheel radius {} m: speed for {limit_g} g peak (30 Hz 4-pole low-pass) = {}",
                setup.height_in,
                setup.wheel_radius_m,
                r.describe()
            );
            match r.lift_off_kmh {
                Some(v) if v <= shock::LIFT_OFF_FLOOR_KMH => println!(
                    "a tyre load already goes below zero at {v:.1} km/h (the slowest speed tried): the linear model is not valid over this obstacle"
                ),
                Some(v) => println!(
                    "a tyre load first goes below zero at {v:.1} km/h: from there on the linear model is not valid"
                ),
                None => println!("every tyre stays loaded up to this speed"),
            }
            print!("{}", shock_text(&r.at_speed));
        }
    } else {
        let r = shock::obstacle_response(&vehicle, &alloc, &setup)?;
        if json {
            println!("{}", serde_json::json!({ "shock": r }));
        } else {
            println!(
                "{} in half-round at {} km/h, {tracks}, road wheel radius {} m",
                setup.height_in, setup.speed_kmh, setup.wheel_radius_m
            );
            print!("{}", shock_text(&r));
        }
    }
    Ok(())
}

fn shock_text(r: &shock::ShockResult) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "at {:.1} km/h: driver peak {:.3} g after the 30 Hz low-pass (up {:.3} g, down {:.3} g; unfiltered {:.3} g) at t = {:.3} s",
        r.speed_kmh, r.peak_g, r.peak_up_g, r.peak_down_g, r.peak_unfiltered_g, r.peak_time_s
    );
    if r.lift_off_wheels.is_empty() {
        let _ = writeln!(
            s,
            "every tyre keeps a positive load: the linear model holds"
        );
    } else {
        let _ = writeln!(
            s,
            "tyre load goes below zero on wheel(s) {:?}: those wheels leave the ground and the linear model is not valid at this speed",
            r.lift_off_wheels
        );
    }
    let _ = writeln!(
        s,
        "\n{:>5} {:>16} {:>16}",
        "wheel", "static load (N)", "least load (N)"
    );
    for (i, (w, m)) in r.static_load_n.iter().zip(&r.min_load_n).enumerate() {
        let _ = writeln!(s, "{:>5} {:>16.1} {:>16.1}", i + 1, w, m);
    }
    s
}
