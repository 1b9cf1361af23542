//! Human-readable tables of summaries and of a scenario's theory.

use tauguard::engine::Summary;
use tauguard::theory;
use tauguard::Scenario;

/// Print the scenario's warnings, loudly, to stderr.
pub fn warnings(scn: &Scenario) {
    for w in &scn.warnings {
        eprintln!("WARNING: {w}");
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.6e}"))
}

/// Print a summary table and the verdict.
pub fn summary(s: &Summary) {
    println!("scenario      {} ({}, law {})", s.scenario, s.mode, s.law);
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
    if let (Some(h), false) = (s.holds, s.mode == "realtime") {
        println!(
            "holds         {} checked; above tau*: {}; above 1.1 tau: {}; above 2 tau: {}",
            h.holds, h.over_tau_star, h.over_1_1_tau, h.over_2_tau
        );
    }
    println!("verdict       {}", s.verdict());
}

/// Print what the theory says of a scenario.
pub fn theory_of(scn: &Scenario) {
    println!("scenario {}: {}", scn.name, scn.description);
    println!(
        "  law {:?}, eps {}, tau {} ({} plant steps of h = {}), {} samples over {} s",
        scn.law, scn.eps, scn.tau, scn.steps_per_sample, scn.plant.h, scn.samples, scn.duration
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

fn pct_row(label: &str, p: Option<&serde_json::Value>) {
    let Some(p) = p else { return };
    let g = |k: &str| p.get(k).and_then(|v| v.as_u64()).unwrap_or(0) as f64 / 1e3;
    let n = p.get("count").and_then(|v| v.as_u64()).unwrap_or(0);
    println!(
        "  {label:<26} {n:>8} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>12.2}",
        g("p50"),
        g("p99"),
        g("p999"),
        g("p9999"),
        g("max")
    );
}

/// Print the timing tables of a realtime run's `summary.json`.
pub fn timing_tables(s: &serde_json::Value) {
    let plant = &s["plant"];
    let ctl = &s["controller"];
    println!(
        "timing (us)                     count        p50        p99      p99.9     p99.99          max"
    );
    pct_row("controller period", ctl.pointer("/monitor/period_ns"));
    pct_row(
        "controller wake latency",
        ctl.pointer("/monitor/wake_latency_ns"),
    );
    pct_row(
        "sampled-state staleness",
        ctl.pointer("/monitor/staleness_ns"),
    );
    pct_row("controller compute", ctl.pointer("/monitor/compute_ns"));
    pct_row("plant hold interval", plant.pointer("/monitor/hold_ns"));
    pct_row(
        "hold interval (wall)",
        plant.pointer("/monitor/hold_wall_ns"),
    );
    pct_row(
        "sample-to-actuation",
        plant.pointer("/monitor/actuation_ns"),
    );
    pct_row(
        "transport (one way)",
        plant.pointer("/monitor/transport_ns"),
    );
    pct_row("plant step cost", plant.get("step_cost_ns"));
    let c = &plant["monitor"]["counts"];
    let tau_star = s["tau_star"]
        .as_f64()
        .map_or("-".into(), |t| format!("{:.2} us", t * 1e6));
    println!(
        "holds         {} checked; above tau* ({tau_star}): {}; above 1.1 tau: {}; above 2 tau: {}; superseded commands: {}",
        c["holds"], c["over_tau_star"], c["over_1_1_tau"], c["over_2_tau"], plant["monitor"]["superseded"]
    );
    let m = &ctl["monitor"];
    println!(
        "controller    {} sent, {} overruns, {} missed (policy {}), {} ticks without a new state; wait {} (margin {} us)",
        m["sent"],
        m["overruns"],
        m["missed"],
        ctl["overrun"].as_str().unwrap_or("-"),
        m["no_new_state"],
        ctl.pointer("/wait/kind").and_then(|v| v.as_str()).unwrap_or("-"),
        ctl.pointer("/wait/margin_ns").and_then(|v| v.as_u64()).unwrap_or(0) as f64 / 1e3
    );
    let cu = &plant["catch_up"];
    println!(
        "plant         {} late steps in {} episodes (largest deficit {:.3} ms); step budget use p50 {:.0}% p99 {:.0}%",
        cu["late_steps"],
        cu["episodes"],
        cu["max_deficit_ns"].as_u64().unwrap_or(0) as f64 / 1e6,
        plant["step_budget_use"][0].as_f64().unwrap_or(0.0) * 100.0,
        plant["step_budget_use"][1].as_f64().unwrap_or(0.0) * 100.0
    );
    let e = &plant["excursions"];
    println!(
        "excursions    {} assumption broken, {} model error",
        e["assumption_broken"], e["model_error"]
    );
    for (who, cert) in [
        ("plant", &plant["certificate"]),
        ("controller", &ctl["certificate"]),
    ] {
        let mut parts = Vec::new();
        for k in cert["knobs"].as_array().into_iter().flatten() {
            let req = k["requested"].as_str().unwrap_or("");
            let name = k["knob"].as_str().unwrap_or("?");
            if req == "not requested" {
                parts.push(format!("{name}: -"));
            } else if k["took_effect"].as_bool() == Some(true) {
                parts.push(format!("{name}: ok"));
            } else {
                parts.push(format!(
                    "{name}: REFUSED ({})",
                    k["detail"].as_str().unwrap_or("")
                ));
            }
        }
        println!("rt {who:<10} {}", parts.join(", "));
    }
    let mut dropped = 0;
    for r in plant["recorders"].as_array().into_iter().flatten() {
        dropped += r[1]["dropped"].as_u64().unwrap_or(0);
    }
    dropped += ctl
        .pointer("/recorder/dropped")
        .and_then(|v| v.as_u64())
        .unwrap_or(0);
    println!("records       {dropped} rows dropped by the recorders");
}
