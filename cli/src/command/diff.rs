//! `tauguard diff RUN_A RUN_B`: two runs side by side (verdicts, counts,
//! percentiles, with the ratio B/A), and a gate for CI: exit 1 when B
//! regresses, that is when B fails `--check` where A passed, or a gated
//! quantity (lower is better) grows past A by more than `--threshold`
//! (relative; from 0, any growth).

use anyhow::Result;
use serde::Serialize;
use tauguard::report::RunReport;

use crate::cli::DiffArgs;

/// One compared quantity.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// What it is.
    pub name: &'static str,
    /// Its value in A and in B.
    pub a: f64,
    /// See `a`.
    pub b: f64,
    /// `b / a` (None when a is 0).
    pub ratio: Option<f64>,
    /// Whether growth is a regression (lower is better).
    pub gated: bool,
    /// Whether B regressed on it.
    pub regressed: bool,
}

fn dropped(r: &RunReport) -> u64 {
    r.plant.as_ref().map_or(0, |p| {
        p.recorders.iter().map(|(_, s)| s.dropped).sum::<u64>()
    }) + r
        .controller
        .as_ref()
        .and_then(|c| c.recorder)
        .map_or(0, |s| s.dropped)
}

fn quantities(r: &RunReport) -> Vec<(&'static str, f64, bool)> {
    let s = &r.summary;
    let t = &r.timing;
    let e = s.excursions;
    let us = |ns: u64| ns as f64 / 1e3;
    vec![
        ("max |x|", s.max_abs_x, true),
        (
            "excursions",
            (e.barrier + e.div34.unwrap_or(0) + e.final_set.unwrap_or(0)) as f64,
            true,
        ),
        ("holds >= tau*", t.counts.over_tau_star as f64, true),
        ("holds > 2 tau", t.counts.over_2_tau as f64, true),
        ("delayed commands", t.counts.delayed as f64, true),
        ("late commands", r.commands.late_commands as f64, true),
        ("watchdog engaged", r.watchdog.engaged as f64, true),
        ("records dropped", dropped(r) as f64, true),
        ("hold p50 [us]", us(t.hold_ns.p50), false),
        ("hold p99 [us]", us(t.hold_ns.p99), true),
        ("hold p99.9 [us]", us(t.hold_ns.p999), true),
        ("hold max [us]", us(t.hold_ns.max), true),
        ("delay max [us]", us(t.delay_ns.max), true),
        ("period p99 [us]", us(t.period_ns.p99), false),
        ("transport p99 [us]", us(t.transport_ns.p99), false),
        ("samples", s.samples as f64, false),
        ("plant steps", s.plant_steps as f64, false),
    ]
}

/// What makes A and B not the same experiment: another scenario, another
/// mode, or the same scenario with other values (`--set`, `--duration`).
fn mismatch(a: &RunReport, b: &RunReport) -> Vec<String> {
    let (sa, sb) = (&a.summary, &b.summary);
    let mut w = Vec::new();
    if sa.scenario != sb.scenario {
        w.push(format!(
            "A is a run of scenario {}, B of {}: the two are not the same experiment, and B/A compares unlike quantities",
            sa.scenario, sb.scenario
        ));
    } else if let (Some(pa), Some(pb)) = (&a.provenance, &b.provenance) {
        if pa.scenario != pb.scenario {
            w.push(format!(
                "A and B are runs of {} with other values (--set, --duration): see their provenance.scenario",
                sa.scenario
            ));
        }
    }
    if sa.mode != sb.mode {
        w.push(format!("A ran in {}, B in {}", sa.mode, sb.mode));
    }
    w
}

/// Compare, print, gate.
pub fn run(a: DiffArgs) -> Result<u8> {
    let (ra, na) = super::load_report(&a.run_a)?;
    let (rb, nb) = super::load_report(&a.run_b)?;
    for n in [na, nb].into_iter().flatten() {
        eprintln!("NOTE: {n}");
    }
    let warnings = mismatch(&ra, &rb);
    for w in &warnings {
        eprintln!("WARNING: {w}");
    }
    let th = a.threshold;
    let rows: Vec<Row> = quantities(&ra)
        .into_iter()
        .zip(quantities(&rb))
        .map(|((name, va, gated), (_, vb, _))| Row {
            name,
            a: va,
            b: vb,
            ratio: (va != 0.0).then(|| vb / va),
            gated,
            regressed: gated && vb > va && vb > va * (1.0 + th),
        })
        .collect();
    let verdict_regressed = ra.passes() && !rb.passes();
    let regressed = verdict_regressed || rows.iter().any(|r| r.regressed);
    if a.json {
        let v = serde_json::json!({
            "run_a": a.run_a, "run_b": a.run_b, "threshold": th,
            "verdict_a": ra.verdict.kind.label(), "verdict_b": rb.verdict.kind.label(),
            "passes_a": ra.passes(), "passes_b": rb.passes(),
            "rows": rows, "regressed": regressed, "warnings": warnings,
        });
        crate::json::print(&v)?;
    } else {
        println!("A  {}", a.run_a.display());
        println!("B  {}", a.run_b.display());
        println!("{:<20} {:>16} {:>16} {:>10}", "", "A", "B", "B/A");
        let pass = |r: &RunReport| if r.passes() { "passes" } else { "fails" };
        println!(
            "{:<20} {:>16} {:>16} {:>10}",
            "verdict",
            ra.verdict.kind.label(),
            rb.verdict.kind.label(),
            if verdict_regressed { "REGRESSED" } else { "" }
        );
        println!("{:<20} {:>16} {:>16}", "--check", pass(&ra), pass(&rb));
        for r in &rows {
            let fmt = |v: f64| {
                if v.fract() == 0.0 && v.abs() < 1e15 {
                    format!("{v:.0}")
                } else {
                    format!("{v:.6}")
                }
            };
            println!(
                "{:<20} {:>16} {:>16} {:>10}{}",
                r.name,
                fmt(r.a),
                fmt(r.b),
                r.ratio.map_or("-".into(), |x| format!("{x:.3}")),
                if r.regressed { "  REGRESSED" } else { "" }
            );
        }
        println!(
            "{}",
            if regressed {
                format!("B REGRESSES on A (threshold {:.1}%): exit 1", th * 100.0)
            } else {
                format!("no regression (threshold {:.1}%)", th * 100.0)
            }
        );
    }
    Ok(if regressed {
        tauguard::exit::VERDICT_FAILED
    } else {
        tauguard::exit::OK
    })
}
