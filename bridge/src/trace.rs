//! Hop timestamps of the bench's messages: each process on the bridge path
//! (the bench's two peers, the two bridges) records when a message passed
//! each of its hops, and `bench --hops` lines them up per message.
//!
//! Off unless asked for (`--trace FILE`, hidden): one branch per hop. The
//! bench's processes all run on one machine, whose CLOCK_MONOTONIC every
//! network namespace shares, so the hops of different processes compare
//! directly.

use std::collections::HashMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Rows kept at most (a longer trace keeps its first ones).
const MAX_ROWS: usize = 1 << 20;

/// A hop a message passes, in the order a round trip passes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Hop {
    /// The plant-like peer published state i.
    PingSent,
    /// The plant's bridge took state i from iceoryx2.
    PlantBridgeLocalRecv,
    /// The plant's bridge's put of state i returned.
    PlantBridgePut,
    /// The controller's bridge's subscriber callback got state i.
    CtrlBridgeArrival,
    /// The controller's bridge's loop took state i from the callback.
    CtrlBridgeTaken,
    /// The controller's bridge published state i on iceoryx2.
    CtrlBridgeLocalSend,
    /// The controller-like peer received state i.
    EchoRecv,
    /// The controller-like peer's publish of command i returned.
    EchoSent,
    /// The controller's bridge took command i from iceoryx2.
    CtrlBridgeLocalRecv,
    /// The controller's bridge's put of command i returned.
    CtrlBridgePut,
    /// The plant's bridge's subscriber callback got command i.
    PlantBridgeArrival,
    /// The plant's bridge's loop took command i from the callback.
    PlantBridgeTaken,
    /// The plant's bridge published command i on iceoryx2.
    PlantBridgeLocalSend,
    /// The plant-like peer received command i.
    PingRecv,
}

/// Every hop, in round-trip order.
pub const HOPS: [Hop; 14] = [
    Hop::PingSent,
    Hop::PlantBridgeLocalRecv,
    Hop::PlantBridgePut,
    Hop::CtrlBridgeArrival,
    Hop::CtrlBridgeTaken,
    Hop::CtrlBridgeLocalSend,
    Hop::EchoRecv,
    Hop::EchoSent,
    Hop::CtrlBridgeLocalRecv,
    Hop::CtrlBridgePut,
    Hop::PlantBridgeArrival,
    Hop::PlantBridgeTaken,
    Hop::PlantBridgeLocalSend,
    Hop::PingRecv,
];

impl Hop {
    fn index(self) -> usize {
        HOPS.iter().position(|h| *h == self).unwrap_or(0)
    }

    /// A short name.
    pub fn name(self) -> &'static str {
        match self {
            Hop::PingSent => "plant peer publishes state",
            Hop::PlantBridgeLocalRecv => "plant bridge takes it from iceoryx2",
            Hop::PlantBridgePut => "plant bridge's zenoh put returns",
            Hop::CtrlBridgeArrival => "controller bridge's zenoh callback",
            Hop::CtrlBridgeTaken => "controller bridge's loop takes it",
            Hop::CtrlBridgeLocalSend => "controller bridge publishes on iceoryx2",
            Hop::EchoRecv => "controller peer receives the state",
            Hop::EchoSent => "controller peer's publish returns",
            Hop::CtrlBridgeLocalRecv => "controller bridge takes it from iceoryx2",
            Hop::CtrlBridgePut => "controller bridge's zenoh put returns",
            Hop::PlantBridgeArrival => "plant bridge's zenoh callback",
            Hop::PlantBridgeTaken => "plant bridge's loop takes it",
            Hop::PlantBridgeLocalSend => "plant bridge publishes on iceoryx2",
            Hop::PingRecv => "plant peer receives the command",
        }
    }
}

/// One process's hop records, written to its file when dropped.
#[derive(Debug)]
pub struct Trace {
    path: PathBuf,
    rows: Vec<(u8, u64, u64)>,
}

impl Trace {
    /// A trace to be written to `path`, if one is asked for.
    pub fn new(path: Option<&Path>) -> Option<Trace> {
        path.map(|p| Trace {
            path: p.to_path_buf(),
            rows: Vec::with_capacity(1 << 16),
        })
    }

    /// Message `id` passed `hop` at `ns` (CLOCK_MONOTONIC).
    #[inline]
    pub fn at(&mut self, hop: Hop, id: u64, ns: u64) {
        if self.rows.len() < MAX_ROWS {
            self.rows.push((hop.index() as u8, id, ns));
        }
    }
}

/// Record `hop` of `id` now, on a trace if there is one.
#[inline]
pub fn note(t: &mut Option<Trace>, hop: Hop, id: u64) {
    if let Some(t) = t {
        t.at(hop, id, tauguard::timing::mono_ns());
    }
}

impl Drop for Trace {
    fn drop(&mut self) {
        let mut s = String::with_capacity(self.rows.len() * 24);
        for (h, id, ns) in &self.rows {
            s.push_str(&format!("{h} {id} {ns}\n"));
        }
        let r = std::fs::File::create(&self.path).and_then(|mut f| f.write_all(s.as_bytes()));
        if let Err(e) = r {
            eprintln!("trace {}: {e}", self.path.display());
        }
    }
}

/// The time between consecutive hops of the same messages: for each hop
/// after the first, the durations since the previous hop, ns, of every
/// message at least `from` that passed both (the first passage of each).
pub fn segments(files: &[PathBuf], from: u64) -> std::io::Result<Vec<(Hop, Vec<u64>)>> {
    let mut at: HashMap<(u8, u64), u64> = HashMap::new();
    for f in files {
        for line in std::fs::read_to_string(f)?.lines() {
            let v: Vec<u64> = line.split(' ').filter_map(|x| x.parse().ok()).collect();
            if let [h, id, ns] = v[..] {
                at.entry((h as u8, id)).or_insert(ns);
            }
        }
    }
    let ids: Vec<u64> = {
        let mut v: Vec<u64> = at
            .keys()
            .filter(|(h, id)| *h == 0 && *id >= from && *id != u64::MAX)
            .map(|(_, id)| *id)
            .collect();
        v.sort_unstable();
        v
    };
    let mut out = Vec::new();
    for (w, hop) in HOPS.iter().enumerate().skip(1) {
        let mut d = Vec::with_capacity(ids.len());
        for id in &ids {
            if let (Some(a), Some(b)) = (at.get(&(w as u8 - 1, *id)), at.get(&(w as u8, *id))) {
                d.push(b.saturating_sub(*a));
            }
        }
        out.push((*hop, d));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_line_up_the_hops_of_each_message_across_files() {
        let dir = std::env::temp_dir().join(format!("tauguard-trace-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (a, b) = (dir.join("a"), dir.join("b"));
        {
            let mut ta = Trace::new(Some(&a)).unwrap();
            let mut tb = Trace::new(Some(&b)).unwrap();
            for id in 0..4u64 {
                ta.at(Hop::PingSent, id, 1000 * id);
                tb.at(Hop::PlantBridgeLocalRecv, id, 1000 * id + 10 + id);
                // A second passage of the same hop does not count.
                tb.at(Hop::PlantBridgeLocalRecv, id, 1000 * id + 999);
            }
        }
        let s = segments(&[a, b], 1).unwrap();
        assert_eq!(s[0].0, Hop::PlantBridgeLocalRecv);
        assert_eq!(s[0].1, vec![11, 12, 13]);
        assert!(s[1].1.is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
