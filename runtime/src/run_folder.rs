//! The one rule of every folder a tauguard command writes (`--out`,
//! `verify --plot`, `report --plot`, bench folders): the command claims it
//! first and holds it to its end; it never removes nor overwrites an entry
//! tauguard did not write.
//!
//! | folder | without `--force` | with `--force` |
//! |---|---|---|
//! | missing, or empty | created 0700 (or taken), [`MARKER`] written, locked | the same |
//! | holding only tauguard's entries (every one noted in its [`MARKER`]) | refused: not empty | those entries removed, then as empty |
//! | holding anything else (a file, a sub-folder, a link of yours) | refused: not empty | refused, naming the first such entry (by name); nothing removed |
//! | without a [`MARKER`] (yours, or written before tauguard 0.1 kept one) | refused: not empty | refused: not a folder tauguard wrote |
//! | locked: a live command writes it | refused: in use | refused: in use |
//!
//! The lock is an `flock` on the marker, taken before the folder is read
//! and held by the [`Claim`] (so by the command, to its exit; the processes
//! it starts do not inherit it). `--force` checks every entry before it
//! removes any, and removes a sub-folder file by file, so what it did not
//! check stays.

use std::collections::HashSet;
use std::fs;
use std::io::{self, Read, Seek};
use std::path::{Path, PathBuf};

use crate::files::{MANIFEST_HEADER, MARKER};

/// Why a folder cannot be claimed; every one is bad input (exit 2).
#[derive(Debug, thiserror::Error)]
pub enum ClaimError {
    /// The path is there and is not a folder.
    #[error("{dir}: exists and is not a folder")]
    NotAFolder {
        /// The folder asked for.
        dir: PathBuf,
    },
    /// A live command holds the folder's lock.
    #[error("{dir} is in use by a live tauguard command (it holds {dir}/{MARKER} locked): wait for it to end, or give another folder")]
    InUse {
        /// The folder asked for.
        dir: PathBuf,
    },
    /// The folder holds entries and `--force` was not given.
    #[error("{dir} is not empty ({count} entries: {names}): give a new folder, or --force to clear a folder tauguard wrote")]
    NotEmpty {
        /// The folder asked for.
        dir: PathBuf,
        /// Its entries (the marker aside).
        count: usize,
        /// The first three, by name.
        names: String,
    },
    /// The folder has no marker: tauguard did not write it (or a tauguard
    /// from before the marker did).
    #[error("{dir} was not written by tauguard (it has no {MARKER}: a folder of yours, or a run folder of a tauguard from before the marker) and holds {first}: tauguard writes into it nothing and removes from it nothing; give a new folder, or empty this one yourself")]
    NotTauguards {
        /// The folder asked for.
        dir: PathBuf,
        /// Its first entry, by name (`(nothing)` when empty).
        first: String,
    },
    /// An entry tauguard did not write: nothing was removed.
    #[error("{dir}: {entry} was not written by tauguard (it is not in {MARKER}): --force removes only what tauguard wrote, and removed nothing; move {entry} away, or give another folder")]
    Foreign {
        /// The folder asked for.
        dir: PathBuf,
        /// The first foreign entry, relative to `dir` (a sub-folder's as
        /// `sub/name`).
        entry: String,
    },
    /// Reading, creating or clearing the folder failed.
    #[error("{path}: {cause}")]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// What failed.
        cause: io::Error,
    },
}

impl ClaimError {
    /// The exit code (README's table): a full disk is an i/o error (7),
    /// anything else bad input (2).
    pub fn exit_code(&self) -> u8 {
        match self {
            ClaimError::Io { cause, .. }
                if matches!(
                    cause.kind(),
                    io::ErrorKind::StorageFull | io::ErrorKind::QuotaExceeded
                ) =>
            {
                crate::exit::IO
            }
            _ => crate::exit::BAD_INPUT,
        }
    }
}

fn io_at(path: &Path) -> impl Fn(io::Error) -> ClaimError + '_ {
    move |cause| ClaimError::Io {
        path: path.to_path_buf(),
        cause,
    }
}

/// A folder claimed by this process: its marker's lock is held until the
/// claim drops (or the process exits).
#[derive(Debug)]
pub struct Claim {
    dir: PathBuf,
    _lock: fs::File,
}

impl Claim {
    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Keep the lock until this process exits.
    pub fn hold_until_exit(self) {
        std::mem::forget(self);
    }
}

/// Claim `dir` for a new run of a command, by the module's rule; `force`
/// clears what tauguard wrote there.
pub fn claim(dir: &Path, force: bool) -> Result<Claim, ClaimError> {
    match fs::metadata(dir) {
        Ok(m) if !m.is_dir() => {
            return Err(ClaimError::NotAFolder {
                dir: dir.to_path_buf(),
            })
        }
        Ok(_) => {}
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            crate::files::create_dir(dir).map_err(io_at(dir))?;
        }
        Err(e) => return Err(io_at(dir)(e)),
    }
    let entries = entries(dir).map_err(io_at(dir))?;
    let Some(lock) = lock_marker(dir)? else {
        if entries.is_empty() {
            return take_empty(dir);
        }
        return Err(if force {
            not_tauguards(dir)
        } else {
            not_empty(dir, &entries)
        });
    };
    // Read again under the lock: what a command that held it wrote.
    let entries = self::entries(dir).map_err(io_at(dir))?;
    if entries.is_empty() {
        return Ok(Claim {
            dir: dir.to_path_buf(),
            _lock: lock,
        });
    }
    if !force {
        return Err(not_empty(dir, &entries));
    }
    clear(dir, lock)
}

/// The folder of a process started by hand (`tauguard plant --out DIR`):
/// created with its marker when missing or empty, so that its entries are
/// noted; not locked (the plant and the controller share it). A folder
/// that holds entries is left as it is.
pub fn mark_new(dir: &Path) -> io::Result<()> {
    crate::files::create_dir(dir)?;
    if entries(dir)?.is_empty() && fs::symlink_metadata(dir.join(MARKER)).is_err() {
        match fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(dir.join(MARKER))
        {
            Ok(mut f) => {
                io::Write::write_all(&mut f, format!("{MANIFEST_HEADER}\n").as_bytes())?;
                f.set_permissions(crate::files::Sharing::current().permissions())?;
            }
            // The other process wrote it first.
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

/// Claim a folder tauguard wrote to add files to it (`report --plot`): it
/// must have its marker and not be in use; what it holds stays.
pub fn reopen(dir: &Path) -> Result<Claim, ClaimError> {
    if !dir.is_dir() {
        return Err(ClaimError::NotAFolder {
            dir: dir.to_path_buf(),
        });
    }
    match lock_marker(dir)? {
        Some(lock) => Ok(Claim {
            dir: dir.to_path_buf(),
            _lock: lock,
        }),
        None => Err(not_tauguards(dir)),
    }
}

/// Whether tauguard may write `path` over what is there: nothing is there,
/// or its run folder's manifest says tauguard wrote it. Outside a run
/// folder (no marker beside it) only a missing file may be written.
pub fn may_overwrite(path: &Path) -> bool {
    if fs::symlink_metadata(path).is_err() {
        return true;
    }
    let (Some(dir), Some(name)) = (path.parent(), path.file_name().and_then(|n| n.to_str())) else {
        return false;
    };
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    let Ok(m) = read_manifest(&dir.join(MARKER)) else {
        return false;
    };
    fs::symlink_metadata(path).is_ok_and(|md| md.is_file()) && m.covers(name)
}

/// The entries of `dir` but its marker, by name.
fn entries(dir: &Path) -> io::Result<Vec<String>> {
    let mut v = Vec::new();
    for e in fs::read_dir(dir)? {
        let name = e?.file_name().to_string_lossy().into_owned();
        if name != MARKER {
            v.push(name);
        }
    }
    v.sort();
    Ok(v)
}

fn not_tauguards(dir: &Path) -> ClaimError {
    let first = entries(dir)
        .ok()
        .and_then(|e| e.into_iter().next())
        .unwrap_or_else(|| "(nothing)".to_string());
    ClaimError::NotTauguards {
        dir: dir.to_path_buf(),
        first,
    }
}

fn not_empty(dir: &Path, entries: &[String]) -> ClaimError {
    let mut names = entries
        .iter()
        .take(3)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    if entries.len() > 3 {
        names.push_str(", ...");
    }
    ClaimError::NotEmpty {
        dir: dir.to_path_buf(),
        count: entries.len(),
        names,
    }
}

/// The marker of `dir` opened and locked; `None` when it has none.
fn lock_marker(dir: &Path) -> Result<Option<fs::File>, ClaimError> {
    let path = dir.join(MARKER);
    match fs::symlink_metadata(&path) {
        Ok(m) if !m.is_file() => return Ok(None),
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_at(&path)(e)),
        Ok(_) => {}
    }
    let f = fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&path)
        .map_err(io_at(&path))?;
    match f.try_lock() {
        Ok(()) => Ok(Some(f)),
        Err(fs::TryLockError::WouldBlock) => Err(ClaimError::InUse {
            dir: dir.to_path_buf(),
        }),
        Err(fs::TryLockError::Error(e)) => Err(io_at(&path)(e)),
    }
}

/// Write the marker into the empty `dir` and lock it.
fn take_empty(dir: &Path) -> Result<Claim, ClaimError> {
    let path = dir.join(MARKER);
    match fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&path)
    {
        Ok(mut f) => {
            use io::Write;
            let written = f
                .write_all(format!("{MANIFEST_HEADER}\n").as_bytes())
                .and_then(|()| f.set_permissions(crate::files::Sharing::current().permissions()));
            if let Err(e) = written {
                // A full disk: no marker without its header is left.
                let _ = fs::remove_file(&path);
                return Err(io_at(&path)(e));
            }
        }
        // Another command wrote it first: whoever locks it has the folder.
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(io_at(&path)(e)),
    }
    match lock_marker(dir)? {
        Some(lock) => Ok(Claim {
            dir: dir.to_path_buf(),
            _lock: lock,
        }),
        None => Err(not_tauguards(dir)),
    }
}

/// What a manifest lists.
struct Manifest(HashSet<String>);

impl Manifest {
    /// Whether `name` (or the file it is the temporary of) was noted.
    fn covers(&self, name: &str) -> bool {
        self.0.contains(name)
            || name
                .strip_suffix(".tmp")
                .is_some_and(|n| self.0.contains(n))
    }
}

fn parse_manifest(text: &str) -> Option<Manifest> {
    let mut lines = text.lines();
    (lines.next() == Some(MANIFEST_HEADER)).then(|| Manifest(lines.map(str::to_string).collect()))
}

fn read_manifest(path: &Path) -> io::Result<Manifest> {
    let text = fs::read_to_string(path)?;
    parse_manifest(&text).ok_or_else(|| io::Error::other("not a tauguard manifest"))
}

/// What `--force` removes from `dir`: a file or a temporary noted in
/// `m` (under `prefix`), a noted sub-folder whose entries are all
/// tauguard's (by its own marker, or noted in `m` as `sub/name`).
/// `Err(entry)`: the first entry that is not, relative to `dir`.
fn removable(dir: &Path, m: &Manifest, prefix: &str) -> Result<Vec<PathBuf>, String> {
    let names = entries(dir).map_err(|_| prefix.trim_end_matches('/').to_string())?;
    let mut out = Vec::new();
    for name in names {
        let path = dir.join(&name);
        let rel = format!("{prefix}{name}");
        let Ok(md) = fs::symlink_metadata(&path) else {
            continue;
        };
        if md.is_file() && m.covers(&rel) {
            out.push(path);
        } else if md.is_dir() && prefix.is_empty() && m.0.contains(&format!("{rel}/")) {
            // A run folder of its own (`replay/`) by its own manifest, else
            // each entry noted here as `sub/name`.
            let own = path.join(MARKER);
            if fs::symlink_metadata(&own).is_ok() {
                let own = read_manifest(&own).map_err(|_| format!("{rel}/{MARKER}"))?;
                out.extend(removable(&path, &own, "").map_err(|e| format!("{rel}/{e}"))?);
            } else {
                out.extend(removable(&path, m, &format!("{rel}/"))?);
            }
            out.push(path);
        } else {
            return Err(rel);
        }
    }
    Ok(out)
}

/// `--force`: remove what tauguard wrote in `dir` (all checked first),
/// then empty the manifest; keeps the lock.
fn clear(dir: &Path, mut lock: fs::File) -> Result<Claim, ClaimError> {
    let marker = dir.join(MARKER);
    let mut text = String::new();
    lock.read_to_string(&mut text).map_err(io_at(&marker))?;
    let Some(m) = parse_manifest(&text) else {
        return Err(not_tauguards(dir));
    };
    let doomed = removable(dir, &m, "").map_err(|entry| ClaimError::Foreign {
        dir: dir.to_path_buf(),
        entry,
    })?;
    // Files first, then each folder once empty (a sub-folder's marker, which
    // `removable` does not list, with it): what appeared since the check
    // keeps its folder.
    for p in &doomed {
        let r = if p.is_dir() {
            let _ = fs::remove_file(p.join(MARKER));
            fs::remove_dir(p)
        } else {
            fs::remove_file(p)
        };
        r.map_err(io_at(p))?;
    }
    let header = format!("{MANIFEST_HEADER}\n");
    lock.set_len(header.len() as u64).map_err(io_at(&marker))?;
    lock.seek(io::SeekFrom::Start(0)).map_err(io_at(&marker))?;
    io::Write::write_all(&mut lock, header.as_bytes()).map_err(io_at(&marker))?;
    Ok(Claim {
        dir: dir.to_path_buf(),
        _lock: lock,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fresh(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("tg-claim-{name}-{}", std::process::id()));
        let _ = fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_folder_tauguard_wrote_is_cleared_and_one_with_a_file_of_yours_is_left_whole() {
        let d = fresh("clear");
        let c = claim(&d, false).unwrap();
        crate::files::write_atomic(&d.join("summary.json"), b"{}").unwrap();
        crate::files::create_dir(&d.join(".observed")).unwrap();
        crate::files::write_atomic(&d.join(".observed/samples.csv"), b"k\n").unwrap();
        drop(c);
        assert!(matches!(
            claim(&d, false),
            Err(ClaimError::NotEmpty { count: 2, .. })
        ));
        fs::write(d.join(".observed/mine.txt"), "mine").unwrap();
        match claim(&d, true) {
            Err(ClaimError::Foreign { entry, .. }) => assert_eq!(entry, ".observed/mine.txt"),
            other => panic!("{other:?}"),
        }
        assert!(d.join("summary.json").exists());
        fs::remove_file(d.join(".observed/mine.txt")).unwrap();
        let c = claim(&d, true).unwrap();
        assert_eq!(entries(&d).unwrap(), Vec::<String>::new());
        // Locked while claimed.
        assert!(matches!(claim(&d, true), Err(ClaimError::InUse { .. })));
        drop(c);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_temporary_is_covered_by_its_final_name_and_a_link_never_is() {
        let d = fresh("tmp");
        let c = claim(&d, false).unwrap();
        crate::files::note(&d.join("x.svg"));
        fs::write(d.join("x.svg.tmp"), "partial").unwrap();
        std::os::unix::fs::symlink("/etc/hostname", d.join("x.svg")).unwrap();
        drop(c);
        match claim(&d, true) {
            Err(ClaimError::Foreign { entry, .. }) => assert_eq!(entry, "x.svg"),
            other => panic!("{other:?}"),
        }
        assert!(!may_overwrite(&d.join("x.svg")));
        fs::remove_file(d.join("x.svg")).unwrap();
        assert!(may_overwrite(&d.join("x.svg")));
        claim(&d, true).unwrap();
        fs::remove_dir_all(&d).unwrap();
    }
}
