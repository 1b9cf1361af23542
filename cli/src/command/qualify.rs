//! `tauguard qualify SCENARIO [--seconds N] [--plan]`: can this machine hold
//! this scenario? A realtime run of the scenario's own processes, cores,
//! knobs and link, judged per command against the verified region; with
//! `--plan` (or `tauguard plan`), the contract the machine holds best.

use std::collections::HashMap;
use std::path::Path;

use anyhow::{Context, Result};
use serde_json::{json, Value};
use tauguard::launch::{self, LaunchSpec};
use tauguard::qualify::{self, Candidate, Contract, Delivery, Qualification};
use tauguard::timing::machine::MachineFacts;
use tauguard::{Mode, Scenario};

use crate::cli::QualifyArgs;
use crate::command::run::self_role;

/// One measurement: a realtime run of `scn` for `seconds` into `dir`.
struct Measurement {
    q: Qualification,
    deliveries: Vec<Delivery>,
    verdict: String,
}

/// Run the scenario `arg` with `overrides` in realtime for `seconds` into
/// `dir` and qualify its records for runs of `horizon_s`.
fn measure(
    arg: &Path,
    overrides: &[(String, String)],
    seconds: f64,
    dir: &Path,
    horizon_s: f64,
) -> Result<Measurement> {
    let mut overrides = overrides.to_vec();
    overrides.push(("duration".into(), format!("{seconds:e}")));
    let scn = Scenario::from_arg_with(arg, &overrides)?;
    // Noted in the qualify folder's manifest, so --force may clear it.
    tauguard::files::create_dir(dir).with_context(|| format!("creating {}", dir.display()))?;
    let spec = LaunchSpec {
        dir: dir.to_path_buf(),
        mode: Mode::Realtime,
        plant: self_role("plant")?,
        controller: self_role("controller")?,
        peer_timeout: 5.0,
    };
    let start = std::time::SystemTime::now();
    let outcome = launch::launch(&scn, &spec).map_err(|e| {
        crate::command::coded(tauguard::exit::IO, format!("launching the processes: {e}"))
    })?;
    let report = launch::gather_with(
        &scn,
        dir,
        Mode::Realtime,
        &outcome,
        Some(crate::command::provenance(&scn, start)),
    )
    .map_err(|e| crate::command::coded(tauguard::exit::IO, e.to_string()))?;
    if !outcome.ok() && !outcome.interrupted {
        crate::command::run::print_failure(&outcome, dir);
    }
    let rows = tauguard::rows::read_timing(&dir.join("timing.csv"))
        .with_context(|| format!("reading {}", dir.join("timing.csv").display()))?;
    let contract = contract_of(&scn);
    let verified = verifier_of(&scn);
    let q = qualify::qualify(&rows, contract, &*verified, scn.plant.h, horizon_s);
    let arrivals = controller_arrivals(&dir.join("controller.csv"), &rows, scn.plant.h);
    let deliveries = qualify::deliveries(&rows, contract, &|k| arrivals.get(&k).copied());
    Ok(Measurement {
        q,
        deliveries,
        verdict: report.verdict_line().to_string(),
    })
}

/// The scenario's contract in plant steps.
fn contract_of(scn: &Scenario) -> Contract {
    Contract {
        period_steps: scn.steps_per_sample,
        delay_steps: scn.actuation.offset_steps(),
    }
}

/// The region `scn`'s timing is judged by: the verified one, or, without
/// one, the theorem's premise (no delay, every hold below tau*).
fn verifier_of(scn: &Scenario) -> Box<dyn Fn(&tauguard::qualify::TimingBox) -> bool> {
    if let Some(v) = tauguard::premise::verifier(scn) {
        return v;
    }
    let limit = scn.tau_star().map(|ts| (ts / scn.plant.h).ceil() as u64);
    Box::new(move |b| limit.is_some_and(|l| b.delay_max == 0 && b.period_max < l))
}

/// When each sample's command could take effect, plant steps after the
/// sample: the controller's wake latency and compute time (controller.csv)
/// and the transport to the plant (timing.csv), rounded up.
fn controller_arrivals(
    path: &Path,
    rows: &[tauguard::rows::TimingRow],
    h: f64,
) -> HashMap<u64, u64> {
    let transport: HashMap<u64, u64> = rows.iter().map(|r| (r.k, r.transport_ns)).collect();
    let Ok(text) = std::fs::read_to_string(path) else {
        return HashMap::new();
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |n: &str| header.iter().position(|h| *h == n);
    let (Some(k), Some(st), Some(w), Some(c)) = (
        col("k"),
        col("status"),
        col("wake_latency_ns"),
        col("compute_ns"),
    ) else {
        return HashMap::new();
    };
    let step_ns = h * 1e9;
    lines
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            if f.get(st) != Some(&"sent") {
                return None;
            }
            let k: u64 = f.get(k)?.parse().ok()?;
            let ns: u64 = f.get(w)?.parse::<u64>().ok()? + f.get(c)?.parse::<u64>().ok()?;
            let ns = ns + transport.get(&k).copied().unwrap_or(0);
            // The latched sample is published one plant step after it.
            Some((k, (ns as f64 / step_ns).ceil() as u64 + 1))
        })
        .collect()
}

/// One piece of advice, and what it rests on.
struct Advice {
    what: String,
    basis: &'static str,
}

/// What the machine's facts and the measurement suggest.
fn advice(f: &MachineFacts, scn: &Scenario, q: &Qualification, h: f64) -> Vec<Advice> {
    let us = |steps: u64| steps as f64 * h * 1e6;
    let mut a = Vec::new();
    if !q.episodes.is_empty() {
        a.push(Advice {
            what: format!(
                "{} episode(s) outside the region, the longest {:.0} us (the slack is {:.1} us for a late command): {}",
                q.episodes.len(),
                us(q.longest_episode_steps),
                us(q.slack.late_steps),
                if f.hypervisor {
                    "this CPU says it runs under a hypervisor, whose vCPU stalls no setting inside the guest removes: a bare-metal machine, or dedicated pinned vCPUs"
                } else {
                    "find what preempts the plant's and the controller's cores (the settings below)"
                }
            ),
            basis: "measured here",
        });
    }
    if !f.preempt_rt {
        a.push(Advice {
            what: format!(
                "a PREEMPT_RT kernel bounds the scheduler's latency (this kernel: {})",
                f.preemption
            ),
            basis: "inferred, not measured here",
        });
    }
    if f.isolated_cpus.is_empty() {
        let cores: Vec<String> = [scn.plant_core, scn.controller_core]
            .iter()
            .flatten()
            .map(|c| c.to_string())
            .collect();
        a.push(Advice {
            what: format!(
                "isolate the run's cores ({}) from other tasks and the tick: isolcpus= and nohz_full= on the kernel command line (none isolated here)",
                cores.join(",")
            ),
            basis: "read here; the gain inferred",
        });
    }
    let irq = std::fs::read_to_string("/proc/irq/default_smp_affinity").unwrap_or_default();
    if !irq.trim().is_empty() {
        a.push(Advice {
            what: format!(
                "steer interrupts off the run's cores (/proc/irq/*/smp_affinity; default mask here {})",
                irq.trim()
            ),
            basis: "read here; the gain inferred",
        });
    }
    if scn.plant_rt.fifo_priority.is_none() {
        a.push(Advice {
            what: "SCHED_FIFO for the plant ([plant.rt] fifo_priority) keeps other tasks off its core; a spinning SCHED_FIFO plant needs RT throttling off and an isolated core, or it starves the core's kernel threads".into(),
            basis: if f.sched_fifo_available {
                "inferred (SCHED_FIFO can be had here)"
            } else {
                "inferred (SCHED_FIFO cannot be had here: run as root or with CAP_SYS_NICE)"
            },
        });
    }
    let period_us: i64 = std::fs::read_to_string("/proc/sys/kernel/sched_rt_period_us")
        .ok()
        .and_then(|t| t.trim().parse().ok())
        .unwrap_or(1_000_000);
    let throttled = f
        .rt_runtime_us
        .parse::<i64>()
        .is_ok_and(|r| r >= 0 && r < period_us);
    if throttled {
        a.push(Advice {
            what: format!(
                "RT throttling is on (sched_rt_runtime_us = {} of every {period_us}): SCHED_FIFO tasks are stopped for the rest of each period once they used that much; turn it off (-1) only with isolated cores",
                f.rt_runtime_us
            ),
            basis: "read here",
        });
    }
    a
}

fn pct(p: f64) -> String {
    format!("{:.1}%", 100.0 * p)
}

fn estimate_line(e: &qualify::Estimate) -> String {
    format!(
        "P(a {:.1} s run stays inside) = {} (95%: {} .. {}), from {} episode(s) in {:.1} s",
        e.horizon_s,
        pct(e.p_inside[0]),
        pct(e.p_inside[1]),
        pct(e.p_inside[2]),
        e.episodes,
        e.seconds
    )
}

fn print_qualification(scn: &Scenario, m: &Measurement, adv: &[Advice]) {
    let h = scn.plant.h;
    let us = |steps: u64| steps as f64 * h * 1e6;
    let q = &m.q;
    println!(
        "contract: period {:.1} us, delay {:.1} us ({})",
        us(q.contract.period_steps),
        us(q.contract.delay_steps),
        if q.slack.contract_verified {
            "inside the verified region"
        } else {
            "NOT inside the verified region"
        }
    );
    println!(
        "slack: a command may be {:.1} us late, a period {:.1} us long, and the run stays verified",
        us(q.slack.late_steps),
        us(q.slack.long_period_steps)
    );
    println!(
        "measured: {} commands, {} late, {} outside the region ({}), {} watchdog engagement(s)",
        q.commands,
        q.late,
        q.outside,
        pct(q.outside as f64 / (q.commands.max(1)) as f64),
        q.watchdog
    );
    for (name, t) in [("period", &q.period), ("delay", &q.delay)] {
        println!(
            "  {name:<7} p50 {:.1} us, p99 {:.1} us, p99.9 {:.1} us, max {:.1} us",
            us(t.p50),
            us(t.p99),
            us(t.p999),
            us(t.max)
        );
    }
    println!(
        "episodes outside: {} (longest {:.0} us){}",
        q.episodes.len(),
        us(q.longest_episode_steps),
        q.episodes
            .first()
            .map(|e| format!(", the first at sample {}", e.first_k))
            .unwrap_or_default()
    );
    println!(
        "first command at sample 0: {}",
        match q.first_k {
            Some(0) => "met".to_string(),
            Some(k) => format!("NOT met (the first answered sample {k})"),
            None => "NOT met (no command)".to_string(),
        }
    );
    println!("{}", estimate_line(&q.estimate));
    println!("this measurement's run: {}", m.verdict);
    println!("advice:");
    for a in adv {
        println!("  - {} [{}]", a.what, a.basis);
    }
}

/// Seconds as a user would write them: the fewest digits within 1e-12
/// of `x` (`steps h` is rarely a short decimal: 50 x 1e-6 is
/// 4.9999999999999996e-5).
fn seconds(x: f64) -> String {
    (0..17)
        .map(|p| format!("{x:.p$e}"))
        .find(|t| {
            t.parse::<f64>()
                .is_ok_and(|y| (y - x).abs() <= 1e-12 * x.abs())
        })
        .unwrap_or_else(|| format!("{x:e}"))
}

/// The `--set` overrides that give a scenario the contract `c`.
fn contract_overrides(scn: &Scenario, c: &Contract) -> Vec<(String, String)> {
    let h = scn.plant.h;
    let act = if c.delay_steps == 0 {
        "{ at = \"arrival\" }".to_string()
    } else {
        format!(
            "{{ at = \"deadline\", offset = {} }}",
            seconds(c.delay_steps as f64 * h)
        )
    };
    vec![
        ("controller.tau".into(), seconds(c.period_steps as f64 * h)),
        ("plant.actuation".into(), act),
    ]
}

/// The same, as a command line's flags.
fn override_of(scn: &Scenario, c: &Contract) -> String {
    contract_overrides(scn, c)
        .iter()
        .map(|(k, v)| format!("--set {k}='{v}'"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn candidate_json(scn: &Scenario, c: &Candidate) -> Value {
    json!({
        "contract": c.contract,
        "override": override_of(scn, &c.contract),
        "slack": c.slack,
        "outside": c.outside,
        "predicted": c.predicted,
    })
}

/// Run `tauguard qualify` (and `plan`).
pub fn run(a: QualifyArgs) -> Result<u8> {
    let scn = Scenario::from_arg_with(&a.scenario, &a.set)?;
    crate::command::refuse_on_this_machine(&scn)?;
    let horizon = scn.duration;
    let dir = crate::command::out_dir(&a.out, &format!("qualify-{}", scn.name))?;
    let facts = tauguard::timing::machine::facts();
    if !a.json {
        println!(
            "qualify: {} in realtime for {:.1} s into {} (judged for runs of {:.1} s)",
            scn.name,
            a.seconds,
            dir.display(),
            horizon
        );
    }
    let m = measure(&a.scenario, &a.set, a.seconds, &dir.join("own"), horizon)?;
    let adv = advice(&facts, &scn, &m.q, scn.plant.h);
    let mut doc = json!({
        "scenario": scn.name,
        "seconds": a.seconds,
        "qualification": m.q,
        "verdict": m.verdict,
        "advice": adv.iter().map(|x| json!({"advice": x.what, "basis": x.basis})).collect::<Vec<_>>(),
        "machine": facts,
    });
    if !a.json {
        print_qualification(&scn, &m, &adv);
    }
    if a.plan {
        let plan = plan(&scn, &a, &dir, &m, horizon)?;
        doc["plan"] = plan;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&doc)?);
    }
    // Through the records' writer: noted in the folder's manifest (so
    // --force may clear it), 0600, a full disk named (exit 7).
    let path = dir.join("qualify.json");
    tauguard::files::write_atomic(&path, serde_json::to_string_pretty(&doc)?.as_bytes())
        .map_err(|e| crate::command::coded(tauguard::exit::IO, e.to_string()))?;
    Ok(tauguard::exit::OK)
}

/// The search of `--plan`: predict every candidate from the measured
/// deliveries, then measure the best one for as long as the first.
fn plan(
    scn: &Scenario,
    a: &QualifyArgs,
    dir: &Path,
    m: &Measurement,
    horizon: f64,
) -> Result<Value> {
    let verified = verifier_of(scn);
    let own = contract_of(scn);
    let seconds = m.q.estimate.seconds;
    let mut cands: Vec<Candidate> = qualify::candidates(own, &m.deliveries, &*verified)
        .into_iter()
        .map(|c| qualify::predict(&m.deliveries, c, &*verified, seconds, horizon))
        .filter(|c| c.slack.contract_verified)
        .collect();
    // The best chance first; among equals the most slack.
    cands.sort_by(|x, y| {
        y.predicted.p_inside[0]
            .total_cmp(&x.predicted.p_inside[0])
            .then(y.slack.late_steps.cmp(&x.slack.late_steps))
    });
    let h = scn.plant.h;
    let us = |steps: u64| steps as f64 * h * 1e6;
    if !a.json {
        println!(
            "plan: {} contracts inside the verified region predicted from this run's deliveries:",
            cands.len()
        );
        for c in cands.iter().take(5) {
            println!(
                "  period {:.1} us, deadline {:.1} us: slack {:.1} us, {} outside, P = {}",
                us(c.contract.period_steps),
                us(c.contract.delay_steps),
                us(c.slack.late_steps),
                c.outside,
                pct(c.predicted.p_inside[0])
            );
        }
    }
    let Some(best) = cands.first().cloned() else {
        if !a.json {
            println!("plan: no contract inside the verified region near this scenario's timing");
        }
        return Ok(json!({"candidates": [], "best": null}));
    };
    let mut overrides = a.set.clone();
    overrides.extend(contract_overrides(scn, &best.contract));
    let measured = measure(
        &a.scenario,
        &overrides,
        a.seconds,
        &dir.join("planned"),
        horizon,
    )?;
    let likely = measured.q.estimate.p_inside[0] >= 0.5 || best.predicted.p_inside[0] >= 0.5;
    if !a.json {
        println!("plan: best {}", override_of(scn, &best.contract));
        println!("  predicted: {}", estimate_line(&best.predicted));
        println!("  measured:  {}", estimate_line(&measured.q.estimate));
        if !likely {
            let worst = m
                .deliveries
                .iter()
                .map(|d| d.arrival_steps)
                .max()
                .unwrap_or(0);
            let scale = (worst as f64 / best.slack.late_steps.max(1) as f64).max(1.0);
            println!(
                "plan: no contract inside the region is likely to hold on this machine: it stalled up to {:.0} us (a command's arrival after its sample, or an episode outside the region), the best slack is {:.1} us. A plant about {:.0}x slower (every time constant {:.0}x longer, e.g. its gain g divided by {:.0}) would be holdable here.",
                us(worst),
                us(best.slack.late_steps),
                scale.ceil(),
                scale.ceil(),
                scale.ceil()
            );
        }
    }
    Ok(json!({
        "candidates": cands.iter().map(|c| candidate_json(scn, c)).collect::<Vec<_>>(),
        "best": candidate_json(scn, &best),
        "best_measured": measured.q,
        "likely": likely,
    }))
}
