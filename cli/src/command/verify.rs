//! `tauguard verify SCENARIO`: what timing keeps each set for every
//! admissible plant of the scenario's law and bounds (tauguard-verify): the
//! exact zero-delay limits, the largest constant delay at a period, the
//! scenario's own timing or a contract box, and the verified region.

use anyhow::{bail, Context, Result};
use serde_json::json;
use tauguard::Scenario;
use tauguard_plot::region::{region, Boundary, Mark, RegionError};
use tauguard_plot::RGBColor;
use tauguard_verify::{
    delay_limits, period_limits, tau_star_check, verify_box, Initial, Limit, Problem, Resolution,
    Set, TimingBox, Verdict,
};

use crate::cli::VerifyArgs;
use crate::json::rejected;

fn problem(scn: &Scenario, every_x0: bool) -> Result<Problem> {
    let Some(p) = tauguard::premise::problem(scn) else {
        bail!(
            "{}: no verification problem: the scenario needs controller.c1 and must satisfy Assumptions 3 and 4",
            scn.name
        );
    };
    if every_x0 {
        return Ok(p.with_initial(Initial::Assumption4)?);
    }
    Ok(p)
}

fn contract(s: &str) -> Result<TimingBox> {
    const FOUR: &str = "four numbers T_MIN,T_MAX,D_MIN,D_MAX (seconds)";
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| rejected("--contract", s, format!("{FOUR}: {e}")))?;
    if v.len() != 4 {
        return Err(rejected(
            "--contract",
            s,
            format!("{FOUR}, found {}", v.len()),
        ));
    }
    TimingBox::new(v[0], v[1], v[2], v[3]).map_err(|e| rejected("--contract", s, e.to_string()))
}

fn limit_text(l: &Limit, unit: f64) -> String {
    let gap = if l.upper.is_finite() {
        format!("[{:.6e}, {:.6e}]", l.lower, l.upper)
    } else {
        format!("[{:.6e}, inf)", l.lower)
    };
    let v = if l.value.is_finite() {
        format!("{:.6e}", l.value)
    } else {
        "inf".into()
    };
    format!(
        "{v} s ({:.4} tau*), bracket {gap}, at the limit: {:?}; {}",
        l.value / unit,
        l.at_limit,
        l.binding
    )
}

fn verdict_text(v: &Verdict) -> String {
    match v {
        Verdict::Verified => "VERIFIED".into(),
        Verdict::NotVerified { witness } => format!("NOT VERIFIED: {witness:?}"),
        Verdict::Undecided { reason } => format!("UNDECIDED: {reason}"),
    }
}

/// Verify and print.
pub fn run(a: VerifyArgs) -> Result<u8> {
    let scn = crate::command::load_scenario(&a.scenario)?;
    if let Some(dir) = &a.plot {
        crate::command::prepare_out("--plot", dir, a.force)?;
    }
    let p = problem(&scn, a.every_x0)?;
    let res = Resolution::default();
    let ts = scn.tau_star().context("no tau* without c1")?;
    let check = tau_star_check(&p.with_initial(Initial::Assumption4)?)?;
    let zero = period_limits(&p)?;
    let period = a.period.unwrap_or(scn.tau);
    // The plant cannot sample faster than it steps: a period below h
    // (1e-300 s) is no timing any run can have.
    if period < scn.plant.h {
        return Err(crate::command::coded(
            tauguard::exit::BAD_INPUT,
            format!(
                "--period {period:e}: must be at least one plant step h = {} s (no run samples faster than its plant steps)",
                scn.plant.h
            ),
        ));
    }
    let delays = delay_limits(&p, period, res)?;
    let asked = match &a.contract {
        Some(c) => contract(c)?,
        None => {
            let d = a
                .delay
                .unwrap_or(scn.actuation.offset_steps() as f64 * scn.plant.h);
            TimingBox::new(period, period, d, d)
                .map_err(|e| rejected("--delay", d, e.to_string()))?
        }
    };
    let report = verify_box(&p, &asked, res)?;
    let all = Set::ALL.iter().all(|s| report.verdict(*s).is_verified());
    if let Some(dir) = &a.plot {
        let t_hi = (4.0 * ts).max(period * 1.2).max(asked.period_max * 1.2);
        let periods: Vec<f64> = (1..=a.grid)
            .map(|i| t_hi * i as f64 / a.grid as f64)
            .collect();
        // A coarser partition for the picture: its lower ends stay rigorous
        // (only more conservative), and it is many delay searches.
        let coarse = Resolution {
            cells: 600,
            strip_cells: 20,
            bands: 1,
        };
        let reg = tauguard_verify::region(&p, &periods, coarse)?;
        let colors = [
            RGBColor(0, 120, 0),
            RGBColor(0, 90, 200),
            RGBColor(200, 120, 0),
        ];
        let bounds: Vec<Boundary> = Set::ALL
            .iter()
            .zip(colors)
            .map(|(set, color)| Boundary {
                name: set.name(),
                points: reg
                    .points
                    .iter()
                    .map(|pt| {
                        (
                            pt.period,
                            pt.delay[set.index()].lower,
                            pt.delay[set.index()].upper,
                        )
                    })
                    .collect(),
                color,
            })
            .collect();
        let label = format!(
            "asked: T {:.1}..{:.1} us, D {:.1}..{:.1} us",
            asked.period_min * 1e6,
            asked.period_max * 1e6,
            asked.delay_min * 1e6,
            asked.delay_max * 1e6
        );
        region(
            &dir.join("region.svg"),
            &format!("{}: verified region for every admissible plant", scn.name),
            ts,
            &bounds,
            &[Mark {
                label: &label,
                period: [asked.period_min, asked.period_max],
                delay: [asked.delay_min, asked.delay_max],
            }],
        )
        .map_err(|e| match e {
            // A full disk is exit 7, the file named, as for every record.
            RegionError::Write { .. } => crate::command::coded(tauguard::exit::IO, e.to_string()),
            RegionError::Draw { .. } => anyhow::Error::new(e),
        })?;
    }
    if a.json {
        let out = json!({
            "scenario": scn.name,
            "tau_star": ts,
            "tau_star_check": check,
            "initial": if a.every_x0 { "assumption4".to_string() } else { format!("x0 = {}", scn.plant.x0) },
            "zero_delay_period_limits": zero,
            "period": period,
            "delay_limits": delays,
            "asked": asked,
            "verdicts": report,
            "verified": all,
        });
        crate::json::print(&out)?;
    } else {
        println!(
            "verify {}: law {}, eps {}, c1 {}, g in [{}, {}], |delta| <= {}, u_safe {}; from {}",
            scn.name,
            tauguard::report::law_kind(&scn.law),
            scn.eps,
            p.c1,
            p.g1,
            p.g2,
            p.dbar,
            p.u_safe,
            if a.every_x0 {
                "every x0 in Div 3 u Div 4 (Assumption 4)".to_string()
            } else {
                format!("x0 = {}", scn.plant.x0)
            }
        );
        println!("tau*          {ts:.6e} s (Proposition sppp: zero delay)");
        match &check.warning {
            Some(w) => println!("WARNING       {w}"),
            None => println!("              tau* keeps Div 4 for every admissible plant"),
        }
        println!("zero delay: the largest period that keeps each set");
        for l in &zero {
            println!("  {:<16} {}", l.set.name(), limit_text(l, ts));
        }
        println!("at period {period:.6e} s: the largest constant delay that keeps each set");
        for l in &delays {
            println!("  {:<16} {}", l.set.name(), limit_text(l, ts));
        }
        println!(
            "box           period {:.6e}..{:.6e} s, delay {:.6e}..{:.6e} s",
            asked.period_min, asked.period_max, asked.delay_min, asked.delay_max
        );
        for s in Set::ALL {
            println!("  {:<16} {}", s.name(), verdict_text(report.verdict(s)));
        }
        if let Some(dir) = &a.plot {
            println!("region        {}", dir.join("region.svg").display());
        }
        println!(
            "{}",
            if all {
                "VERIFIED      every set, for every timing in the box and every admissible plant"
            } else {
                "NOT VERIFIED  for every set"
            }
        );
    }
    Ok(if all {
        tauguard::exit::OK
    } else {
        tauguard::exit::VERDICT_FAILED
    })
}
