//! The live view of `run` and `soak` on a terminal: a line on stderr,
//! redrawn four times a second, read from the run folder's CSV files as the
//! writer threads append to them (no protocol of its own): elapsed time,
//! samples, holds at or above tau*, late commands (deadline actuation:
//! after their deadline; else delayed: any input delay, the summary's two
//! words), watchdog engagements and the largest |x| so far, with an alarm
//! (`!!`, red) once a set the state had entered is left or the watchdog
//! engaged; the last frame stays, and the run's verdict follows it.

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
    /// The highest division a sample was in (4: the final set).
    best_division: u8,
    /// A sample's division fell below one entered before (left a set).
    left_division: Option<u8>,
}

impl Counts {
    /// The alarm to raise, if any.
    fn alarm(&self, eps: f64) -> Option<String> {
        let mut a = Vec::new();
        if self.max_abs_x >= eps {
            a.push(format!(
                "LEFT THE BARRIER (|x| {:.3e} >= eps {eps})",
                self.max_abs_x
            ));
        }
        if let Some(d) = self.left_division {
            a.push(match d {
                4 => "LEFT Div 4".to_string(),
                _ => "LEFT Div 3 u Div 4".to_string(),
            });
        }
        if self.watchdog > 0 {
            a.push(format!("WATCHDOG x{}", self.watchdog));
        }
        (!a.is_empty()).then(|| a.join(", "))
    }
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
        let late_word = if offset > 0 { "late" } else { "delayed" };
        let duration = scn.duration;
        let eps = scn.eps;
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
                        if let Some(d) = col("division").and_then(|i| f.get(i)?.parse::<u8>().ok()) {
                            // Div 3 and 4 are the sets (Div 3 u Div 4, Div 4).
                            let entered = c.best_division;
                            if entered >= 3 && d < entered && c.left_division.is_none() {
                                c.left_division = Some(if entered == 4 && d == 3 { 4 } else { 3 });
                            }
                            c.best_division = c.best_division.max(d);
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
                    // The alarm as text ("!!") and colour: it survives a
                    // copy of the terminal, a pipe of the last frame.
                    let alarm = c
                        .alarm(eps)
                        .map(|a| format!("  \x1b[1;31m!! {a}\x1b[0m"))
                        .unwrap_or_default();
                    let _ = write!(
                        err,
                        "\r\x1b[2K{label}  {:.1} s  t {:.3}/{duration} s  samples {}  holds>=tau* {}  {late_word} {}  watchdog {}  max|x| {:.4e}{alarm}",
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
                // The last frame stays: the run's verdict follows it.
                let _ = writeln!(err);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_alarm_names_the_set_left_and_the_watchdog() {
        let mut c = Counts::default();
        assert_eq!(c.alarm(0.01), None);
        c.max_abs_x = 0.02;
        c.left_division = Some(4);
        c.watchdog = 2;
        let a = c.alarm(0.01).unwrap();
        assert!(a.contains("LEFT THE BARRIER"), "{a}");
        assert!(a.contains("LEFT Div 4"), "{a}");
        assert!(a.contains("WATCHDOG x2"), "{a}");
    }
}
