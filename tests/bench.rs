//! Each bench runs end to end on a tiny iteration count and writes
//! well-formed output (the numbers themselves are not asserted: this is a
//! shared, noisy machine).

use std::path::Path;
use std::time::Duration;

use crate::util::*;

fn hlog_tags(path: &Path) -> Vec<String> {
    read_hlog(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .into_iter()
        .map(|(t, h)| {
            assert!(!h.is_empty(), "{}: tag {t} is empty", path.display());
            t
        })
        .collect()
}

#[test]
fn bench_engine_runs_and_writes_its_table() {
    let _g = process_lock();
    let dir = fresh_dir("bench-engine");
    let out = run_tauguard(
        &[
            "bench",
            "engine",
            "--scenario",
            scenario("ic-0.201").to_str().unwrap(),
            "--reps",
            "1",
            "--out",
            dir.to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_code(&out, 0);
    let t = json(&dir.join("engine.json"));
    for k in [
        "naive_steps_per_s",
        "engine_steps_per_s",
        "lockstep_steps_per_s",
        "lockstep_vs_engine",
        "engine_vs_naive",
        "board_lockstep_steps_per_s",
        "board_lockstep_vs_engine",
        "board_vs_pubsub_lockstep",
    ] {
        assert!(t[k].as_f64().is_some_and(|v| v > 0.0), "{k}: {}", t[k]);
    }
    assert!(t["lockstep_handshake_rtt_ns"]["count"].as_u64().unwrap() > 0);
    assert!(
        t["board_lockstep_handshake_rtt_ns"]["count"]
            .as_u64()
            .unwrap()
            > 0
    );
    // The floor was measured in the same run, and the handshake is stated
    // against it.
    assert!(t["floor_round_trip_ns"]["count"].as_u64().unwrap() > 0);
    assert_eq!(
        t["handshake_vs_floor_p50"].as_f64().unwrap(),
        t["lockstep_handshake_rtt_ns"]["p50"].as_u64().unwrap() as f64
            / t["floor_round_trip_ns"]["p50"].as_u64().unwrap() as f64
    );
    // The ratios are the JSON's own rates divided.
    let f = |k: &str| t[k].as_f64().unwrap();
    assert_eq!(
        f("engine_vs_naive"),
        f("engine_steps_per_s") / f("naive_steps_per_s")
    );
    assert_eq!(
        f("lockstep_vs_engine"),
        f("lockstep_steps_per_s") / f("engine_steps_per_s")
    );
    // The state link on a blackboard, measured in the same rounds.
    assert_eq!(
        f("board_vs_pubsub_lockstep"),
        f("board_lockstep_steps_per_s") / f("lockstep_steps_per_s")
    );
    assert_eq!(
        hlog_tags(&dir.join("engine.hlog")),
        vec![
            "lockstep_handshake_rtt_ns".to_string(),
            "board_lockstep_handshake_rtt_ns".to_string()
        ]
    );
    assert!(std::fs::read_to_string(dir.join("engine-percentiles.svg"))
        .unwrap()
        .contains("<text"));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("lockstep (publish-subscribe) / in-process")
            && text.contains("lockstep (blackboard) / in-process")
            && text.contains("goal >= 0.80x")
            && text.contains("handshake round trip p50 / floor round trip p50"),
        "{text}"
    );
}

#[test]
fn bench_wakeup_runs_and_writes_its_table_histograms_and_plot() {
    let _g = process_lock();
    let dir = fresh_dir("bench-wakeup");
    let out = run_tauguard(
        &[
            "bench",
            "wakeup",
            "--seconds",
            "0.2",
            "--strategies",
            "sleep,hybrid",
            "--out",
            dir.to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_code(&out, 0);
    let t = json(&dir.join("wakeup.json"));
    assert!(t["machine"]["kernel_release"]
        .as_str()
        .is_some_and(|s| !s.is_empty()));
    assert_eq!(
        t["table"].as_array().unwrap().len(),
        6,
        "3 loops x 2 strategies"
    );
    assert_eq!(t["goals"].as_array().unwrap().len(), 2);
    let tags = hlog_tags(&dir.join("wakeup.hlog"));
    assert!(
        tags.contains(&"hybrid.controller.period_error_ns".to_string()),
        "{tags:?}"
    );
    assert!(
        tags.contains(&"sleep.bare_rt.latency_ns".to_string()),
        "{tags:?}"
    );
    assert!(std::fs::read_to_string(dir.join("wakeup-percentiles.svg"))
        .unwrap()
        .contains("<text"));
    let text = String::from_utf8_lossy(&out.stdout);
    for s in [
        "PREEMPT_RT",
        "clocksource",
        "SCHED_FIFO available",
        "goal <= 1.10x",
        "plant step budget use",
    ] {
        assert!(text.contains(s), "missing {s:?} in\n{text}");
    }
}

#[test]
fn bench_transport_runs_every_transport_and_writes_its_table() {
    let _g = process_lock();
    let dir = fresh_dir("bench-transport");
    let out = run_tauguard(
        &[
            "bench",
            "transport",
            "--round-trips",
            "200",
            "--rounds",
            "1",
            "--out",
            dir.to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_code(&out, 0);
    let tags = hlog_tags(&dir.join("transport.hlog"));
    for t in [
        "floor",
        "tauguard",
        "tauguard_board",
        "raw_iceoryx2",
        "raw_blackboard",
        "raw_blackboard_16",
        "raw_request_response",
        "unix_socket",
        "udp",
        "pipe",
    ] {
        assert!(tags.contains(&t.to_string()), "{tags:?}");
    }
    let t = json(&dir.join("transport.json"));
    assert!(t.to_string().contains("raw_iceoryx2"));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("one-way p50 / floor")
            && text.contains("goal <= 2.5x")
            && text.contains("goal <= 1.1x")
            && text.contains("goal >= 5x")
            && text.contains("tauguard link, state on a blackboard"),
        "{text}"
    );
    assert!(
        std::fs::read_to_string(dir.join("transport-percentiles.svg"))
            .unwrap()
            .contains("<text")
    );
}

#[test]
fn bench_transport_ratios_are_computed_from_its_own_percentiles() {
    let _g = process_lock();
    let dir = fresh_dir("bench-transport-ratios");
    let out = run_tauguard(
        &[
            "bench",
            "transport",
            "--round-trips",
            "300",
            "--rounds",
            "2",
            "--out",
            dir.to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_code(&out, 0);
    let t = json(&dir.join("transport.json"));
    let rows = t["transports"].as_array().unwrap();
    let p = |tag: &str, q: &str| {
        rows.iter()
            .find(|r| r["transport"] == tag)
            .unwrap_or_else(|| panic!("no {tag}"))["one_way_ns"][q]
            .as_u64()
            .unwrap()
    };
    let ratio = |a: u64, b: u64| a as f64 / b.max(1) as f64;
    let log = read_hlog(&dir.join("transport.hlog")).unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    for r in rows {
        let tag = r["transport"].as_str().unwrap();
        assert_eq!(
            r["p50_vs_floor"].as_f64().unwrap(),
            ratio(p(tag, "p50"), p("floor", "p50")),
            "{tag}"
        );
        assert_eq!(
            r["p99_vs_floor"].as_f64().unwrap(),
            ratio(p(tag, "p99"), p("floor", "p99")),
            "{tag}"
        );
        // The JSON's percentiles are its histogram's (the .hlog).
        let h = &log.iter().find(|(t, _)| t == tag).unwrap().1;
        let mut hp = serde_json::to_value(h.percentiles()).unwrap();
        let mut jp = r["one_way_ns"].clone();
        let (hm, jm) = (
            hp["mean"].take().as_f64().unwrap(),
            jp["mean"].take().as_f64().unwrap(),
        );
        assert_eq!(jp, hp, "{tag}");
        assert!((hm - jm).abs() <= 1e-12 * hm, "{tag}: mean {jm} vs {hm}");
        assert_eq!(
            hp["count"].as_u64(),
            Some(2 * 300),
            "{tag}: every round trip"
        );
        // and the printed table shows them
        let label = r["label"].as_str().unwrap();
        let line = text
            .lines()
            .find(|l| l.starts_with(label))
            .unwrap_or_else(|| panic!("no row {label} in\n{text}"));
        assert!(
            line.contains(&format!("{:.2}x", r["p50_vs_floor"].as_f64().unwrap())),
            "{line}"
        );
    }
    let g = &t["goals"];
    assert_eq!(
        g["tauguard_vs_floor_p50"].as_f64().unwrap(),
        ratio(p("tauguard", "p50"), p("floor", "p50"))
    );
    assert_eq!(
        g["tauguard_vs_floor_met"].as_bool().unwrap(),
        g["tauguard_vs_floor_p50"].as_f64().unwrap() <= 2.5
    );
    assert_eq!(
        g["tauguard_vs_raw_pubsub_p50"].as_f64().unwrap(),
        ratio(p("tauguard", "p50"), p("raw_iceoryx2", "p50"))
    );
    assert_eq!(
        g["tauguard_vs_raw_pubsub_p99"].as_f64().unwrap(),
        ratio(p("tauguard", "p99"), p("raw_iceoryx2", "p99"))
    );
    assert_eq!(
        g["tauguard_board_vs_floor_p50"].as_f64().unwrap(),
        ratio(p("tauguard_board", "p50"), p("floor", "p50"))
    );
    assert_eq!(
        g["tauguard_board_vs_tauguard_p50"].as_f64().unwrap(),
        ratio(p("tauguard_board", "p50"), p("tauguard", "p50"))
    );
    assert_eq!(
        g["blackboard_vs_pubsub_p50"].as_f64().unwrap(),
        ratio(p("raw_blackboard", "p50"), p("raw_iceoryx2", "p50"))
    );
    assert_eq!(
        g["unix_socket_vs_tauguard_p50"].as_f64().unwrap(),
        ratio(p("unix_socket", "p50"), p("tauguard", "p50"))
    );
    assert_eq!(
        g["tauguard_vs_raw_pubsub_met"].as_bool().unwrap(),
        g["tauguard_vs_raw_pubsub_p50"].as_f64().unwrap() <= 1.1
            && g["tauguard_vs_raw_pubsub_p99"].as_f64().unwrap() <= 1.1
    );
}
