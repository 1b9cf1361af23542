//! `tauguard map`: a grid of two knobs, each cell a run in process on every
//! core. A few cells are checked against `tauguard sim` of the same
//! scenario, and the files against each other.

use std::time::Duration;

use crate::util::*;

#[test]
fn map_cells_are_the_runs_sim_gives() {
    let _g = process_lock();
    let dir = fresh_dir("map");
    let out = dir.join("map");
    let o = run_tauguard(
        &[
            "map",
            "samg1",
            "--x",
            "tau=100e-6..200e-6:3",
            "--y",
            "delay=0..0.4:3",
            "--duration",
            "0.05",
            "--out",
            out.to_str().unwrap(),
        ],
        Duration::from_secs(120),
    );
    assert_code(&o, 0);
    let m = json(&out.join("map.json"));
    let cells = m["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 9);
    let csv = Csv::read(&out.join("map.csv"));
    assert_eq!(csv.rows.len(), 9);
    assert!(out.join("map.svg").exists());
    assert!(m["scaling"]["cells_per_second_one_core"].as_f64().unwrap() > 0.0);
    // Row by row of y, x fastest.
    assert!((cells[1]["x"].as_f64().unwrap() - 150e-6).abs() < 1e-18);
    assert!((cells[3]["y"].as_f64().unwrap() - 0.2).abs() < 1e-15);
    for c in [0usize, 4, 8, 2, 6] {
        let cell = &cells[c];
        let (tau, delay) = (cell["x"].as_f64().unwrap(), cell["y"].as_f64().unwrap());
        let name = format!("cell{c}");
        let scn = scenario_variant(
            &dir,
            "samg1",
            &name,
            &[
                ("duration = 5.0", "duration = 0.05"),
                ("tau = 1.38e-4", &format!("tau = {tau:e}")),
            ],
        );
        let mut text = std::fs::read_to_string(&scn).unwrap();
        text += &format!("\n[faults]\nseed = 1\ndelay = {{ every = 1, by = {delay:e} }}\n");
        std::fs::write(&scn, text).unwrap();
        let run = dir.join(format!("{name}-sim"));
        let o = run_tauguard(
            &[
                "sim",
                scn.to_str().unwrap(),
                "--out",
                run.to_str().unwrap(),
                "--no-plot",
            ],
            Duration::from_secs(60),
        );
        assert!(
            o.status.code().is_some_and(|c| c == 0 || c == 1),
            "{}",
            output_text(&o)
        );
        let s = json(&run.join("summary.json"));
        let eps = s["eps"].as_f64().unwrap();
        assert_eq!(
            cell["max_abs_over_eps"].as_f64(),
            s["max_abs_x"].as_f64().map(|x| x / eps),
            "{name}"
        );
        let barrier = s["left_barrier"].is_null();
        let div34 =
            !s["first_entry_div34"].is_null() && s["left_div34_after_entry"] == false && barrier;
        let div4 = !s["first_entry_final_set"].is_null()
            && s["left_final_set_after_entry"] == false
            && div34;
        assert_eq!(cell["barrier"], barrier, "{name}");
        assert_eq!(cell["div34"], div34, "{name}");
        assert_eq!(cell["div4"], div4, "{name}");
    }
    // The grid crosses the theorem: zero delay below tau* keeps Div 4, a
    // delay of 0.4 tau* at 200 us (past tau* = 138 us) does not.
    assert_eq!(cells[0]["div4"], true);
    assert_eq!(cells[8]["div4"], false);
}

#[test]
fn map_refuses_a_bad_axis_naming_it() {
    let o = run_tauguard(
        &["map", "samg1", "--x", "speed=0..1:3"],
        Duration::from_secs(30),
    );
    assert_code(&o, 2);
    assert!(output_text(&o).contains("speed"), "{}", output_text(&o));
    let o = run_tauguard(
        &["map", "samg1", "--x", "tau=1e-3..1e-4:3"],
        Duration::from_secs(30),
    );
    assert_code(&o, 2);
    assert!(
        output_text(&o).contains("must go up"),
        "{}",
        output_text(&o)
    );
}
