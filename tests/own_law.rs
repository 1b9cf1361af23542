//! A user's own controller and plant in Rust, in process
//! (examples/own-law: a `Controller` and a `PlantModel` run by
//! `engine::run_custom`): the run folder is the engine's, the law the
//! user's, the bound held against the one the controller declared.

use std::time::Duration;

use crate::util::*;

#[test]
fn a_users_law_and_plant_run_in_process_against_their_declared_bound() {
    let _g = process_lock();
    let dir = fresh_dir("own-law");
    let exe = tauguard()
        .parent()
        .unwrap()
        .join("examples")
        .join("own-law");
    let mut child = std::process::Command::new(&exe)
        .args(["--out", dir.to_str().unwrap()])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}", exe.display()));
    let st = wait_with_watchdog(&mut child, Duration::from_secs(120), "own-law");
    assert!(st.success());
    let s = json(&dir.join("summary.json"));
    // The declared bound, not the paper's tau* (0.01/(1.5*5+1)^2 = 138 us).
    assert_eq!(s["tau_star"].as_f64(), Some(2e-4));
    assert_eq!(s["verdict"]["kind"], "held", "{}", s["verdict_line"]);
    // Every command is the user's law of the sampled state.
    let recs = read_samples(&dir.join("samples.csv")).unwrap();
    assert_eq!(recs.len(), 5000);
    assert!(recs
        .iter()
        .all(|r| r.u == -5.0 * (r.x / 0.004).clamp(-1.0, 1.0)));
    // The sweep: Div 4 kept up to some period, then lost for good; the
    // declared bound is on the safe side of it for this plant.
    let sweep = json(&dir.join("sweep.json"));
    let rows = sweep.as_array().unwrap();
    let kept: Vec<bool> = rows.iter().map(|r| r["div4_kept"] == true).collect();
    let first_lost = kept
        .iter()
        .position(|k| !k)
        .expect("a period that loses Div 4");
    assert!(
        first_lost > 0 && kept[first_lost..].iter().all(|k| !k),
        "{kept:?}"
    );
    assert!(rows[first_lost]["tau"].as_f64().unwrap() > 2e-4);
}
