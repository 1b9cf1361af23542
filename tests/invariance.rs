//! The invariance monitor watches every plant step, not only the samples:
//! an excursion that happens strictly between two samples is caught.

use std::time::Duration;

use crate::util::*;

/// A sine disturbance with exactly one period per sampling interval and a
/// negligible control: the state returns to `x0` at every `t_k` (inside Div 4)
/// but bulges above the Div 4 bound in the middle of every interval.
fn between_samples_scenario(dir: &std::path::Path) -> std::path::PathBuf {
    let tau = 1.38e-4f64;
    let omega = 2.0 * std::f64::consts::PI / tau;
    let amplitude = 1.0;
    let bound = 4.4 / 5.4 * 0.01; // dbar/(1+dbar) eps
    let x0 = bound - amplitude / omega; // the bulge peaks at x0 + 2A/w = bound + A/w
    let text = format!(
        r#"name = "between-samples"
duration = 0.05
[controller]
law = "linear"
eps = 0.01
c1 = 5.0
k = 1e-9
tau = {tau:e}
[plant]
x0 = {x0:e}
gain = {{ kind = "constant", g = 1.0 }}
disturbance = {{ kind = "sine", amplitude = {amplitude:e}, omega = {omega:e}, phase = 0.0 }}
[bounds]
dbar = 4.4
"#
    );
    let p = dir.join("between.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn an_excursion_strictly_between_samples_is_caught() {
    let _g = process_lock();
    let dir = fresh_dir("between");
    let scn = between_samples_scenario(&dir);
    for (mode, sub) in [("sim", "sim"), ("lockstep", "lockstep")] {
        let out_dir = dir.join(sub);
        let args: Vec<&str> = if mode == "sim" {
            vec![
                "sim",
                scn.to_str().unwrap(),
                "--out",
                out_dir.to_str().unwrap(),
                "--no-plot",
            ]
        } else {
            vec![
                "run",
                scn.to_str().unwrap(),
                "--mode",
                "lockstep",
                "--out",
                out_dir.to_str().unwrap(),
                "--no-plot",
            ]
        };
        let out = run_tauguard(&args, Duration::from_secs(60));
        assert_code(&out, 0);
        let s = json(&out_dir.join("summary.json"));
        let bound = s["final_set_bound"].as_f64().unwrap();
        // No sample shows it: every x_k is in Div 4 ...
        let recs = read_samples(&out_dir.join("samples.csv")).unwrap();
        assert!(recs.len() > 300);
        assert!(
            recs.iter().all(|r| r.x.abs() < bound),
            "{mode}: a sample is outside Div 4"
        );
        let text = std::fs::read_to_string(out_dir.join("samples.csv")).unwrap();
        assert!(text
            .lines()
            .skip(1)
            .all(|l| l.split(',').nth(4) == Some("4")));
        // ... but the per-step watch saw the state leave Div 4 in between.
        assert!(
            s["max_abs_x"].as_f64().unwrap() > bound,
            "{mode}: {}",
            s["max_abs_x"]
        );
        assert_eq!(s["left_final_set_after_entry"], true, "{mode}");
        let n = s["excursions"]["final_set"].as_u64().unwrap();
        assert!(
            n as usize >= recs.len() - 2,
            "{mode}: one excursion per interval, got {n}"
        );
        assert_eq!(
            s["excursions"]["div34"], 0,
            "{mode}: it stays in Div 3 u Div 4"
        );
    }
}
