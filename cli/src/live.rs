//! The live view of `run` and `soak` on a terminal: a line on stderr,
//! redrawn four times a second, read from the run folder's CSV files as the
//! writer threads append to them (no protocol of its own): elapsed time,
//! samples, holds at or above tau*, late commands, watchdog engagements and
//! the largest |x| so far.

use std::io::{IsTerminal, Read, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use tauguard::Scenario;

/// New complete lines of a growing file.
struct Follow {
    path: PathBuf,
    offset: u64,
    partial: String,
    header: Option<Vec<String>>,
}

impl Follow {
    fn new(path: PathBuf) -> Self {
        Follow {
            path,
            offset: 0,
            partial: String::new(),
            header: None,
        }
    }

    /// Each new row, split into fields, with the column index of `name`.
    fn rows(&mut self, mut each: impl FnMut(&dyn Fn(&str) -> Option<usize>, &[&str])) {
        let Ok(mut f) = std::fs::File::open(&self.path) else {
            return;
        };
        let mut bytes = Vec::new();
        if f.seek(std::io::SeekFrom::Start(self.offset)).is_err()
            || f.read_to_end(&mut bytes).is_err()
        {
            return;
        }
        self.offset += bytes.len() as u64;
        self.partial.push_str(&String::from_utf8_lossy(&bytes));
        let Some(end) = self.partial.rfind('\n') else {
            return;
        };
        let whole: String = self.partial.drain(..=end).collect();
        for line in whole.lines() {
            let fields: Vec<&str> = line.split(',').collect();
            match &self.header {
                None => self.header = Some(fields.iter().map(|s| s.to_string()).collect()),
                Some(h) => {
                    let col = |name: &str| h.iter().position(|c| c == name);
                    each(&col, &fields);
                }
            }
        }
    }
}

/// What the view shows.
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    samples: u64,
    holds_over_tau_star: u64,
    late: u64,
    watchdog: u64,
    max_abs_x: f64,
    t: f64,
}

/// The live view while it runs.
pub struct Live {
    done: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Live {
    /// Start the view of the run folder `dir` when stderr is a terminal and
    /// not `quiet`.
    pub fn start(dir: &Path, scn: &Scenario, label: &str, quiet: bool) -> Option<Live> {
        if quiet || !std::io::stderr().is_terminal() {
            return None;
        }
        let done = Arc::new(AtomicBool::new(false));
        let d = Arc::clone(&done);
        let (dir, label) = (dir.to_path_buf(), label.to_string());
        let h = scn.plant.h;
        // A hold counts from tau* up (the theorem needs every hold below it).
        let over = scn.tau_star().map(|ts| (ts / h).ceil() as u64);
        let offset = scn.actuation.offset_steps();
        let duration = scn.duration;
        // Off the plant's core, as the launcher's supervisor: a wake-up there
        // is a late step of the spinning plant.
        let core = scn.housekeeping_core();
        let thread = std::thread::Builder::new()
            .name("tauguard-live".into())
            .spawn(move || {
                if let Some(c) = core {
                    tauguard::timing::pin_to_core(c);
                }
                let start = Instant::now();
                let mut timing = Follow::new(dir.join("timing.csv"));
                let mut samples = Follow::new(dir.join("samples.csv"));
                let mut traj = Follow::new(dir.join("trajectory.csv"));
                let mut c = Counts::default();
                let mut err = std::io::stderr();
                loop {
                    // Read after the stop too: the last frame shows the whole
                    // run, however fast it went (a lockstep run can end
                    // within one redraw).
                    let last = d.load(Ordering::Relaxed);
                    samples.rows(|col, f| {
                        c.samples += 1;
                        if let Some(t) = col("t_k").and_then(|i| f.get(i)?.parse().ok()) {
                            c.t = t;
                        }
                    });
                    timing.rows(|col, f| {
                        let get = |n: &str| col(n).and_then(|i| f.get(i).copied());
                        let num = |n: &str| get(n).and_then(|v| v.parse::<u64>().ok());
                        match get("status") {
                            Some("watchdog") => c.watchdog += 1,
                            Some("applied") | Some("final") => {
                                if let (Some(o), Some(hold)) = (over, num("hold_steps")) {
                                    c.holds_over_tau_star += u64::from(hold >= o);
                                }
                                if num("actuation_steps").is_some_and(|d| d > offset) {
                                    c.late += 1;
                                }
                            }
                            _ => {}
                        }
                    });
                    traj.rows(|col, f| {
                        for n in ["x_min", "x_max"] {
                            if let Some(v) = col(n).and_then(|i| f.get(i)?.parse::<f64>().ok()) {
                                if v.abs() > c.max_abs_x {
                                    c.max_abs_x = v.abs();
                                }
                            }
                        }
                    });
                    let _ = write!(
                        err,
                        "\r\x1b[2K{label}  {:.1} s  t {:.3}/{duration} s  samples {}  holds>=tau* {}  late {}  watchdog {}  max|x| {:.4e}",
                        start.elapsed().as_secs_f64(),
                        c.t,
                        c.samples,
                        c.holds_over_tau_star,
                        c.late,
                        c.watchdog,
                        c.max_abs_x
                    );
                    let _ = err.flush();
                    if last {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(250));
                }
                let _ = write!(err, "\r\x1b[2K");
                let _ = err.flush();
            })
            .ok()?;
        Some(Live {
            done,
            thread: Some(thread),
        })
    }

    /// Clear the line and stop.
    pub fn finish(mut self) {
        self.done.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
