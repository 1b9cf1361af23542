//! Peers played by the test process over the real shared memory, against a
//! real tauguard process on the other side: they misbehave on purpose
//! (non-finite values, skipped sample indices, no final acknowledgement).

use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

use tauguard::timing::mono_ns;
use tauguard::transport::{msg, ControlCommand, ControllerLink, PlantLink, PlantState, RunId};

use crate::util::*;

/// `tauguard ROLE --scenario SCN --run-id RUN --out OUT --mode MODE`.
pub fn spawn_side(role: &str, scn: &Path, run: &RunId, out: &Path, mode: &str) -> Child {
    spawn_tauguard(&[
        role,
        "--scenario",
        scn.to_str().unwrap(),
        "--run-id",
        run.as_str(),
        "--out",
        out.to_str().unwrap(),
        "--mode",
        mode,
        "--peer-timeout",
        "2",
    ])
}

/// What a lockstep controller played by the test saw.
pub struct FakeControllerRun {
    /// The plant process's exit.
    pub status: ExitStatus,
    /// Its stderr.
    pub stderr: String,
    /// Its run folder.
    pub out: PathBuf,
    /// From the plant's final state to the plant's exit, when the test did
    /// not acknowledge it.
    pub after_final: Option<Duration>,
}

/// Play the lockstep controller (BFA of samg1) against a real `tauguard
/// plant` on `scn`; `misbehave` may change each command before it is sent;
/// the plant's final state is acknowledged only when `ack_final`.
pub fn lockstep_controller(
    name: &str,
    scn: &Path,
    ack_final: bool,
    misbehave: impl Fn(u64, &mut ControlCommand),
) -> FakeControllerRun {
    let run = RunId::fresh(name);
    let out = scn.parent().unwrap().join("run");
    let mut plant = spawn_side("plant", scn, &run, &out, "lockstep");
    tauguard::transport::quiet_logs();
    let mut link = ControllerLink::open_controller(&run).unwrap();
    link.wait_for_peer(Duration::from_secs(10)).unwrap();
    let mut after_final = None;
    while let Ok(st) = link.recv_until(Duration::from_secs(5), |_| true) {
        if st.flags & msg::STATE_FINAL != 0 {
            if ack_final {
                let mut ack = ControlCommand::new();
                ack.flags = msg::CMD_FINAL;
                let _ = link.send(ack);
            } else {
                let at = Instant::now();
                wait_with_watchdog(&mut plant, Duration::from_secs(30), "plant");
                after_final = Some(at.elapsed());
            }
            break;
        }
        let tag = msg::run_tag(run.as_str());
        let mut c =
            ControlCommand::answering(st.seq, -st.sigma / (0.01 - st.sigma.abs()), &st, 0, 0, tag);
        misbehave(st.seq, &mut c);
        if link.send(c).is_err() {
            break;
        }
    }
    let status = wait_with_watchdog(&mut plant, Duration::from_secs(30), "plant");
    FakeControllerRun {
        status,
        stderr: stderr_text(&mut plant),
        out,
        after_final,
    }
}

/// Play the lockstep plant against a real `tauguard controller` on `scn`:
/// publish `states(k)` for k in 0..n (steps of tau/h = 138), collect the
/// commands, end the run. Returns the controller's exit and the commands.
pub fn lockstep_plant(
    name: &str,
    scn: &Path,
    n: u64,
    states: impl Fn(u64) -> f64,
) -> (ExitStatus, String, PathBuf, Vec<ControlCommand>) {
    let run = RunId::fresh(name);
    let out = scn.parent().unwrap().join("run");
    let mut controller = spawn_side("controller", scn, &run, &out, "lockstep");
    tauguard::transport::quiet_logs();
    let mut link = PlantLink::open_plant(&run).unwrap();
    link.wait_for_peer(Duration::from_secs(10)).unwrap();
    let mut got = Vec::new();
    for k in 0..n {
        let mut st = PlantState::new();
        st.seq = k;
        st.step = k * 138;
        st.t = st.step as f64 * 1e-6;
        let x = states(k);
        st.set_state(x, &tauguard::plant::StateVec::scalar(x));
        link.send(st).unwrap();
        got.push(
            link.recv_until(Duration::from_secs(5), |c| c.k == k)
                .unwrap_or_else(|e| panic!("command {k}: {e}")),
        );
    }
    let mut fin = PlantState::new();
    fin.flags = msg::STATE_FINAL;
    fin.seq = n;
    link.send(fin).unwrap();
    let _ = link.recv_until(Duration::from_secs(2), |c| c.flags & msg::CMD_FINAL != 0);
    let status = wait_with_watchdog(&mut controller, Duration::from_secs(30), "controller");
    (status, stderr_text(&mut controller), out, got)
}

/// Play the realtime controller against a real `tauguard plant --mode
/// realtime` on `scn` (tau = 138 us): wake at `t0 + k tau`, send `u_k`
/// unless `skip(k)`, send it twice when `twice(k)`; acknowledge the end.
/// Returns the plant's exit, stderr, run folder and the commands sent.
pub fn realtime_controller(
    name: &str,
    scn: &Path,
    skip: impl Fn(u64) -> bool,
    twice: impl Fn(u64) -> bool,
) -> (ExitStatus, String, PathBuf, u64) {
    let run = RunId::fresh(name);
    let out = scn.parent().unwrap().join("run");
    let mut plant = spawn_side("plant", scn, &run, &out, "realtime");
    tauguard::transport::quiet_logs();
    let mut link = ControllerLink::open_controller(&run).unwrap();
    link.wait_for_peer(Duration::from_secs(10)).unwrap();
    let first = link
        .recv_until(Duration::from_secs(10), |s| s.t0_ns != 0)
        .unwrap();
    let t0 = first.t0_ns;
    let tau_ns = 138_000;
    let mut latest = first;
    let mut sent = 0u64;
    let mut k = 0u64;
    loop {
        let deadline = t0 + k * tau_ns;
        let now = mono_ns();
        if deadline > now {
            std::thread::sleep(Duration::from_nanos(deadline - now));
        }
        while let Ok(Some(s)) = link.try_recv() {
            latest = s;
        }
        if latest.flags & msg::STATE_FINAL != 0 {
            break;
        }
        if !skip(k) {
            let c = ControlCommand::answering(
                k,
                -latest.sigma / (0.01 - latest.sigma.abs()),
                &latest,
                now,
                mono_ns(),
                msg::run_tag(run.as_str()),
            );
            for _ in 0..if twice(k) { 2 } else { 1 } {
                link.send(c).unwrap();
                sent += 1;
            }
        }
        k += 1;
        assert!(k < 1_000_000, "the plant never ended its run");
    }
    let mut ack = ControlCommand::new();
    ack.flags = msg::CMD_FINAL;
    ack.k = k;
    let _ = link.send(ack);
    std::thread::sleep(Duration::from_millis(20));
    let status = wait_with_watchdog(&mut plant, Duration::from_secs(30), "plant");
    (status, stderr_text(&mut plant), out, sent)
}
