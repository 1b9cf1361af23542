//! Python on the wire (the package python/ installed with `pip install
//! ./python`, on iceoryx2's own Python bindings from PyPI; examples/python/):
//! the BFA controller is byte-identical to the built-in one in lockstep, from
//! the clone and copied into a folder of its own, and the plant driver, which
//! records nothing, is judged by tauguard's observer. The virtual environment
//! is made when missing (util::python_iceoryx2): a machine without python3
//! fails these tests.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use crate::util::*;

fn example(name: &str) -> String {
    root()
        .join("examples/python")
        .join(name)
        .canonicalize()
        .unwrap()
        .to_str()
        .unwrap()
        .to_string()
}

/// `expr` (a Python expression over `w`, the module) as JSON, evaluated by
/// the venv's Python in a fresh folder outside the repository's Python
/// sources: the `tauguard_wire` it imports is the one `pip install
/// ./python` installed, which the answer's `"file"` proves.
fn installed_wire(name: &str, expr: &str) -> serde_json::Value {
    let py = python_iceoryx2();
    let o = Command::new(&py)
        .current_dir(fresh_dir(name))
        .args([
            "-c",
            &format!(
                "import ctypes, json, tauguard_wire as w\n\
                 print(json.dumps({{'file': w.__file__, 'got': {expr}}}))"
            ),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let file = v["file"].as_str().unwrap();
    assert!(
        file.contains("/site-packages/tauguard_wire/"),
        "not the installed package: {file}"
    );
    v["got"].clone()
}

/// Runs scenario `name` in sim and in lockstep with `controller` (a
/// command line) into `dir`, and checks the two `samples.csv` are the same
/// bytes and that the external controller answered every sample.
fn lockstep_is_byte_identical_to_sim(dir: &Path, name: &str, controller: &str) {
    let sim = dir.join(format!("{name}-sim"));
    let o = run_tauguard(
        &[
            "sim",
            scenario(name).to_str().unwrap(),
            "--out",
            sim.to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(120),
    );
    assert_code(&o, 0);
    let run = dir.join(format!("{name}-python"));
    let o = run_tauguard(
        &[
            "run",
            scenario(name).to_str().unwrap(),
            "--mode",
            "lockstep",
            "--controller-command",
            controller,
            "--out",
            run.to_str().unwrap(),
            "--no-plot",
        ],
        Duration::from_secs(240),
    );
    assert_code(&o, 0);
    let a = std::fs::read(sim.join("samples.csv")).unwrap();
    let b = std::fs::read(run.join("samples.csv")).unwrap();
    assert!(a.len() > 1000, "{name}");
    assert!(
        a == b,
        "{name}: the Python controller's samples.csv differs"
    );
    // It was Python that answered: the built-in controller writes these.
    assert!(!run.join("controller.csv").exists(), "{name}");
    let s = json(&run.join("summary.json"));
    assert_eq!(s["complete"], true, "{name}");
    assert_eq!(s["observer"]["agrees"], true, "{name}");
    assert_eq!(s["observer"]["feed"]["commands"], s["samples"], "{name}");
}

#[test]
fn the_python_structures_have_the_rust_layout() {
    use std::mem::{offset_of, size_of};
    use tauguard::transport::msg::IntervalReport;
    use tauguard::transport::{ControlCommand, PlantState};
    let got = installed_wire(
        "python-layout",
        "{c.__name__: [ctypes.sizeof(c)] + [getattr(c, f[0]).offset for f in c._fields_] \
         for c in (w.PlantState, w.ControlCommand, w.IntervalReport)}",
    );
    macro_rules! layout {
        ($t:ty; $($f:ident),*) => { serde_json::json!([size_of::<$t>(), $(offset_of!($t, $f)),*]) };
    }
    assert_eq!(
        got["PlantState"],
        layout!(PlantState; layout_version, flags, seq, step, t, sigma, u_applied, u_k,
            mono_ns, t0_ns, u_effect_step, sigma_min, sigma_max, first_exit, dim, reserved, x)
    );
    assert_eq!(
        got["ControlCommand"],
        layout!(ControlCommand; layout_version, flags, k, u, state_seq, state_step,
            sigma_sampled, wake_ns, publish_ns, run_tag)
    );
    assert_eq!(
        got["IntervalReport"],
        layout!(IntervalReport; layout_version, flags, k, sample_step, effect_step, end_step,
            sigma_sampled, sigma_min, sigma_max, first_exit, exit_sigma, exits, non_finite,
            u, run_tag, sigma_end)
    );
}

/// The flags and constants of the installed tauguard_wire are Rust's.
#[test]
fn the_python_wire_constants_are_rust_s() {
    use tauguard::transport::msg;
    let names = [
        ("LAYOUT_VERSION", u64::from(msg::LAYOUT_VERSION)),
        ("STATE_FINAL", msg::STATE_FINAL.into()),
        ("STATE_SAFE", msg::STATE_SAFE.into()),
        ("STATE_STOP", msg::STATE_STOP.into()),
        ("STATE_SAMPLE", msg::STATE_SAMPLE.into()),
        ("STATE_WARMUP", msg::STATE_WARMUP.into()),
        ("CMD_FINAL", msg::CMD_FINAL.into()),
        ("CMD_STOP", msg::CMD_STOP.into()),
        ("CMD_WARMUP", msg::CMD_WARMUP.into()),
        ("FEED_CUT", msg::FEED_CUT.into()),
        ("FEED_SAFE", msg::FEED_SAFE.into()),
        ("NO_COMMAND", msg::NO_COMMAND),
    ];
    let list = names.map(|(n, _)| format!("'{n}'")).join(",");
    let got = installed_wire(
        "python-constants",
        &format!("{{n: getattr(w, n) for n in [{list}]}}"),
    );
    for (n, v) in names {
        assert_eq!(got[n], v, "{n}");
    }
}

#[test]
fn the_python_controller_in_lockstep_is_byte_identical_to_the_built_in_one() {
    let py = python_iceoryx2();
    let _g = process_lock();
    let dir = fresh_dir("python-controller");
    let cmd = format!("{} {}", py.display(), example("bfa_controller.py"));
    for name in ["samg1", "lvb-linear", "ic-0.201"] {
        lockstep_is_byte_identical_to_sim(&dir, name, &cmd);
    }
}

/// A user starts their law by copying bfa_controller.py into a folder of
/// their own (issue 25: the copy failed with `No module named
/// 'tauguard_wire'`). With the package installed, the copy, alone in a
/// folder with no tauguard_wire and no ../../python, runs samg1 in
/// lockstep byte-identical to the built-in law.
#[test]
fn a_copy_of_the_python_controller_in_a_folder_of_its_own_is_byte_identical_to_the_built_in_one() {
    let py = python_iceoryx2();
    let _g = process_lock();
    let dir = fresh_dir("python-copied-controller");
    let own = dir.join("my-law").join("controllers");
    std::fs::create_dir_all(&own).unwrap();
    let copy = own.join("my_controller.py");
    std::fs::copy(example("bfa_controller.py"), &copy).unwrap();
    // Nothing beside it or where the clone fallback looks.
    assert!(!own.join("tauguard_wire.py").exists());
    assert!(!own.join("../../python").exists());
    let cmd = format!("{} {}", py.display(), copy.display());
    lockstep_is_byte_identical_to_sim(&dir, "samg1", &cmd);
}

/// dc-motor-python (1 s) with the Python driver as the plant side.
fn python_plant(mode: &str) -> (serde_json::Value, PathBuf) {
    let py = python_iceoryx2();
    let dir = fresh_dir(&format!("python-plant-{mode}"));
    let scn = scenario_variant(
        &dir,
        "dc-motor-python",
        "dcpy",
        &[("duration = 2.0", "duration = 1.0")],
    );
    let out = dir.join("run");
    let o = run_tauguard(
        &[
            "run",
            scn.to_str().unwrap(),
            "--mode",
            mode,
            "--plant-command",
            py.to_str().unwrap(),
            "--plant-arg",
            &example("motor_driver.py"),
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(180),
    );
    assert_code(&o, 0);
    (json(&out.join("summary.json")), out)
}

fn judged_by_tauguard(s: &serde_json::Value, out: &Path) {
    assert_eq!(s["complete"], true);
    // The driver wrote nothing: what the folder holds is tauguard's.
    assert!(!out.join("plant.json").exists());
    assert_eq!(s["observer"]["judged"], true, "{}", s["observer"]);
    assert!(s["observer"]["agrees"].is_null());
    assert_eq!(s["observer"]["verdict"], s["verdict"]["kind"]);
    assert_eq!(s["observer"]["feed"]["gaps"], 0);
    assert_eq!(s["observer"]["feed"]["foreign"], 0);
    for f in [
        "samples.csv",
        "timing.csv",
        "violations.csv",
        "excursions.csv",
        "trajectory.csv",
    ] {
        assert!(out.join(f).exists(), "{f}");
    }
    // The rows the observer streamed during the run were moved into place.
    assert!(!out.join(tauguard::launch::OBSERVED_ROWS).exists());
    // One row per command, every one whole.
    let rows = read_samples(&out.join("samples.csv")).unwrap();
    assert_eq!(Some(rows.len() as u64), s["samples"].as_u64());
    // One trajectory point per interval the feed reported.
    let points = read_trajectory(&out.join("trajectory.csv")).unwrap();
    assert_eq!(
        Some(points.len() as u64),
        s["observer"]["feed"]["reports"].as_u64()
    );
    assert_csvs_end_at_a_row_boundary(out);
    let log = std::fs::read_to_string(out.join("plant.log")).unwrap_or_default();
    assert!(!log.contains("tauguard-plant"), "{log}");
}

#[test]
fn the_python_plant_driver_in_lockstep_is_judged_by_tauguard() {
    let _g = process_lock();
    let (s, out) = python_plant("lockstep");
    judged_by_tauguard(&s, &out);
    assert_eq!(s["mode"], "lockstep");
    assert_eq!(s["samples"].as_u64(), Some(500), "1 s at tau = 2 ms");
    assert_eq!(s["controller"]["samples"], s["samples"]);
    assert_eq!(s["observer"]["feed"]["reports"].as_u64(), Some(501));
    // The encoder quantizes the speed: the sampled x_k are multiples of 1e-3 rad/s.
    let recs = read_samples(&out.join("samples.csv")).unwrap();
    assert_eq!(recs.len(), 500);
    assert!(
        recs.iter()
            .all(|r| ((r.x / 1e-3).round() * 1e-3 - r.x).abs() < 1e-9),
        "encoder resolution"
    );
    // The PWM stage: every command takes effect 2 ticks (20 us) late, as
    // tauguard measured it on the driver's clock.
    let t = Csv::read(&out.join("timing.csv"));
    let applied = t.rows_where("status", "applied");
    assert_eq!(applied.len(), 499);
    assert!(applied.iter().all(|r| t.get::<u64>(r, "delay_steps") == 2));
    assert_eq!(s["timing"]["counts"]["delayed"].as_u64(), Some(500));
    assert!(
        s["verdict_line"].as_str().unwrap().contains("Div 4"),
        "{}",
        s["verdict_line"]
    );
    assert!(s["verdict"]["kind"].as_str().unwrap().starts_with("held"));
    assert!(s["max_abs_x"].as_f64().unwrap() > 0.0);
}

#[test]
fn the_python_plant_driver_in_realtime_is_judged_by_tauguard() {
    let _g = process_lock();
    let (s, out) = python_plant("realtime");
    judged_by_tauguard(&s, &out);
    let t = Csv::read(&out.join("timing.csv"));
    let applied = t.rows_where("status", "applied").len() as u64;
    assert!(applied > 0);
    // Every delay includes the PWM stage's 2 ticks.
    assert!(s["timing"]["delay_ns"]["min"].as_u64().unwrap() >= 20_000);
    // The verdict is the one its counts give (a slow Python loop or a VM
    // stall may take the timing out of the region: then the excursions are
    // the timing's), and the motor obeys its declared bounds.
    assert_realtime_verdict_agrees(&out, &s);
    assert_eq!(
        s["excursion_classes"]["model_error"], 0,
        "{}",
        s["verdict_line"]
    );
}
