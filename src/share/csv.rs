//! CSV exports of a study report (Table 3, the allocations and the speed sweep) and of a
//! trade-off front (RFC 4180, CRLF line ends,
//! ASCII only, every number in shortest round-trip form so a spreadsheet reads the report's
//! exact bits).

use crate::front::FrontReport;
use crate::indexes::UNITS;
use crate::study::StudyReport;
use std::fmt::Write as _;

/// Table 3 as CSV (RFC 4180, CRLF line ends, ASCII only), `None` before the fused runs end.
/// Reductions are in per cent (`100 × reduction`); every number is in shortest round-trip form.
pub fn table3_csv(report: &StudyReport) -> Option<String> {
    let t = report.table3.as_ref()?;
    let mut out = String::from(
        "index,unit,initial,equal,equal_difference,equal_reduction_percent,expert,expert_difference,expert_reduction_percent\r\n",
    );
    for j in 0..5 {
        let _ = write!(
            out,
            "PI{},{},{},{},{},{},{},{},{}\r\n",
            j + 1,
            csv_unit(j),
            t.initial[j],
            t.equal[j],
            t.equal_difference[j],
            t.equal_reduction[j] * 100.0,
            t.expert[j],
            t.expert_difference[j],
            t.expert_reduction[j] * 100.0,
        );
    }
    Some(out)
}

/// The allocation of every run as CSV: one row per run and wheel (ks in N/m, cs in N s/m),
/// for the baseline, the single-index optima (runs PI1..PI5, whose values are e0) and the
/// equal and expert optima
/// (runs that have not finished are left out).
pub fn allocation_csv(report: &StudyReport) -> String {
    let mut out = String::from("run,wheel,ks_n_per_m,cs_ns_per_m\r\n");
    let mut rows = |run: &str, ks: &[f64], cs: &[f64]| {
        for (i, (k, c)) in ks.iter().zip(cs).enumerate() {
            let _ = write!(out, "{run},{},{k},{c}\r\n", i + 1);
        }
    };
    rows("baseline", &report.baseline.ks, &report.baseline.cs);
    for o in report
        .singles
        .iter()
        .flatten()
        .chain(report.equal.iter())
        .chain(report.expert.iter())
    {
        rows(&o.name.to_string(), &o.ks, &o.cs);
    }
    out
}

/// The speed sweep as CSV, one row per road, speed and allocation (baseline, equal, expert),
/// `None` when the study ran without a sweep.
pub fn sweep_csv(report: &StudyReport) -> Option<String> {
    let sweep = report.sweep.as_ref()?;
    let mut out = String::from("road,speed_kmh,allocation,PI1,PI2,PI3,PI4,PI5,violation\r\n");
    for p in sweep {
        for (k, (name, pi)) in [
            ("baseline", &p.baseline),
            ("equal", &p.equal),
            ("expert", &p.expert),
        ]
        .into_iter()
        .enumerate()
        {
            let _ = write!(
                out,
                "{},{},{name},{},{},{},{},{},{}\r\n",
                p.road.name(),
                p.speed_kmh,
                pi[0],
                pi[1],
                pi[2],
                pi[3],
                pi[4],
                p.violation[k],
            );
        }
    }
    Some(out)
}

/// The trade-off front as CSV: one row per point, x ascending, with PI1..PI5, the
/// constraint violation (m, ≤ 0 feasible), then each wheel's ks (N/m) and cs (N s/m).
/// `trackride front --csv` writes it and the page's download is it.
pub fn front_csv(report: &FrontReport) -> String {
    let wheels = report.points.first().map_or(0, |p| p.ks.len());
    let mut out = String::from("point");
    for j in 0..5 {
        let _ = write!(out, ",PI{} ({})", j + 1, csv_unit(j));
    }
    out.push_str(",violation (m)");
    for i in 1..=wheels {
        let _ = write!(out, ",ks{i} (N/m)");
    }
    for i in 1..=wheels {
        let _ = write!(out, ",cs{i} (N s/m)");
    }
    out.push_str("\r\n");
    for (k, p) in report.points.iter().enumerate() {
        let _ = write!(out, "{}", k + 1);
        for v in p.pi.iter().chain([&p.violation]).chain(&p.ks).chain(&p.cs) {
            let _ = write!(out, ",{v}");
        }
        out.push_str("\r\n");
    }
    out
}

/// The index units in ASCII, so the CSV opens the same in any spreadsheet.
fn csv_unit(j: usize) -> &'static str {
    match UNITS[j] {
        "m/s²" => "m/s^2",
        "rad/s²" => "rad/s^2",
        "m" => "m",
        "m/s" => "m/s",
        _ => "-",
    }
}
