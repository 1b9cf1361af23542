//! `tauguard bench link-stress` (internal): the plant side of the link's
//! stress test (tests/link.rs), a real process over the real shared memory.
//!
//! It writes plant states as fast as it can, every field derived from the
//! state's `seq` (so a torn read shows as fields that disagree), and checks
//! every command the test sends back: each one must arrive, in order (`k`
//! counts from 0 without a gap), untorn (every field derived from `k` and
//! from the state it answers). It ends on the test's final command and
//! prints what it counted as one JSON line.

use std::time::{Duration, Instant};

use anyhow::{bail, ensure, Result};
use tauguard::transport::msg::{CMD_FINAL, STATE_FINAL};
use tauguard::transport::{quiet_logs, ControlCommand, PlantLink, PlantState, RunId, StateLink};

/// `tauguard bench link-stress`.
#[derive(Debug, clap::Args)]
pub struct LinkStressArgs {
    /// The run id the channels are named after.
    #[arg(long)]
    pub id: String,
    /// Stop writing states once this many were written and the final
    /// command came.
    #[arg(long, default_value_t = 100_000)]
    pub states: u64,
    /// Sleep this long after connecting before reading any command (the
    /// test fills the command ring meanwhile).
    #[arg(long, default_value_t = 0)]
    pub stall_ms: u64,
    /// Give up after this many seconds.
    #[arg(long, default_value_t = 60)]
    pub max_seconds: u64,
    /// Write the states on a blackboard (`[link] state = "blackboard"`)
    /// instead of publishing them.
    #[arg(long)]
    pub state_on_blackboard: bool,
}

/// State `i` as the stress writes it: every field a function of `i`.
pub fn state(i: u64) -> PlantState {
    let mut s = PlantState::new();
    s.seq = i;
    s.step = 3 * i + 1;
    s.t = i as f64 * 0.5;
    // Every field of the 192-byte layout v2 a function of `i`, so that a
    // state torn between two writes is seen wherever the tear falls.
    s.sigma = x_of(i);
    s.dim = tauguard::transport::msg::MAX_DIM as u32;
    for (j, x) in s.x.iter_mut().enumerate() {
        *x = x_of(i) + j as f64;
    }
    s.u_effect_step = i + 2;
    s.sigma_min = x_of(i) - 1.0;
    s.sigma_max = x_of(i) + 1.0;
    s.first_exit = [i, i + 1, i + 2];
    s.u_applied = -(i as f64);
    s.u_k = i ^ 0xa5a5_a5a5;
    s.mono_ns = i.wrapping_mul(7);
    s.t0_ns = !i;
    s
}

/// `x` of state `i`.
pub fn x_of(i: u64) -> f64 {
    i as f64 * 1.25 - 3.0
}

/// Whether `s` is a whole state of the stress (no field from another).
pub fn state_is_whole(s: &PlantState) -> bool {
    let mut w = state(s.seq);
    w.flags = s.flags;
    *s == w
}

/// Command `k` answering state `st` as the test sends it.
pub fn command(k: u64, st: &PlantState) -> ControlCommand {
    ControlCommand::answering(k, k as f64 * 2.0, st, !k, k.wrapping_mul(11), k ^ 0x5a5a)
}

/// Whether `c` is a whole command of the stress.
pub fn command_is_whole(c: &ControlCommand) -> bool {
    let st = state(c.state_seq);
    let mut w = command(c.k, &st);
    w.flags = c.flags;
    *c == w
}

/// Run the plant side of the stress.
pub fn run(a: LinkStressArgs) -> Result<u8> {
    let max = Duration::from_secs(a.max_seconds);
    std::thread::spawn(move || {
        std::thread::sleep(max);
        eprintln!("tauguard bench link-stress: still running after {max:?}: exiting");
        tauguard::exit::exit_now(tauguard::exit::PEER_TIMEOUT);
    });
    quiet_logs();
    let run = RunId::new(&a.id)?;
    let state_link = if a.state_on_blackboard {
        StateLink::Blackboard
    } else {
        StateLink::PublishSubscribe
    };
    let mut link = PlantLink::open_plant_with(&run, state_link)?;
    link.wait_for_peer(Duration::from_secs(10))?;
    if a.stall_ms > 0 {
        std::thread::sleep(Duration::from_millis(a.stall_ms));
    }
    let start = Instant::now();
    let mut i = 0u64;
    let mut next_k = 0u64;
    let mut done = false;
    while !(done && i >= a.states) {
        link.send(state(i))?;
        i += 1;
        while let Some(c) = link.try_recv()? {
            if c.flags & CMD_FINAL != 0 {
                ensure!(
                    c.k == next_k,
                    "final command says {} sent, {next_k} arrived",
                    c.k
                );
                done = true;
                continue;
            }
            ensure!(
                c.k == next_k,
                "command {} arrived where {next_k} was due (lost or out of order)",
                c.k
            );
            ensure!(command_is_whole(&c), "torn command: {c:?}");
            next_k += 1;
        }
        if start.elapsed() > max {
            bail!("no final command within {max:?}");
        }
    }
    let mut fin = state(i);
    fin.flags = STATE_FINAL;
    link.send(fin)?;
    // The test reads the final state, then exits; give it the time to.
    std::thread::sleep(Duration::from_millis(50));
    println!("{{\"states\": {}, \"commands\": {next_k}}}", i + 1);
    Ok(tauguard::exit::OK)
}
