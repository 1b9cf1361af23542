//! The run folder as README.md and RELIABILITY.md describe it: the
//! trajectory envelope keeps every peak, the plots draw the recorded data,
//! whole files are renamed into place, CSV rows are whole, and the `.hlog`
//! files are read by an independent HdrHistogram implementation.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use crate::util::*;

fn sim(scn: &Path, out: &Path, plot: bool) {
    let mut args = vec!["sim", scn.to_str().unwrap(), "--out", out.to_str().unwrap()];
    if !plot {
        args.push("--no-plot");
    }
    assert_code(&run_tauguard(&args, Duration::from_secs(120)), 0);
}

#[test]
fn the_trajectory_envelope_holds_the_largest_state_of_every_step() {
    let _g = process_lock();
    let dir = fresh_dir("envelope");
    for name in ["samg1", "ic-0.201", "pert"] {
        let out = dir.join(name);
        sim(&scenario(name), &out, false);
        let s = json(&out.join("summary.json"));
        let traj = read_trajectory(&out.join("trajectory.csv")).unwrap();
        let env = traj
            .iter()
            .map(|p| p.x_min.abs().max(p.x_max.abs()))
            .fold(0.0, f64::max);
        assert_eq!(env, s["max_abs_x"].as_f64().unwrap(), "{name}");
        assert!(
            traj.iter().all(|p| p.x_min <= p.x && p.x <= p.x_max),
            "{name}: a point outside its own envelope"
        );
        // 20000 points by default, plus the initial state
        assert_eq!(traj.len(), 20_001, "{name}");
    }
}

/// The `points="x,y x,y ..."` of every `<polyline>` with `attrs` in `svg`.
fn polylines(svg: &str, attrs: &str) -> Vec<Vec<(f64, f64)>> {
    svg.split("<polyline ")
        .skip(1)
        .filter(|p| p.split("/>").next().unwrap().contains(attrs))
        .map(|p| {
            let pts = p
                .split("points=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap();
            pts.split_whitespace()
                .map(|xy| {
                    let (x, y) = xy.split_once(',').unwrap();
                    (x.parse().unwrap(), y.parse().unwrap())
                })
                .collect()
        })
        .collect()
}

/// Least-squares `pixel = a + b value`; returns (a, b, largest residual).
fn affine(values: &[f64], pixels: &[f64]) -> (f64, f64, f64) {
    assert_eq!(values.len(), pixels.len());
    let n = values.len() as f64;
    let (mv, mp) = (
        values.iter().sum::<f64>() / n,
        pixels.iter().sum::<f64>() / n,
    );
    let cov: f64 = values
        .iter()
        .zip(pixels)
        .map(|(v, p)| (v - mv) * (p - mp))
        .sum();
    let var: f64 = values.iter().map(|v| (v - mv) * (v - mv)).sum();
    let b = cov / var;
    let a = mp - b * mv;
    let worst = values
        .iter()
        .zip(pixels)
        .map(|(v, p)| (a + b * v - p).abs())
        .fold(0.0, f64::max);
    (a, b, worst)
}

/// A plotted series is its data: the same number of points, each the same
/// affine image of (t, value) up to the pixel rounding, time to the right,
/// values up. Returns the value axis' `(a, b)`.
fn series_is(what: &str, pts: &[(f64, f64)], data: &[(f64, f64)]) -> (f64, f64) {
    assert_eq!(pts.len(), data.len(), "{what}: points vs data rows");
    let (t, v): (Vec<f64>, Vec<f64>) = data.iter().copied().unzip();
    let (px, py): (Vec<f64>, Vec<f64>) = pts.iter().copied().unzip();
    let (_, bt, et) = affine(&t, &px);
    let (a, bv, ev) = affine(&v, &py);
    assert!(bt > 0.0 && bv < 0.0, "{what}: axes {bt} {bv}");
    assert!(
        et <= 1.0 && ev <= 1.0,
        "{what}: the plot is not the data (worst residuals {et:.2} px in t, {ev:.2} px in the value)"
    );
    (a, bv)
}

#[test]
fn the_plots_draw_the_recorded_data() {
    let _g = process_lock();
    let dir = fresh_dir("plots-data");
    let h = 1e-6;
    for name in ["ic-0.201", "samg1"] {
        let out = dir.join(name);
        sim(&scenario(name), &out, true);
        let scn = tauguard::Scenario::load(&out.join("scenario.toml")).unwrap();
        let traj = read_trajectory(&out.join("trajectory.csv")).unwrap();
        // x.svg: the envelope's upper and lower lines.
        let svg = std::fs::read_to_string(out.join("x.svg")).unwrap();
        let lines = polylines(&svg, "opacity=\"0.5\" stroke=\"#0000FF\"");
        assert_eq!(lines.len(), 2, "{name}: x_max and x_min");
        let upper: Vec<(f64, f64)> = traj.iter().map(|p| (p.t, p.x_max)).collect();
        let lower: Vec<(f64, f64)> = traj.iter().map(|p| (p.t, p.x_min)).collect();
        series_is(&format!("{name} x.svg x_max"), &lines[0], &upper);
        series_is(&format!("{name} x.svg x_min"), &lines[1], &lower);
        // u.svg: the held command, a staircase over the samples (every
        // stride-th, each stair as long as stride holds).
        let samples = read_samples(&out.join("samples.csv")).unwrap();
        let stride = (samples.len() / 4000).max(1);
        let stairs: Vec<(f64, f64)> = samples
            .iter()
            .step_by(stride)
            .flat_map(|s| {
                [
                    (s.t, s.u),
                    (s.t + (stride as f64) * s.steps as f64 * h, s.u),
                ]
            })
            .collect();
        let svg = std::fs::read_to_string(out.join("u.svg")).unwrap();
        let stair = polylines(&svg, "opacity=\"1\" stroke=\"#0000FF\"")
            .into_iter()
            .max_by_key(|p| p.len())
            .unwrap();
        series_is(&format!("{name} u.svg"), &stair, &stairs);
        // x-zoom.svg only when the state went far (beyond 20 eps): the same
        // data clipped to +-1.15 eps, with the barrier dashed at +-eps.
        let far = traj
            .iter()
            .any(|p| p.x_min.abs().max(p.x_max.abs()) > 20.0 * scn.eps);
        let zoom = out.join("x-zoom.svg");
        assert_eq!(zoom.exists(), far, "{name}: x-zoom.svg");
        if far {
            let svg = std::fs::read_to_string(&zoom).unwrap();
            let lines = polylines(&svg, "opacity=\"0.5\" stroke=\"#0000FF\"");
            let frame = 1.15 * scn.eps;
            let clipped: Vec<(f64, f64)> = traj
                .iter()
                .map(|p| (p.t, p.x_max.clamp(-frame, frame)))
                .collect();
            let (a, b) = series_is(&format!("{name} x-zoom.svg"), &lines[0], &clipped);
            let red = polylines(&svg, "stroke=\"#FF0000\" stroke-width=\"2\"");
            for level in [scn.eps, -scn.eps] {
                let y = a + b * level;
                assert!(
                    red.iter()
                        .any(|l| l.len() == 2 && l.iter().all(|p| (p.1 - y).abs() <= 1.0)),
                    "{name}: no barrier line at {level} (pixel {y:.1})"
                );
            }
        }
    }
}

#[test]
fn whole_file_outputs_are_renamed_into_place() {
    let _g = process_lock();
    let dir = fresh_dir("atomic");
    let scn = scenario_variant(&dir, "ic-0.201", "at", &[]);
    // `--out` takes only a new or empty folder, so what is rewritten in
    // place is what a run folder gets again: its plots (`report --plot`),
    // and the processes' reports when they are started by hand.
    let run = dir.join("run");
    let out = run_tauguard(
        &[
            "run",
            scn.to_str().unwrap(),
            "--mode",
            "lockstep",
            "--out",
            run.to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_code(&out, 0);
    let plots = ["x.svg", "x-zoom.svg", "u.svg"];
    for p in plots {
        std::fs::remove_file(run.join(p)).unwrap();
    }
    link_before_writing(&run, &plots);
    let out = run_tauguard(
        &["report", run.to_str().unwrap(), "--plot"],
        Duration::from_secs(120),
    );
    assert_code(&out, 0);
    assert_renamed_into_place(&run, &plots);
    let reports = ["plant.json", "controller.json", "plant.hlog"];
    link_before_writing(&dir.join("rerun"), &reports);
    rerun_on_run_id(&dir, tauguard::transport::RunId::fresh("atomic").as_str());
    assert_renamed_into_place(&dir.join("rerun"), &reports);
}

#[test]
fn a_csv_row_cut_mid_field_is_refused() {
    let _g = process_lock();
    let dir = fresh_dir("cut-row");
    let out = dir.join("run");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "cut",
        &[("duration = 5.0", "duration = 0.1")],
    );
    sim(&scn, &out, false);
    for (file, read) in [
        (
            "samples.csv",
            (|p: &Path| read_samples(p).map(|v| v.len())) as fn(&Path) -> std::io::Result<usize>,
        ),
        ("trajectory.csv", |p: &Path| {
            read_trajectory(p).map(|v| v.len())
        }),
    ] {
        let p = out.join(file);
        let whole = std::fs::read(&p).unwrap();
        let rows = read(&p).expect("the whole file reads");
        // The last row cut inside its last field: still as many fields.
        std::fs::write(&p, &whole[..whole.len() - 2]).unwrap();
        let e = read(&p).expect_err("a cut row must not be read as a row");
        let m = e.to_string();
        assert!(
            m.contains(file) && m.contains(&format!(":{}:", rows + 1)) && m.contains("cut"),
            "{m}"
        );
        // `tauguard report --plot` says so instead of plotting a wrong value.
        let rep = run_tauguard(
            &["report", out.to_str().unwrap(), "--plot"],
            Duration::from_secs(60),
        );
        assert_code(&rep, 2);
        assert!(output_text(&rep).contains("cut"), "{}", output_text(&rep));
        std::fs::write(&p, &whole).unwrap();
    }
}

const READ_HLOG: &str = r#"
import json, sys
from hdrh.histogram import HdrHistogram
from hdrh.log import HistogramLogReader
out = {}
reader = HistogramLogReader(sys.argv[1], HdrHistogram(1, 2**40, 3))
while True:
    h = reader.get_next_interval_histogram()
    if h is None:
        break
    out[h.get_tag()] = {
        "count": h.get_total_count(),
        "buckets": [
            [h.get_lowest_equivalent_value(i.value_iterated_to), i.count_added_in_this_iter_step]
            for i in h.get_recorded_iterator()
        ],
    }
print(json.dumps(out))
"#;

#[test]
fn the_hlog_files_are_read_alike_by_hdrhistogram_py() {
    // pip is busy for seconds on a fresh machine: not beside a realtime run.
    let _g = process_lock();
    let python = python_hdrhistogram();
    let dir = fresh_dir("hlog-py");
    let scn = scenario_variant(&dir, "samg1", "hl", &[("duration = 5.0", "duration = 0.3")]);
    let run = dir.join("run");
    assert_code(&run_mode(&scn, "realtime", &run), 0);
    let mut tags = 0;
    for (file, want) in [
        (
            "plant.hlog",
            &[
                "hold_ns",
                "hold_wall_ns",
                "delay_ns",
                "period_ns",
                "age_ns",
                "transport_ns",
                "step_cost_ns",
            ][..],
        ),
        (
            "controller.hlog",
            &[
                "period_ns",
                "period_error_ns",
                "wake_latency_ns",
                "staleness_ns",
                "compute_ns",
            ][..],
        ),
    ] {
        let path = run.join(file);
        let out = Command::new(&python)
            .args(["-c", READ_HLOG, path.to_str().unwrap()])
            .output()
            .unwrap();
        assert!(out.status.success(), "{file}: {}", output_text(&out));
        let py: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let ours = read_hlog(&path).unwrap();
        let names: Vec<&str> = ours.iter().map(|(t, _)| t.as_str()).collect();
        assert_eq!(names, want, "{file}");
        for (tag, h) in &ours {
            let p = h.percentiles();
            let q = &py[tag.as_str()];
            assert_eq!(q["count"].as_u64(), Some(p.count), "{file} {tag}: {q}");
            assert!(p.count > 0, "{file} {tag} is empty");
            // The same values in the same buckets, bucket by bucket.
            let buckets: Vec<(u64, u64)> = h
                .inner()
                .iter_recorded()
                .map(|v| {
                    (
                        h.inner().lowest_equivalent(v.value_iterated_to()),
                        v.count_since_last_iteration(),
                    )
                })
                .collect();
            let theirs: Vec<(u64, u64)> = q["buckets"]
                .as_array()
                .unwrap()
                .iter()
                .map(|b| (b[0].as_u64().unwrap(), b[1].as_u64().unwrap()))
                .collect();
            assert_eq!(buckets, theirs, "{file} {tag}");
            tags += 1;
        }
    }
    assert_eq!(tags, 12);
}

#[test]
fn sim_lockstep_and_realtime_write_one_summary_shape() {
    let _g = process_lock();
    let dir = fresh_dir("one-shape");
    let scn = scenario_variant(
        &dir,
        "samg1",
        "shape",
        &[("duration = 5.0", "duration = 0.2")],
    );
    let mut keys = Vec::new();
    for mode in ["sim", "lockstep", "realtime"] {
        let out = dir.join(mode);
        let args: Vec<&str> = if mode == "sim" {
            vec![
                "sim",
                scn.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--no-plot",
            ]
        } else {
            vec![
                "run",
                scn.to_str().unwrap(),
                "--mode",
                mode,
                "--out",
                out.to_str().unwrap(),
                "--no-plot",
            ]
        };
        let o = run_tauguard(&args, Duration::from_secs(120));
        assert!(
            o.status.code().is_some_and(|c| c == 0 || c == 1),
            "{mode}: {}",
            output_text(&o)
        );
        let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
        // One type reads all three.
        let r: tauguard::report::RunReport = serde_json::from_str(&text)
            .unwrap_or_else(|e| panic!("{mode}: summary.json is not a RunReport: {e}"));
        assert_eq!(r.schema, tauguard::rows::RECORDS_SCHEMA, "{mode}");
        assert!(!r.verdict_line.is_empty(), "{mode}");
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        keys.push((mode, k));
    }
    assert_eq!(
        keys[0].1, keys[1].1,
        "sim and lockstep summaries differ in shape"
    );
    assert_eq!(
        keys[1].1, keys[2].1,
        "lockstep and realtime summaries differ in shape"
    );
}
