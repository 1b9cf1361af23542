//! `tauguard bench wakeup`: a cyclictest-style wake-up loop per wait
//! strategy, bare and with the controller's real-time knobs (SCHED_FIFO,
//! mlockall, timer slack, cpu_dma_latency), as the physical floor of this
//! machine, beside the realtime controller's own wake-up latency and period
//! error with the same strategy and knobs, measured in the same run,
//! interleaved. The controller is compared with the loop that has its knobs.

use std::collections::BTreeMap;

use anyhow::{Context, Result};
use serde_json::json;
use tauguard::histo::{self, read_interval_log, NsHistogram, Percentiles};
use tauguard::launch::{self, LaunchSpec};
use tauguard::timing::wait::{self, WaitKind, WaitStrategy};
use tauguard::timing::{machine, wakeloop};
use tauguard::Mode;

use crate::BenchWakeupArgs;
use tauguard::launch::this_executable as self_role;

fn kind_name(k: WaitKind) -> &'static str {
    match k {
        WaitKind::Sleep => "sleep",
        WaitKind::Spin => "spin",
        WaitKind::Hybrid => "hybrid",
    }
}

fn parse_kind(s: &str) -> Result<WaitKind> {
    Ok(match s {
        "sleep" => WaitKind::Sleep,
        "spin" => WaitKind::Spin,
        "hybrid" => WaitKind::Hybrid,
        other => anyhow::bail!("--strategies: {other:?} is not sleep, spin or hybrid"),
    })
}

#[derive(Default)]
struct Pair {
    latency: NsHistogram,
    period_error: NsHistogram,
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

fn row(label: &str, p: &Pair) {
    let (l, e) = (p.latency.percentiles(), p.period_error.percentiles());
    println!(
        "  {label:<30} {:>8} | {:>8.2} {:>9.2} {:>10.2} {:>10.2} | {:>8.2} {:>9.2} {:>10.2} {:>10.2}",
        l.count,
        us(l.p50),
        us(l.p99),
        us(l.p999),
        us(l.max),
        us(e.p50),
        us(e.p99),
        us(e.p999),
        us(e.max)
    );
}

/// Run the bench.
pub fn run(a: BenchWakeupArgs) -> Result<()> {
    let dir = super::out_dir("wakeup", a.out)?;
    let facts = machine::facts();
    println!(
        "machine       {} ({} cores{})",
        facts.cpu_model,
        facts.cores.len(),
        if facts.hypervisor {
            ", under a hypervisor"
        } else {
            ""
        }
    );
    println!(
        "kernel        {} {}",
        facts.kernel_release, facts.kernel_version
    );
    println!(
        "preemption    {}; PREEMPT_RT: {}; clocksource {}; isolated cpus: [{}]; nohz_full: [{}]",
        facts.preemption,
        if facts.preempt_rt { "yes" } else { "no" },
        facts.clocksource,
        facts.isolated_cpus,
        facts.nohz_full
    );
    println!(
        "rt            SCHED_FIFO available: {}; mlockall available: {}; sched_rt_runtime_us = {}",
        facts.sched_fifo_available, facts.mlockall_available, facts.rt_runtime_us
    );
    let scn = tauguard::Scenario::from_arg(&a.scenario)?;
    let tau_ns = (scn.tau * 1e9).round() as u64;
    let iterations = ((a.seconds / scn.tau) as u64).max(10);
    // The bare loop with the controller's own knobs is the fair floor.
    let rt_knobs = tauguard::timing::rt::RtKnobs {
        fifo_priority: scn.controller_rt.fifo_priority.or(Some(80)),
        require: false,
        ..scn.controller_rt
    };
    let core = scn.controller_core;
    // One margin for both the bare loop and the controller, so the hybrid
    // strategy is the same strategy on both sides.
    let margin = wait::calibrate_margin(tau_ns.min(500_000), 200).min(tau_ns / 2);
    let strategies: Vec<WaitKind> = a
        .strategies
        .split(',')
        .map(|s| parse_kind(s.trim()))
        .collect::<Result<_>>()?;

    let mut results: BTreeMap<(String, &'static str), Pair> = BTreeMap::new();
    let mut budget = Vec::new();
    for round in 0..a.rounds {
        for &kind in &strategies {
            let strategy = WaitStrategy {
                kind,
                margin_ns: margin,
            };
            for (label, knobs) in [("bare", Default::default()), ("bare+rt", rt_knobs)] {
                let w = wakeloop::run(wakeloop::WakeLoopSpec {
                    strategy,
                    period_ns: tau_ns,
                    iterations,
                    core,
                    knobs,
                });
                let e = results
                    .entry((kind_name(kind).to_string(), label))
                    .or_default();
                e.latency.add(&w.latency_ns);
                e.period_error.add(&w.period_error_ns);
            }
            if a.no_controller {
                continue;
            }
            let mut file = scn.file.clone();
            file.duration = a.seconds;
            file.controller.wait = kind;
            file.controller.hybrid_margin_us = Some(margin as f64 / 1e3);
            let run_dir = dir.join(format!("run-{round}-{}", kind_name(kind)));
            std::fs::create_dir_all(&run_dir)?;
            let variant = file
                .validate()
                .map_err(|e| anyhow::anyhow!("scenario variant: {e:?}"))?;
            let spec = LaunchSpec {
                dir: run_dir.clone(),
                mode: Mode::Realtime,
                plant: self_role("plant")?,
                controller: self_role("controller")?,
                peer_timeout: 5.0,
            };
            let out = launch::launch(&variant, &spec)?;
            anyhow::ensure!(
                out.ok(),
                "realtime run failed: {} / {}",
                out.plant.how,
                out.controller.how
            );
            let s = launch::gather(&variant, &run_dir, Mode::Realtime, &out)?;
            let log =
                read_interval_log(&run_dir.join("controller.hlog")).context("controller.hlog")?;
            let get = |t: &str| {
                log.iter()
                    .find(|(n, _)| n == t)
                    .map(|(_, h)| h.clone())
                    .unwrap_or_default()
            };
            let e = results
                .entry((kind_name(kind).to_string(), "controller"))
                .or_default();
            e.latency.add(&get("wake_latency_ns"));
            e.period_error.add(&get("period_error_ns"));
            let fifo_ok = s
                .controller
                .as_ref()
                .and_then(|c| c.certificate.as_ref())
                .and_then(|c| c.knobs.iter().find(|k| k.knob == "sched_fifo"))
                .is_some_and(|k| k.took_effect);
            let costs = s.plant.as_ref().and_then(|p| p.costs);
            budget.push(json!({
                "strategy": kind_name(kind),
                "round": round,
                "controller_fifo": fifo_ok,
                "plant_step_budget_use_p50_p99": costs.map(|c| c.step_budget_use),
                "plant_step_cost_ns": costs.map(|c| c.step_cost_ns),
                "plant_publish_cost_ns": costs.map(|c| c.publish_cost_ns),
                "plant_late_steps": costs.map(|c| c.catch_up.late_steps),
            }));
        }
    }

    println!();
    println!("wake-ups every tau = {:.2} us on core {:?}, {} per loop, {} round(s); hybrid margin {:.1} us", tau_ns as f64 / 1e3, core, iterations, a.rounds, margin as f64 / 1e3);
    println!(
        "  {:<30} {:>8} | {:>8} {:>9} {:>10} {:>10} | {:>8} {:>9} {:>10} {:>10}",
        "strategy / loop (us)",
        "count",
        "lat p50",
        "lat p99",
        "lat p99.9",
        "lat max",
        "err p50",
        "err p99",
        "err p99.9",
        "err max"
    );
    let mut table = Vec::new();
    let mut goals = Vec::new();
    for &kind in &strategies {
        let k = kind_name(kind);
        for label in ["bare", "bare+rt", "controller"] {
            if let Some(p) = results.get(&(k.to_string(), label)) {
                row(&format!("{k} / {label}"), p);
                table.push(json!({
                    "strategy": k, "loop": label,
                    "wake_latency_ns": p.latency.percentiles(),
                    "period_error_ns": p.period_error.percentiles(),
                }));
            }
        }
        if let (Some(c), Some(b)) = (
            results.get(&(k.to_string(), "controller")),
            results.get(&(k.to_string(), "bare+rt")),
        ) {
            let (cp, bp): (Percentiles, Percentiles) =
                (c.period_error.percentiles(), b.period_error.percentiles());
            let ratio = cp.p99 as f64 / (bp.p99 as f64).max(1.0);
            let line = format!(
                "{k}: controller period error p99 {:.2} us vs bare loop {:.2} us: {ratio:.2}x (goal <= 1.10x: {})",
                us(cp.p99),
                us(bp.p99),
                if ratio <= 1.1 { "met" } else { "NOT met" }
            );
            goals.push(json!({"strategy": k, "controller_p99_ns": cp.p99, "bare_p99_ns": bp.p99, "ratio": ratio, "met": ratio <= 1.1}));
            println!("{line}");
        }
    }
    for b in &budget {
        if let Some(u) = b["plant_step_budget_use_p50_p99"].as_array() {
            println!(
                "plant step budget use ({} run {}): p50 {:.0}%, p99 {:.0}% of h; publish p50 {} ns",
                b["strategy"].as_str().unwrap_or(""),
                b["round"],
                u[0].as_f64().unwrap_or(0.0) * 100.0,
                u[1].as_f64().unwrap_or(0.0) * 100.0,
                b.pointer("/plant_publish_cost_ns/p50")
                    .and_then(|v| v.as_u64())
                    .unwrap_or(0)
            );
        }
    }
    let tags: Vec<(String, &NsHistogram)> = results
        .iter()
        .flat_map(|((k, l), p)| {
            [
                (
                    format!("{k}.{}.latency_ns", l.replace('+', "_")),
                    &p.latency,
                ),
                (
                    format!("{k}.{}.period_error_ns", l.replace('+', "_")),
                    &p.period_error,
                ),
            ]
        })
        .collect();
    let refs: Vec<(&str, &NsHistogram)> = tags.iter().map(|(t, h)| (t.as_str(), *h)).collect();
    let total = std::time::Duration::from_secs_f64(
        a.seconds * a.rounds as f64 * strategies.len() as f64 * 3.0,
    );
    histo::write_interval_log(
        &dir.join("wakeup.hlog"),
        std::time::SystemTime::now() - total,
        total,
        &refs,
    )?;
    let lat: Vec<(&str, &NsHistogram)> = tags
        .iter()
        .filter(|(t, _)| t.ends_with("latency_ns"))
        .map(|(t, h)| (t.as_str(), *h))
        .collect();
    tauguard_plot::percentiles(
        &dir.join("wakeup-percentiles.svg"),
        "wake-up latency by strategy",
        &lat,
    )?;
    super::write_table(
        &dir,
        "wakeup",
        &json!({"machine": facts, "tau_ns": tau_ns, "iterations": iterations, "rounds": a.rounds, "hybrid_margin_ns": margin, "table": table, "goals": goals, "plant": budget}),
    )?;
    println!("bench folder  {}", dir.display());
    Ok(())
}
