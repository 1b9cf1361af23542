//! Input delay and the premise: the monitor measures the delay of every
//! command on the plant's clock, the verdict names it when it breaks the
//! premise (never blaming the plant), open intervals count, deadline
//! actuation makes the timing one known point, and `check --from` and the
//! delay sweep read what a run measured.

use std::path::{Path, PathBuf};
use std::time::Duration;

use tauguard::report::{RunReport, VerdictKind};
use tauguard::rows::{read_timing, Component, Status, TimingRow};

use crate::util::*;

/// samg1 (1 s, cores free) with `extra` appended to its text.
fn samg1_with(dir: &Path, name: &str, extra: &str) -> PathBuf {
    let p = scenario_variant(
        dir,
        "samg1",
        name,
        &[
            ("duration = 5.0", "duration = 1.0"),
            ("name = \"samg1\"", &format!("name = \"{name}\"")),
        ],
    );
    let text = std::fs::read_to_string(&p).unwrap() + "\n" + extra + "\n";
    std::fs::write(&p, text).unwrap();
    p
}

fn tauguard_ok(args: &[&str], code: i32) -> std::process::Output {
    let out = run_tauguard(args, Duration::from_secs(120));
    assert_code(&out, code);
    out
}

fn sim(scn: &Path, out: &Path, code: i32) -> RunReport {
    tauguard_ok(
        &[
            "sim",
            scn.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-plot",
        ],
        code,
    );
    report(out)
}

fn report(dir: &Path) -> RunReport {
    let text = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn commands(dir: &Path) -> Vec<TimingRow> {
    read_timing(&dir.join("timing.csv"))
        .unwrap()
        .into_iter()
        .filter(|r| matches!(r.status, Status::Applied | Status::Final))
        .collect()
}

/// samg1's tau* in plant steps of 1 us: 0.01 / 72.25 / 1e-6.
fn tau_star_steps() -> f64 {
    0.01 / 72.25 / 1e-6
}

#[test]
fn a_constant_delay_is_measured_to_the_step_on_every_command() {
    let _g = process_lock();
    let dir = fresh_dir("delay-exact");
    for (b, name) in [(0.1, "d01"), (1.5, "d15")] {
        let scn = samg1_with(
            &dir,
            name,
            &format!("[faults]\ndelay = {{ every = 1, by = {b} }}"),
        );
        // Through the real processes (lockstep): the plant measures it.
        let run = dir.join(format!("{name}-lockstep"));
        let out = run_mode(&scn, "lockstep", &run);
        assert_code(&out, 0);
        let want = (b * tau_star_steps()).round() as u64;
        let rows = commands(&run);
        assert!(rows.len() > 7000, "{}", rows.len());
        for r in &rows {
            assert_eq!(r.delay_steps(), want, "{name} k={}", r.k);
            assert_eq!(r.effect_step, r.state_step + want);
        }
        // No cap: 1.5 tau* is longer than a period (208 > 138 steps).
        if b > 1.0 {
            assert!(want > 138);
            assert!(rows.iter().all(|r| r.state_step % 138 == 0));
        }
        let s = report(&run);
        assert_eq!(s.summary.holds.delayed, rows.len() as u64);
        assert_eq!(s.timing.delay_ns.count, rows.len() as u64);
        assert_eq!(
            s.commands.faults_injected,
            std::fs::read_to_string(run.join("faults.csv"))
                .unwrap()
                .lines()
                .count() as u64
                - 1
        );
        let b = s.verdict.timing_box.unwrap();
        assert_eq!((b.delay_min, b.delay_max), (want, want));
        let t = s.verdict.theorem.expect("a delay breaks the theorem");
        assert_eq!((t.k, t.component), (Some(0), Component::Delay));
        assert_ne!(s.verdict.kind, VerdictKind::Held, "{}", s.verdict_line);
        // The in-process engine measures the same, bit for bit.
        let simd = dir.join(format!("{name}-sim"));
        sim(&scn, &simd, 0);
        assert_eq!(
            std::fs::read(simd.join("timing.csv")).unwrap(),
            std::fs::read(run.join("timing.csv")).unwrap()
        );
    }
}

#[test]
fn a_delay_that_breaks_div4_is_blamed_on_the_timing_and_fails_check() {
    let _g = process_lock();
    let dir = fresh_dir("delay-breaks");
    let scn = samg1_with(&dir, "d02", "[faults]\ndelay = { every = 1, by = 0.2 }");
    let run = dir.join("run");
    let s = sim(&scn, &run, 0);
    // It leaves Div 4 (max |x| = 8.1504e-3 > 8.1481e-3) with no hold above tau*.
    assert!(s.summary.max_abs_x > s.summary.final_set_bound.unwrap());
    assert!(s.summary.left_final_set_after_entry);
    assert_eq!(s.summary.holds.over_tau_star, 0);
    assert_eq!(s.verdict.kind, VerdictKind::ViolatedAssumptionBroken);
    let t = s.verdict.theorem.unwrap();
    assert_eq!(t.component, Component::Delay);
    assert_eq!(t.steps, (0.2 * tau_star_steps()).round() as u64);
    assert!(
        s.verdict_line.contains("input delay 28 steps"),
        "{}",
        s.verdict_line
    );
    assert_eq!(s.excursion_classes.model_error, 0);
    assert!(s.excursion_classes.assumption_broken > 0);
    // `sim --check` fails a run that left the final set.
    let out = run_tauguard(
        &[
            "sim",
            scn.to_str().unwrap(),
            "--out",
            dir.join("checked").to_str().unwrap(),
            "--no-plot",
            "--check",
        ],
        Duration::from_secs(60),
    );
    assert_code(&out, 1);
}

#[test]
fn intervals_that_never_close_are_counted() {
    let _g = process_lock();
    let dir = fresh_dir("delay-open");
    // A stretch of 1e6 tau*: the last hold lasts to the end of the run.
    let scn = samg1_with(&dir, "st", "[faults]\nstretch = { every = 50, by = 1e6 }");
    let run = dir.join("stretch");
    let s = sim(&scn, &run, 0);
    assert!(s.summary.holds.over_tau_star >= 1);
    let last = commands(&run).into_iter().last().unwrap();
    assert_eq!(last.status, Status::Final);
    assert!(last.hold_steps > 990_000, "{}", last.hold_steps);
    let v = std::fs::read_to_string(run.join("violations.csv")).unwrap();
    assert!(
        v.lines().skip(1).any(|l| l.ends_with(",true")),
        "the cut hold is a violation row:\n{v}"
    );
    assert!(!s.verdict.kind.passes(), "{}", s.verdict_line);
    // Every command dropped: only the safe command's hold, never closed.
    let scn = samg1_with(&dir, "dr", "[faults]\ndrop = { every = 1 }");
    let run = dir.join("drop");
    let s = sim(&scn, &run, 0);
    assert_eq!(s.summary.holds.holds, 1);
    assert_eq!(s.summary.holds.over_tau_star, 1);
    assert_eq!(s.summary.holds.open_over_tau_star, 1);
    assert_eq!(s.verdict.theorem.unwrap().k, None);
    assert_eq!(s.commands.dropped_by_faults, s.commands.faults_injected);
}

/// samg1 with deadline actuation `offset` (s) and, for realtime, its
/// cores and rt knobs as shipped.
fn deadline(dir: &Path, name: &str, offset: &str) -> PathBuf {
    let p = scenario_variant(
        dir,
        "samg1",
        name,
        &[
            ("duration = 5.0", "duration = 1.0"),
            ("name = \"samg1\"", &format!("name = \"{name}\"")),
            (
                "[plant]",
                &format!("[plant]\nactuation = {{ at = \"deadline\", offset = {offset} }}"),
            ),
        ],
    );
    p
}

#[test]
fn deadline_actuation_makes_period_and_delay_exact_in_lockstep() {
    let _g = process_lock();
    let dir = fresh_dir("let-lockstep");
    let scn = deadline(&dir, "let", "2e-5");
    let run = dir.join("run");
    assert_code(&run_mode(&scn, "lockstep", &run), 0);
    let rows = commands(&run);
    for r in &rows {
        assert_eq!(r.delay_steps(), 20, "k={}", r.k);
        assert_eq!(r.state_step, r.k * 138);
        if r.status == Status::Applied {
            assert_eq!((r.period_steps, r.hold_steps, r.age_steps), (138, 138, 158));
        }
    }
    let s = report(&run);
    assert_eq!(s.commands.late_commands, 0);
    let b = s.verdict.timing_box.unwrap();
    assert_eq!(
        (b.period_min, b.period_max, b.delay_min, b.delay_max),
        (138, 138, 20, 20)
    );
    // and the engine gives the same records
    let simd = dir.join("sim");
    sim(&scn, &simd, 0);
    assert_eq!(
        std::fs::read(simd.join("timing.csv")).unwrap(),
        std::fs::read(run.join("timing.csv")).unwrap()
    );
}

#[test]
fn deadline_actuation_in_realtime_is_exact_for_every_command_on_time() {
    let _g = process_lock();
    let dir = fresh_dir("let-realtime");
    let scn = deadline(&dir, "letrt", "4e-5");
    let run = dir.join("run");
    assert_code(&run_mode(&scn, "realtime", &run), 0);
    let rows = commands(&run);
    // How many samples a stalled VM makes the controller miss is the
    // machine's business; what each command's record says is not.
    assert!(!rows.is_empty());
    let s = report(&run);
    // Every sample is the latched state of step k m.
    for r in &rows {
        assert_eq!(r.state_step, r.k * 138, "k={}", r.k);
    }
    // On time: effect exactly D after the sample. Late: applied on arrival,
    // and counted.
    assert!(rows.iter().all(|r| r.delay_steps() >= 40));
    // A late command is counted when it arrives, whether it then drives a
    // step or a newer one arriving with it supersedes it (its row then
    // has the step it was seen at): the count is over both (612 against
    // 611 applied ones, once, at load 8).
    let late = read_timing(&run.join("timing.csv"))
        .unwrap()
        .iter()
        .filter(|r| r.status != Status::Watchdog && r.delay_steps() > 40)
        .count() as u64;
    assert_eq!(s.commands.late_commands, late);
    // Two consecutive on-time commands are one period apart exactly.
    let mut pairs = 0;
    for w in rows.windows(2) {
        if w[0].delay_steps() == 40 && w[1].delay_steps() == 40 && w[1].k == w[0].k + 1 {
            assert_eq!(w[0].period_steps, 138);
            assert_eq!(w[0].hold_steps, 138);
            pairs += 1;
        }
    }
    assert!(pairs >= 1, "no two consecutive commands on time");
}

/// `timing.csv` of commands sampled at `states`, taking effect at
/// `effects`, the last one cut by the end at `end`: every column as the
/// plant writes it (`check --from` recomputes them and refuses a file
/// whose columns disagree with its steps).
fn timing_csv(states: &[u64], effects: &[u64], end: u64) -> String {
    let mut t = String::from(
        "k,status,state_step,effect_step,hold_steps,hold_ns,hold_wall_ns,actuation_steps,transport_ns,period_steps,delay_steps,age_steps\n",
    );
    for (k, (&s, &e)) in states.iter().zip(effects).enumerate() {
        let last = k + 1 == states.len();
        let (status, next_e, next_s) = if last {
            ("final", end, end)
        } else {
            ("applied", effects[k + 1], states[k + 1])
        };
        let (hold, d) = (next_e - e, e - s);
        t.push_str(&format!(
            "{k},{status},{s},{e},{hold},{},0,{d},0,{},{d},{}\n",
            hold * 1000,
            next_s - s,
            next_e - s
        ));
    }
    t
}

#[test]
fn check_from_a_run_reads_its_maxima() {
    let dir = fresh_dir("check-from");
    let run = dir.join("run");
    std::fs::create_dir_all(&run).unwrap();
    // A hand-made run of samg1: four commands, periods 138, 140, 139 steps,
    // delays 2, 0, 5, 3 steps; the last one cut by the end at step 560.
    let states = [0, 138, 278, 417];
    let check = |effects: &[u64]| {
        std::fs::write(run.join("timing.csv"), timing_csv(&states, effects, 560)).unwrap();
        run_tauguard(
            &["check", "samg1", "--from", run.to_str().unwrap()],
            Duration::from_secs(60),
        )
    };
    let out = check(&[2, 138, 283, 420]);
    // Delays up to 5 steps: outside the theorem (which allows none), but
    // inside the verified region of samg1 from its x0: at the Div 4 corner
    // sqrt(143 us) + sqrt(5 us) = 0.011958 + 0.002236 = 0.014194 <=
    // sqrt(eps/(g2 (1+dbar)^2)) = sqrt(228.6 us) = 0.015120.
    assert_code(&out, 0);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("4 commands took effect"), "{text}");
    // The cut interval's age (560 - 417 = 143) is explained by a period of
    // 140 and the box's longest delay, 5: it does not lengthen the period.
    assert!(
        text.contains("period        max 140 steps (140.00 us), min 138 steps"),
        "{text}"
    );
    assert!(
        text.contains("delay         max 5 steps (5.00 us), min 0 steps"),
        "{text}"
    );
    assert!(text.contains("hold          max 145 steps"), "{text}");
    assert!(text.contains("NOT HELD (delays up to 5.00 us)"), "{text}");
    assert!(text.contains("is INSIDE the region"), "{text}");
    assert!(text.contains("this machine  HELD"), "{text}");
    // A delay of 40 steps: sqrt(143 us) + sqrt(40 us) = 0.018282 > 0.015120.
    let out = check(&[2, 138, 318, 420]);
    assert_code(&out, 1);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("delay         max 40 steps"), "{text}");
    assert!(text.contains("is OUTSIDE the region"), "{text}");
    assert!(text.contains("did NOT hold"), "{text}");
    // No delay at all: holds up to 143 steps break tau* = 138.41 us, but the
    // zero-delay limit of Div 4 for every plant is eps/(g2 (1+dbar)^2) =
    // 228.6 us > 143 us: verified.
    let out = check(&states);
    assert_code(&out, 0);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("NOT HELD (holds up to 143.00 us)"), "{text}");
    assert!(text.contains("is INSIDE the region"), "{text}");
}

#[test]
fn the_delay_sweep_finds_the_stability_limit_of_a_delayed_linear_loop() {
    let _g = process_lock();
    let dir = fresh_dir("sweep-delay");
    // x' = g u, u = -k x (never saturated: |k x| < c1 for |x| < eps = 1),
    // g = 1, k = 100, T = 0.015 s. With u_k acting D < T after its sample,
    // x_{k+1} = x_k - g k ((T - D) x_k + D x_{k-1}); the characteristic
    // polynomial z^2 - (1 - g k (T - D)) z + g k D has complex roots of
    // modulus sqrt(g k D): the loop is stable for D < 1/(g k) = 10 ms and
    // the oscillation grows past the barrier for D > 10 ms.
    let scn = dir.join("lin.toml");
    std::fs::write(
        &scn,
        r#"name = "lin-delay"
duration = 30.0
[controller]
law = "linear"
eps = 1.0
c1 = 200.0
k = 100.0
tau = 0.015
[plant]
x0 = 0.1
h = 1e-5
gain = { kind = "constant", g = 1.0 }
disturbance = { kind = "zero" }
"#,
    )
    .unwrap();
    let out = dir.join("sweep");
    // tau* = 1/(201)^2 = 2.4752e-5 s: the limit is 404 tau*.
    let o = run_tauguard(
        &[
            "sweep",
            scn.to_str().unwrap(),
            "--axis",
            "delay",
            "--step",
            "50",
            "--max",
            "600",
            "--resolution",
            "1",
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(300),
    );
    assert_code(&o, 0);
    let t = json(&out.join("sweep.json"));
    let d = t["barrier"]["delay"].as_f64().unwrap();
    assert!(
        (0.0100..0.0102).contains(&d),
        "delay limit {d} s vs 1/(g k) = 0.01 s"
    );
}

#[test]
fn neither_the_hold_nor_period_plus_delay_is_a_safe_criterion() {
    let _g = process_lock();
    let dir = fresh_dir("delay-counterexample");
    // samg1's bounds with the admissible worst case held constant (g = g2,
    // delta = dbar); period + delay = 130 steps = 0.94 tau* in both runs.
    let run = |name: &str, tau: &str, offset: &str| {
        let p = dir.join(format!("{name}.toml"));
        std::fs::write(
            &p,
            format!(
                "name = \"{name}\"\nduration = 0.05\n[controller]\nlaw = \"bfa\"\neps = 0.01\nc1 = 5.0\ntau = {tau}\n[plant]\nx0 = 0.005\nh = 1e-6\ngain = {{ kind = \"constant\", g = 1.5 }}\ndisturbance = {{ kind = \"constant\", value = 4.4 }}\nactuation = {{ at = \"deadline\", offset = {offset} }}\n"
            ),
        )
        .unwrap();
        sim(&p, &dir.join(name), 0)
    };
    let bound = 4.4 / 5.4 * 0.01;
    // Period 90 steps, delay 40: Div 4 is left (by about 5.3e-8).
    let a = run("p90d40", "90e-6", "40e-6");
    assert!(a.summary.left_final_set_after_entry);
    let over = a.summary.max_abs_x - bound;
    assert!((4e-8..7e-8).contains(&over), "left by {over:e}");
    assert_eq!(a.summary.holds.over_tau_star, 0, "every hold is 90 steps");
    assert_eq!(a.verdict.kind, VerdictKind::ViolatedAssumptionBroken);
    assert_eq!(a.verdict.theorem.unwrap().component, Component::Delay);
    // Period 120, delay 10 (the same sum): kept.
    let b = run("p120d10", "120e-6", "10e-6");
    assert!(!b.summary.left_final_set_after_entry);
    assert!(b.summary.max_abs_x < bound);
}
