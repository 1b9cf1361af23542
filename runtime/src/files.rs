//! Files of a run folder written whole: to a temporary name, synced, and
//! renamed into place, so a crash never leaves a half-written file; and the
//! CSV stream of a process that records while it runs; and whether a file
//! is a program the system can execute (before a run starts it). Every
//! file and folder tauguard creates here is private to its user (0600,
//! 0700) unless `TAUGUARD_SHARE_RECORDS=1` shares it with the group (0640,
//! 0750), set whatever the umask (which stays the user's: iceoryx2 sets its
//! own), and each is noted, before it is written, in its run folder's
//! manifest ([`MARKER`]): what `--force` may remove (crate::run_folder).

use std::fs;
use std::io;
use std::os::unix::fs::{DirBuilderExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use serde::Serialize;

/// The file that makes a folder tauguard's run folder: written first when
/// tauguard creates (or takes an empty) folder, its first line
/// [`MANIFEST_HEADER`], then one line per entry tauguard wrote there, noted
/// before the entry is created (`name`, `sub/` for a folder, `sub/name`
/// for a file in it). It is also the folder's lock (crate::run_folder).
pub const MARKER: &str = ".tauguard-run";

/// The manifest's first line (its format's version).
pub const MANIFEST_HEADER: &str = "tauguard run folder, manifest 1";

/// The environment variable that shares the records with the group.
pub const SHARE_RECORDS: &str = "TAUGUARD_SHARE_RECORDS";

/// Who may read what tauguard records: its user only (the default, like
/// the run's shared memory), or its group too (`TAUGUARD_SHARE_RECORDS=1`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Sharing {
    /// Files 0600, folders 0700.
    Private,
    /// Files 0640, folders 0750.
    Group,
}

impl Sharing {
    /// The setting in the environment: unset, empty or `0` is private, `1`
    /// shares; any other value is refused, named.
    pub fn from_env() -> Result<Sharing, String> {
        match std::env::var(SHARE_RECORDS).as_deref() {
            Err(_) | Ok("") | Ok("0") => Ok(Sharing::Private),
            Ok("1") => Ok(Sharing::Group),
            Ok(v) => Err(format!(
                "{SHARE_RECORDS}={v:?}: must be 1 (records readable by the group) or 0 (by you only, the default)"
            )),
        }
    }

    /// The setting, a value that cannot be read taken as private.
    pub fn current() -> Sharing {
        Sharing::from_env().unwrap_or(Sharing::Private)
    }

    /// The mode of a file.
    pub fn file_mode(self) -> u32 {
        match self {
            Sharing::Private => 0o600,
            Sharing::Group => 0o640,
        }
    }

    /// A file's mode as permissions.
    pub fn permissions(self) -> fs::Permissions {
        fs::Permissions::from_mode(self.file_mode())
    }

    /// The mode of a folder.
    pub fn dir_mode(self) -> u32 {
        match self {
            Sharing::Private => 0o700,
            Sharing::Group => 0o750,
        }
    }
}

/// Note `path` in its run folder's manifest before it is written: the
/// folder is `path`'s parent when that holds a [`MARKER`], else its
/// grandparent (a file in a sub-folder, `sub/name`). Outside a run folder
/// nothing is noted. Best effort: an entry that could not be noted is
/// one `--force` refuses to remove, never one it removes unasked.
pub fn note(path: &Path) {
    let _ = note_as(path, "");
}

/// [`note`] for a folder (`name/`).
fn note_dir(path: &Path) {
    let _ = note_as(path, "/");
}

fn note_as(path: &Path, suffix: &str) -> io::Result<()> {
    use io::Write;
    let Some(name) = path.file_name().and_then(|n| n.to_str()) else {
        return Ok(());
    };
    // Noted when it was first written (or not tauguard's): a file written
    // again and again adds no line.
    if fs::symlink_metadata(path).is_ok() {
        return Ok(());
    }
    let parent = path.parent().filter(|p| !p.as_os_str().is_empty());
    let parent = parent.unwrap_or(Path::new("."));
    let (folder, line) = if parent.join(MARKER).is_file() {
        (parent.to_path_buf(), format!("{name}{suffix}\n"))
    } else {
        let sub = parent.file_name().and_then(|n| n.to_str());
        match (sub, parent.parent()) {
            (Some(sub), Some(gp)) => {
                let gp = if gp.as_os_str().is_empty() {
                    Path::new(".")
                } else {
                    gp
                };
                if !gp.join(MARKER).is_file() {
                    return Ok(());
                }
                (gp.to_path_buf(), format!("{sub}/{name}{suffix}\n"))
            }
            _ => return Ok(()),
        }
    };
    // One write of one short line with O_APPEND: the processes of a run
    // note their files into the same manifest without mixing lines.
    let mut f = fs::OpenOptions::new()
        .append(true)
        .open(folder.join(MARKER))?;
    f.write_all(line.as_bytes())
}

/// Create (or truncate) `path` for writing, noted in its run folder's
/// manifest first, with the records' mode ([`Sharing`]) whatever the umask.
pub fn create(path: &Path) -> io::Result<fs::File> {
    note(path);
    open_new(path)
}

/// [`create`] without the note (a temporary name the final one covers).
fn open_new(path: &Path) -> io::Result<fs::File> {
    let sharing = Sharing::current();
    let f = fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(sharing.file_mode())
        .open(path)?;
    // The umask or a file that was there changed the mode: set it.
    f.set_permissions(sharing.permissions())?;
    Ok(f)
}

/// Create the folder `path` (and its missing parents) with the records'
/// mode, noted in the run folder that holds it.
pub fn create_dir(path: &Path) -> io::Result<()> {
    if path.is_dir() {
        return Ok(());
    }
    note_dir(path);
    let mode = Sharing::current().dir_mode();
    fs::DirBuilder::new()
        .recursive(true)
        .mode(mode)
        .create(path)?;
    // The umask took bits off the mode: set it.
    fs::set_permissions(path, fs::Permissions::from_mode(mode))
}

/// The temporary name `path` is written under before it is renamed into
/// place (`name.tmp`): one of the entries a manifest's `name` covers.
pub fn partial(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".tmp");
    path.with_file_name(name)
}

/// Write `bytes` to `path` atomically (temporary file in the same folder,
/// fsync, rename).
/// A failure names the file, and removes the temporary one (a full disk
/// leaves the old file or none, never a `*.tmp`).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let tmp = partial(path);
    note(path);
    let written = (|| {
        use io::Write;
        let mut f = open_new(&tmp)?;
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
        let file = create(path)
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
