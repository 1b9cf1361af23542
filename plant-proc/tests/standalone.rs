//! `tauguard-plant`, the standalone binary, is the plant process: against
//! the controller process's code it runs a lockstep run whose samples are
//! the in-process engine's, bit for bit.

#[path = "../../tests/util.rs"]
mod util;

use std::process::{Command, ExitCode, Stdio};
use std::time::Duration;

use tauguard::transport::RunId;
use util::*;

#[test]
fn the_standalone_plant_binary_runs_the_plant_process() {
    let _g = process_lock();
    let dir = fresh_dir("standalone-plant");
    let scn = scenario_variant(&dir, "samg1", "sp", &[("duration = 5.0", "duration = 0.5")]);
    let run = RunId::fresh("standalone-plant");
    let out = dir.join("run");
    let mut plant = Command::new(env!("CARGO_BIN_EXE_tauguard-plant"))
        .args([
            "--scenario",
            scn.to_str().unwrap(),
            "--run-id",
            run.as_str(),
        ])
        .args(["--out", out.to_str().unwrap(), "--mode", "lockstep"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let args = controller_proc::Args {
        scenario: scn.clone(),
        run_id: run.as_str().to_string(),
        out: out.clone(),
        mode: tauguard::Mode::Lockstep,
        connect_timeout: 10.0,
        peer_timeout: 2.0,
    };
    let controller = std::thread::spawn(move || controller_proc::main_with(args));
    let st = wait_with_watchdog(&mut plant, Duration::from_secs(60), "tauguard-plant");
    assert!(st.success(), "{}", stderr_text(&mut plant));
    assert!(controller.join().unwrap() == ExitCode::SUCCESS);
    let p = json(&out.join("plant.json"));
    assert_eq!(p["plant"]["pid"].as_u64(), Some(plant.id() as u64));
    assert_eq!(p["ending"]["ended"], "completed");
    let s = tauguard::Scenario::load(&scn).unwrap();
    let engine = tauguard::engine::run_in_process(&s, |_| {});
    assert!(
        std::fs::read_to_string(out.join("samples.csv")).unwrap()
            == tauguard::rows::csv(engine.records().samples.iter().copied()),
        "tauguard-plant's samples are not the engine's"
    );
}
