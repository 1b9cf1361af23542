//! The lockstep plant's side of the wire: publish `x_k`, wait for the
//! command with the same `k` (counting and dropping the others), with the
//! peer's liveness watched and the stop flag honoured while waiting.

use std::time::Duration;

use super::sampled::CommandSource;
use crate::histo::NsHistogram;
use crate::outcome::End;
use crate::plant::Tick;
use crate::stop::StopFlag;
use crate::timing::mono_ns;
use crate::transport::{msg, PlantLink, PlantState, WaitError};
use tauguard_core::observe::SincePublished;
use tauguard_core::state::StateVec;

/// Commands the lockstep plant dropped, by why.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Dropped {
    /// Repeating the sample index just received.
    pub duplicate: u64,
    /// Older than the one awaited.
    pub out_of_order: u64,
    /// Newer than the one awaited.
    pub unexpected: u64,
}

/// `u_k` from the controller process over the run's link.
pub struct LinkSource<'a> {
    link: &'a mut PlantLink,
    stop: StopFlag,
    timeout: Duration,
    h: f64,
    sent_ns: u64,
    step: Tick,
    /// The last command received and its k (published with each state).
    last_u: f64,
    last_k: Option<u64>,
    /// What the sliding variable did since the previous state, and the
    /// effect step of the command in force: set by the loop before each
    /// request.
    since: Option<SincePublished>,
    effect_step: Option<Tick>,
    tag: u64,
    /// Commands of another run (a wrong run tag), refused.
    pub foreign: u64,
    /// Publish of `x_k` to receipt of `u_k`.
    pub rtt: NsHistogram,
    /// Commands dropped.
    pub dropped: Dropped,
}

impl<'a> LinkSource<'a> {
    /// A source over `link` for the run of `run_tag`; a silent peer is hung
    /// after `timeout`.
    pub fn new(
        link: &'a mut PlantLink,
        stop: StopFlag,
        timeout: Duration,
        h: f64,
        safe: f64,
        run_tag: u64,
    ) -> Self {
        LinkSource {
            link,
            stop,
            timeout,
            h,
            since: None,
            effect_step: None,
            tag: run_tag,
            foreign: 0,
            sent_ns: 0,
            step: 0,
            last_u: safe,
            last_k: None,
            rtt: NsHistogram::new(),
            dropped: Dropped::default(),
        }
    }
}

impl CommandSource for LinkSource<'_> {
    fn since(&mut self, since: SincePublished, effect_step: Option<Tick>) {
        self.since = Some(since);
        self.effect_step = effect_step;
    }

    fn request(&mut self, k: u64, step: Tick, sigma: f64, x: &StateVec) -> Result<(), End> {
        let mut m = PlantState::new();
        m.seq = k;
        m.step = step;
        m.t = step as f64 * self.h;
        m.set_state(sigma, x);
        if let Some(s) = self.since.take() {
            m.sigma_min = s.min;
            m.sigma_max = s.max;
            m.first_exit = s.first_exit;
        }
        m.u_applied = self.last_u;
        m.u_k = self.last_k.unwrap_or(msg::NO_COMMAND);
        m.u_effect_step = self.effect_step.unwrap_or(msg::NO_COMMAND);
        self.sent_ns = mono_ns();
        m.mono_ns = self.sent_ns;
        self.step = step;
        self.link.send(m).map_err(|e| End::Failed(e.into()))
    }

    fn receive(&mut self, k: u64) -> Result<f64, End> {
        let last = self.last_k;
        let d = &mut self.dropped;
        let (tag, foreign) = (self.tag, &mut self.foreign);
        let got = self.link.recv_until(self.timeout, |c| {
            // The controller's goodbye first: tauguard's own controller
            // tags it, another (a Python one, an older one) may not, and
            // taken for another run's it was dropped, the controller's
            // exit then read as "peer lost" instead of its stop.
            if c.flags & msg::CMD_FINAL != 0 {
                return c.run_tag == tag || c.run_tag == 0;
            }
            if c.run_tag != tag {
                *foreign += 1;
                return false;
            }
            let ok = c.k == k;
            if !ok {
                if Some(c.k) == last {
                    d.duplicate += 1;
                } else if c.k < k {
                    d.out_of_order += 1;
                } else {
                    d.unexpected += 1;
                }
            }
            ok
        });
        let c = match got {
            Ok(c) => c,
            Err(WaitError::Stopped) => {
                return Err(End::interrupted(&self.stop, false, self.last_k, self.step))
            }
            Err(WaitError::Timeout(t)) => {
                return Err(End::Failed(crate::exit::Failure::new(
                    crate::exit::PEER_TIMEOUT,
                    format!(
                        "the controller stopped answering at sample {k}: no command for {:.1} s (--peer-timeout) while its process is alive (hung or stopped)",
                        t.as_secs_f64()
                    ),
                )))
            }
            Err(e) => return Err(End::Failed(e.into())),
        };
        if c.flags & msg::CMD_FINAL != 0 {
            // The controller stopped before the run's end: it was interrupted.
            return Err(End::interrupted(&self.stop, true, self.last_k, self.step));
        }
        self.rtt.record(mono_ns().saturating_sub(self.sent_ns));
        self.last_u = c.u;
        self.last_k = Some(k);
        Ok(c.u)
    }
}
