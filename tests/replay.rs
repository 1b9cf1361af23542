//! Record and replay of timing: a realtime run's measured hold intervals,
//! replayed in lockstep, reproduce its recorded samples exactly.

use std::time::Duration;

use crate::util::*;

#[test]
fn replaying_a_realtime_run_reproduces_its_samples_bit_for_bit() {
    let _g = process_lock();
    let dir = fresh_dir("replay");
    let scn = scenario_variant(&dir, "samg1", "rp", &[("duration = 5.0", "duration = 1.0")]);
    let run = dir.join("run");
    let out = run_mode(&scn, "realtime", &run);
    assert_code(&out, 0);
    let rep = dir.join("replay");
    let out = run_tauguard(
        &[
            "replay",
            run.to_str().unwrap(),
            "--out",
            rep.to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(60),
    );
    assert_code(&out, 0);
    assert!(String::from_utf8_lossy(&out.stdout).contains("REPRODUCED"));
    // The files themselves are byte-identical, and so is what the per-step
    // watch saw.
    let a = std::fs::read(run.join("samples.csv")).unwrap();
    let b = std::fs::read(rep.join("samples.csv")).unwrap();
    assert!(a.len() > 1000 && a == b, "samples.csv differ");
    let (sa, sb) = (
        json(&run.join("summary.json")),
        json(&rep.join("summary.json")),
    );
    assert_eq!(sb["mode"], "replay");
    for k in [
        "max_abs_x",
        "max_abs_u",
        "samples",
        "plant_steps",
        "left_barrier",
        "left_final_set_after_entry",
        "excursions",
        "final_x",
        "first_entry_div34",
    ] {
        assert_eq!(sa[k], sb[k], "{k}");
    }
    // A tampered timing record no longer reproduces (the check can fail):
    // an applied command (not one a stall had superseded) takes effect 7
    // steps later, within its own hold, so the command before it holds 7
    // steps longer than recorded.
    let timing = std::fs::read_to_string(run.join("timing.csv")).unwrap();
    let mut lines: Vec<String> = timing.lines().map(str::to_string).collect();
    let i = (1..lines.len())
        .filter(|&i| {
            let f: Vec<&str> = lines[i].split(',').collect();
            f[1] == "applied" && f[4].parse::<u64>().unwrap() > 7
        })
        .nth(5)
        .expect("applied rows");
    let mut f: Vec<String> = lines[i].split(',').map(str::to_string).collect();
    f[3] = (f[3].parse::<u64>().unwrap() + 7).to_string(); // effect 7 steps later
    lines[i] = f.join(",");
    std::fs::write(run.join("timing.csv"), lines.join("\n") + "\n").unwrap();
    let out = run_tauguard(
        &[
            "replay",
            run.to_str().unwrap(),
            "--out",
            dir.join("r2").to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(60),
    );
    assert_code(&out, 1);
    assert!(String::from_utf8_lossy(&out.stdout).contains("DIFFERS"));
}
