//! Across hosts, on one machine: two network namespaces joined by a veth
//! pair stand for two hosts, each with its own iceoryx2 domain; the real
//! `tauguard plant` and `tauguard controller` run on them, unchanged, and two
//! `tauguard-bridge` processes carry the run between them over Zenoh (QUIC,
//! mutual TLS, certificates made here).

mod common;
mod input_bounds;

use std::time::{Duration, Instant};

use common::*;

/// Lockstep samg1 across the hosts gives the same samples.csv, byte for
/// byte, as `tauguard sim` of the same scenario, and every command crossed
/// in order, none missing.
#[test]
fn lockstep_samg1_across_hosts_is_bit_identical_to_sim() {
    let _lock = process_lock();
    let t0 = Instant::now();
    let tmp = fresh_dir("lockstep-scn");
    // 0.03 s of samg1 (218 samples): each sample is a round trip through
    // both bridges, tens of ms on this shared 2-core VM (0.1 s, 725
    // samples, held the test lock for 45 s at load 8); a few hundred
    // samples prove the bytes as well as thousands.
    let scn = scenario_variant(&tmp, "samg1", &[("duration = 5.0", "duration = 0.03")]);
    let spec = RunSpec {
        mode: "lockstep",
        scenario: scn.clone(),
        plant_bridge: vec![],
        controller_bridge: vec![],
        plant_peer_name: None,
        plant_clock_offset_s: 0,
    };
    let mut run = start("lockstep", &spec);
    let codes = run.wait(Duration::from_secs(120));
    let all_ok = [
        codes.plant,
        codes.controller,
        codes.plant_bridge,
        codes.controller_bridge,
    ]
    .iter()
    .all(|c| *c == Some(0));
    assert!(all_ok, "exit codes {codes:?}\n{}", run.logs());

    let sim = tmp.join("sim");
    let out = std::process::Command::new(tauguard())
        .arg("sim")
        .arg(&scn)
        .arg("--out")
        .arg(&sim)
        .arg("--no-plot")
        .output()
        .expect("tauguard sim");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let a = std::fs::read(sim.join("samples.csv")).expect("sim samples.csv");
    let b = std::fs::read(run.dir.join("p/samples.csv")).expect("bridged samples.csv");
    // 218 samples of at least 20 bytes a row.
    assert!(a.len() > 200 * 20, "sim wrote {} bytes only", a.len());
    assert!(a == b, "samples.csv across hosts differs from tauguard sim");
    // The plant host's folder reads back as the complete run it was, with
    // the plant's own provenance (no launcher gathered it).
    let plant = json(&run.dir.join("p/plant.json"));
    assert!(plant["provenance"].is_object(), "{}", plant["provenance"]);
    let report = std::process::Command::new(tauguard())
        .arg("report")
        .arg(run.dir.join("p"))
        .arg("--json")
        .output()
        .expect("tauguard report");
    assert!(
        report.status.success(),
        "{}",
        String::from_utf8_lossy(&report.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&report.stdout).expect("one JSON document");
    assert_eq!(r["complete"], true, "{}", r["verdict_line"]);
    assert!(
        !r["verdict_line"]
            .as_str()
            .unwrap()
            .starts_with("INCOMPLETE"),
        "{}",
        r["verdict_line"]
    );

    for side in ["plant", "controller"] {
        let r = json(&run.dir.join(format!("bridge-{side}.json")));
        assert_eq!(r["exit_code"], 0, "{side}: {r}");
        let c = &r["commands"];
        assert_eq!(c["missing"], 0, "{side}: {r}");
        assert_eq!(c["duplicates"], 0, "{side}: {r}");
        assert_eq!(c["out_of_order"], 0, "{side}: {r}");
    }
    let p = json(&run.dir.join("bridge-plant.json"));
    let c = json(&run.dir.join("bridge-controller.json"));
    // Every command the controller's bridge sent was delivered to the plant,
    // and every state the plant's bridge sent reached the controller.
    assert_eq!(c["commands"]["sent"], p["commands"]["delivered"]);
    assert_eq!(p["states"]["sent"], c["states"]["delivered"]);
    eprintln!("lockstep across hosts: {:.1} s", t0.elapsed().as_secs_f64());
}

/// The delay histogram of a plant's `plant.hlog`.
fn delay_histogram(dir: &std::path::Path) -> tauguard::histo::NsHistogram {
    let logs =
        tauguard::histo::read_interval_log(&dir.join("plant.hlog")).expect("read plant.hlog");
    logs.into_iter()
        .find(|(tag, _)| tag == "delay_ns")
        .map(|(_, h)| h)
        .expect("plant.hlog has a delay_ns histogram")
}

fn realtime_spec(dir: &std::path::Path, duration: &str, plant_bridge: &[&str]) -> RunSpec {
    RunSpec {
        mode: "realtime",
        scenario: scenario_variant(dir, "lvb-bfa", &[("duration = 5.0", duration)]),
        plant_bridge: plant_bridge.iter().map(|s| s.to_string()).collect(),
        controller_bridge: vec![],
        plant_peer_name: None,
        // The plant's host has a CLOCK_MONOTONIC 1000 s ahead of the
        // controller's: nothing may lean on the hosts sharing a clock.
        plant_clock_offset_s: 1000,
    }
}

fn all_zero(run: &Run, codes: Codes) {
    let ok = [
        codes.plant,
        codes.controller,
        codes.plant_bridge,
        codes.controller_bridge,
    ]
    .iter()
    .all(|c| *c == Some(0));
    assert!(ok, "exit codes {codes:?}\n{}", run.logs());
}

/// Realtime lvb-bfa across hosts whose clocks differ by 1000 s, with the
/// bridge's delay knob at 200 us: the run completes, every delay the plant
/// measured (in its own steps, h = 1 us) is at least the knob's, and the
/// delay histogram of plant.hlog shows it; the bridges estimated the clock
/// offset they needed for the controller's wake-up grid.
#[test]
fn realtime_lvb_bfa_across_hosts_measures_every_delay_above_the_knob() {
    let _lock = process_lock();
    let t0 = Instant::now();
    let tmp = fresh_dir("rt-knob-scn");
    let spec = realtime_spec(&tmp, "duration = 2.0", &["--delay-us", "200"]);
    let mut run = start("rt-knob", &spec);
    let codes = run.wait(Duration::from_secs(60));
    all_zero(&run, codes);

    let rows = timing(&run.dir.join("p/timing.csv"));
    let applied: Vec<&Timing> = rows
        .iter()
        .filter(|r| r.status == "applied" || r.status == "final")
        .collect();
    let p = json(&run.dir.join("p/plant.json"));
    let b = json(&run.dir.join("bridge-plant.json"));
    // Every command the controller's bridge sent reached the plant.
    let sent = json(&run.dir.join("bridge-controller.json"))["commands"]["sent"].clone();
    assert_eq!(b["commands"]["delivered"], sent, "{b}");
    assert!(
        applied.len() > 50,
        "{} commands applied\n{}",
        applied.len(),
        run.logs()
    );

    // At least the knob for every command, in plant steps and in wall-clock
    // time from the controller's publication to the plant's pick-up (the
    // controller's clock rebased by the bridge, within its error bound),
    // unless the plant itself stalled (a starved or stalled VM), which it
    // counts: its steps stop while the commands keep coming, and one read
    // right after the stall meets a clock reading from before it.
    let late = p["plant"]["costs"]["catch_up"]["late_steps"]
        .as_u64()
        .unwrap_or(0);
    let err = b["clock_error_max_ns"]
        .as_u64()
        .expect("a clock error bound");
    let short: Vec<_> = applied
        .iter()
        .filter(|r| r.delay_steps < 200 || r.transport_ns + err < 200_000)
        .collect();
    if late == 0 {
        assert!(
            short.is_empty(),
            "commands below the knob's 200 us: {short:?}"
        );
    } else {
        eprintln!(
            "the plant ran behind for {late} steps: {} of {} delays below the knob",
            short.len(),
            applied.len()
        );
    }
    let h = delay_histogram(&run.dir.join("p"));
    assert_eq!(
        h.len(),
        applied.len() as u64,
        "one delay per applied command"
    );
    // However the plant ran, the knob is in the bulk of the histogram.
    let p50 = h.percentiles().p50;
    assert!(
        p50 >= 200_000,
        "plant.hlog delay_ns median {p50} ns < 200 us"
    );
    if late == 0 {
        assert!(
            h.inner().min() >= 200_000,
            "plant.hlog delay_ns min {} ns < 200 us",
            h.inner().min()
        );
    }

    // The plant's host is 1000 s ahead: seen from it, the controller's
    // clock is 1000 s behind, within half the probe's round trip.
    let off = b["clock"]["offset_ns"].as_i64().expect("a clock offset");
    assert!(
        (off + 1_000_000_000_000).abs() < 20_000_000,
        "clock offset {off} ns, expected -1000 s"
    );
    assert_eq!(b["commands"]["missing"], 0, "{b}");
    eprintln!("realtime across hosts: {:.1} s", t0.elapsed().as_secs_f64());
}

/// A knob of several milliseconds: 5 ms on the controller's bridge (it
/// holds every state 5 ms before the controller sees it), against
/// lvb-bfa's tau = 6.2 ms and tau* = 6.9 ms. Every command computed from a
/// delayed state takes effect at least 5000 plant steps after its sample,
/// and the verdict names the input delay with the measured value.
#[test]
fn a_delay_knob_of_milliseconds_gives_a_verdict_naming_the_input_delay() {
    let _lock = process_lock();
    let tmp = fresh_dir("rt-slow-scn");
    let mut spec = realtime_spec(&tmp, "duration = 1.5", &[]);
    spec.controller_bridge = vec!["--delay-us".into(), "5000".into()];
    let mut run = start("rt-slow", &spec);
    let codes = run.wait(Duration::from_secs(60));
    all_zero(&run, codes);
    let rows = timing(&run.dir.join("p/timing.csv"));
    let p = json(&run.dir.join("p/plant.json"));
    // Sample 0 is the plant's state of step 0, which holds until the plant
    // starts 50 ms later: it is not old when the controller reads it at
    // step 0. Every later sample is, unless the plant ran behind the wall
    // clock (counted), when its steps lag.
    let late = p["plant"]["costs"]["catch_up"]["late_steps"]
        .as_u64()
        .unwrap_or(0);
    let short: Vec<_> = rows
        .iter()
        .filter(|r| (r.status == "applied" || r.status == "final") && r.k > 0)
        .filter(|r| r.delay_steps < 5000)
        .collect();
    let v = &p["verdict"];
    assert_ne!(v["kind"], "held", "{v}");
    assert!(
        v["timing_box"]["delay_max"].as_u64().unwrap_or(0) >= 5000,
        "{v}"
    );
    if late == 0 {
        // The plant kept time: every delay is the knob's or more, and the
        // first break of the premise the verdict names is the input delay.
        assert!(short.is_empty(), "delays below 5000 steps: {short:?}");
        assert_eq!(v["theorem"]["component"], "delay", "{v}");
        let line = v["line"].as_str().unwrap_or("");
        assert!(line.contains("input delay"), "{line}");
        if v["region_known"] == true && !v["verified_region"].is_null() {
            // Once a verified region exists for the scenario, leaving it
            // is named the same way.
            assert_eq!(v["verified_region"]["component"], "delay", "{v}");
        }
    } else {
        // Stalled, the plant's steps stop while the commands keep coming:
        // the stalls are counted, and the first break may be a hold.
        eprintln!(
            "the plant ran behind for {late} steps: {} delays below 5000 steps; verdict: {}",
            short.len(),
            v["line"]
        );
    }
}

/// Realtime samg1 (tau = 138 us, tau* = 138.4 us: no room for any delay)
/// across the hosts, no knob: the veth and the two bridges alone put every
/// command's delay far beyond what samg1's verified region allows, and the
/// monitor says so: the verdict is neither HELD nor HELD (verified), it
/// names the input delay, and its timing box carries the measured delay
/// (the largest in timing.csv, in plant steps of h = 1 us).
#[test]
fn realtime_samg1_across_hosts_leaves_the_verified_region_by_the_measured_delay() {
    let _lock = process_lock();
    let tmp = fresh_dir("rt-samg1-scn");
    let spec = RunSpec {
        mode: "realtime",
        scenario: scenario_variant(&tmp, "samg1", &[("duration = 5.0", "duration = 1.0")]),
        plant_bridge: vec![],
        controller_bridge: vec![],
        plant_peer_name: None,
        plant_clock_offset_s: 0,
    };
    let mut run = start("rt-samg1", &spec);
    let codes = run.wait(Duration::from_secs(60));
    all_zero(&run, codes);
    let rows = timing(&run.dir.join("p/timing.csv"));
    let measured = rows
        .iter()
        .filter(|r| r.status == "applied" || r.status == "final")
        .map(|r| r.delay_steps)
        .max()
        .expect("applied commands");
    let p = json(&run.dir.join("p/plant.json"));
    let v = &p["verdict"];
    let kind = v["kind"].as_str().unwrap_or("");
    assert!(kind != "held" && kind != "held_verified", "{v}");
    // A round trip through two bridges and two QUIC hops is no faster
    // than samg1's whole period.
    assert!(measured > 138, "largest measured delay {measured} steps");
    let boxed = v["timing_box"]["delay_max"].as_u64().unwrap_or(0);
    assert!(
        boxed >= measured,
        "box delay {boxed} < measured {measured}: {v}"
    );
    let line = v["line"].as_str().unwrap_or("");
    assert!(line.contains("input delay"), "{line}");
    assert_eq!(v["theorem"]["component"], "delay", "{v}");
    assert_eq!(v["region_known"], true, "{v}");
    assert!(
        !v["verified_region"].is_null(),
        "samg1 stayed inside its region: {v}"
    );
    eprintln!("samg1 across hosts: {line}");
}

/// Wait until the plant's bridge says both processes are up (the run is
/// bridging), up to `limit`.
fn wait_bridging(run: &Run, limit: Duration) {
    let start = Instant::now();
    let log = run.dir.join("bridge-plant.log");
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("are up: bridging")
    {
        assert!(start.elapsed() < limit, "never bridging\n{}", run.logs());
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The watchdog row of a plant's timing.csv and the effect step of the
/// command in force before it.
fn watchdog_engagement(rows: &[Timing]) -> (u64, u64) {
    let i = rows
        .iter()
        .position(|r| r.status == "watchdog")
        .expect("a watchdog row in timing.csv");
    let engaged = rows[i].state_step;
    // The command in force then: its row is written when its hold ends,
    // after the watchdog's.
    let last_effect = rows
        .iter()
        .filter(|r| (r.status == "applied" || r.status == "final") && r.effect_step < engaged)
        .map(|r| r.effect_step)
        .max()
        .expect("a command applied before the watchdog");
    (engaged, last_effect)
}

/// lvb-bfa: 10 periods of 6200 steps without a command engage the safe command.
const WATCHDOG_STEPS: u64 = 10 * 6200;

/// The link lost for longer than the bridges' --link-timeout (1.5 s): the
/// plant holds its safe command from exactly the watchdog's bound after the
/// last command, both bridges report the link lost (exit 10) and leave, the
/// plant and the controller see their peer leave (exit 3), and the plant's
/// records are complete up to its end.
#[test]
fn link_loss_puts_the_plant_in_its_safe_state_within_the_watchdog_bound() {
    let _lock = process_lock();
    let tmp = fresh_dir("loss-scn");
    let spec = realtime_spec(&tmp, "duration = 4.0", &[]);
    let mut run = start("loss", &spec);
    wait_bridging(&run, Duration::from_secs(30));
    std::thread::sleep(Duration::from_millis(800));
    run.hosts.set_link(false).expect("link down");
    let codes = run.wait(Duration::from_secs(30));
    run.hosts.set_link(true).expect("link up");
    assert_eq!(codes.plant_bridge, Some(10), "{codes:?}\n{}", run.logs());
    assert_eq!(
        codes.controller_bridge,
        Some(10),
        "{codes:?}\n{}",
        run.logs()
    );
    assert_eq!(codes.plant, Some(3), "{codes:?}\n{}", run.logs());
    assert_eq!(codes.controller, Some(3), "{codes:?}\n{}", run.logs());

    let rows = timing(&run.dir.join("p/timing.csv"));
    let (engaged, last_effect) = watchdog_engagement(&rows);
    assert_eq!(
        engaged - last_effect,
        WATCHDOG_STEPS,
        "safe command {} steps after the last command's effect",
        engaged - last_effect
    );
    let p = json(&run.dir.join("p/plant.json"));
    assert!(
        p["watchdog"]["engaged"].as_u64().unwrap_or(0) >= 1,
        "{}",
        p["watchdog"]
    );
    assert_eq!(
        p["watchdog"]["first_engaged_step"], engaged,
        "{}",
        p["watchdog"]
    );
    assert_eq!(p["ending"]["ended"], "failed", "{}", p["ending"]);
    // The records cover the run to its end: the safe period is in them.
    assert!(
        p["plant_steps"].as_u64().unwrap_or(0) > engaged,
        "{}",
        p["plant_steps"]
    );
    assert!(p["watchdog"]["steps_in_safe_state"].as_u64().unwrap_or(0) > 0);
    for side in ["plant", "controller"] {
        let b = json(&run.dir.join(format!("bridge-{side}.json")));
        assert_eq!(b["ending"], "link_lost", "{side}: {b}");
        assert!(
            b["link"]["longest_silence_ms"].as_f64().unwrap_or(0.0) >= 1500.0,
            "{b}"
        );
    }
}

/// A link lost (300 ms) for less than --link-timeout: the plant holds its safe
/// command within the watchdog's bound, the bridges resume when the link is
/// back (nothing lost: QUIC retransmits), the plant resumes on the next
/// command and the run completes.
#[test]
fn a_short_link_loss_engages_the_watchdog_and_the_run_resumes() {
    let _lock = process_lock();
    let tmp = fresh_dir("blip-scn");
    // QUIC backs off while the link is down: after a 300 ms outage it is
    // back within about 0.5 s; 3 s leaves room on a loaded VM.
    let mut spec = realtime_spec(&tmp, "duration = 3.0", &["--link-timeout", "3"]);
    spec.controller_bridge = vec!["--link-timeout".into(), "3".into()];
    let mut run = start("blip", &spec);
    wait_bridging(&run, Duration::from_secs(30));
    std::thread::sleep(Duration::from_millis(800));
    run.hosts.set_link(false).expect("link down");
    std::thread::sleep(Duration::from_millis(300));
    run.hosts.set_link(true).expect("link up");
    let codes = run.wait(Duration::from_secs(60));
    all_zero(&run, codes);
    let rows = timing(&run.dir.join("p/timing.csv"));
    let (engaged, last_effect) = watchdog_engagement(&rows);
    assert_eq!(engaged - last_effect, WATCHDOG_STEPS);
    let p = json(&run.dir.join("p/plant.json"));
    assert!(
        p["watchdog"]["resumed"].as_u64().unwrap_or(0) >= 1,
        "{}",
        p["watchdog"]
    );
    assert_eq!(p["ending"]["ended"], "completed");
    let b = json(&run.dir.join("bridge-plant.json"));
    assert_eq!(b["commands"]["missing"], 0, "{b}");
    assert!(b["link"]["silences"].as_u64().unwrap_or(0) >= 1, "{b}");
}

/// A `tauguard-bridge probe` running from the controller's host against
/// the plant's endpoint; [`Probe::report`] waits for it.
struct Probe {
    proc: Proc,
    name: String,
    out: std::path::PathBuf,
    log: std::path::PathBuf,
}

/// Start a probe with configuration `config`; it tries for `seconds`.
fn probe(run: &Run, config: &std::path::Path, name: &str, seconds: f64) -> Probe {
    let out = run.dir.join(format!("probe-{name}.json"));
    let log = run.dir.join(format!("probe-{name}.log"));
    let mut c = run.hosts.controller.command(bridge_bin());
    c.args([
        "probe",
        "--run-id",
        &run.id,
        "--seconds",
        &seconds.to_string(),
    ])
    .arg("--config")
    .arg(config)
    .arg("--connect")
    .arg(endpoint(&run.hosts))
    .arg("--report")
    .arg(&out);
    Probe {
        proc: Proc::spawn(c, &format!("probe {name}"), &log),
        name: name.to_string(),
        out,
        log,
    }
}

impl Probe {
    /// Wait for the probe; its report.
    fn report(mut self) -> serde_json::Value {
        let st = self.proc.wait(Duration::from_secs(60));
        assert!(
            st.success(),
            "probe {}: {st}\n{}",
            self.name,
            std::fs::read_to_string(&self.log).unwrap_or_default()
        );
        json(&self.out)
    }
}

/// Nobody else drives the rig. During a run, from the controller's host:
/// a peer with a certificate of another CA cannot even connect, so it
/// neither reads a state nor publishes a command; and even a peer holding
/// the controller's own certificate, which TLS admits and which reads the
/// states (the positive control: the probe works), cannot get a command
/// into the plant: the plant's bridge refuses what does not come from the
/// bridge it paired with.
#[test]
fn a_peer_without_the_right_certificate_can_neither_publish_commands_nor_read_states() {
    let _lock = process_lock();
    let tmp = fresh_dir("certs-scn");
    let mut spec = realtime_spec(&tmp, "duration = 15.0", &[]);
    spec.plant_clock_offset_s = 0;
    let mut run = start("certs", &spec);
    wait_bridging(&run, Duration::from_secs(30));
    let c = &run.certs;
    make_ca(c, "rogue");
    make_host_cert(
        c,
        "rogue",
        "controller",
        &run.hosts.controller.addr,
        "rogue",
        "run",
    );
    // Both at once, each for 5 s (a QUIC handshake on a loaded VM takes a
    // while), well inside the 15 s run: one after the other, the insider
    // once came on only as the run was ending and saw no state.
    let rogue = probe(&run, &c.join("rogue.toml"), "rogue", 5.0);
    let insider = probe(&run, &c.join("controller.toml"), "insider", 5.0);
    let (rogue, insider) = (rogue.report(), insider.report());
    let codes = run.wait(Duration::from_secs(60));
    all_zero(&run, codes);

    assert_eq!(
        rogue["peers_max"], 0,
        "another CA's certificate connected: {rogue}"
    );
    assert_eq!(rogue["states_received"], 0, "{rogue}");
    assert_eq!(rogue["statuses_received"], 0, "{rogue}");
    assert!(
        rogue["commands_published"].as_u64().unwrap_or(0) > 0,
        "{rogue}"
    );
    assert!(insider["peers_max"].as_u64().unwrap_or(0) >= 1, "{insider}");
    assert!(
        insider["states_received"].as_u64().unwrap_or(0) > 0,
        "{insider}"
    );
    assert!(
        insider["commands_published"].as_u64().unwrap_or(0) > 0,
        "{insider}"
    );
    let b = json(&run.dir.join("bridge-plant.json"));
    assert!(b["refused"]["session"].as_u64().unwrap_or(0) > 0, "{b}");
    // No forged command reached the plant: every command it got is one the
    // controller's bridge sent, none carries the forged k or value.
    let forged = tauguard_bridge::probe::FORGED_U.to_string();
    let samples = std::fs::read_to_string(run.dir.join("p/samples.csv")).expect("samples.csv");
    assert!(!samples.contains(&forged), "a forged command was applied");
    let rows = timing(&run.dir.join("p/timing.csv"));
    assert!(
        rows.iter().all(|r| r.k < 1_000_000),
        "a forged k in timing.csv"
    );
    let delivered = b["commands"]["delivered"].as_u64().unwrap_or(0);
    let sent = json(&run.dir.join("bridge-controller.json"))["commands"]["sent"]
        .as_u64()
        .unwrap_or(0);
    assert_eq!(
        delivered, sent,
        "the plant got other commands than the controller's"
    );
}

/// With `peer_name = "controller"` in the plant's configuration (Zenoh's
/// access control on the certificate's common name), a peer holding a
/// certificate of the run's own CA under another name connects but reads
/// no state, while the run's controller bridge works as before.
#[test]
fn a_named_peer_config_keeps_other_holders_of_the_run_s_ca_from_reading_states() {
    let _lock = process_lock();
    let tmp = fresh_dir("named-scn");
    let mut spec = realtime_spec(&tmp, "duration = 5.0", &[]);
    spec.plant_clock_offset_s = 0;
    spec.plant_peer_name = Some("controller".into());
    let mut run = start("named", &spec);
    wait_bridging(&run, Duration::from_secs(30));
    let c = &run.certs;
    make_host_cert(
        c,
        "stranger",
        "stranger",
        &run.hosts.controller.addr,
        "run",
        "run",
    );
    let stranger = probe(&run, &c.join("stranger.toml"), "stranger", 3.0).report();
    let codes = run.wait(Duration::from_secs(60));
    all_zero(&run, codes);
    assert_eq!(
        stranger["states_received"], 0,
        "a stranger read states: {stranger}"
    );
    assert_eq!(stranger["statuses_received"], 0, "{stranger}");
    let p = json(&run.dir.join("bridge-plant.json"));
    let k = json(&run.dir.join("bridge-controller.json"));
    assert!(k["states"]["delivered"].as_u64().unwrap_or(0) > 100, "{k}");
    assert_eq!(k["commands"]["sent"], p["commands"]["delivered"], "{p}");
}

/// A bridge that dies (SIGKILL) mid-run is reported: its process sees a
/// dead peer and exits 3 with complete records; the other bridge sees the
/// link go silent and ends (exit 10), so the other process exits 3 too.
#[test]
fn a_bridge_that_dies_is_reported_and_both_processes_end_with_their_records() {
    let _lock = process_lock();
    let tmp = fresh_dir("deadbridge-scn");
    let mut spec = realtime_spec(&tmp, "duration = 4.0", &[]);
    spec.plant_clock_offset_s = 0;
    let mut run = start("deadbridge", &spec);
    wait_bridging(&run, Duration::from_secs(30));
    std::thread::sleep(Duration::from_millis(600));
    run.plant_bridge.kill();
    let codes = run.wait(Duration::from_secs(30));
    assert_eq!(codes.plant, Some(3), "{codes:?}\n{}", run.logs());
    assert_eq!(
        codes.controller_bridge,
        Some(10),
        "{codes:?}\n{}",
        run.logs()
    );
    assert_eq!(codes.controller, Some(3), "{codes:?}\n{}", run.logs());
    let p = json(&run.dir.join("p/plant.json"));
    assert_eq!(p["ending"]["ended"], "failed", "{}", p["ending"]);
    // Complete records: every sample the report counts is a row of
    // samples.csv (how many there are in 600 ms is the machine's speed:
    // 24 at load 8, where this once asked for more than 50).
    let samples = p["samples"].as_u64().unwrap_or(0);
    assert!(samples > 0, "{}", p["samples"]);
    let rows = std::fs::read_to_string(run.dir.join("p/samples.csv"))
        .expect("samples.csv")
        .lines()
        .count() as u64;
    assert_eq!(rows, samples + 1, "samples.csv rows (with its header)");
    let log = std::fs::read_to_string(run.dir.join("plant.log")).unwrap_or_default();
    assert!(
        log.contains("died"),
        "the plant did not report a dead peer: {log}"
    );
    assert!(run.dir.join("c/controller.json").exists());
}

/// A process that dies mid-run (the controller, SIGKILL): its bridge says
/// so and exits 3, the plant's bridge lets the plant go and exits 11, and
/// the plant ends as when its controller dies on one host (exit 3).
#[test]
fn a_process_that_dies_on_one_host_ends_the_run_on_the_other() {
    let _lock = process_lock();
    let tmp = fresh_dir("deadctl-scn");
    let mut spec = realtime_spec(&tmp, "duration = 4.0", &[]);
    spec.plant_clock_offset_s = 0;
    let mut run = start("deadctl", &spec);
    wait_bridging(&run, Duration::from_secs(30));
    std::thread::sleep(Duration::from_millis(600));
    run.controller.kill();
    let codes = run.wait(Duration::from_secs(30));
    assert_eq!(
        codes.controller_bridge,
        Some(3),
        "{codes:?}\n{}",
        run.logs()
    );
    assert_eq!(codes.plant_bridge, Some(11), "{codes:?}\n{}", run.logs());
    assert_eq!(codes.plant, Some(3), "{codes:?}\n{}", run.logs());
    let p = json(&run.dir.join("p/plant.json"));
    assert_eq!(p["ending"]["ended"], "failed", "{}", p["ending"]);
    let b = json(&run.dir.join("bridge-plant.json"));
    assert_eq!(b["remote_ending"], "local_lost", "{b}");
}
