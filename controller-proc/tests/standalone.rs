//! `tauguard-controller`, the standalone binary, is the controller process:
//! against the plant process's code it runs a lockstep run whose samples
//! are the in-process engine's, bit for bit.

#[path = "../../tests/util.rs"]
mod util;

use std::process::{Command, ExitCode, Stdio};
use std::time::Duration;

use tauguard::transport::RunId;
use util::*;

#[test]
fn the_standalone_controller_binary_runs_the_controller_process() {
    let _g = process_lock();
    let dir = fresh_dir("standalone-controller");
    let scn = scenario_variant(&dir, "samg1", "sc", &[("duration = 5.0", "duration = 0.5")]);
    let run = RunId::fresh("standalone-controller");
    let out = dir.join("run");
    let mut controller = Command::new(env!("CARGO_BIN_EXE_tauguard-controller"))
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
    let args = plant_proc::Args {
        scenario: scn.clone(),
        run_id: run.as_str().to_string(),
        out: out.clone(),
        mode: tauguard::Mode::Lockstep,
        connect_timeout: 10.0,
        peer_timeout: 2.0,
    };
    let plant = std::thread::spawn(move || plant_proc::main_with(args));
    let st = wait_with_watchdog(
        &mut controller,
        Duration::from_secs(60),
        "tauguard-controller",
    );
    assert!(st.success(), "{}", stderr_text(&mut controller));
    assert!(plant.join().unwrap() == ExitCode::SUCCESS);
    let c = json(&out.join("controller.json"));
    assert_eq!(c["pid"].as_u64(), Some(controller.id() as u64));
    assert_eq!(c["completed"], true);
    let s = tauguard::Scenario::load(&scn).unwrap();
    let engine = tauguard::engine::run_in_process(&s, |_| {});
    assert_eq!(c["samples"].as_u64(), Some(engine.samples().len() as u64));
    assert!(
        std::fs::read_to_string(out.join("samples.csv")).unwrap()
            == tauguard::rows::csv(engine.records().samples.iter().copied()),
        "the run's samples are not the engine's"
    );
    // controller.csv: the law the binary evaluated on every sample
    let csv = Csv::read(&out.join("controller.csv"));
    for (r, e) in csv.rows.iter().zip(engine.samples().iter()) {
        assert_eq!(csv.get::<f64>(r, "u_k"), e.u);
    }
}
