//! The hardware swap: the example driver (an emulated DC motor, built only
//! on the public contract) runs against the unchanged controller process,
//! and the monitor measures it as it measures the built-in plant.

use std::time::Duration;

use crate::util::*;

fn run(mode: &str) -> (serde_json::Value, std::path::PathBuf) {
    let dir = fresh_dir(&format!("driver-{mode}"));
    let scn = scenario_variant(
        &dir,
        "dc-motor",
        "dc",
        &[("duration = 2.0", "duration = 1.0")],
    );
    let out = dir.join("run");
    let o = run_tauguard(
        &[
            "run",
            scn.to_str().unwrap(),
            "--mode",
            mode,
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(90),
    );
    assert_code(&o, 0);
    (json(&out.join("summary.json")), out)
}

#[test]
fn the_example_driver_runs_in_lockstep_against_the_unchanged_controller() {
    let _g = process_lock();
    let (s, out) = run("lockstep");
    assert_eq!(s["complete"], true);
    assert_eq!(s["mode"], "lockstep");
    // The driver wrote its own rows: the observer's streamed copy is gone.
    assert_eq!(s["observer"]["judged"], false);
    assert!(!out.join(tauguard::launch::OBSERVED_ROWS).exists());
    // It is the driver that ran, not the built-in plant.
    let log = std::fs::read_to_string(out.join("plant.log")).unwrap_or_default();
    assert!(!log.contains("tauguard-plant"), "{log}");
    let pid = s["processes"]["plant"]["pid"].as_u64().unwrap();
    assert_eq!(s["plant"]["pid"].as_u64(), Some(pid));
    assert_eq!(s["samples"].as_u64(), Some(500), "1 s at tau = 2 ms");
    assert_eq!(s["controller"]["samples"], s["samples"]);
    // The encoder quantizes the speed: the sampled x_k are multiples of 1e-3 rad/s.
    let recs = read_samples(&out.join("samples.csv")).unwrap();
    assert!(
        recs.iter()
            .all(|r| ((r.x / 1e-3).round() * 1e-3 - r.x).abs() < 1e-9),
        "encoder resolution"
    );
    // The PWM latency shows in the holds: every command takes effect 20 ticks late.
    assert_eq!(
        s["timing"]["delay_ns"]["p50"].as_u64().map(|v| v / 1000),
        Some(20)
    );
    assert!(
        s["verdict_line"].as_str().unwrap().contains("Div 4"),
        "{}",
        s["verdict_line"]
    );
    assert!(out.join("x.svg").exists());
}

#[test]
fn the_example_driver_runs_in_realtime_and_the_monitor_measures_it() {
    let _g = process_lock();
    let (s, out) = run("realtime");
    assert_eq!(s["complete"], true);
    let m = &s["timing"];
    // Every applied command's hold, and the initial one, is counted (how
    // many a loaded VM lets through in a second is not asserted).
    let t = Csv::read(&out.join("timing.csv"));
    let applied = t.rows_where("status", "applied").len() as u64;
    assert!(applied > 0);
    let tau_star_steps = s["tau_star"].as_f64().unwrap() / 1e-6;
    let final_over = t
        .rows_where("status", "final")
        .iter()
        .filter(|r| t.get::<f64>(r, "hold_steps") > tau_star_steps)
        .count() as u64;
    assert_eq!(
        m["counts"]["holds"].as_u64(),
        Some(applied + 1 + final_over),
        "the applied holds, the initial one and a last one that broke the premise"
    );
    // sample-to-actuation includes the PWM stage's 20 us
    assert!(
        m["delay_ns"]["p50"].as_u64().unwrap() >= 20_000,
        "{}",
        m["delay_ns"]
    );
    for tag in ["hold_ns", "delay_ns", "transport_ns", "step_cost_ns"] {
        let h = read_hlog(&out.join("plant.hlog")).unwrap();
        assert!(h.iter().any(|(t, h)| t == tag && !h.is_empty()), "{tag}");
    }
    // The verdict is the one its counts give (a VM stall may break the
    // premise: that shows as HELD, BUT... or VIOLATED (assumption broken)),
    // and the motor obeys its declared bounds: never a model error.
    assert_realtime_verdict_agrees(&out, &s);
    assert_eq!(
        s["excursion_classes"]["model_error"], 0,
        "{}",
        s["verdict_line"]
    );
    let o = run_tauguard(
        &["report", out.to_str().unwrap(), "--plot"],
        Duration::from_secs(60),
    );
    assert_code(&o, 0);
    assert!(out.join("hold-histogram.svg").exists());
}
