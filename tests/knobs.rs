//! The scenario knobs of README.md, each run end to end through the real
//! processes and checked by what it must change: `integrator = "rk4"`,
//! `wait`, `overrun = "catchup"`, `publish_every`, `watchdog_periods`, a
//! non-zero `safe_command`, `[bounds]`, `trajectory_points` and the
//! constant disturbance.

use std::path::{Path, PathBuf};
use std::time::Duration;

use nix::sys::signal::Signal;

use crate::util::*;

/// samg1 with `replace`d lines and `append`ed text, for `duration` seconds.
fn samg1_with(
    dir: &Path,
    name: &str,
    duration: &str,
    replace: &[(&str, &str)],
    append: &str,
) -> PathBuf {
    let d = format!("duration = {duration}");
    let mut r = vec![("duration = 5.0", d.as_str())];
    r.extend_from_slice(replace);
    let p = scenario_variant(dir, "samg1", name, &r);
    let text = std::fs::read_to_string(&p).unwrap() + append;
    std::fs::write(&p, text).unwrap();
    p
}

fn sim(scn: &Path, out: &Path) {
    let o = run_tauguard(
        &[
            "sim",
            scn.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(60),
    );
    assert_code(&o, 0);
}

fn lockstep(scn: &Path, out: &Path) {
    assert_code(&run_mode(scn, "lockstep", out), 0);
}

/// samg1's plant integrated the naive way (libm at every evaluation), Euler
/// or classic RK4 with `u_k` held: the state at every sample over `samples`.
fn naive_samg1(rk4: bool, samples: usize) -> Vec<f64> {
    use std::f64::consts::{PI, SQRT_2};
    let sign = |v: f64| {
        if v > 0.0 {
            1.0
        } else if v < 0.0 {
            -1.0
        } else {
            0.0
        }
    };
    let f = |t: f64, u: f64| {
        let g = 1.0 + 0.5 * (1.0 + sign((3.0 * PI * t).sin())) * 0.5;
        g * (4.4 * (0.7 * (10.0 * t).cos() + 0.3 * sign((SQRT_2 * t).cos())) + u)
    };
    let h = 1e-6;
    let (mut x, mut n, mut out) = (0.005f64, 0u64, Vec::new());
    for _ in 0..samples {
        out.push(x);
        let u = tauguard::control::bfa(x, 0.01);
        for _ in 0..138 {
            let t = n as f64 * h;
            x += if rk4 {
                h / 6.0 * (f(t, u) + 4.0 * f(t + h / 2.0, u) + f(t + h, u))
            } else {
                h * f(t, u)
            };
            n += 1;
        }
    }
    out
}

#[test]
fn rk4_integrates_the_plant_with_simpsons_rule_in_both_runs() {
    let _g = process_lock();
    let dir = fresh_dir("knob-rk4");
    let rk4 = samg1_with(
        &dir,
        "rk4",
        "0.5",
        &[("integrator = \"euler\"", "integrator = \"rk4\"")],
        "",
    );
    let euler = samg1_with(&dir, "euler", "0.5", &[], "");
    sim(&rk4, &dir.join("sim"));
    lockstep(&rk4, &dir.join("lockstep"));
    sim(&euler, &dir.join("euler"));
    let read = |d: &str| std::fs::read(dir.join(d).join("samples.csv")).unwrap();
    assert!(
        read("sim") == read("lockstep"),
        "rk4: lockstep differs from the engine"
    );
    let recs = read_samples(&dir.join("sim/samples.csv")).unwrap();
    let e = read_samples(&dir.join("euler/samples.csv")).unwrap();
    let (ref_rk4, ref_euler) = (
        naive_samg1(true, recs.len()),
        naive_samg1(false, recs.len()),
    );
    let worst = |a: &[f64], b: &[f64]| {
        a.iter()
            .zip(b)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    let xs: Vec<f64> = recs.iter().map(|r| r.x).collect();
    let xe: Vec<f64> = e.iter().map(|r| r.x).collect();
    let (d_rk4, d_euler, apart) = (
        worst(&xs, &ref_rk4),
        worst(&xe, &ref_euler),
        worst(&xs, &xe),
    );
    // Each run is its own scheme (to the forcing's rotation drift), and the
    // two schemes are told apart by far more than that.
    assert!(
        d_rk4 < 1e-10 && d_euler < 1e-10,
        "rk4 {d_rk4}, euler {d_euler}"
    );
    assert!(
        apart > 100.0 * d_rk4.max(d_euler).max(1e-13),
        "rk4 vs euler: {apart}"
    );
    assert_eq!(json(&dir.join("lockstep/summary.json"))["complete"], true);
}

#[test]
fn the_constant_disturbance_is_the_plants_forcing() {
    let _g = process_lock();
    let dir = fresh_dir("knob-constant");
    let scn = samg1_with(
        &dir,
        "const",
        "0.2",
        &[
            (
                "{ kind = \"switching\", g1 = 1.0, g2 = 1.5 }",
                "{ kind = \"constant\", g = 1.3 }",
            ),
            (
                "{ kind = \"paper\", dbar = 4.4 }",
                "{ kind = \"constant\", value = -2.0 }",
            ),
        ],
        "",
    );
    let out = dir.join("run");
    lockstep(&scn, &out);
    let s = json(&out.join("summary.json"));
    let ts = s["tau_star"].as_f64().unwrap();
    assert!(
        (ts - 0.01 / 56.25).abs() < 1e-18,
        "tau* with g2 = g = 1.3: {ts}"
    );
    // x' = g (delta + u): Euler step by step with the held BFA command
    // agrees with the plant's block kernel (x_s + (B + u A), the running
    // sums of h g and h g delta) to rounding, and the command is the law's
    // of the sample.
    let recs = read_samples(&out.join("samples.csv")).unwrap();
    let (h, g, d) = (1e-6f64, 1.3f64, -2.0f64);
    let mut x = 0.005f64;
    for r in &recs {
        assert!(
            (r.x - x).abs() <= 1e-12 * x.abs(),
            "k = {}: {} vs {x}",
            r.k,
            r.x
        );
        let u = tauguard::control::bfa(r.x, 0.01);
        assert_eq!(r.u, u);
        for _ in 0..r.steps {
            x += h * (g * (d + u));
        }
    }
    // (read as text: serde_json's default float parser may miss by an ulp)
    let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
    let final_x: f64 = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("\"final_x\": "))
        .unwrap()
        .trim_end_matches(',')
        .parse()
        .unwrap();
    assert!((final_x - x).abs() <= 1e-12 * x.abs(), "{final_x} vs {x}");
}

#[test]
fn declared_bounds_are_the_ones_the_theory_uses() {
    let _g = process_lock();
    let dir = fresh_dir("knob-bounds");
    let scn = samg1_with(
        &dir,
        "bounds",
        "0.2",
        &[],
        "\n[bounds]\ng1 = 0.8\ng2 = 2.0\ndbar = 4.6\n",
    );
    let out = dir.join("run");
    let o = run_mode(&scn, "lockstep", &out);
    assert_code(&o, 0);
    let tau_star = 0.01 / 121.0; // eps/(g2 c1 + 1)^2 with the declared g2 = 2
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("GUARANTEE IS VOID"),
        "tau = 1.38e-4 > {tau_star}"
    );
    let s = json(&out.join("summary.json"));
    assert!((s["tau_star"].as_f64().unwrap() - tau_star).abs() < 1e-18);
    assert_eq!(s["final_set_bound"].as_f64(), Some(4.6 / 5.6 * 0.01));
    assert_eq!(s["div34_bound"].as_f64(), Some(5.0 / 6.0 * 0.01));
    // Every hold of 138 steps is above that tau* (82.6 steps), and flagged
    // (only the last, cut to 38 steps by the end, is not).
    let holds = &s["holds"];
    let recs = read_samples(&out.join("samples.csv")).unwrap();
    let above = recs
        .iter()
        .filter(|r| r.steps as f64 * 1e-6 > tau_star)
        .count() as u64;
    assert_eq!(above, recs.len() as u64 - 1);
    assert!(above > 1000);
    assert_eq!(holds["over_tau_star"].as_u64(), Some(above), "{holds}");
    let v = Csv::read(&out.join("violations.csv"));
    assert_eq!(Some(v.rows.len() as u64), holds["over_tau_star"].as_u64());
    // The plant is the model's: the same samples as without [bounds].
    let plain = dir.join("plain");
    sim(&samg1_with(&dir, "plain", "0.2", &[], ""), &plain);
    assert!(
        std::fs::read(out.join("samples.csv"))
            .unwrap()
            .split(|b| *b == b'\n')
            .map(|l| l.split(|b| *b == b',').take(4).collect::<Vec<_>>())
            .eq(std::fs::read(plain.join("samples.csv"))
                .unwrap()
                .split(|b| *b == b'\n')
                .map(|l| l.split(|b| *b == b',').take(4).collect::<Vec<_>>())),
        "k, t, x and u are the model's"
    );
}

#[test]
fn trajectory_points_sets_the_envelope_resolution() {
    let _g = process_lock();
    let dir = fresh_dir("knob-points");
    let scn = samg1_with(
        &dir,
        "pts",
        "0.5",
        &[],
        "\n[output]\ntrajectory_points = 500\n",
    );
    for (what, out) in [("sim", dir.join("sim")), ("lockstep", dir.join("lockstep"))] {
        if what == "sim" {
            sim(&scn, &out);
        } else {
            lockstep(&scn, &out);
        }
        let traj = read_trajectory(&out.join("trajectory.csv")).unwrap();
        // 500 strides of 1000 steps, after the initial state
        assert_eq!(traj.len(), 501, "{what}");
        assert!(traj[1..]
            .iter()
            .enumerate()
            .all(|(i, p)| (p.t - (i as f64 + 1.0) * 1e-3).abs() < 1e-12));
        let env = traj
            .iter()
            .map(|p| p.x_min.abs().max(p.x_max.abs()))
            .fold(0.0, f64::max);
        assert_eq!(
            env,
            json(&out.join("summary.json"))["max_abs_x"]
                .as_f64()
                .unwrap()
        );
    }
}

#[test]
fn spin_waits_and_publish_every_thins_the_published_states() {
    let _g = process_lock();
    let dir = fresh_dir("knob-spin");
    let scn = samg1_with(
        &dir,
        "spin",
        "0.3",
        &[
            ("core = 1\n", "core = 1\nwait = \"spin\"\n"),
            ("core = 0\n", "core = 0\npublish_every = 23\n"),
            // A SCHED_FIFO spinner would own core 1: spin without it here.
            ("fifo_priority = 80\n", ""),
        ],
        "",
    );
    let run = dir.join("run");
    assert_code(&run_mode(&scn, "realtime", &run), 0);
    let ctl = json(&run.join("controller.json"));
    assert_eq!(ctl["wait"]["kind"], "spin", "{}", ctl["wait"]);
    assert_eq!(ctl["wait"]["margin_ns"], 0);
    assert_eq!(ctl["margin_calibrated"], false);
    // Every state the controller sampled was published at a multiple of 23
    // steps (of 32 while the plant caught up after a stall).
    let c = Csv::read(&run.join("controller.csv"));
    let sent = c.rows_where("status", "sent");
    // (By chance, one step in 8 is on that grid: 20 samples are plenty.)
    assert!(sent.len() >= 20, "{} samples sent", sent.len());
    let odd: Vec<u64> = sent
        .iter()
        .map(|r| c.get::<u64>(r, "state_step"))
        .filter(|s| s % 23 != 0 && s % 32 != 0)
        .collect();
    assert!(
        odd.is_empty(),
        "states published off the 23-step grid: {odd:?}"
    );
    assert_realtime_verdict_agrees(&run, &json(&run.join("summary.json")));
}

#[test]
fn catchup_sleep_watchdog_periods_and_a_nonzero_safe_command_in_realtime() {
    let _g = process_lock();
    let dir = fresh_dir("knob-catchup");
    let scn = samg1_with(
        &dir,
        "catchup",
        "1.0",
        &[
            (
                "core = 1\n",
                "core = 1\nwait = \"sleep\"\noverrun = \"catchup\"\n",
            ),
            (
                "core = 0\n",
                "core = 0\nwatchdog_periods = 3\nsafe_command = 0.5\n",
            ),
        ],
        "",
    );
    let run = dir.join("run");
    let mut launcher = spawn_tauguard(&[
        "run",
        scn.to_str().unwrap(),
        "--mode",
        "realtime",
        "--out",
        run.to_str().unwrap(),
        "--no-plot",
    ]);
    wait_until(Duration::from_secs(30), "samples flowing", || {
        std::fs::metadata(run.join("samples.csv")).is_ok_and(|m| m.len() > 50_000)
            && run.join("processes.json").exists()
    });
    let ctl_pid = json(&run.join("processes.json"))["controller_pid"]
        .as_u64()
        .unwrap();
    signal(ctl_pid, Signal::SIGSTOP);
    std::thread::sleep(Duration::from_millis(60));
    signal(ctl_pid, Signal::SIGCONT);
    let st = wait_with_watchdog(&mut launcher, Duration::from_secs(30), "launcher");
    assert_eq!(st.code(), Some(0), "{}", stderr_text(&mut launcher));
    let s = json(&run.join("summary.json"));
    let ctl = &s["controller"];
    assert_eq!(ctl["wait"]["kind"], "sleep");
    assert_eq!(ctl["overrun"], "catchup");
    // Frozen 60 ms: it woke past its next deadline. Catching up, it skips
    // no index: every missed row is a tick on a stale state.
    let m = &ctl["monitor"];
    assert!(m["overruns"].as_u64().unwrap() >= 1, "{m}");
    assert_eq!(m["missed"], ctl["stale_skipped"], "{m}");
    let c = Csv::read(&run.join("controller.csv"));
    assert_eq!(
        Some(c.rows_where("status", "missed").len() as u64),
        m["missed"].as_u64()
    );
    // The watchdog engaged 3 periods after the last command, every time,
    // and held u = 0.5 until the controller was back.
    let engaged = watchdog_rows_agree(&run, &s, 3);
    assert!(!engaged.is_empty());
    assert_eq!(s["watchdog"]["safe_command"], 0.5);
    let t = Csv::read(&run.join("timing.csv"));
    let mut effects: Vec<u64> = t
        .rows
        .iter()
        .filter(|r| r[t.col("status")] == "applied" || r[t.col("status")] == "final")
        .map(|r| t.get(r, "effect_step"))
        .collect();
    effects.sort_unstable();
    let traj = read_trajectory(&run.join("trajectory.csv")).unwrap();
    let mut held = 0;
    for &w in &engaged {
        let back = effects
            .iter()
            .copied()
            .find(|&e| e >= w)
            .unwrap_or(u64::MAX);
        for p in &traj {
            let n = (p.t / 1e-6).round() as u64;
            if n > w && n <= back {
                assert_eq!(p.u, 0.5, "step {n}, safe from {w} to {back}");
                held += 1;
            }
        }
    }
    assert!(held >= 100, "{held} trajectory points in the safe state");
}
