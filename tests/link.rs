//! The link's semantics under stress, through a real plant-side process
//! (`tauguard bench link-stress`) and the real shared memory: the state
//! channel gives the newest state, whole, never an older one, and counts
//! the states it passed over; the command channel delivers every command,
//! whole and in order, up to its ring's 4096 slots, and reports (never
//! hides) a writer that lapped its reader; tauguard's observer reads the
//! same ring with a place of its own, taking nothing from the plant.

use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use tauguard::observer::{FeedCounts, Observer};
use tauguard::transport::feed::ObserverPorts;
use tauguard::transport::msg::{CMD_FINAL, STATE_FINAL};
use tauguard::transport::{ControlCommand, ControllerLink, RunId};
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
    tauguard::transport::quiet_logs();
    let mut link = ControllerLink::open_controller(run).unwrap();
    link.wait_for_peer(Duration::from_secs(10)).unwrap();
    link
}

fn final_command(k: u64) -> ControlCommand {
    let mut c = ControlCommand::new();
    c.flags = CMD_FINAL;
    c.k = k;
    c
}

#[test]
fn the_link_keeps_latest_whole_states_and_every_command_in_order_under_stress() {
    let _g = process_lock();
    let run = RunId::fresh("link-stress");
    let mut plant = spawn_stress(&run, &["--states", "300000"]);
    let mut link = connect(&run);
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
    // were passed over, and the link counted exactly the ones skipped.
    assert!(reads > 100, "{reads} reads");
    assert!(passed > 0, "no state passed over in {reads} reads");
    assert_eq!(passed, gaps, "passed-over count vs the seq gaps");
}

/// Send `n` commands (then the final one) while the plant side sleeps;
/// tauguard's observer reads the ring too, before the plant wakes (its
/// counts are returned: the stress commands carry tags of their own, so it
/// counts them as another run's).
fn fill_while_stalled(
    name: &str,
    n: u64,
) -> (std::process::ExitStatus, String, String, FeedCounts) {
    let _g = process_lock();
    let run = RunId::fresh(name);
    let mut plant = spawn_stress(&run, &["--states", "10", "--stall-ms", "1500"]);
    let mut link = connect(&run);
    let mut ports = ObserverPorts::open(&run).unwrap();
    let scn = tauguard::Scenario::builtin("samg1").unwrap();
    let mut obs = Observer::new(&scn, run.as_str());
    let st = state(0);
    for k in 0..n {
        link.send(command(k, &st)).unwrap();
    }
    link.send(final_command(n)).unwrap();
    obs.poll(&mut ports);
    let status = wait_with_watchdog(&mut plant, Duration::from_secs(30), "link-stress");
    let err = stderr_text(&mut plant);
    let out = stdout_text(&mut plant);
    (status, err, out, obs.feed())
}

#[test]
fn a_full_command_ring_delivers_every_command_to_a_stalled_reader() {
    // 4095 commands and the final one: the ring's 4096 slots.
    let (status, err, out, seen) = fill_while_stalled("link-full", 4095);
    assert!(status.success(), "{status}: {err}");
    let counted: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(counted["commands"], 4095, "{out}");
    // The observer read all of them first, and took none from the plant.
    assert_eq!(
        (seen.commands, seen.foreign_commands, seen.skipped_commands),
        (0, 4095, 0)
    );
}

#[test]
fn a_writer_that_laps_the_command_ring_is_reported_not_hidden() {
    let (status, err, _, seen) = fill_while_stalled("link-overrun", 4096 + 100);
    assert!(!status.success(), "an overrun went unnoticed");
    // The observer, lapped too, must not stop the run: it skips to the
    // oldest command left (message 4097) and counts the 4096 it missed.
    assert_eq!((seen.foreign_commands, seen.skipped_commands), (100, 4096));
    assert!(
        err.contains("command ring overran") && err.contains("message 1 was overwritten"),
        "{err}"
    );
}
