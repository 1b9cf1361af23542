//! One conformance suite over every device tauguard's plant loop runs: the
//! built-in simulated plant, the dc-motor driver (Sensor + Actuator of its
//! own) and the vector motor-position model (a PlantModel). Each gets the
//! same faults in lockstep and must give the same accounts: every fault
//! injected recorded and counted, the delays measured to the step, the
//! drops as held commands, whole records, and tauguard's observer of the
//! wire agreeing with the loop. Device errors of every kind are
//! tests/hardware.rs (the failing driver); the watchdog on a frozen
//! controller is tests/reliability.rs.

use std::path::Path;
use std::time::Duration;

use crate::util::*;

/// (name, base scenario, its duration line, the plant command if not built in).
const DEVICES: [(&str, &str, &str, Option<&str>); 3] = [
    ("sim", "samg1", "duration = 5.0", None),
    (
        "dc-motor",
        "dc-motor",
        "duration = 2.0",
        Some("dc-motor-driver"),
    ),
    (
        "motor-position",
        "motor-position",
        "duration = 2.0",
        Some("motor-position"),
    ),
];

fn faulted(dir: &Path, base: &str, duration: &str) -> std::path::PathBuf {
    let scn = scenario_variant(dir, base, "conf", &[(duration, "duration = 0.4")]);
    let mut text = std::fs::read_to_string(&scn).unwrap();
    assert!(!text.contains("[faults]"), "{base} has faults of its own");
    text += "\n[faults]\nseed = 7\ndelay = { every = 7, by = 0.3 }\ndrop = { every = 11 }\n";
    std::fs::write(&scn, text).unwrap();
    scn
}

#[test]
fn every_device_gives_the_same_accounts_of_the_same_faults() {
    let _g = process_lock();
    for (name, base, duration, cmd) in DEVICES {
        let dir = fresh_dir(&format!("conformance-{name}"));
        let scn = faulted(&dir, base, duration);
        let out = dir.join("run");
        let mut args = vec![
            "run",
            scn.to_str().unwrap(),
            "--mode",
            "lockstep",
            "--out",
            out.to_str().unwrap(),
            "--no-plot",
        ];
        if let Some(c) = cmd {
            args.extend(["--plant-command", c]);
        }
        let o = run_tauguard(&args, Duration::from_secs(120));
        assert_code(&o, 0);
        let s = json(&out.join("summary.json"));
        assert_eq!(s["complete"], true, "{name}");
        // It was the device that ran.
        if cmd.is_some() {
            let log = std::fs::read_to_string(out.join("plant.log")).unwrap_or_default();
            assert!(!log.contains("tauguard-plant"), "{name}: {log}");
        }
        // Every fault injected is a row of faults.csv and a count.
        let f = Csv::read(&out.join("faults.csv"));
        let injected = s["commands"]["faults_injected"].as_u64().unwrap();
        assert!(injected > 0, "{name}");
        assert_eq!(f.rows.len() as u64, injected, "{name}");
        let drops = f.rows_where("drop", "true").len() as u64;
        assert!(drops > 0, "{name}");
        assert_eq!(
            s["commands"]["dropped_by_faults"].as_u64(),
            Some(drops),
            "{name}"
        );
        // Each delayed command took effect exactly its delay after its
        // sample (on top of the device's own actuation latency, the same
        // for every command of the run).
        let t = Csv::read(&out.join("timing.csv"));
        let base_delay = t
            .rows_where("status", "applied")
            .iter()
            .map(|r| t.get::<u64>(r, "delay_steps"))
            .min()
            .unwrap();
        for r in f.rows.iter().filter(|r| r[f.col("drop")] == "false") {
            let k: u64 = f.get(r, "k");
            let want: u64 = f.get(r, "delay_steps");
            let row = t
                .rows
                .iter()
                .find(|x| t.get::<u64>(x, "k") == k && x[t.col("status")] != "superseded")
                .unwrap_or_else(|| panic!("{name}: k = {k} has no timing row"));
            assert_eq!(
                t.get::<u64>(row, "delay_steps"),
                base_delay + want,
                "{name}: k = {k}"
            );
        }
        // A dropped k never took effect.
        for r in f.rows_where("drop", "true") {
            let k: u64 = f.get(r, "k");
            assert!(
                !t.rows.iter().any(|x| t.get::<u64>(x, "k") == k),
                "{name}: dropped k = {k} took effect"
            );
        }
        assert_eq!(s["observer"]["agrees"], true, "{name}: {}", s["observer"]);
        assert_csvs_end_at_a_row_boundary(&out);
        read_samples(&out.join("samples.csv")).expect("samples.csv parses");
    }
}
