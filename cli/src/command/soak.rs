//! `tauguard soak SCENARIO --minutes M`: a realtime run for minutes that
//! reports memory growth of both processes, the count of every anomaly, and
//! whether any sample was lost between the controller and the plant.

use std::collections::BTreeSet;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use serde_json::{json, Value};
use tauguard::launch::{self, LaunchSpec};
use tauguard::{records as record, Mode};

use crate::cli::SoakArgs;
use crate::command::run::self_role;

/// One memory sample: seconds since start, plant RSS, controller RSS (KiB).
/// Seconds into the run, and the RSS of the plant, the controller and the
/// launcher (this process: its observer judges the wire as the run goes).
type MemSample = (f64, Option<u64>, Option<u64>, Option<u64>);

/// Resident set size of a process, KiB (None once it is gone).
fn rss_kib(pid: u64) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|v| v.parse().ok())
}

fn column_set(path: &Path, status_col: &str, keep: &[&str]) -> Result<BTreeSet<u64>> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let k = header
        .iter()
        .position(|h| *h == "k")
        .context("no k column")?;
    let st = header
        .iter()
        .position(|h| *h == status_col)
        .context("no status column")?;
    Ok(lines
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (keep.contains(&f.get(st).copied().unwrap_or("")))
                .then(|| f[k].parse().ok())
                .flatten()
        })
        .collect())
}

/// Run the soak.
pub fn run(a: SoakArgs) -> Result<u8> {
    let seconds = a.duration.unwrap_or(a.minutes * 60.0);
    let minutes = seconds / 60.0;
    let mut overrides = a.set.clone();
    overrides.push(("duration".into(), format!("{seconds:e}")));
    let scn = tauguard::Scenario::from_arg_with(&a.scenario, &overrides)?;
    crate::print::warnings(&scn);
    crate::print::realtime_warnings(&scn);
    crate::command::refuse_on_this_machine(&scn)?;
    let dir = crate::command::out_dir(&a.out, &format!("soak-{}", scn.name))?;
    let spec = LaunchSpec {
        dir: dir.clone(),
        mode: Mode::Realtime,
        plant: self_role("plant")?,
        controller: self_role("controller")?,
        peer_timeout: 5.0,
    };
    println!(
        "soak: {} in realtime for {:.1} min into {}",
        scn.name,
        minutes,
        dir.display()
    );
    let start_time = std::time::SystemTime::now();
    let stop = tauguard::stop::StopFlag::install()?;
    let live = crate::live::Live::start(&dir, &scn, &format!("soak {}", scn.name), a.quiet);
    let (scn_t, spec_t, stop_t) = (scn.clone(), spec.clone(), stop.clone());
    let handle = std::thread::spawn(move || launch::launch_with_stop(&scn_t, &spec_t, &stop_t));

    // Memory: sample both processes' RSS, and this one's, every few seconds.
    let start = Instant::now();
    let mut pids = None;
    let mut mem: Vec<MemSample> = Vec::new();
    while !handle.is_finished() {
        std::thread::sleep(Duration::from_millis(500));
        if pids.is_none() {
            if let Ok(t) = std::fs::read_to_string(dir.join("processes.json")) {
                let v: Value = serde_json::from_str(&t).unwrap_or(Value::Null);
                pids = v["plant_pid"].as_u64().zip(v["controller_pid"].as_u64());
            }
        }
        if let Some((p, c)) = pids {
            let t = start.elapsed().as_secs_f64();
            if mem.last().is_none_or(|m| t - m.0 >= a.sample_seconds) {
                mem.push((
                    t,
                    rss_kib(p),
                    rss_kib(c),
                    rss_kib(u64::from(std::process::id())),
                ));
            }
        }
    }
    if let Some(l) = live {
        l.finish();
    }
    let outcome = handle
        .join()
        .map_err(|_| anyhow::anyhow!("launcher thread panicked"))?
        .map_err(|e| {
            crate::command::coded(tauguard::exit::IO, format!("launching the processes: {e}"))
        })?;
    crate::guard::after_stop_exit_within(&stop, &dir, crate::guard::GRACE);
    let s = launch::gather_with(
        &scn,
        &dir,
        tauguard::Mode::Realtime,
        &outcome,
        Some(crate::command::provenance(&scn, start_time)),
    )
    .map_err(|e| crate::command::coded(tauguard::exit::IO, e.to_string()))?;
    if !outcome.ok() && !outcome.interrupted {
        crate::command::run::print_failure(&outcome, &dir);
    }

    // Memory growth after the first 10% of the run (start-up allocations excluded).
    let warm = mem
        .iter()
        .find(|m| m.0 >= minutes * 6.0)
        .or(mem.first())
        .copied();
    let last = mem
        .iter()
        .rev()
        .find(|m| m.1.is_some() && m.2.is_some())
        .copied();
    let growth = |f: fn(&MemSample) -> Option<u64>| -> Value {
        match (warm.as_ref().and_then(f), last.as_ref().and_then(f)) {
            (Some(a0), Some(a1)) => {
                json!({"start_kib": a0, "end_kib": a1, "growth_kib": a1 as i64 - a0 as i64})
            }
            _ => Value::Null,
        }
    };
    let memory = json!({
        "plant": growth(|m| m.1),
        "controller": growth(|m| m.2),
        "launcher": growth(|m| m.3),
        "samples": mem.len()
    });

    // Samples lost: sent by the controller, never seen by the plant (the
    // last three may be published after the plant's last step).
    let sent = column_set(&dir.join("controller.csv"), "status", &["sent"])?;
    let seen = column_set(
        &dir.join("timing.csv"),
        "status",
        &["applied", "superseded", "final"],
    )?;
    let k_max = sent.iter().next_back().copied().unwrap_or(0);
    let lost: Vec<u64> = sent
        .difference(&seen)
        .copied()
        .filter(|k| k + 3 < k_max)
        .collect();
    let dropped: u64 = s.plant.as_ref().map_or(0, |p| {
        p.recorders.iter().map(|(_, r)| r.dropped).sum::<u64>()
    }) + s
        .controller
        .as_ref()
        .and_then(|c| c.recorder)
        .map_or(0, |r| r.dropped);
    let costs = s.plant.as_ref().and_then(|p| p.costs);
    let cm = s.controller.as_ref().and_then(|c| c.monitor);
    let counts = s.timing.counts;
    let anomalies = json!({
        "holds": counts.holds,
        "holds_over_tau_star": counts.over_tau_star,
        "holds_over_1_1_tau": counts.over_1_1_tau,
        "holds_over_2_tau": counts.over_2_tau,
        "delayed_commands": counts.delayed,
        "superseded_commands": s.commands.superseded,
        "duplicate_commands": s.commands.duplicate_commands,
        "k_gaps_at_plant": s.commands.k_gaps,
        "non_finite_commands": s.commands.non_finite_commands,
        "late_plant_steps": costs.map(|c| c.catch_up.late_steps),
        "catch_up_episodes": costs.map(|c| c.catch_up.episodes),
        "max_plant_deficit_ns": costs.map(|c| c.catch_up.max_deficit_ns),
        "watchdog_engaged": s.watchdog.engaged,
        "excursions_assumption_broken": s.excursion_classes.assumption_broken,
        "excursions_model_error": s.excursion_classes.model_error,
        "controller_overruns": cm.map(|m| m.overruns),
        "controller_missed_samples": cm.map(|m| m.missed),
        "controller_stale_ticks": s.controller.as_ref().map(|c| c.stale_skipped),
        "non_finite_states": s.controller.as_ref().map(|c| c.non_finite_states),
        "records_dropped": dropped,
    });
    let report = json!({
        "scenario": scn.name,
        "minutes": minutes,
        "complete": s.complete,
        "verdict": s.verdict_line(),
        "memory": memory,
        "samples_sent": sent.len(),
        "samples_seen_by_plant": seen.len(),
        "samples_lost": lost.len(),
        "lost_k": lost.iter().take(20).collect::<Vec<_>>(),
        "anomalies": anomalies,
        "wall_seconds": start.elapsed().as_secs_f64(),
    });
    record::write_json(&dir.join("soak.json"), &report)
        .map_err(|e| crate::command::coded(tauguard::exit::IO, e.to_string()))?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    if let Some(code) = crate::guard::interrupted(&stop).filter(|_| outcome.ok()) {
        return Ok(code);
    }
    Ok(if !outcome.ok() {
        outcome.exit_code()
    } else if !lost.is_empty() || (a.check && !s.passes()) {
        tauguard::exit::VERDICT_FAILED
    } else {
        tauguard::exit::OK
    })
}
