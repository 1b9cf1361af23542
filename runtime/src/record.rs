//! The run folder: `summary.json`, `samples.csv`, `trajectory.csv` and the
//! scenario copy, each written to a temporary name and renamed into place so
//! a crash never leaves a half-written file.

use std::fmt::Write as _;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::engine::{RunResult, SampleRecord, TrajectoryPoint};
use crate::scenario::Scenario;

/// Header of `samples.csv`.
pub const SAMPLES_HEADER: &str = "k,t_k,x_k,u_k,division,steps";
/// Header of `trajectory.csv`.
pub const TRAJECTORY_HEADER: &str = "t,x,x_min,x_max,u";

/// Write `bytes` to `path` atomically (temporary file in the same folder,
/// fsync, rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    {
        use io::Write;
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    fs::rename(&tmp, path)
}

/// Write `value` as pretty JSON, atomically.
pub fn write_json(path: &Path, value: &impl Serialize) -> io::Result<()> {
    let mut s = serde_json::to_string_pretty(value).map_err(io::Error::other)?;
    s.push('\n');
    write_atomic(path, s.as_bytes())
}

/// One `samples.csv` row (floats in Rust's shortest round-trip form, so the
/// file holds every bit).
pub fn sample_row(out: &mut String, r: &SampleRecord, division: Option<u8>) {
    let _ = write!(out, "{},{},{},{},", r.k, r.t, r.x, r.u);
    if let Some(d) = division {
        let _ = write!(out, "{d}");
    }
    let _ = writeln!(out, ",{}", r.steps);
}

/// `samples.csv` content.
pub fn samples_csv(scn: &Scenario, samples: &[SampleRecord]) -> String {
    let mut s = String::with_capacity(samples.len() * 64 + 64);
    s.push_str(SAMPLES_HEADER);
    s.push('\n');
    let div = scn.divisions();
    for r in samples {
        sample_row(&mut s, r, div.map(|d| d.classify(r.x).number()));
    }
    s
}

/// `trajectory.csv` content.
pub fn trajectory_csv(points: &[TrajectoryPoint]) -> String {
    let mut s = String::with_capacity(points.len() * 80 + 32);
    s.push_str(TRAJECTORY_HEADER);
    s.push('\n');
    for p in points {
        trajectory_row(&mut s, p);
    }
    s
}

/// A CSV file streamed while a run goes: rows are formatted into a buffer
/// and written out in whole lines, so a crash leaves a file that ends at a
/// row boundary (at worst missing the rows since the last write).
#[derive(Debug)]
pub struct CsvStream {
    file: fs::File,
    buf: String,
    path: PathBuf,
    rows: u64,
}

/// Bytes buffered before a write.
const CSV_CHUNK: usize = 1 << 16;

impl CsvStream {
    /// Create `path` and write `header`.
    pub fn create(path: &Path, header: &str) -> io::Result<CsvStream> {
        let file = fs::File::create(path)?;
        let mut s = CsvStream {
            file,
            buf: String::with_capacity(CSV_CHUNK * 2),
            path: path.to_path_buf(),
            rows: 0,
        };
        s.buf.push_str(header);
        s.buf.push('\n');
        s.write_out()?;
        Ok(s)
    }

    /// The buffer to format one complete row (with its newline) into.
    pub fn row(&mut self) -> &mut String {
        self.rows += 1;
        &mut self.buf
    }

    /// Rows written so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Write the buffer out when it is large (call between rows).
    pub fn maybe_flush(&mut self) -> io::Result<()> {
        if self.buf.len() >= CSV_CHUNK {
            self.write_out()?;
        }
        Ok(())
    }

    /// Write everything buffered now.
    pub fn write_out(&mut self) -> io::Result<()> {
        use io::Write;
        self.file.write_all(self.buf.as_bytes())?;
        self.buf.clear();
        Ok(())
    }

    /// Write everything and sync to disk.
    pub fn finish(mut self) -> io::Result<PathBuf> {
        self.write_out()?;
        self.file.sync_all()?;
        Ok(self.path)
    }
}

/// One `trajectory.csv` row.
pub fn trajectory_row(out: &mut String, p: &TrajectoryPoint) {
    let _ = writeln!(out, "{},{},{},{},{}", p.t, p.x, p.x_min, p.x_max, p.u);
}

/// `violations.csv` content.
pub fn violations_csv(rows: &[crate::monitor::ViolationRow]) -> String {
    use crate::recorder::CsvRow;
    let mut s = String::new();
    s.push_str(crate::monitor::ViolationRow::HEADER);
    s.push('\n');
    for r in rows {
        r.write_row(&mut s);
    }
    s
}

/// `faults.csv` content.
pub fn faults_csv(rows: &[crate::faults::FaultRow]) -> String {
    let mut s = String::new();
    s.push_str(crate::faults::FAULTS_HEADER);
    s.push('\n');
    for r in rows {
        r.write_row(&mut s);
    }
    s
}

/// A fresh run folder under `runs/`: `runs/<name>-<unix seconds>-<pid>`.
pub fn default_run_dir(name: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from("runs").join(format!("{name}-{secs}-{}", std::process::id()))
}

/// Write the run folder of an in-process or lockstep run.
pub fn write_run(dir: &Path, scn: &Scenario, run: &RunResult) -> io::Result<()> {
    fs::create_dir_all(dir)?;
    write_atomic(&dir.join("scenario.toml"), scn.to_toml().as_bytes())?;
    write_atomic(
        &dir.join("samples.csv"),
        samples_csv(scn, &run.samples).as_bytes(),
    )?;
    write_atomic(
        &dir.join("trajectory.csv"),
        trajectory_csv(&run.trajectory).as_bytes(),
    )?;
    write_atomic(
        &dir.join("violations.csv"),
        violations_csv(&run.violations).as_bytes(),
    )?;
    if !run.faults.is_empty() {
        write_atomic(&dir.join("faults.csv"), faults_csv(&run.faults).as_bytes())?;
    }
    write_json(&dir.join("summary.json"), &run.summary)
}

/// The text of a CSV file tauguard wrote, refused when its last row is cut
/// (no newline at the end): the writers write whole lines, so such a row is
/// a truncated file, and its last field would read as a wrong number.
fn whole_rows(path: &Path) -> io::Result<String> {
    let text = fs::read_to_string(path)?;
    if !text.is_empty() && !text.ends_with('\n') {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            format!(
                "{}:{}: the last row is cut (no newline at its end): the file does not end at a row boundary",
                path.display(),
                text.lines().count()
            ),
        ));
    }
    Ok(text)
}

/// Parse `samples.csv` back (for comparisons and reports).
pub fn read_samples_csv(path: &Path) -> io::Result<Vec<SampleRecord>> {
    let text = whole_rows(path)?;
    let bad = |line: usize, what: &str| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}:{line}: {what}", path.display()),
        )
    };
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if i == 0 {
            if line != SAMPLES_HEADER {
                return Err(bad(1, "unexpected header"));
            }
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        if f.len() != 6 {
            return Err(bad(i + 1, "expected 6 fields"));
        }
        let num = |s: &str| s.parse::<f64>().map_err(|_| bad(i + 1, "bad number"));
        out.push(SampleRecord {
            k: f[0].parse().map_err(|_| bad(i + 1, "bad k"))?,
            t: num(f[1])?,
            x: num(f[2])?,
            u: num(f[3])?,
            steps: f[5].parse().map_err(|_| bad(i + 1, "bad steps"))?,
        });
    }
    Ok(out)
}

/// Parse `trajectory.csv` back (for plots and reports).
pub fn read_trajectory_csv(path: &Path) -> io::Result<Vec<TrajectoryPoint>> {
    let text = whole_rows(path)?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let f: Vec<f64> = line.split(',').filter_map(|v| v.parse().ok()).collect();
        if f.len() != 5 {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                format!("{}:{}: expected 5 numbers", path.display(), i + 1),
            ));
        }
        out.push(TrajectoryPoint {
            t: f[0],
            x: f[1],
            x_min: f[2],
            x_max: f[3],
            u: f[4],
        });
    }
    Ok(out)
}
