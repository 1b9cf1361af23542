//! `tauguard bench engine`: plant steps per second of the in-process engine
//! and of the two-process lockstep run, beside a naive baseline (libm
//! evaluation of the paper's delta and g at every step), interleaved so
//! the machine's drift hits all alike.

use std::hint::black_box;
use std::time::Instant;

use anyhow::Result;
use serde_json::json;
use tauguard::control::Law;
use tauguard::engine;
use tauguard::histo::NsHistogram;
use tauguard::launch::{self, LaunchSpec};
use tauguard::theory::sign;
use tauguard::transport::StateLink;
use tauguard::{Mode, Scenario};

use crate::BenchEngineArgs;
use tauguard::launch::this_executable as self_role;

/// 0.8 x the in-process engine on samg1 before issue 16 (90 M steps/s):
/// the goal for two-process lockstep, as a fixed reference.
const ENGINE_BEFORE_GOAL: f64 = 72e6;

/// Round trips of the floor (a cache line between `core_a`, this bench's
/// thread, and `core_b`, a peer process), the same as `bench transport`'s.
fn floor_round_trips(core_a: usize, core_b: usize) -> Result<NsHistogram> {
    let seg = crate::transport::Seg {
        warmup: 2000,
        round_trips: 20_000,
        core_pong: core_b,
        budget: std::time::Duration::from_secs(30),
        whole_round_trips: true,
    };
    std::thread::spawn(move || {
        let _ = tauguard::timing::pin_to_core(core_a);
        crate::transport::seg_floor(&seg)
    })
    .join()
    .map_err(|_| anyhow::anyhow!("the floor thread panicked"))?
}

/// The naive loop: the same sampled loop and per-step |x| check, with
/// `g(t)` and `delta(t)` evaluated by libm at every step.
fn naive(scn: &Scenario) -> (u64, f64) {
    let m = scn.plant;
    let law = Law(scn.law);
    let mut x = m.x0;
    let mut n = 0u64;
    let mut max_abs = 0.0f64;
    for k in 0..scn.samples {
        let u = law.eval(x);
        let held = sign(x);
        for _ in 0..scn.steps_in_sample(k) {
            let t = n as f64 * m.h;
            let g = m.gain.eval(t);
            let d = m.disturbance.eval(t, held);
            x += m.h * (g * (d + u));
            max_abs = max_abs.max(x.abs());
            n += 1;
        }
    }
    (n, black_box(max_abs + x * 0.0))
}

struct Best {
    wall: f64,
    steps: u64,
}

impl Best {
    fn new() -> Self {
        Best {
            wall: f64::INFINITY,
            steps: 0,
        }
    }
    fn add(&mut self, wall: f64, steps: u64) {
        if wall < self.wall {
            self.wall = wall;
            self.steps = steps;
        }
    }
    fn rate(&self) -> f64 {
        self.steps as f64 / self.wall
    }
}

/// The best lockstep run of one state link.
struct Lockstep {
    best: Best,
    rtt: Option<serde_json::Value>,
    best_run: Option<std::path::PathBuf>,
}

/// One lockstep run of `scn` into `run_dir`, kept in `l` when it is the best.
fn lockstep_run(scn: &Scenario, run_dir: std::path::PathBuf, l: &mut Lockstep) -> Result<()> {
    let spec = LaunchSpec {
        dir: run_dir.clone(),
        mode: Mode::Lockstep,
        plant: self_role("plant")?,
        controller: self_role("controller")?,
        peer_timeout: 5.0,
    };
    let out = launch::launch(scn, &spec)?;
    anyhow::ensure!(
        out.ok(),
        "lockstep run failed: {} / {}",
        out.plant.how,
        out.controller.how
    );
    let s = launch::gather(scn, &run_dir, Mode::Lockstep, &out)?;
    let wall = s.summary.wall_seconds;
    if wall < l.best.wall {
        l.rtt = s
            .plant
            .as_ref()
            .and_then(|p| p.handshake_rtt_ns)
            .map(|p| serde_json::to_value(p).unwrap_or_default());
        l.best_run = Some(run_dir);
    }
    l.best.add(wall, s.summary.plant_steps);
    Ok(())
}

/// Run the bench.
pub fn run(a: BenchEngineArgs) -> Result<()> {
    let scn = tauguard::Scenario::from_arg(&a.scenario)?;
    let dir = super::out_dir("engine", a.out)?;
    let (mut b_naive, mut b_engine) = (Best::new(), Best::new());
    let new_lockstep = || Lockstep {
        best: Best::new(),
        rtt: None,
        best_run: None,
    };
    let (mut pubsub, mut board) = (new_lockstep(), new_lockstep());
    // The same run with the state on a blackboard, where the scenario's
    // processes are tauguard's own (a driver speaks publish-subscribe).
    let board_scn = scn.with_state_link(StateLink::Blackboard).ok();
    let (core_plant, core_ctl) = (
        scn.plant_core.unwrap_or(0),
        scn.controller_core.unwrap_or(1),
    );
    let mut floor = NsHistogram::new();
    for rep in 0..a.reps {
        let t = Instant::now();
        let (n, _) = naive(&scn);
        b_naive.add(t.elapsed().as_secs_f64(), n);

        let r = engine::run_in_process(&scn, |_| {});
        b_engine.add(r.summary().wall_seconds, r.summary().plant_steps);

        if !a.no_lockstep {
            floor.add(&floor_round_trips(core_plant, core_ctl)?);
            lockstep_run(&scn, dir.join(format!("lockstep-{rep}")), &mut pubsub)?;
            if let Some(b) = &board_scn {
                lockstep_run(b, dir.join(format!("lockstep-board-{rep}")), &mut board)?;
            }
        }
    }
    let h = scn.plant.h;
    println!(
        "engine bench: {} ({} plant steps, h = {h} s), best of {} interleaved rounds",
        scn.name, scn.total_steps, a.reps
    );
    println!(
        "{:<34} {:>14} {:>12} {:>16}",
        "loop", "M steps/s", "vs naive", "real-time factor"
    );
    let row = |name: &str, b: &Best| {
        println!(
            "{name:<34} {:>14.1} {:>11.2}x {:>15.1}x",
            b.rate() / 1e6,
            b.rate() / b_naive.rate(),
            b.rate() * h
        );
    };
    row("naive (libm per step)", &b_naive);
    row("in-process engine", &b_engine);
    let mut table = json!({
        "scenario": scn.name,
        "plant_steps": scn.total_steps,
        "reps": a.reps,
        "naive_steps_per_s": b_naive.rate(),
        "engine_steps_per_s": b_engine.rate(),
        "engine_vs_naive": b_engine.rate() / b_naive.rate(),
        "engine_realtime_factor": b_engine.rate() * h,
    });
    if !a.no_lockstep {
        row("two-process lockstep (iceoryx2)", &pubsub.best);
        if board_scn.is_some() {
            row("  the state on a blackboard", &board.best);
        }
        let f = floor.percentiles();
        println!(
            "floor: cache-line round trip between cores {core_plant} and {core_ctl} (same run): \
             p50 {} ns  p99 {} ns",
            f.p50, f.p99
        );
        let o = table.as_object_mut().expect("object");
        o.insert("floor_round_trip_ns".into(), json!(f));
        report_lockstep("", "publish-subscribe", &pubsub, &b_engine, f.p50, h, o);
        if board_scn.is_some() {
            report_lockstep("board_", "blackboard", &board, &b_engine, f.p50, h, o);
            let x = board.best.rate() / pubsub.best.rate();
            println!("lockstep, state on a blackboard / on publish-subscribe: {x:.2}x");
            o.insert("board_vs_pubsub_lockstep".into(), json!(x));
        }
    }
    super::write_table(&dir, "engine", &table)?;
    // The best lockstep run's handshake histograms, as a log and a plot.
    let mut logs = Vec::new();
    for (tag, l) in [
        ("lockstep_handshake_rtt_ns", &pubsub),
        ("board_lockstep_handshake_rtt_ns", &board),
    ] {
        let Some(run) = &l.best_run else { continue };
        let log = tauguard::histo::read_interval_log(&run.join("plant.hlog"))?;
        if let Some((_, h)) = log.into_iter().find(|(t, _)| t == "handshake_rtt_ns") {
            logs.push((tag, h));
        }
    }
    if !logs.is_empty() {
        let span = std::time::Duration::from_secs_f64(pubsub.best.wall);
        let tagged: Vec<(&str, &NsHistogram)> = logs.iter().map(|(t, h)| (*t, h)).collect();
        tauguard::histo::write_interval_log(
            &dir.join("engine.hlog"),
            std::time::SystemTime::now() - span,
            span,
            &tagged,
        )?;
        let named: Vec<(&str, &NsHistogram)> = logs
            .iter()
            .map(|(t, h)| {
                let name = if t.starts_with("board_") {
                    "handshake round trip, state on a blackboard"
                } else {
                    "handshake round trip"
                };
                (name, h)
            })
            .collect();
        tauguard_plot::percentiles(
            &dir.join("engine-percentiles.svg"),
            &format!("{}: lockstep handshake round trip", scn.name),
            &named,
        )?;
    }
    println!("bench folder  {}", dir.display());
    Ok(())
}

/// Print one state link's lockstep lines (ratios, handshake against the
/// floor, the goals) and put them in the table under keys prefixed `key`.
fn report_lockstep(
    key: &str,
    name: &str,
    l: &Lockstep,
    engine: &Best,
    floor_p50: u64,
    h: f64,
    o: &mut serde_json::Map<String, serde_json::Value>,
) {
    let ratio = l.best.rate() / engine.rate();
    println!(
        "lockstep ({name}) / in-process: {ratio:.2}x (goal >= 0.80x: {})",
        if ratio >= 0.8 { "met" } else { "NOT met" }
    );
    println!(
        "lockstep ({name}) vs {:.0} M steps/s (0.8x the in-process engine before issue 16): {:.2}x",
        ENGINE_BEFORE_GOAL / 1e6,
        l.best.rate() / ENGINE_BEFORE_GOAL
    );
    let mut hs_vs_floor = None;
    if let Some(r) = &l.rtt {
        let g = |k: &str| r.get(k).and_then(|v| v.as_u64()).unwrap_or(0);
        println!(
            "lockstep ({name}) handshake round trip per sample: p50 {} ns  p99 {} ns  p99.9 {} ns  max {} ns",
            g("p50"),
            g("p99"),
            g("p999"),
            g("max")
        );
        let x = g("p50") as f64 / floor_p50.max(1) as f64;
        println!(
            "lockstep ({name}) handshake round trip p50 / floor round trip p50: {x:.2}x (goal <= 2.5x: {})",
            if x <= 2.5 { "met" } else { "NOT met" }
        );
        hs_vs_floor = Some(x);
    }
    let k = |s: &str| format!("{key}{s}");
    o.insert(k("handshake_vs_floor_p50"), json!(hs_vs_floor));
    o.insert(
        k("lockstep_vs_engine_before_goal"),
        json!(l.best.rate() / ENGINE_BEFORE_GOAL),
    );
    o.insert(k("lockstep_steps_per_s"), json!(l.best.rate()));
    o.insert(k("lockstep_vs_engine"), json!(ratio));
    o.insert(k("lockstep_realtime_factor"), json!(l.best.rate() * h));
    o.insert(
        k("lockstep_handshake_rtt_ns"),
        l.rtt.clone().unwrap_or(json!(null)),
    );
}
