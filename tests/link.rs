//! The link's semantics under stress, through a real plant-side process
//! (`tauguard bench link-stress`) and the real shared memory: the state
//! channel gives the newest state, whole, never an older one; the command
//! channel delivers every command, whole and in order, up to its
//! subscriber buffer's 4096, and tauguard's observer, a second subscriber,
//! takes none of them from the plant. What publish-subscribe does not do
//! is pinned too: a state overwritten in the one-deep buffer is not counted
//! by the link (the seq gap shows it), and a command pushed out of a full
//! buffer is dropped silently (safe overflow): only the plant side's own
//! check of `k` sees it.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use tauguard::observer::{FeedCounts, Observer};
use tauguard::transport::feed::ObserverPorts;
use tauguard::transport::msg::{CMD_FINAL, STATE_FINAL};
use tauguard::transport::{ControlCommand, ControllerLink, RunId, StateLink};
use tauguard_bench::stress::{command, state, state_is_whole};

use crate::util::*;

fn spawn_stress(run: &RunId, extra: &[&str]) -> Child {
    Command::new(tauguard())
        .args(["bench", "link-stress", "--id", run.as_str()])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn tauguard bench link-stress")
}

fn stdout_text(child: &mut Child) -> String {
    let mut s = String::new();
    if let Some(o) = child.stdout.as_mut() {
        let _ = std::io::Read::read_to_string(o, &mut s);
    }
    s
}

fn connect(run: &RunId) -> ControllerLink {
    connect_with(run, StateLink::PublishSubscribe)
}

fn connect_with(run: &RunId, state: StateLink) -> ControllerLink {
    tauguard::transport::quiet_logs();
    let mut link = ControllerLink::open_controller_with(run, state).unwrap();
    link.wait_for_peer(Duration::from_secs(10)).unwrap();
    link
}

fn final_command(k: u64) -> ControlCommand {
    let mut c = ControlCommand::new();
    c.flags = CMD_FINAL;
    c.k = k;
    c
}

/// What a stress run counted: reads, states passed over as the link
/// counted them, and as the seq gaps show them.
struct Stressed {
    reads: u64,
    passed: u64,
    gaps: u64,
}

/// The stress through a real plant-side process with the state on `state`;
/// asserts what both state links keep (every command in order and whole,
/// states whole and newest, the final one the plant's last).
fn stress(state: StateLink) -> Stressed {
    let _g = process_lock();
    let run = RunId::fresh("link-stress");
    let mut args = vec!["--states", "300000"];
    if state == StateLink::Blackboard {
        args.push("--state-on-blackboard");
    }
    let mut plant = spawn_stress(&run, &args);
    let link = connect_with(&run, state);
    const COMMANDS: u64 = 60_000;
    let (mut k, mut reads, mut passed, mut gaps) = (0u64, 0u64, 0u64, 0u64);
    let mut last_seq: Option<u64> = None;
    let start = Instant::now();
    let fin = loop {
        assert!(start.elapsed() < Duration::from_secs(60), "stress hung");
        let Some((st, p)) = link.recv_latest().unwrap() else {
            continue;
        };
        if st.flags & STATE_FINAL != 0 {
            break st;
        }
        assert!(state_is_whole(&st), "torn state: {st:?}");
        if let Some(l) = last_seq {
            assert!(st.seq > l, "state {} after {l}: not the latest", st.seq);
            gaps += st.seq - l - 1;
        } else {
            gaps += st.seq;
        }
        last_seq = Some(st.seq);
        passed += p;
        reads += 1;
        // Bursts of up to 700 commands: the plant side drains them while
        // it keeps writing states.
        let burst = if reads % 16 == 0 { 700 } else { 1 };
        for _ in 0..burst {
            if k < COMMANDS {
                link.send(command(k, &st)).unwrap();
                k += 1;
            }
        }
        if k == COMMANDS {
            link.send(final_command(k)).unwrap();
            k += 1;
        }
    };
    let status = wait_with_watchdog(&mut plant, Duration::from_secs(30), "link-stress");
    let err = stderr_text(&mut plant);
    let out = stdout_text(&mut plant);
    assert!(status.success(), "{status}: {err}");
    let counted: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    // Every command arrived, in order and whole (the plant side checks
    // each one and fails otherwise).
    assert_eq!(counted["commands"], COMMANDS, "{out}");
    // The final state is the plant's last and the newest seen.
    assert_eq!(fin.seq + 1, counted["states"].as_u64().unwrap());
    assert!(last_seq.unwrap() < fin.seq);
    // Latest-value: the plant wrote faster than this side read, so states
    // were passed over (the seq gaps).
    assert!(reads > 100, "{reads} reads");
    assert!(gaps > 0, "no state passed over in {reads} reads");
    Stressed {
        reads,
        passed,
        gaps,
    }
}

#[test]
fn the_link_keeps_latest_whole_states_and_every_command_in_order_under_stress() {
    let s = stress(StateLink::PublishSubscribe);
    // Publish-subscribe counts only the states it drained itself, never
    // more (the subscriber buffer is one deep, so a state overwritten there
    // is not seen).
    assert!(
        s.passed <= s.gaps,
        "passed-over count {} vs the seq gaps {} in {} reads",
        s.passed,
        s.gaps,
        s.reads
    );
}

#[test]
fn the_blackboard_state_link_keeps_latest_whole_states_and_counts_every_one_passed_over() {
    let s = stress(StateLink::Blackboard);
    // The board's cell carries the publication count: every state passed
    // over is counted, exactly.
    assert_eq!(
        s.passed, s.gaps,
        "passed-over count vs the seq gaps in {} reads",
        s.reads
    );
}

/// Send `n` commands (then the final one) while the plant side sleeps;
/// tauguard's observer takes them too, before the plant wakes (its counts
/// are returned: the stress commands carry tags of their own, so it counts
/// them as another run's).
fn fill_while_stalled(
    name: &str,
    n: u64,
) -> (std::process::ExitStatus, String, String, FeedCounts) {
    let _g = process_lock();
    let run = RunId::fresh(name);
    let mut plant = spawn_stress(&run, &["--states", "10", "--stall-ms", "1500"]);
    let link = connect(&run);
    let ports = ObserverPorts::open(&run).unwrap();
    let scn = tauguard::Scenario::builtin("samg1").unwrap();
    let mut obs = Observer::new(&scn, run.as_str());
    let st = state(0);
    for k in 0..n {
        link.send(command(k, &st)).unwrap();
    }
    link.send(final_command(n)).unwrap();
    obs.poll(&ports);
    let status = wait_with_watchdog(&mut plant, Duration::from_secs(30), "link-stress");
    let err = stderr_text(&mut plant);
    let out = stdout_text(&mut plant);
    (status, err, out, obs.feed())
}

#[test]
fn a_full_command_ring_delivers_every_command_to_a_stalled_reader() {
    // 4095 commands and the final one: the subscriber buffer's 4096.
    let (status, err, out, seen) = fill_while_stalled("link-full", 4095);
    assert!(status.success(), "{status}: {err}");
    let counted: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(counted["commands"], 4095, "{out}");
    // The observer read all of them first, and took none from the plant.
    assert_eq!((seen.commands, seen.foreign_commands), (0, 4095));
}

#[test]
fn a_command_pushed_out_of_a_full_buffer_is_lost_silently_and_caught_by_its_k() {
    let (status, err, _, seen) = fill_while_stalled("link-overflow", 4096 + 100);
    assert!(!status.success(), "an overflow went unnoticed");
    // The link says nothing (safe overflow drops the oldest); the plant
    // side's own check of k is what fails the run.
    assert!(
        err.contains("arrived where 0 was due (lost or out of order)"),
        "{err}"
    );
    // The observer's buffer overflowed the same way: it kept the newest.
    assert!(seen.foreign_commands < 4096 + 100, "{seen:?}");
}

/// A real `tauguard ROLE` on a scenario whose state is on a blackboard,
/// against a peer (played here) that opens the publish-subscribe services:
/// it must stop with the protocol exit code and say why, not wait out its
/// connect timeout.
fn mismatched(role: &str) {
    let _g = process_lock();
    let dir = fresh_dir(&format!("link-mismatch-{role}"));
    let mut text = std::fs::read_to_string(scenario("samg1")).unwrap();
    text.push_str("\n[link]\nstate = \"blackboard\"\n");
    let scn = dir.join("board.toml");
    std::fs::write(&scn, text).unwrap();
    let run = RunId::fresh("mismatch");
    let mut side = crate::fake::spawn_side(role, &scn, &run, &dir.join("run"), "lockstep");
    tauguard::transport::quiet_logs();
    // The other side, on publish-subscribe; kept open until the process ends.
    let (_plant, _controller) = if role == "plant" {
        (None, Some(ControllerLink::open_controller(&run).unwrap()))
    } else {
        let l = tauguard::transport::PlantLink::open_plant(&run).unwrap();
        (Some(l), None)
    };
    let start = Instant::now();
    let status = wait_with_watchdog(&mut side, Duration::from_secs(30), role);
    let err = stderr_text(&mut side);
    assert_eq!(status.code(), Some(6), "{role}: {status}: {err}");
    assert!(
        err.contains("[link] state") && err.contains("publish-subscribe"),
        "{role}: {err}"
    );
    // Well inside the 10 s connect timeout it would otherwise wait out.
    assert!(
        start.elapsed() < Duration::from_secs(8),
        "{:?}",
        start.elapsed()
    );
}

#[test]
fn a_blackboard_plant_refuses_a_publish_subscribe_controller_naming_the_setting() {
    mismatched("plant");
}

#[test]
fn a_blackboard_controller_refuses_a_publish_subscribe_plant_naming_the_setting() {
    mismatched("controller");
}
