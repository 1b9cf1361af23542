//! Two "hosts" on one machine, for the tests and the bench: two network
//! namespaces joined by a veth pair, each with its own iceoryx2 domain (a
//! prefix of its own, so shared memory cannot be a shortcut between them)
//! and, when asked, its own CLOCK_MONOTONIC (a time namespace with an
//! offset, so nothing can lean on the two hosts sharing a clock).
//!
//! Needs root. Everything is created with names unique to this process and
//! removed when [`Hosts`] drops; namespaces left by a killed process (their
//! pid gone) are removed by the next [`Hosts::create`].

use std::ffi::OsStr;
use std::io;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};

/// Prefix of every namespace this module creates.
const NS_PREFIX: &str = "tgb-";

/// One host.
#[derive(Debug, Clone)]
pub struct Host {
    /// Network namespace.
    pub ns: String,
    /// Its end of the veth pair.
    pub dev: String,
    /// Its address on the veth.
    pub addr: String,
    /// Its iceoryx2 prefix (`TAUGUARD_IOX2_PREFIX`).
    pub iox_prefix: String,
    /// Its iceoryx2 root folder (`TAUGUARD_IOX2_ROOT`), removed with it.
    pub iox_root: std::path::PathBuf,
    /// Seconds added to CLOCK_MONOTONIC for its processes (0: none).
    pub monotonic_offset_s: u64,
}

/// The two hosts.
#[derive(Debug)]
pub struct Hosts {
    /// The plant's host (listens).
    pub plant: Host,
    /// The controller's host (connects).
    pub controller: Host,
}

fn ip(args: &[&str]) -> io::Result<()> {
    let out = Command::new("ip")
        .args(args)
        .stdin(Stdio::null())
        .output()?;
    if out.status.success() {
        Ok(())
    } else {
        Err(io::Error::other(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        )))
    }
}

/// Remove the namespaces of processes that are gone.
fn remove_stale() {
    let Ok(out) = Command::new("ip").args(["netns", "list"]).output() else {
        return;
    };
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let name = line.split_whitespace().next().unwrap_or("");
        let Some(rest) = name.strip_prefix(NS_PREFIX) else {
            continue;
        };
        let pid = rest.split('-').nth(1).and_then(|p| p.parse::<u32>().ok());
        if let Some(pid) = pid {
            if !std::path::Path::new(&format!("/proc/{pid}")).exists() {
                let _ = ip(&["netns", "del", name]);
            }
        }
    }
}

impl Hosts {
    /// Create the two hosts; the plant's host gets `plant_clock_offset_s`
    /// seconds added to its CLOCK_MONOTONIC (0: the machine's).
    pub fn create(tag: &str, plant_clock_offset_s: u64) -> io::Result<Hosts> {
        static N: AtomicU32 = AtomicU32::new(0);
        remove_stale();
        let n = N.fetch_add(1, Ordering::Relaxed);
        let pid = std::process::id();
        let tag: String = tag
            .chars()
            .filter(|c| c.is_ascii_alphanumeric())
            .take(12)
            .collect();
        let host = |side: &str, addr: &str, offset: u64| Host {
            ns: format!("{NS_PREFIX}{tag}-{pid}-{n}-{side}"),
            // Interface names have 15 characters at most.
            dev: format!("tgv{}{n}{}", pid % 10_000_000, &side[..1]),
            addr: addr.to_string(),
            iox_prefix: format!("tgb{pid}x{n}{}_", &side[..1]),
            iox_root: std::env::temp_dir()
                .join("tauguard-hosts")
                .join(format!("{NS_PREFIX}{tag}-{pid}-{n}-{side}")),
            monotonic_offset_s: offset,
        };
        let hosts = Hosts {
            plant: host("p", "10.199.0.1", plant_clock_offset_s),
            controller: host("c", "10.199.0.2", 0),
        };
        for h in [&hosts.plant, &hosts.controller] {
            std::fs::create_dir_all(&h.iox_root)?;
        }
        hosts.setup()?;
        Ok(hosts)
    }

    fn setup(&self) -> io::Result<()> {
        let (p, c) = (&self.plant, &self.controller);
        ip(&["netns", "add", &p.ns])?;
        ip(&["netns", "add", &c.ns])?;
        ip(&[
            "link", "add", &p.dev, "type", "veth", "peer", "name", &c.dev,
        ])?;
        for h in [p, c] {
            ip(&["link", "set", &h.dev, "netns", &h.ns])?;
            ip(&[
                "-n",
                &h.ns,
                "addr",
                "add",
                &format!("{}/30", h.addr),
                "dev",
                &h.dev,
            ])?;
            ip(&["-n", &h.ns, "link", "set", &h.dev, "up"])?;
            ip(&["-n", &h.ns, "link", "set", "lo", "up"])?;
        }
        Ok(())
    }

    /// Take the link down (`false`) or up again (`true`), on the plant's end.
    pub fn set_link(&self, up: bool) -> io::Result<()> {
        let p = &self.plant;
        ip(&[
            "-n",
            &p.ns,
            "link",
            "set",
            &p.dev,
            if up { "up" } else { "down" },
        ])
    }
}

impl Drop for Hosts {
    fn drop(&mut self) {
        // Deleting a namespace deletes its end of the veth, and so the pair.
        let _ = ip(&["netns", "del", &self.plant.ns]);
        let _ = ip(&["netns", "del", &self.controller.ns]);
        for h in [&self.plant, &self.controller] {
            h.remove_iceoryx2_files();
        }
    }
}

impl Host {
    /// Remove what iceoryx2 left of this host: its root folder and its
    /// shared memory (named after its prefix), however its processes ended.
    fn remove_iceoryx2_files(&self) {
        let _ = std::fs::remove_dir_all(&self.iox_root);
        if let Ok(d) = std::fs::read_dir("/dev/shm") {
            for e in d.flatten() {
                if e.file_name()
                    .to_string_lossy()
                    .starts_with(&self.iox_prefix)
                {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }

    /// `program` to run on this host: in its namespace, with its iceoryx2
    /// prefix, and in a time namespace of its own when it has a clock
    /// offset (its child is killed with it).
    pub fn command(&self, program: impl AsRef<OsStr>) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", &self.ns]);
        if self.monotonic_offset_s > 0 {
            c.args([
                "unshare",
                "--time",
                "--monotonic",
                &self.monotonic_offset_s.to_string(),
                "--fork",
                "--kill-child",
                "--",
            ]);
        }
        c.arg("env")
            .arg(format!(
                "{}={}",
                tauguard::transport::PREFIX_ENV,
                self.iox_prefix
            ))
            .arg(format!(
                "{}={}",
                tauguard::transport::ROOT_ENV,
                self.iox_root.display()
            ))
            .arg(program);
        c
    }
}
