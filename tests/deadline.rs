//! Deadline actuation in realtime (samg1-rt, the paper's rate on a rig): the
//! start is warmed up, and the controller keeps answering each tick's own
//! sample after a late wake-up instead of falling one period behind.

use crate::util::*;

/// samg1-rt for `duration` seconds with a `[faults]` table.
fn samg1_rt(dir: &std::path::Path, name: &str, duration: &str, faults: &str) -> std::path::PathBuf {
    scenario_variant(
        dir,
        "samg1-rt",
        name,
        &[(
            "duration = 5.0",
            &format!("duration = {duration}\n{faults}"),
        )],
    )
}

/// Every 1500th sample the controller wakes 1.1 tau* (152 us) late: that
/// command is late, and by then sample k+1 is waiting unanswered while
/// sample k+2 is one plant step away. Answering the waiting one (the
/// controller did, until it took each tick's own sample) put every later
/// command a period late for the rest of the run; now the commands are on
/// time again at once. Counted from timing.csv, away from the stretches:
/// 98.9% on time here (the VM's own stalls make about 1% late), 68% with
/// the old rule; the bar is 85%. A machine too loaded to hold the plant
/// on wall time (other jobs on its core: every command late either way)
/// cannot show the phase; then the test says so and checks the records.
#[test]
fn after_a_late_wake_up_the_controller_answers_its_own_samples_again() {
    let _lock = process_lock();
    let dir = fresh_dir("deadline-phase");
    let faults = "[faults]\nstretch = { every = 1500, by = 1.1 }";
    let scn = samg1_rt(&dir, "phase", "1.2", faults);
    let run = dir.join("run");
    let out = run_mode(&scn, "realtime", &run);
    assert_code(&out, 0);
    let p = json(&run.join("plant.json"));
    let late_steps = p["plant"]["costs"]["catch_up"]["late_steps"]
        .as_f64()
        .unwrap();
    let steps = p["plant_steps"].as_f64().unwrap();
    if late_steps > 0.25 * steps {
        eprintln!(
            "the plant ran behind wall time for {:.0}% of its steps: this machine \
             is too loaded to show the phase; not judged",
            100.0 * late_steps / steps
        );
        return;
    }
    // The stretches were there: those ticks woke 1.1 tau* late.
    let c = Csv::read(&run.join("controller.csv"));
    let stretched = c
        .rows_where("status", "sent")
        .into_iter()
        .filter(|r| c.get::<u64>(r, "wake_latency_ns") >= 150_000)
        // Woken that late, the tick answers the newest sample, 1500 m.
        .filter(|r| c.get::<u64>(r, "k").is_multiple_of(1500))
        .count();
    assert!(stretched >= 6, "{stretched} stretched ticks found");
    let t = Csv::read(&run.join("timing.csv"));
    let offset = 20u64;
    let (mut on_time, mut counted) = (0u64, 0u64);
    for r in t.rows_where("status", "applied") {
        let k: u64 = t.get(r, "k");
        // The stretched tick (k = 1499, 2999, ...) and the two after it
        // (skipped or late).
        if k < 1500 || (k + 1) % 1500 <= 3 {
            continue;
        }
        counted += 1;
        if t.get::<u64>(r, "delay_steps") == offset {
            on_time += 1;
        }
    }
    assert!(counted > 2000, "{counted} commands counted");
    assert!(
        on_time as f64 >= 0.85 * counted as f64,
        "{on_time} of {counted} commands after the first stretch on time"
    );
}

/// The controller's warm-up command reaches the plant before step 0 (so
/// the plant maps the controller's segment then, not at sample 0), and the
/// first command answers a latched sample: its row carries the step of its
/// own sample index. Whether that is sample 0 is the machine's speed (a
/// vCPU stall at the start makes it sample 4 under load): `tauguard
/// qualify` prints it as met / NOT met.
#[test]
fn the_plant_is_warmed_up_before_step_0() {
    let _lock = process_lock();
    let dir = fresh_dir("deadline-warm");
    let scn = samg1_rt(&dir, "warm", "0.3", "");
    let run = dir.join("run");
    let out = run_mode(&scn, "realtime", &run);
    assert_code(&out, 0);
    let p = json(&run.join("plant.json"));
    assert_eq!(p["plant"]["costs"]["warmed_up"], true, "{}", p["plant"]);
    // Warm-ups are not commands: none is counted as foreign or applied.
    assert_eq!(p["commands"]["foreign_commands"], 0, "{}", p["commands"]);
    let t = Csv::read(&run.join("timing.csv"));
    let first = &t.rows[0];
    let tau_steps = 100; // samg1-rt: 100 us periods of 1 us steps
    assert_eq!(
        t.get::<u64>(first, "state_step"),
        t.get::<u64>(first, "k") * tau_steps
    );
}
