//! A vector plant through the real processes: the DC motor position loop
//! (examples/motor-position, x = (angle, speed), sigma = lambda angle +
//! speed) as a PlantModel behind the unchanged controller. The monitor
//! watches sigma at every plant step; a load beyond the declared bound
//! drives sigma out of Div 4 with the timing inside the theorem: the plant
//! broke its declared bounds, a model error.

use std::path::{Path, PathBuf};
use std::time::Duration;

use crate::util::*;

fn run(
    dir: &Path,
    name: &str,
    mode: &str,
    replace: &[(&str, &str)],
) -> (serde_json::Value, PathBuf) {
    let mut r = vec![("duration = 2.0", "duration = 1.0")];
    r.extend_from_slice(replace);
    let scn = scenario_variant(dir, "motor-position", name, &r);
    let out = dir.join(format!("{name}-{mode}"));
    let o = run_tauguard(
        &[
            "run",
            scn.to_str().unwrap(),
            "--mode",
            mode,
            "--out",
            out.to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(120),
    );
    assert_code(&o, 0);
    (json(&out.join("summary.json")), out)
}

#[test]
fn the_vector_plant_runs_in_lockstep_and_keeps_its_sliding_variable_in_div_4() {
    let _g = process_lock();
    let dir = fresh_dir("vector-lockstep");
    let (s, out) = run(&dir, "mp", "lockstep", &[]);
    assert_eq!(s["complete"], true);
    assert_eq!(s["samples"].as_u64(), Some(500));
    assert_eq!(s["verdict"]["kind"], "held", "{}", s["verdict_line"]);
    assert_eq!(s["observer"]["agrees"], true);
    // The sampled x_k is sigma = 0.26 angle + speed, from the device's own
    // initial state (angle 0.2, speed 0): 0.052 at k = 0.
    let recs = read_samples(&out.join("samples.csv")).unwrap();
    assert!((recs[0].x - 0.26 * 0.2).abs() < 1e-12, "{}", recs[0].x);
    // BFA of sigma: the controller regulates the sliding variable.
    assert!(recs.iter().all(|r| r.u == tauguard::control::bfa(r.x, 0.5)));
    // sigma moves with the load, watched at every step, and stays in Div 4.
    assert!(s["max_abs_x"].as_f64().unwrap() >= 0.052);
    assert!(s["max_abs_x"].as_f64().unwrap() < 0.8 / 1.8 * 0.5);
    assert!(recs.iter().any(|r| (r.x - recs[0].x).abs() > 0.01));
}

#[test]
fn a_load_beyond_the_declared_bound_is_a_model_error_of_the_vector_plant() {
    let _g = process_lock();
    let dir = fresh_dir("vector-model-error");
    // |T| = 0.2 N m: |delta| <= 4, five times the declared dbar = 0.8.
    let (s, out) = run(
        &dir,
        "heavy",
        "lockstep",
        &[("load_amplitude = 0.02", "load_amplitude = 0.2")],
    );
    assert_eq!(
        s["verdict"]["kind"], "violated_model_error",
        "{}",
        s["verdict_line"]
    );
    assert!(
        s["verdict"]["theorem"].is_null(),
        "the timing was inside the theorem"
    );
    let e = Csv::read(&out.join("excursions.csv"));
    assert!(!e.rows.is_empty());
    assert!(e
        .rows
        .iter()
        .all(|r| r[e.col("classification")] == "model_error"));
    // Div 4's bound is dbar/(1+dbar) eps = 0.8/1.8 * 0.5.
    let b4 = 0.8 / 1.8 * 0.5;
    assert!(s["max_abs_x"].as_f64().unwrap() > b4);
    assert_eq!(s["observer"]["agrees"], true);
}

#[test]
fn the_vector_plant_runs_in_realtime_and_the_monitor_measures_it() {
    let _g = process_lock();
    let dir = fresh_dir("vector-realtime");
    let (s, out) = run(&dir, "mp", "realtime", &[]);
    assert_eq!(s["complete"], true);
    assert!(s["timing"]["counts"]["holds"].as_u64().unwrap() > 0);
    assert_realtime_verdict_agrees(&out, &s);
    assert_eq!(
        s["excursion_classes"]["model_error"], 0,
        "{}",
        s["verdict_line"]
    );
}
