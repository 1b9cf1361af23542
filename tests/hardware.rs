//! docs/HARDWARE.md's contract through the real processes: a device error
//! of each kind ends the run with exit 9 and whole records, a driver named
//! by `--plant-command` or `[driver]` (with its args) is what runs, the
//! services carry the documented settings, a peer with another layout is a
//! layout error, and the lockstep plant waits 0.5 s for `CMD_FINAL`.

use std::path::{Path, PathBuf};
use std::time::Duration;

use iceoryx2::prelude::*;
use tauguard::transport::{ControlCommand, PlantState, RunId};

use crate::fake;
use crate::util::*;

/// How the failing driver is named.
enum Named {
    /// `--plant-command failing-driver --plant-arg=...`.
    PlantCommand,
    /// `[driver] command = "failing-driver"`, `args = [...]`.
    DriverTable,
}

/// Launch a run whose plant side is examples/failing-driver failing with
/// `kind` in `op` from tick 20000 on; returns the launcher's output.
fn failing_run(
    dir: &Path,
    base: &str,
    kind: &str,
    op: &str,
    named: Named,
    mode: &str,
) -> (std::process::Output, PathBuf) {
    let duration = match base {
        "samg1" => "duration = 5.0",
        _ => "duration = 2.0",
    };
    let scn = scenario_variant(dir, base, "fail", &[(duration, "duration = 0.3")]);
    // The disconnected driver lingers 300 ms before it exits: its
    // controller notices first, and must still not be blamed.
    let linger = if kind == "disconnected" { 300 } else { 0 };
    let fault = [
        format!("--fail-kind={kind}"),
        format!("--fail-in={op}"),
        format!("--linger-ms={linger}"),
    ];
    let mut text = std::fs::read_to_string(&scn).unwrap();
    if let Named::DriverTable = named {
        assert!(!text.contains("[driver]"));
        text += &format!(
            "\n[driver]\ncommand = \"failing-driver\"\nargs = [\"{}\", \"{}\", \"{}\"]\n",
            fault[0], fault[1], fault[2]
        );
    }
    std::fs::write(&scn, text).unwrap();
    let run = dir.join("run");
    let mut args = vec![
        "run".to_string(),
        scn.to_str().unwrap().to_string(),
        "--mode".into(),
        mode.into(),
        "--out".into(),
        run.to_str().unwrap().to_string(),
        "--no-plot".into(),
    ];
    if let Named::PlantCommand = named {
        args.push("--plant-command".into());
        args.push("failing-driver".into());
        for f in &fault {
            args.push(format!("--plant-arg={f}"));
        }
    }
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    (run_tauguard(&args, Duration::from_secs(60)), run)
}

/// The run ended with exit 9 on the plant's device error, the controller
/// noticed by itself, and the records are whole.
fn ended_by_the_device(out: &std::process::Output, run: &Path, kind: &str, op: &str) {
    assert_code(out, 9);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("first to fail: plant"), "{err}");
    let s = json(&run.join("summary.json"));
    assert_eq!(s["complete"], false);
    assert_eq!(s["processes"]["plant"]["code"], 9);
    assert_eq!(
        s["processes"]["controller"]["code"], 3,
        "{}",
        s["processes"]
    );
    assert_eq!(s["processes"]["controller"]["killed_by_launcher"], false);
    let p = json(&run.join("plant.json"));
    assert_eq!(p["ending"]["ended"], "failed");
    let f = p["ending"]["failure"].as_str().unwrap();
    assert!(
        f.contains("plant device (")
            && f.contains(&format!("injected {kind} fault in {op}"))
            && f.contains("exit 9"),
        "{f}"
    );
    // The driver ran, not the built-in plant.
    let log = std::fs::read_to_string(run.join("plant.log")).unwrap();
    assert!(log.contains("failing-driver: error"), "{log}");
    assert_csvs_end_at_a_row_boundary(run);
    read_trajectory(&run.join("trajectory.csv")).unwrap();
}

#[test]
fn a_device_error_of_each_kind_ends_a_lockstep_run_with_exit_9_and_whole_records() {
    let _g = process_lock();
    let base = fresh_dir("device-error");
    for (kind, debug, op, named, scn, spp) in [
        (
            "timeout",
            "Timeout",
            "read",
            Named::PlantCommand,
            "samg1",
            138,
        ),
        (
            "out-of-range",
            "OutOfRange",
            "write",
            Named::DriverTable,
            "samg1",
            138,
        ),
        (
            "disconnected",
            "Disconnected",
            "read",
            Named::DriverTable,
            "samg1",
            138,
        ),
        // --plant-command overrides the scenario's own [driver].
        (
            "other",
            "Other",
            "write",
            Named::PlantCommand,
            "dc-motor",
            2000,
        ),
    ] {
        let dir = base.join(kind);
        std::fs::create_dir_all(&dir).unwrap();
        let (out, run) = failing_run(&dir, scn, kind, op, named, "lockstep");
        ended_by_the_device(&out, &run, debug, op);
        // Every command applied up to the failure: a read fails inside the
        // hold of sample (20000-1)/spp, whose command is in force and
        // recorded, cut by the failure; a write fails at the first sample
        // at or after 20000, whose command never took effect.
        let want = if op == "read" {
            (20_000 - 1) / spp + 1
        } else {
            20_000u64.div_ceil(spp)
        };
        let recs = read_samples(&run.join("samples.csv")).unwrap();
        assert_eq!(recs.len() as u64, want, "{kind}");
        assert!(recs.iter().enumerate().all(|(i, r)| r.k == i as u64));
    }
}

#[test]
fn a_device_error_ends_a_realtime_run_with_exit_9_and_whole_records() {
    let _g = process_lock();
    let dir = fresh_dir("device-error-rt");
    let (out, run) = failing_run(
        &dir,
        "samg1",
        "timeout",
        "read",
        Named::PlantCommand,
        "realtime",
    );
    ended_by_the_device(&out, &run, "Timeout", "read");
    let s = json(&run.join("summary.json"));
    // Step 19999 read step 20000 and failed: the loop stopped there.
    assert_eq!(s["plant_steps"], 19_999);
    let t = Csv::read(&run.join("timing.csv"));
    let samples = read_samples(&run.join("samples.csv")).unwrap();
    assert_eq!(
        samples.len(),
        t.rows_where("status", "applied").len() + t.rows_where("status", "final").len()
    );
    assert!(!read_hlog(&run.join("plant.hlog")).unwrap().is_empty());
}

/// A `tauguard plant` of run `run` waiting for its controller (it holds the
/// run's services meanwhile).
fn waiting_plant(dir: &Path, run: &RunId) -> std::process::Child {
    let scn = scenario_variant(dir, "samg1", "svc", &[]);
    let child = spawn_tauguard(&[
        "plant",
        "--scenario",
        scn.to_str().unwrap(),
        "--run-id",
        run.as_str(),
        "--out",
        dir.join("p").to_str().unwrap(),
        "--connect-timeout",
        "20",
    ]);
    let pid = child.id();
    wait_until(Duration::from_secs(10), "the plant's node", || {
        iceoryx2_nodes().iter().any(|(_, p)| *p == pid)
    });
    // Its node is up; its services follow within microseconds.
    std::thread::sleep(Duration::from_millis(100));
    child
}

fn node() -> Node<ipc::Service> {
    tauguard::transport::quiet_logs();
    NodeBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .expect("a node of the test")
}

#[test]
fn the_services_carry_the_documented_settings() {
    let _g = process_lock();
    let dir = fresh_dir("services");
    let run = RunId::fresh("services");
    let mut plant = waiting_plant(&dir, &run);
    let node = node();
    // Opened without requirements: what the plant created, as it is.
    let name = |c: &str| ServiceName::new(&run.service_name(c)).unwrap();
    let state = node
        .service_builder(&name("state"))
        .publish_subscribe::<PlantState>()
        .open()
        .expect("the state service, type tauguard::PlantState");
    let command = node
        .service_builder(&name("command"))
        .publish_subscribe::<ControlCommand>()
        .open()
        .expect("the command service, type tauguard::ControlCommand");
    for (what, c, buffer) in [
        ("state", state.static_config(), 1),
        ("command", command.static_config(), 4096),
    ] {
        assert_eq!(
            (
                c.history_size(),
                c.subscriber_max_buffer_size(),
                c.subscriber_max_borrowed_samples(),
                c.max_publishers(),
                c.max_subscribers(),
                c.max_nodes(),
                c.has_safe_overflow()
            ),
            (1, buffer, 2, 1, 4, 8, true),
            "{what}: (history, buffer, borrowed, publishers, subscribers, nodes, safe overflow)"
        );
    }
    signal(plant.id() as u64, nix::sys::signal::Signal::SIGTERM);
    let st = wait_with_watchdog(&mut plant, Duration::from_secs(10), "plant");
    assert_eq!(st.code(), Some(130), "{}", stderr_text(&mut plant));
}

/// A plant state of another layout under the same type name: what a peer
/// built from another version of the messages would create.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("tauguard::PlantState")]
struct OtherPlantState {
    layout_version: u32,
    flags: u32,
    x: f64,
}

#[test]
fn a_peer_with_another_message_type_is_a_layout_error() {
    let _g = process_lock();
    let dir = fresh_dir("incompatible-types");
    let run = RunId::fresh("types");
    let node = node();
    let _other = node
        .service_builder(&ServiceName::new(&run.service_name("state")).unwrap())
        .publish_subscribe::<OtherPlantState>()
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(2)
        .max_publishers(1)
        .max_subscribers(4)
        .max_nodes(8)
        .enable_safe_overflow(true)
        .create()
        .unwrap();
    let scn = scenario_variant(&dir, "samg1", "t", &[]);
    let out = run_tauguard(
        &[
            "plant",
            "--scenario",
            scn.to_str().unwrap(),
            "--run-id",
            run.as_str(),
            "--out",
            dir.join("p").to_str().unwrap(),
        ],
        Duration::from_secs(30),
    );
    assert_code(&out, 6);
    let t = output_text(&out);
    assert!(
        t.contains("state service exists with a different message type or size")
            && t.contains("another message layout than v2"),
        "{t}"
    );
}

#[test]
fn the_lockstep_plant_waits_half_a_second_for_the_final_acknowledgement() {
    let _g = process_lock();
    let dir = fresh_dir("cmd-final");
    let scn = scenario_variant(&dir, "samg1", "f", &[("duration = 5.0", "duration = 0.01")]);
    let r = fake::lockstep_controller("cmd-final", &scn, false, |_, _| {});
    assert!(r.status.success(), "{}", r.stderr);
    let waited = r.after_final.unwrap();
    assert!(
        waited >= Duration::from_millis(490) && waited < Duration::from_secs(5),
        "the plant exited {waited:?} after its final state"
    );
    let p = json(&r.out.join("plant.json"));
    assert_eq!(p["ending"]["ended"], "completed");
    // With the acknowledgement the run completes the same way.
    let dir = fresh_dir("cmd-final-acked");
    let scn = scenario_variant(&dir, "samg1", "f", &[("duration = 5.0", "duration = 0.01")]);
    let r = fake::lockstep_controller("cmd-final-acked", &scn, true, |_, _| {});
    assert!(r.status.success(), "{}", r.stderr);
}
