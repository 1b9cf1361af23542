//! The node counter of this process's iceoryx2 domain, kept private: the
//! one file iceoryx2 0.10 makes world-writable, made here by its user, 0600,
//! and checked before every node is created.
//!
//! iceoryx2 0.10 keeps a 16-byte counter (`version: u64`, `node_counter:
//! u32`, padding) in `/dev/shm/<prefix><hash>_node.0_10_0.global_mgmt` ([`file_name`])
//! and opens it to every user (`enable_global_access(true)`, not configurable
//! in 0.10), so that any local user could stop every later run of the
//! domain (16 bytes of `0xff`: a version mismatch, exit 5) or hang it
//! (truncated to 0 bytes: iceoryx2's open retries a zero-sized mapping
//! without a timeout). Before a node is created, [`secure`]:
//!
//! | the file | what happens |
//! |---|---|
//! | missing | made here as iceoryx2 makes it (mode 0200 while it is written, then 0600, never 0666): iceoryx2 opens it as it finds it |
//! | this user's, valid | made 0600 if it was not (iceoryx2 made it, or a Python wire of this user) |
//! | this user's, unreadable (0200) | another process is making it: waited for, up to iceoryx2's creation timeout |
//! | this user's, corrupt (too short, a wrong version) or still unreadable after that | removed and made anew (a counter only numbers nodes: ids also carry the pid and the time) |
//! | another user's, or not a plain file | refused at once ([`ChannelError::NodeCounter`], exit 5), never removed: this user cannot make it private |
//!
//! Once private, no other user can open the file, and `/dev/shm`'s sticky
//! bit keeps them from replacing it. docs/RELIABILITY.md says what remains.

use std::io::{Read, Write};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::prelude::SemanticString as _;
use iceoryx2_bb_elementary::package_version::PackageVersion;

use super::ChannelError;

/// The counter's size: iceoryx2's `Data<State>` (`version: u64`,
/// `node_counter: u32`, 4 bytes of padding).
const SIZE: usize = 16;
/// Where POSIX shared memory lives on Linux.
const SHM: &str = "/dev/shm";
/// How often a counter another process is making is looked at again.
const POLL: Duration = Duration::from_millis(2);

/// What is wrong with a domain's node counter that this user cannot mend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CounterFault {
    /// Another user owns it (their uid).
    Foreign {
        /// The owner's uid.
        owner: u32,
    },
    /// It is not a plain file (a symlink, a folder).
    NotAFile,
    /// It could not be made, read, made private or removed (the OS's error).
    Io(std::io::ErrorKind),
}

impl std::fmt::Display for CounterFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CounterFault::Foreign { owner } => write!(
                f,
                "belongs to uid {owner}, not to this user (uid {}): another user made it and can stop or hang every run of this domain through it",
                nix::unistd::geteuid()
            ),
            CounterFault::NotAFile => f.write_str("is not a plain file"),
            CounterFault::Io(kind) => write!(f, "cannot be made private: {kind}"),
        }
    }
}

/// The type iceoryx2 0.10 keeps in the counter (its own, private): the
/// SHA-1 of its name is part of the file's name. A unit test holds the name
/// to the file iceoryx2 makes.
const STATE_TYPE: &str = "iceoryx2::node::global_management_segment::State";

/// The counter file's name in `/dev/shm` for `config`'s prefix:
/// `<prefix><sha1 of its type>_node.<major>_<minor>_<patch>.global_mgmt`.
pub fn file_name(config: &Config) -> String {
    use iceoryx2_cal::hash::{sha1::Sha1, Hash as _};
    let v = PackageVersion::get();
    format!(
        "{}{}_node.{}_{}_{}{}",
        String::from_utf8_lossy(config.global.prefix.as_bytes()),
        String::from(Sha1::new(STATE_TYPE.as_bytes()).value()),
        v.major(),
        v.minor(),
        v.patch(),
        String::from_utf8_lossy(config.global.node.global_mgmt_suffix.as_bytes()),
    )
}

/// The counter's content as iceoryx2 makes it: its version, a zero count.
fn fresh_content() -> [u8; SIZE] {
    let mut b = [0u8; SIZE];
    b[..8].copy_from_slice(&PackageVersion::get().to_u64().to_ne_bytes());
    b
}

/// What was found at the counter's path.
enum Found {
    /// Nothing: to be made.
    Missing,
    /// This user's, valid: used as it is (made private).
    Valid,
    /// This user's, still being made by another process (mode 0200).
    Unreadable,
    /// This user's, but not a counter iceoryx2 can use (why).
    Corrupt(&'static str),
}

fn io(kind: std::io::ErrorKind) -> CounterFault {
    CounterFault::Io(kind)
}

fn look(path: &std::path::Path) -> Result<Found, CounterFault> {
    let meta = match std::fs::symlink_metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Found::Missing),
        Err(e) => return Err(io(e.kind())),
    };
    if !meta.file_type().is_file() {
        return Err(CounterFault::NotAFile);
    }
    if meta.uid() != nix::unistd::geteuid().as_raw() {
        return Err(CounterFault::Foreign { owner: meta.uid() });
    }
    if meta.mode() & 0o400 == 0 {
        return Ok(Found::Unreadable);
    }
    if meta.len() < SIZE as u64 {
        return Ok(Found::Corrupt("truncated"));
    }
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(nix::libc::O_NOFOLLOW)
        .open(path)
        .map_err(|e| io(e.kind()))?;
    let mut version = [0u8; 8];
    f.read_exact(&mut version).map_err(|e| io(e.kind()))?;
    if version != fresh_content()[..8] {
        return Ok(Found::Corrupt("of another version or overwritten"));
    }
    if meta.mode() & 0o077 != 0 {
        f.set_permissions(std::fs::Permissions::from_mode(0o600))
            .map_err(|e| io(e.kind()))?;
    }
    Ok(Found::Valid)
}

/// Make the counter: unreadable (0200) while it is written, as iceoryx2
/// does, then 0600. `false` when another process made it first.
fn make(path: &std::path::Path) -> Result<bool, CounterFault> {
    let mut f = match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o200)
        .custom_flags(nix::libc::O_NOFOLLOW)
        .open(path)
    {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Ok(false),
        Err(e) => return Err(io(e.kind())),
    };
    f.write_all(&fresh_content()).map_err(|e| io(e.kind()))?;
    f.set_permissions(std::fs::Permissions::from_mode(0o600))
        .map_err(|e| io(e.kind()))?;
    Ok(true)
}

/// Make sure the node counter of `config`'s domain is this user's, valid
/// and private (the module's table), before a node is created: within
/// iceoryx2's creation timeout, never longer.
pub fn secure(config: &Config) -> Result<(), ChannelError> {
    if !std::path::Path::new(SHM).is_dir() {
        return Ok(());
    }
    let name = file_name(config);
    let path = PathBuf::from(SHM).join(&name);
    // Leaked on a failure only, which ends the process: the error stays
    // `Copy` and small, as the transport's errors are.
    let fault = |fault| ChannelError::NodeCounter {
        file: Box::leak(name.clone().into_boxed_str()),
        fault,
    };
    let start = Instant::now();
    let deadline = start + config.global.creation_timeout;
    loop {
        // Each turn finds something new (made, removed by another process):
        // twice the timeout is never reached but by a fight over the file.
        if start.elapsed() > 2 * config.global.creation_timeout {
            return Err(fault(io(std::io::ErrorKind::TimedOut)));
        }
        let why = match look(&path).map_err(fault)? {
            Found::Valid => return Ok(()),
            Found::Missing => {
                if make(&path).map_err(fault)? {
                    return Ok(());
                }
                continue;
            }
            Found::Unreadable if Instant::now() < deadline => {
                std::thread::sleep(POLL);
                continue;
            }
            Found::Unreadable => "left unreadable by a process that died making it",
            Found::Corrupt(why) => why,
        };
        eprintln!(
            "tauguard: the iceoryx2 node counter {} was {why}: removed, made anew",
            path.display()
        );
        match std::fs::remove_file(&path) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(fault(io(e.kind()))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::node::NodeBuilder;
    use iceoryx2::prelude::{ipc, FileName, Path as IoxPath};

    /// A domain of its own: a prefix and a root no other test uses.
    fn domain(tag: &str) -> Config {
        let mut c = Config::default();
        let prefix = format!("tgunit{tag}{}_", std::process::id());
        c.global.prefix = FileName::new(prefix.as_bytes()).unwrap();
        let root = format!("/tmp/tauguard-unit-{tag}-{}/", std::process::id());
        c.global
            .set_root_path(&IoxPath::new(root.as_bytes()).unwrap());
        c
    }

    fn counter_of(c: &Config) -> PathBuf {
        PathBuf::from(SHM).join(file_name(c))
    }

    fn node_in(c: &Config) -> iceoryx2::node::Node<ipc::Service> {
        NodeBuilder::new()
            .config(c)
            .create::<ipc::Service>()
            .expect("a node")
    }

    #[test]
    fn the_counter_made_here_is_the_one_iceoryx2_makes_and_counts_in_privately() {
        // iceoryx2 alone: its file, where file_name says, world-writable.
        let theirs = domain("i");
        let path = counter_of(&theirs);
        let _ = std::fs::remove_file(&path);
        drop(node_in(&theirs));
        let made = std::fs::read(&path).expect("iceoryx2 made the counter there");
        let mode = std::fs::metadata(&path).unwrap().mode() & 0o777;
        assert_eq!(mode, 0o666, "iceoryx2 0.10 makes it world-writable");
        let _ = std::fs::remove_file(&path);
        // Made here: the same bytes before any node, 0600.
        let ours = domain("o");
        let path = counter_of(&ours);
        let _ = std::fs::remove_file(&path);
        secure(&ours).unwrap();
        let fresh = std::fs::read(&path).unwrap();
        assert_eq!(fresh.len(), made.len());
        assert_eq!(fresh[..8], made[..8], "the version");
        assert_eq!(fresh[8..12], [0; 4], "no node counted yet");
        assert_eq!(made[8..12], 1u32.to_ne_bytes(), "iceoryx2 counted its node");
        // iceoryx2 takes it as it is, counts in it, and leaves it private.
        drop(node_in(&ours));
        let after = std::fs::read(&path).unwrap();
        assert_eq!(after, made);
        assert_eq!(std::fs::metadata(&path).unwrap().mode() & 0o777, 0o600);
        let _ = std::fs::remove_file(&path);
        for c in [&theirs, &ours] {
            let root = String::from_utf8_lossy(c.global.root_path().as_bytes()).into_owned();
            let _ = std::fs::remove_dir_all(root);
        }
    }

    #[test]
    fn a_corrupt_counter_of_this_user_is_made_anew_and_a_valid_one_private() {
        let c = domain("c");
        let path = counter_of(&c);
        for (bytes, mode) in [
            (vec![0xffu8; 16], 0o600),
            (Vec::new(), 0o600),
            (vec![1, 2, 3], 0o666),
            (fresh_content().to_vec(), 0o666),
        ] {
            let _ = std::fs::remove_file(&path);
            std::fs::write(&path, &bytes).unwrap();
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
            secure(&c).unwrap();
            assert_eq!(std::fs::read(&path).unwrap(), fresh_content());
            assert_eq!(std::fs::metadata(&path).unwrap().mode() & 0o777, 0o600);
        }
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn what_is_not_a_plain_file_is_refused_and_left_alone() {
        let c = domain("l");
        let path = counter_of(&c);
        let _ = std::fs::remove_file(&path);
        std::os::unix::fs::symlink("/dev/null", &path).unwrap();
        let e = secure(&c).unwrap_err();
        assert!(
            matches!(
                e,
                ChannelError::NodeCounter {
                    fault: CounterFault::NotAFile,
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains(&file_name(&c)), "{e}");
        assert!(std::fs::symlink_metadata(&path).unwrap().is_symlink());
        let _ = std::fs::remove_file(&path);
    }
}
