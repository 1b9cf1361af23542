//! Human-readable tables of summaries and of a scenario's theory.

use tauguard::histo::Percentiles;
use tauguard::report::RunReport;
use tauguard::theory;
use tauguard::Scenario;

/// Print the scenario's warnings, loudly, to stderr.
pub fn warnings(scn: &Scenario) {
    for w in &scn.warnings {
        eprintln!("WARNING: {w}");
    }
}

/// Print the scenario's realtime concerns, its file's and this machine's,
/// loudly, to stderr.
pub fn realtime_warnings(scn: &Scenario) {
    let machine = tauguard::scenario::machine::check(scn).warnings;
    for w in scn.realtime_warnings().into_iter().chain(machine) {
        eprintln!("WARNING (realtime): {w}");
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.6e}"))
}

/// Print a summary table (the verdict is printed by [`verdict`]).
pub fn summary(r: &RunReport) {
    let s = &r.summary;
    println!(
        "scenario      {} ({}, law {})",
        s.scenario,
        s.mode,
        s.law.name()
    );
    println!(
        "tau           {:.6e} s   tau* {}   tau/tau* {}",
        s.tau,
        opt(s.tau_star),
        s.tau_over_tau_star
            .map_or("-".into(), |r| format!("{r:.4}"))
    );
    println!(
        "bounds        eps {:.6e}   Div3uDiv4 {}   Div4 {}",
        s.eps,
        opt(s.div34_bound),
        opt(s.final_set_bound)
    );
    println!("max |x|       {:.9e}  (every plant step)", s.max_abs_x);
    println!(
        "u             max |u| {:.6}   mean |u| {:.6}   rms {:.6}   max gain {}",
        s.max_abs_u,
        s.mean_abs_u,
        s.rms_u,
        s.max_gain.map_or("-".into(), |g| format!("{g:.4}"))
    );
    if let Some(e) = s.first_entry_div34 {
        println!(
            "Div 3 u Div 4 first entry k = {} t = {:.6} s; left after: {}",
            e.k, e.t, s.left_div34_after_entry
        );
    }
    if let Some(d) = s.samples_per_division {
        println!(
            "samples/div   Div1 {}  Div2 {}  Div3 {}  Div4 {}",
            d[0], d[1], d[2], d[3]
        );
    }
    println!(
        "loop          {} samples, {} plant steps in {:.3} s ({:.1} M steps/s, {:.1}x real time)",
        s.samples,
        s.plant_steps,
        s.wall_seconds,
        s.steps_per_second / 1e6,
        s.realtime_factor
    );
    let h = s.holds;
    let tau_star = s
        .tau_star
        .map_or("-".into(), |t| format!("{:.2} us", t * 1e6));
    println!(
        "holds         {} checked; above tau* ({tau_star}): {} ({} while open); above 1.1 tau: {}; above 2 tau: {}",
        h.holds, h.over_tau_star, h.open_over_tau_star, h.over_1_1_tau, h.over_2_tau
    );
    let t = &r.timing;
    let h_ns = r
        .provenance
        .as_ref()
        .and_then(|p| p.scenario["plant"]["h"].as_f64())
        .unwrap_or(tauguard::scenario::DEFAULT_H)
        * 1e9;
    let us = |ns: u64| whole_steps_us(ns, h_ns);
    println!(
        "delay         {} of {} commands delayed; delay max {} us, period max {} us, age max {} us",
        h.delayed,
        t.delay_ns.count,
        us(t.delay_ns.max),
        us(t.period_ns.max),
        us(t.age_ns.max)
    );
    let c = &r.commands;
    if c.faults_injected
        + c.dropped_by_faults
        + c.superseded
        + c.late_commands
        + c.non_finite_commands
        > 0
    {
        println!(
            "commands      {} faults injected, {} dropped by faults, {} superseded, {} late, {} not finite, {} k gaps",
            c.faults_injected, c.dropped_by_faults, c.superseded, c.late_commands, c.non_finite_commands, c.k_gaps
        );
    }
}

/// Print the verdict line.
pub fn verdict(r: &RunReport) {
    println!("VERDICT       {}", r.verdict_line());
}

/// The law's name as scenarios write it.
pub fn law_name(l: tauguard::scenario::LawKind) -> &'static str {
    l.name()
}

/// Print what the theory says of a scenario.
pub fn theory_of(scn: &Scenario) {
    println!("scenario {}: {}", scn.name, scn.description);
    println!(
        "  law {}, eps {}, tau {} ({} plant steps of h = {}), {} samples over {} s",
        law_name(tauguard::report::law_kind(&scn.law)),
        scn.eps,
        scn.tau,
        scn.steps_per_sample,
        scn.plant.h,
        scn.samples,
        scn.duration
    );
    println!(
        "  bounds g1 {} g2 {} dbar {}",
        scn.bounds.g1, scn.bounds.g2, scn.bounds.dbar
    );
    if let (Some(c1), Some(d)) = (scn.c1, scn.divisions()) {
        let f = theory::bound_forms(scn.eps, c1, scn.bounds.g2, Some(scn.bounds.dbar));
        println!(
            "  tau* = eps/(g2 c1+1)^2 = {:.6e}  (tau/tau* = {:.4})",
            f.theorem,
            scn.tau / f.theorem
        );
        println!(
            "  Div 3 u Div 4: |x| < {:.6e}   Div 4 (final set): |x| < {:.6e}",
            d.div34_bound, d.final_set_bound
        );
        println!(
            "  x0 = {} is in Div {}",
            scn.plant.x0,
            d.classify(scn.plant.x0).number()
        );
    }
}

/// A percentile of a whole-step quantity, in us: the whole number of
/// plant steps `h_ns` its HdrHistogram bucket holds. A bucket narrower
/// than half a step holds exactly one (below 2^19 ns at 3 significant
/// digits); a wider one is shown as its value, marked `~`.
pub fn whole_steps_us(v_ns: u64, h_ns: f64) -> String {
    let width = if v_ns < 2048 {
        1.0
    } else {
        2f64.powi(63 - v_ns.leading_zeros() as i32 - 10)
    };
    if h_ns > 0.0 && width < h_ns / 2.0 {
        format!("{:.2}", (v_ns as f64 / h_ns).round() * h_ns / 1e3)
    } else {
        format!("~{:.2}", v_ns as f64 / 1e3)
    }
}

/// One row of a timing table; `h_ns` for a whole-step quantity.
fn pct_row(label: &str, p: Option<&Percentiles>, h_ns: Option<f64>) {
    let Some(p) = p else { return };
    let g = |v: u64| match h_ns {
        Some(h) => whole_steps_us(v, h),
        None => format!("{:.2}", v as f64 / 1e3),
    };
    println!(
        "  {label:<26} {:>8} {:>10} {:>10} {:>10} {:>10} {:>12}",
        p.count,
        g(p.p50),
        g(p.p99),
        g(p.p999),
        g(p.p9999),
        g(p.max)
    );
}

/// Print the timing tables of a realtime run.
pub fn timing_tables(r: &RunReport) {
    let t = &r.timing;
    let ctl = r.controller.as_ref();
    let m = ctl.and_then(|c| c.monitor.as_ref());
    // The plant step, for the quantities counted in whole steps.
    let h_ns = r
        .provenance
        .as_ref()
        .and_then(|p| p.scenario["plant"]["h"].as_f64())
        .unwrap_or(tauguard::scenario::DEFAULT_H)
        * 1e9;
    let steps = Some(h_ns);
    println!(
        "timing (us)                     count        p50        p99      p99.9     p99.99          max"
    );
    pct_row("controller period", m.map(|m| &m.period_ns), None);
    pct_row(
        "controller wake latency",
        m.map(|m| &m.wake_latency_ns),
        None,
    );
    pct_row("sampled-state staleness", m.map(|m| &m.staleness_ns), None);
    pct_row("controller compute", m.map(|m| &m.compute_ns), None);
    pct_row("plant period (samples)", Some(&t.period_ns), steps);
    pct_row("plant hold interval", Some(&t.hold_ns), steps);
    pct_row("hold interval (wall)", Some(&t.hold_wall_ns), None);
    pct_row("input delay", Some(&t.delay_ns), steps);
    pct_row("age at replacement", Some(&t.age_ns), steps);
    pct_row("transport (one way)", Some(&t.transport_ns), None);
    let costs = r.plant.as_ref().and_then(|p| p.costs.as_ref());
    pct_row("plant step cost", costs.map(|c| &c.step_cost_ns), None);
    println!("  (pN: the smallest recorded value that at least N% of the values do not exceed, at HdrHistogram's 3 significant digits; period, hold, delay and age are whole plant steps, printed as such; ~: a bucket wider than half a step)");
    if let (Some(c), Some(m)) = (ctl, m) {
        println!(
            "controller    {} sent, {} overruns, {} missed (policy {}), {} ticks without a new state; wait {} (margin {} us)",
            m.sent,
            m.overruns,
            m.missed,
            c.overrun.map_or("-", |o| match o {
                tauguard::scenario::OverrunPolicy::Skip => "skip",
                tauguard::scenario::OverrunPolicy::Catchup => "catchup",
            }),
            m.no_new_state,
            c.wait.map_or("-", |w| match w.kind {
                tauguard::timing::wait::WaitKind::Sleep => "sleep",
                tauguard::timing::wait::WaitKind::Spin => "spin",
                tauguard::timing::wait::WaitKind::Hybrid => "hybrid",
            }),
            c.wait.map_or(0, |w| w.margin_ns) as f64 / 1e3
        );
    }
    if let Some(cu) = costs {
        println!(
            "plant         {} late steps in {} episodes (largest deficit {:.3} ms); step budget use p50 {:.0}% p99 {:.0}%",
            cu.catch_up.late_steps,
            cu.catch_up.episodes,
            cu.catch_up.max_deficit_ns as f64 / 1e6,
            cu.step_budget_use.0 * 100.0,
            cu.step_budget_use.1 * 100.0
        );
    }
    println!(
        "excursions    {} assumption broken, {} controller, {} model error",
        r.excursion_classes.assumption_broken,
        r.excursion_classes.controller,
        r.excursion_classes.model_error
    );
    let certs = [
        (
            "plant",
            r.plant.as_ref().and_then(|p| p.certificate.as_ref()),
        ),
        ("controller", ctl.and_then(|c| c.certificate.as_ref())),
    ];
    for (who, cert) in certs {
        let Some(cert) = cert else { continue };
        let parts: Vec<String> = cert
            .knobs
            .iter()
            .map(|k| {
                if k.requested == "not requested" {
                    format!("{}: -", k.knob)
                } else if k.took_effect {
                    format!("{}: ok", k.knob)
                } else {
                    format!("{}: REFUSED ({})", k.knob, k.detail)
                }
            })
            .collect();
        println!("rt {who:<10} {}", parts.join(", "));
    }
    let mut dropped: u64 = r
        .plant
        .as_ref()
        .map_or(0, |p| p.recorders.iter().map(|(_, s)| s.dropped).sum());
    dropped += ctl.and_then(|c| c.recorder).map_or(0, |s| s.dropped);
    println!("records       {dropped} rows dropped by the recorders");
}
