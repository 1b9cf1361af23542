//! Files of a run folder written whole: to a temporary name, synced, and
//! renamed into place, so a crash never leaves a half-written file; and the
//! CSV stream of a process that records while it runs; and whether a file
//! is a program the system can execute (before a run starts it).

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use serde::Serialize;

/// Write `bytes` to `path` atomically (temporary file in the same folder,
/// fsync, rename).
/// A failure names the file, and removes the temporary one (a full disk
/// leaves the old file or none, never a `*.tmp`).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let written = (|| {
        use io::Write;
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    written.map_err(|e| {
        let _ = fs::remove_file(&tmp);
        io::Error::new(e.kind(), format!("writing {}: {e}", path.display()))
    })
}

/// Append `bytes` to `file`, whose length is `*len`, whole or not at all: a
/// write that fails part way (a full disk) is cut back to `*len`, so the
/// file keeps ending at a row boundary.
pub fn append_whole(file: &mut fs::File, len: &mut u64, bytes: &[u8]) -> io::Result<()> {
    use io::{Seek, Write};
    match file.write_all(bytes) {
        Ok(()) => {
            *len += bytes.len() as u64;
            Ok(())
        }
        Err(e) => {
            let _ = file.set_len(*len);
            let _ = file.seek(io::SeekFrom::Start(*len));
            Err(e)
        }
    }
}

/// Write `value` as pretty JSON, atomically.
pub fn write_json(path: &Path, value: &impl Serialize) -> io::Result<()> {
    let mut s = serde_json::to_string_pretty(value).map_err(io::Error::other)?;
    s.push('\n');
    write_atomic(path, s.as_bytes())
}

/// A CSV file streamed while a run goes: rows are formatted into a buffer
/// and written out in whole lines, so a crash leaves a file that ends at a
/// row boundary (at worst missing the rows since the last write).
#[derive(Debug)]
pub struct CsvStream {
    file: fs::File,
    len: u64,
    buf: String,
    path: PathBuf,
    rows: u64,
}

/// Bytes buffered before a write.
const CSV_CHUNK: usize = 1 << 16;

impl CsvStream {
    /// Create `path` and write `header`.
    pub fn create(path: &Path, header: &str) -> io::Result<CsvStream> {
        let file = fs::File::create(path)
            .map_err(|e| io::Error::new(e.kind(), format!("creating {}: {e}", path.display())))?;
        let mut s = CsvStream {
            file,
            len: 0,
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
        let r = append_whole(&mut self.file, &mut self.len, self.buf.as_bytes());
        self.buf.clear();
        r.map_err(|e| io::Error::new(e.kind(), format!("writing {}: {e}", self.path.display())))
    }

    /// Write everything and sync to disk.
    pub fn finish(mut self) -> io::Result<PathBuf> {
        self.write_out()?;
        self.file.sync_all()?;
        Ok(self.path)
    }
}

/// A fresh run folder under `runs/`: `runs/<name>-<unix seconds>-<pid>`.
pub fn default_run_dir(name: &str) -> PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0);
    PathBuf::from("runs").join(format!("{name}-{secs}-{}", std::process::id()))
}

/// Whether the kernel can execute the file at `path`: an ELF binary, or a
/// script whose `#!` line names an interpreter that exists. An executable
/// text file without a shebang fails `exec` with "Exec format error" (os
/// error 8): it is bad input (exit 2), found before anything starts, not an
/// i/o failure of the run (it was exit 7, and `check` accepted it).
pub fn program_format(path: &Path) -> Result<(), String> {
    use std::io::Read;
    let mut head = [0u8; 256];
    let n = std::fs::File::open(path)
        .and_then(|mut f| f.read(&mut head))
        .map_err(|e| format!("program {}: {e}", path.display()))?;
    let head = &head[..n];
    if head.starts_with(b"\x7fELF") {
        return Ok(());
    }
    let Some(line) = head.strip_prefix(b"#!") else {
        return Err(format!(
            "program {} is neither a binary (ELF) nor a script with a #! line: the system cannot execute it (Exec format error); add a #! line such as #!/bin/sh, or run it through its interpreter",
            path.display()
        ));
    };
    let line = line.split(|&b| b == b'\n').next().unwrap_or_default();
    let line = String::from_utf8_lossy(line);
    let interpreter = line.split_whitespace().next().unwrap_or_default();
    let ok = !interpreter.is_empty() && Path::new(interpreter).is_file();
    if !ok {
        return Err(format!(
            "program {}: its #! line names the interpreter {interpreter:?}, which is not a file",
            path.display()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn write_atomic_renames_a_new_file_into_place_and_leaves_no_tmp() {
        use std::os::unix::fs::MetadataExt;
        let dir = std::env::temp_dir().join(format!("tg-atomic-{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let p = dir.join("summary.json");
        let keep = dir.join("keep");
        fs::write(&keep, "old").unwrap();
        fs::hard_link(&keep, &p).unwrap();
        write_atomic(&p, b"new").unwrap();
        assert_eq!(fs::read_to_string(&keep).unwrap(), "old");
        assert_eq!(fs::read_to_string(&p).unwrap(), "new");
        assert_ne!(
            fs::metadata(&keep).unwrap().ino(),
            fs::metadata(&p).unwrap().ino()
        );
        // A write that cannot happen names the file and leaves no *.tmp.
        let e = write_atomic(&dir.join("no-such-dir").join("x.json"), b"x").unwrap_err();
        assert!(e.to_string().contains("no-such-dir/x.json"), "{e}");
        let left: Vec<_> = fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.path().to_string_lossy().ends_with(".tmp"))
            .collect();
        assert!(left.is_empty());
        fs::remove_dir_all(&dir).unwrap();
    }
}
