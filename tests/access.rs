//! Access: a run's shared-memory resources are not writable (nor readable)
//! by another local user. Needs root to act as that other user (`nobody`).

use std::os::unix::fs::PermissionsExt;
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::util::*;

const NOBODY: u32 = 65534;

fn is_root() -> bool {
    nix::unistd::geteuid().is_root()
}

fn shm_files() -> std::collections::BTreeSet<std::path::PathBuf> {
    std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.file_name()
                        .and_then(|n| n.to_str())
                        .is_some_and(|n| n.starts_with("iox2_") && !n.ends_with("global_mgmt"))
                })
                .collect()
        })
        .unwrap_or_default()
}

fn mode(p: &std::path::Path) -> u32 {
    std::fs::metadata(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .permissions()
        .mode()
        & 0o7777
}

/// `/tmp/iceoryx2/{nodes,services}` are 0750, the folders in them too, and
/// every file in them 0400 or 0600 (docs/RELIABILITY.md), with the node of
/// process `pid` among them.
fn iceoryx2_folders_are_private(pid: u32) {
    let root = std::path::Path::new("/tmp/iceoryx2");
    assert!(
        iceoryx2_nodes().iter().any(|(_, p)| *p == pid),
        "no node of the plant"
    );
    let mut files = 0;
    for sub in ["nodes", "services"] {
        let d = root.join(sub);
        assert_eq!(mode(&d), 0o750, "{}", d.display());
        let mut stack = vec![d];
        while let Some(d) = stack.pop() {
            for e in std::fs::read_dir(&d).unwrap() {
                let p = e.unwrap().path();
                let m = mode(&p);
                if p.is_dir() {
                    assert_eq!(m, 0o750, "{}", p.display());
                    stack.push(p);
                } else {
                    assert!(m == 0o400 || m == 0o600, "{} is mode {m:o}", p.display());
                    files += 1;
                }
            }
        }
    }
    assert!(files >= 4, "only {files} files under {}", root.display());
}

#[test]
fn another_user_cannot_write_or_join_a_run() {
    // Acting as another user needs root; CI runs as root. Not root is a
    // failure, not a silent pass.
    assert!(
        is_root(),
        "this test needs root (it acts as the user nobody); run the suite as root"
    );
    let _g = process_lock();
    let dir = fresh_dir("access");
    std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777)).unwrap();
    let scn = scenario_variant(
        &dir,
        "samg1",
        "acc",
        &[("duration = 5.0", "duration = 0.5")],
    );
    std::fs::set_permissions(&scn, std::fs::Permissions::from_mode(0o644)).unwrap();
    let before = shm_files();
    let run_id = format!("access-{}", std::process::id());
    // A plant waiting for its controller holds the run's services.
    let mut plant = Command::new(tauguard())
        .args([
            "plant",
            "--scenario",
            scn.to_str().unwrap(),
            "--run-id",
            &run_id,
            "--out",
            dir.join("p").to_str().unwrap(),
            "--connect-timeout",
            "20",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut ours = Vec::new();
    for _ in 0..200 {
        ours = shm_files().difference(&before).cloned().collect();
        if ours.len() >= 2 {
            break;
        }
        std::thread::sleep(Duration::from_millis(25));
    }
    assert!(!ours.is_empty(), "the plant created no shared memory");
    iceoryx2_folders_are_private(plant.id());
    for f in &ours {
        let mode = std::fs::metadata(f).unwrap().permissions().mode() & 0o777;
        assert_eq!(
            mode & 0o077,
            0,
            "{} is mode {mode:o}: group/others have access",
            f.display()
        );
        // As `nobody`: neither write nor read.
        for (what, script) in [("write", ": >> \"$1\""), ("read", "cat \"$1\" > /dev/null")] {
            let st = Command::new("sh")
                .args(["-c", script, "sh", f.to_str().unwrap()])
                .uid(NOBODY)
                .gid(NOBODY)
                .stderr(Stdio::null())
                .status()
                .unwrap();
            assert!(!st.success(), "nobody could {what} {}", f.display());
        }
    }
    // Nor can `nobody` join the run as its controller.
    let st = Command::new(tauguard())
        .args([
            "controller",
            "--scenario",
            scn.to_str().unwrap(),
            "--run-id",
            &run_id,
            "--out",
            dir.join("c").to_str().unwrap(),
            "--connect-timeout",
            "2",
        ])
        .uid(NOBODY)
        .gid(NOBODY)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    assert!(!st.status.success(), "nobody joined the run");
    let _ = plant.kill();
    let _ = plant.wait();
}
