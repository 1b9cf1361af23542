//! The offset between this host's CLOCK_MONOTONIC and the remote's,
//! estimated from the heartbeats' symmetric probes (as NTP does), for the
//! only fields that name a clock: a state's `t0_ns`/`mono_ns`, a command's
//! `wake_ns`/`publish_ns`.
//!
//! The verdict does not depend on it: the plant measures every delay and
//! age in its own steps from the `state_step` the controller echoes. The
//! offset only lets the remote controller wake on the plant's grid and
//! lets `transport_ns` read as a one-way time (within half the round trip).

/// How fast two hosts' CLOCK_MONOTONIC may drift apart, ns per s (100
/// ppm: a generous bound for crystal oscillators; NTP-disciplined clocks do
/// far better). It ages a probe: an old probe's error grows by it.
const DRIFT_NS_PER_S: u64 = 100_000;

/// One probe: the remote's clock minus this one's, and the round trip that
/// bounds its error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct Probe {
    /// remote - local, ns.
    pub offset_ns: i64,
    /// Round trip of the probe, ns (the offset is within half of it).
    pub rtt_ns: u64,
}

/// The estimator: the probe with the smallest error bound (half its round
/// trip, grown by the drift since it was taken).
#[derive(Debug, Clone, Default)]
pub struct ClockOffset {
    best: Option<(Probe, u64)>,
    /// Probes taken.
    pub probes: u64,
}

impl ClockOffset {
    /// Add the probe of a status: this side sent at `origin` (its clock),
    /// the remote received at `receive` and sent the status at `transmit`
    /// (its clock), and it arrived here at `arrival`. Nonsense (a remote
    /// that held it longer than the round trip) is dropped.
    pub fn add(&mut self, origin: u64, receive: u64, transmit: u64, arrival: u64) {
        if origin == 0 || arrival < origin || transmit < receive {
            return;
        }
        let held = transmit - receive;
        let total = arrival - origin;
        if held > total {
            return;
        }
        let rtt = total - held;
        let offset =
            ((receive as i128 - origin as i128) + (transmit as i128 - arrival as i128)) / 2;
        let p = Probe {
            offset_ns: offset as i64,
            rtt_ns: rtt,
        };
        self.probes += 1;
        if self.error_ns(arrival).is_none_or(|e| p.rtt_ns / 2 <= e) {
            self.best = Some((p, arrival));
        }
    }

    /// The probe in use, once there is one.
    pub fn best(&self) -> Option<Probe> {
        self.best.map(|(p, _)| p)
    }

    /// The bound of the estimate's error at `now` (this host's clock), ns.
    pub fn error_ns(&self, now: u64) -> Option<u64> {
        self.best.map(|(p, at)| {
            let age_ns = now.saturating_sub(at);
            p.rtt_ns / 2 + (age_ns as u128 * DRIFT_NS_PER_S as u128 / 1_000_000_000) as u64
        })
    }

    /// A remote clock reading in this host's clock (0 stays 0: "not set").
    pub fn to_local(&self, remote_ns: u64) -> u64 {
        match (remote_ns, self.best()) {
            (0, _) | (_, None) => remote_ns,
            (t, Some(p)) => (t as i128 - p.offset_ns as i128).max(1) as u64,
        }
    }

    /// The latest instant on this host's clock that a remote reading can
    /// be: the estimate plus its error bound at `now` (whatever the two
    /// directions' latencies, the true offset is within half the probe's
    /// round trip, plus the drift since). A controller woken at the
    /// plant's step 0 rebased so never samples before the plant started.
    pub fn to_local_latest(&self, remote_ns: u64, now: u64) -> u64 {
        match (remote_ns, self.best(), self.error_ns(now)) {
            (0, _, _) | (_, None, _) | (_, _, None) => remote_ns,
            (t, Some(p), Some(e)) => (t as i128 - p.offset_ns as i128 + e as i128).max(1) as u64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_symmetric_probe_gives_the_offset_exactly() {
        // Remote clock = local + 1_000_000_000; 30 us each way; held 5 us.
        let mut c = ClockOffset::default();
        let off = 1_000_000_000u64;
        let origin = 5_000;
        let receive = origin + 30_000 + off;
        let transmit = receive + 5_000;
        let arrival = transmit - off + 30_000;
        c.add(origin, receive, transmit, arrival);
        let p = c.best().unwrap();
        assert_eq!(p.offset_ns, off as i64);
        assert_eq!(p.rtt_ns, 60_000);
        assert_eq!(c.to_local(off + 7), 7);
        assert_eq!(c.to_local(0), 0);
        assert_eq!(c.to_local_latest(off + 7, arrival), 7 + 30_000);
        // A second later the drift bound has added 100 us.
        assert_eq!(c.error_ns(arrival + 1_000_000_000), Some(130_000));
    }

    #[test]
    fn an_old_probe_ages_by_the_drift_bound() {
        let mut c = ClockOffset::default();
        c.add(200_000, 210_000, 210_000, 220_000);
        // A slower probe just after does not replace the fast one...
        c.add(230_000, 250_000, 250_000, 270_000);
        assert_eq!(c.best().unwrap().rtt_ns, 20_000);
        // ...but 2 s later the fast one's bound is 10 + 200 us, and a
        // 100 us probe (bound 50 us) takes over.
        let t = 220_000 + 2_000_000_000;
        assert_eq!(c.error_ns(t), Some(210_000));
        c.add(t - 100_000, t - 50_000, t - 50_000, t);
        assert_eq!(c.best().unwrap().rtt_ns, 100_000);
    }

    #[test]
    fn the_shortest_round_trip_wins_and_nonsense_is_dropped() {
        let mut c = ClockOffset::default();
        // An asymmetric slow probe (100 us out, 10 us back) is off by 45 us.
        c.add(1_000, 101_000, 101_000, 111_000);
        assert_eq!(c.best().unwrap().offset_ns, 45_000);
        // A fast symmetric one replaces it.
        c.add(200_000, 210_000, 210_000, 220_000);
        assert_eq!(
            c.best().unwrap(),
            Probe {
                offset_ns: 0,
                rtt_ns: 20_000
            }
        );
        // Held longer than the round trip, or no origin: dropped.
        c.add(300_000, 300_000, 400_000, 310_000);
        c.add(0, 1, 2, 3);
        assert_eq!(c.probes, 2);
        // A remote behind this host (negative offset).
        let mut c = ClockOffset::default();
        c.add(1_000_000, 10, 20, 1_000_030);
        assert_eq!(c.best().unwrap().offset_ns, -1_000_000 + 10 - 15 + 5);
    }
}
