//! Whether this machine holds a scenario's timing: every command's period
//! and input delay, measured on the plant's clock, held against the region
//! verified for every admissible plant; the episodes that leave it, their
//! rate, and the chance that a run of the scenario's length stays inside.
//! Pure arithmetic on a run's records (no I/O): `tauguard qualify` and
//! `tauguard plan` print it.
//!
//! Why per command and per episode: the verified region is a down-set of
//! timing boxes, and a run is inside it when the box of all its commands
//! is. A command is *inside* when the box spanning the scenario's own
//! timing (its period `T`, its delay `D`) and the command's (period,
//! delay) is verified; an *episode* is a maximal run of consecutive
//! commands that are not (one VM stall makes several late commands in a
//! row: they are one event, not several). Episodes are counted as a
//! Poisson process in the plant's time, so a run of length `L` stays
//! inside with probability `exp(-lambda L)`; the uncertainty is the exact
//! (Garwood) 95% interval on `lambda` from the count.

use std::collections::HashMap;

use serde::Serialize;

use crate::rows::{Status, TimingRow};
pub use tauguard_core::monitor::TimingBox;

/// The timing a scenario asks for, plant steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Contract {
    /// The sampling period `T`.
    pub period_steps: u64,
    /// The input delay every command should have: the deadline offset
    /// (deadline actuation), 0 on arrival.
    pub delay_steps: u64,
}

impl Contract {
    /// The box spanning the contract and one command's timing.
    pub fn spanning(&self, period: u64, delay: u64) -> TimingBox {
        TimingBox {
            period_min: period.min(self.period_steps),
            period_max: period.max(self.period_steps),
            delay_min: delay.min(self.delay_steps),
            delay_max: delay.max(self.delay_steps),
        }
    }
}

/// The contract's slack inside the verified region, plant steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Slack {
    /// Whether the contract itself is verified.
    pub contract_verified: bool,
    /// How much later than `D` a command may take effect (the period
    /// kept at `T`): the largest `d` with `[T, T] x [D, D + d]` verified.
    pub late_steps: u64,
    /// How much longer than `T` a period may be (the delay kept at `D`):
    /// the largest `p` with `[T, T + p] x [D, D]` verified.
    pub long_period_steps: u64,
}

/// The largest `x` in `0..=hi` with `ok(x)`, for `ok` true on a down-set
/// (`ok(x)` implies `ok(y)` for `y <= x`), given `ok(0)`.
fn largest(hi: u64, ok: impl Fn(u64) -> bool) -> u64 {
    if ok(hi) {
        return hi;
    }
    let (mut lo, mut hi) = (0u64, hi);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if ok(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

impl Slack {
    /// The slack of `c` in the region `verified` checks.
    pub fn of(c: Contract, verified: &dyn Fn(&TimingBox) -> bool) -> Slack {
        let (t, d) = (c.period_steps, c.delay_steps);
        let at = |p: u64, dd: u64| TimingBox {
            period_min: t,
            period_max: t + p,
            delay_min: d,
            delay_max: d + dd,
        };
        if !verified(&at(0, 0)) {
            return Slack {
                contract_verified: false,
                late_steps: 0,
                long_period_steps: 0,
            };
        }
        // Delays are supported up to the period (commands would queue
        // beyond it); periods up to four times T are asked about.
        Slack {
            contract_verified: true,
            late_steps: largest(t.saturating_sub(d), |x| verified(&at(0, x))),
            long_period_steps: largest(3 * t, |x| verified(&at(x, 0))),
        }
    }
}

/// A maximal run of consecutive commands outside the verified region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Episode {
    /// The first command's sample index.
    pub first_k: u64,
    /// Commands in it.
    pub commands: u64,
    /// Its length on the plant's clock, steps: from the first command's
    /// sample to the last one's effect.
    pub steps: u64,
    /// The longest delay in it, steps.
    pub delay_max_steps: u64,
    /// The longest period in it, steps.
    pub period_max_steps: u64,
}

/// A rate of events and the chance of none in a horizon.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// Episodes counted.
    pub episodes: u64,
    /// Seconds (plant clock) they were counted over.
    pub seconds: f64,
    /// Episodes per second: the estimate, and its 95% interval.
    pub rate_per_s: [f64; 3],
    /// The horizon, seconds (the scenario's duration).
    pub horizon_s: f64,
    /// The chance that a run of the horizon's length stays inside: the
    /// estimate, and its 95% interval (low, high).
    pub p_inside: [f64; 3],
}

/// `ln P(X <= k)` for `X ~ Poisson(mu)`, summed in log space (mu may be
/// large, where `e^-mu` underflows).
fn ln_poisson_cdf(k: u64, mu: f64) -> f64 {
    if mu <= 0.0 {
        return 0.0;
    }
    let (mut ln_term, mut acc) = (-mu, -mu);
    for i in 1..=k {
        ln_term += (mu / i as f64).ln();
        let (a, b) = if acc > ln_term {
            (acc, ln_term)
        } else {
            (ln_term, acc)
        };
        acc = a + (b - a).exp().ln_1p();
    }
    acc
}

/// The `mu` where `f(mu) = target`, for `f` decreasing in `mu`.
fn solve_decreasing(f: impl Fn(f64) -> f64, target: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while f(hi) > target && hi < 1e12 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The exact 95% interval on a Poisson mean from `k` events (Garwood):
/// `P(X >= k; lo) = 0.025`, `P(X <= k; hi) = 0.025`.
pub fn poisson_interval(k: u64) -> (f64, f64) {
    let a = 0.025f64.ln();
    let hi = solve_decreasing(|mu| ln_poisson_cdf(k, mu), a);
    let lo = if k == 0 {
        0.0
    } else {
        // P(X >= k; mu) = 1 - P(X <= k - 1; mu) increases with mu.
        solve_decreasing(|mu| ln_poisson_cdf(k - 1, mu), (1.0f64 - 0.025).ln())
    };
    (lo, hi)
}

impl Estimate {
    /// `episodes` in `seconds`, for a horizon of `horizon_s`.
    pub fn of(episodes: u64, seconds: f64, horizon_s: f64) -> Estimate {
        let s = seconds.max(f64::MIN_POSITIVE);
        let (lo, hi) = poisson_interval(episodes);
        let rate = [episodes as f64 / s, lo / s, hi / s];
        let p = |r: f64| (-r * horizon_s).exp();
        Estimate {
            episodes,
            seconds,
            rate_per_s: rate,
            horizon_s,
            p_inside: [p(rate[0]), p(rate[2]), p(rate[1])],
        }
    }
}

/// Quantiles of a distribution of plant steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Tail {
    /// Median.
    pub p50: u64,
    /// 99th percentile.
    pub p99: u64,
    /// 99.9th percentile.
    pub p999: u64,
    /// Largest.
    pub max: u64,
}

/// The smallest value with at least `q` of the sorted `v` at or below it
/// (0 for none).
fn nearest_rank(v: &[u64], q: f64) -> u64 {
    if v.is_empty() {
        return 0;
    }
    v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
}

impl Tail {
    fn of(mut v: Vec<u64>) -> Tail {
        v.sort_unstable();
        Tail {
            p50: nearest_rank(&v, 0.5),
            p99: nearest_rank(&v, 0.99),
            p999: nearest_rank(&v, 0.999),
            max: v.last().copied().unwrap_or(0),
        }
    }
}

/// What a run's records say of the machine's hold on a contract.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Qualification {
    /// The contract judged.
    pub contract: Contract,
    /// Its slack in the verified region.
    pub slack: Slack,
    /// Commands judged (applied, or in force at the end).
    pub commands: u64,
    /// Commands outside the verified region.
    pub outside: u64,
    /// Commands later than the contract's delay.
    pub late: u64,
    /// The sample the first command answered (0: the start cost none).
    pub first_k: Option<u64>,
    /// Watchdog engagements (the safe command put in force).
    pub watchdog: u64,
    /// Periods, steps (applied commands).
    pub period: Tail,
    /// Delays, steps.
    pub delay: Tail,
    /// The episodes outside the region, in order.
    pub episodes: Vec<Episode>,
    /// The longest episode, steps.
    pub longest_episode_steps: u64,
    /// Whether the whole run's box was inside the region.
    pub run_inside: bool,
    /// The rate of episodes and the chance to stay inside.
    pub estimate: Estimate,
}

/// Whether a command's (period, delay) keeps the run inside the region,
/// with the contract's box: per distinct period, the largest lateness the
/// region allows, found once by bisection (the region is a down-set, so a
/// later command is inside whenever a later one is).
pub struct Region<'a> {
    contract: Contract,
    verified: &'a dyn Fn(&TimingBox) -> bool,
    limits: HashMap<u64, Option<u64>>,
}

impl<'a> Region<'a> {
    /// The region `verified` checks, around `contract`.
    pub fn new(contract: Contract, verified: &'a dyn Fn(&TimingBox) -> bool) -> Region<'a> {
        Region {
            contract,
            verified,
            limits: HashMap::new(),
        }
    }

    /// The largest lateness (delay beyond the contract's) verified with a
    /// command of period `p`; `None` when even an on-time one is not.
    pub fn limit(&mut self, p: u64) -> Option<u64> {
        let (c, v) = (self.contract, self.verified);
        *self.limits.entry(p).or_insert_with(|| {
            let at = |x: u64| v(&c.spanning(p, c.delay_steps + x));
            if !at(0) {
                return None;
            }
            // Delays are supported up to the shortest period of the box.
            let hi = p.min(c.period_steps).saturating_sub(c.delay_steps);
            Some(largest(hi, at))
        })
    }

    /// Whether a command of period `p` and delay `d` is inside.
    pub fn inside(&mut self, p: u64, d: u64) -> bool {
        let late = d.saturating_sub(self.contract.delay_steps);
        self.limit(p).is_some_and(|x| late <= x)
    }
}

/// Judge a run's `timing.csv` rows against `contract` in the region that
/// `verified` checks (plant steps of `h` seconds), for runs of
/// `horizon_s` seconds.
pub fn qualify(
    rows: &[TimingRow],
    contract: Contract,
    verified: &dyn Fn(&TimingBox) -> bool,
    h: f64,
    horizon_s: f64,
) -> Qualification {
    let slack = Slack::of(contract, verified);
    let mut region = Region::new(contract, verified);
    let (mut periods, mut delays) = (Vec::new(), Vec::new());
    let (mut commands, mut outside, mut late, mut watchdog) = (0u64, 0u64, 0u64, 0u64);
    let mut episodes = Episodes::default();
    let mut run_box: Option<TimingBox> = None;
    let (mut first_step, mut last_step) = (None, 0u64);
    for r in rows {
        match r.status {
            Status::Watchdog => {
                watchdog += 1;
                continue;
            }
            Status::Superseded => continue,
            Status::Applied | Status::Final => {}
        }
        commands += 1;
        let d = r.delay_steps();
        // A command in force at the end has no next sample: its period is
        // the contract's as far as anyone knows.
        let p = if r.status == Status::Final {
            contract.period_steps
        } else {
            periods.push(r.period_steps);
            r.period_steps
        };
        delays.push(d);
        first_step.get_or_insert(r.state_step);
        last_step = last_step.max(r.effect_step);
        late += u64::from(d > contract.delay_steps);
        let b = contract.spanning(p, d);
        run_box = Some(run_box.map_or(b, |a| TimingBox {
            period_min: a.period_min.min(b.period_min),
            period_max: a.period_max.max(b.period_max),
            delay_min: a.delay_min.min(b.delay_min),
            delay_max: a.delay_max.max(b.delay_max),
        }));
        if region.inside(p, d) {
            episodes.inside();
        } else {
            outside += 1;
            episodes.outside(r.k, r.state_step, r.effect_step, p, d);
        }
    }
    let episodes = episodes.done();
    let seconds = last_step.saturating_sub(first_step.unwrap_or(0)) as f64 * h;
    let estimate = Estimate::of(episodes.len() as u64, seconds, horizon_s);
    Qualification {
        contract,
        slack,
        commands,
        outside,
        late,
        first_k: rows
            .iter()
            .find(|r| matches!(r.status, Status::Applied | Status::Final))
            .map(|r| r.k),
        watchdog,
        period: Tail::of(periods),
        delay: Tail::of(delays),
        longest_episode_steps: episodes.iter().map(|e| e.steps).max().unwrap_or(0),
        episodes,
        run_inside: run_box.is_some_and(|b| verified(&b)),
        estimate,
    }
}

/// Episodes as the commands come.
#[derive(Default)]
struct Episodes {
    done: Vec<Episode>,
    open: Option<(u64, Episode)>,
}

impl Episodes {
    fn inside(&mut self) {
        if let Some((_, e)) = self.open.take() {
            self.done.push(e);
        }
    }

    fn outside(&mut self, k: u64, sample: u64, effect: u64, p: u64, d: u64) {
        let (start, e) = self.open.get_or_insert((
            sample,
            Episode {
                first_k: k,
                commands: 0,
                steps: 0,
                delay_max_steps: 0,
                period_max_steps: 0,
            },
        ));
        e.commands += 1;
        e.delay_max_steps = e.delay_max_steps.max(d);
        e.period_max_steps = e.period_max_steps.max(p);
        e.steps = effect.saturating_sub(*start);
    }

    fn done(mut self) -> Vec<Episode> {
        self.inside();
        self.done
    }
}

/// One command as the machine delivered it, whatever the contract: how
/// many plant steps after its sample it could take effect (its arrival),
/// and after how many periods the next sample came (1 unless samples were
/// missed).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Delivery {
    /// Steps from the sample to the earliest effect.
    pub arrival_steps: u64,
    /// Periods to the next sample.
    pub periods: u64,
}

/// What the machine delivered in a run of `contract`: a late command's
/// arrival is its delay (it took effect on arrival); an on-time one's is
/// `arrival_of(k)` (the controller's wake latency, compute and transport,
/// from its records) or, unknown, the contract's delay.
pub fn deliveries(
    rows: &[TimingRow],
    contract: Contract,
    arrival_of: &dyn Fn(u64) -> Option<u64>,
) -> Vec<Delivery> {
    rows.iter()
        .filter(|r| matches!(r.status, Status::Applied | Status::Final))
        .map(|r| {
            let d = r.delay_steps();
            let arrival = if d > contract.delay_steps || contract.delay_steps == 0 {
                d
            } else {
                arrival_of(r.k).map_or(d, |a| a.min(contract.delay_steps))
            };
            let periods = if r.status == Status::Final {
                1
            } else {
                (r.period_steps + contract.period_steps / 2) / contract.period_steps.max(1)
            };
            Delivery {
                arrival_steps: arrival,
                periods: periods.max(1),
            }
        })
        .collect()
}

/// A contract the machine might hold, and what the measured deliveries
/// predict for it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    /// The contract.
    pub contract: Contract,
    /// Its slack in the region.
    pub slack: Slack,
    /// Commands of the measured run that would be outside.
    pub outside: u64,
    /// The predicted rate of episodes and chance to stay inside.
    pub predicted: Estimate,
}

/// Predict `contract` from deliveries measured over `seconds`: each
/// command takes effect at its arrival or the deadline, whichever is
/// later, and its period is as many of the new periods as it spanned.
pub fn predict(
    ds: &[Delivery],
    contract: Contract,
    verified: &dyn Fn(&TimingBox) -> bool,
    seconds: f64,
    horizon_s: f64,
) -> Candidate {
    let mut region = Region::new(contract, verified);
    let (mut outside, mut episodes, mut open) = (0u64, 0u64, false);
    for d in ds {
        let delay = d.arrival_steps.max(contract.delay_steps);
        let inside = region.inside(d.periods * contract.period_steps, delay);
        if !inside {
            outside += 1;
            episodes += u64::from(!open);
        }
        open = !inside;
    }
    Candidate {
        contract,
        slack: Slack::of(contract, verified),
        outside,
        predicted: Estimate::of(episodes, seconds, horizon_s),
    }
}

/// Contracts worth predicting around `c`: periods from a quarter of `T`
/// to one and a half `T`, and for each the deadline offsets just above the
/// measured arrivals' median, 90th, 99th and 99.9th percentiles, half the
/// largest verified constant delay, and the scenario's own (0: arrival),
/// each no later than the largest constant delay verified at that period.
pub fn candidates(
    c: Contract,
    ds: &[Delivery],
    verified: &dyn Fn(&TimingBox) -> bool,
) -> Vec<Contract> {
    let mut a: Vec<u64> = ds.iter().map(|d| d.arrival_steps).collect();
    a.sort_unstable();
    let quantiles = [0.5, 0.9, 0.99, 0.999].map(|q| nearest_rank(&a, q));
    let mut out = Vec::new();
    for f in [0.25, 0.5, 0.75, 1.0, 1.25, 1.5] {
        let t = ((c.period_steps as f64 * f).round() as u64).max(2);
        let constant = |d: u64| {
            verified(&TimingBox {
                period_min: t,
                period_max: t,
                delay_min: d,
                delay_max: d,
            })
        };
        if !constant(0) && !constant(1) {
            continue;
        }
        let dmax = largest(t - 1, constant);
        let mut offsets: Vec<u64> = quantiles.iter().map(|a| a + 1).collect();
        offsets.push(dmax / 2);
        offsets.push(c.delay_steps);
        offsets.retain(|&d| d <= dmax && (d > 0 || c.delay_steps == 0));
        offsets.sort_unstable();
        offsets.dedup();
        out.extend(offsets.into_iter().map(|d| Contract {
            period_steps: t,
            delay_steps: d,
        }));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(k: u64, status: Status, sample: u64, delay: u64, period: u64) -> TimingRow {
        TimingRow {
            k,
            status,
            state_step: sample,
            effect_step: sample + delay,
            hold_steps: period,
            hold_ns: 0,
            hold_wall_ns: 0,
            actuation_steps: delay,
            transport_ns: 0,
            period_steps: period,
            age_steps: 0,
        }
    }

    /// A region like samg1-rt's corner, in steps: delays up to 26, periods
    /// up to 120.
    fn corner(b: &TimingBox) -> bool {
        b.delay_max <= 26 && b.period_max <= 120
    }

    const RT: Contract = Contract {
        period_steps: 100,
        delay_steps: 20,
    };

    #[test]
    fn the_poisson_interval_is_garwoods() {
        // Tabulated exact 95% limits (Garwood 1936).
        for (k, lo, hi) in [(0, 0.0, 3.6889), (1, 0.0253, 5.5716), (10, 4.7954, 18.3904)] {
            let (l, h) = poisson_interval(k);
            assert!((l - lo).abs() < 1e-3, "k = {k}: lo {l}");
            assert!((h - hi).abs() < 1e-3, "k = {k}: hi {h}");
        }
    }

    #[test]
    fn the_slack_is_the_largest_verified_lateness_and_period_stretch() {
        let s = Slack::of(RT, &corner);
        assert!(s.contract_verified);
        assert_eq!((s.late_steps, s.long_period_steps), (6, 20));
        let none = Slack::of(RT, &|_: &TimingBox| false);
        assert!(!none.contract_verified);
    }

    #[test]
    fn consecutive_commands_outside_the_region_are_one_episode() {
        // k 0..10 on time, 3..6 late by 10 steps (one stall), 8 late by 7.
        let rows: Vec<TimingRow> = (0..10u64)
            .map(|k| {
                let late = match k {
                    3..=5 => 10,
                    8 => 7,
                    _ => 0,
                };
                let st = if k == 9 {
                    Status::Final
                } else {
                    Status::Applied
                };
                row(k, st, 100 * k, 20 + late, 100)
            })
            .collect();
        let q = qualify(&rows, RT, &corner, 1e-6, 5.0);
        assert_eq!((q.commands, q.late, q.outside), (10, 4, 4));
        assert_eq!(q.episodes.len(), 2);
        assert_eq!(q.episodes[0].first_k, 3);
        assert_eq!(q.episodes[0].commands, 3);
        // From sample 300 to the effect of k = 5 (530).
        assert_eq!(q.episodes[0].steps, 230);
        assert_eq!(q.episodes[1].first_k, 8);
        assert!(!q.run_inside);
        assert_eq!(q.delay.max, 30);
        assert_eq!(q.estimate.episodes, 2);
        // 2 episodes in the span from sample 0 to the last effect (920 steps).
        assert!((q.estimate.seconds - 920e-6).abs() < 1e-12);
        assert!(q.estimate.p_inside[0] < 1e-6);
    }

    #[test]
    fn a_run_with_every_command_inside_has_no_episode_and_a_bounded_chance() {
        let rows: Vec<TimingRow> = (0..1000u64)
            .map(|k| row(k, Status::Applied, 100 * k, 20 + k % 5, 100))
            .collect();
        let q = qualify(&rows, RT, &corner, 1e-6, 0.1);
        assert_eq!(q.outside, 0);
        assert!(q.episodes.is_empty() && q.run_inside);
        let p = q.estimate.p_inside;
        assert_eq!(p[0], 1.0);
        // No episode in 0.1 s: the 95% interval reaches down to exp(-3.69).
        assert!((p[1] - (-3.6889f64).exp()).abs() < 1e-3, "{p:?}");
        assert_eq!(p[2], 1.0);
    }

    /// A region where lateness and a long period trade off: delay_max +
    /// period_max / 4 <= 60 steps.
    fn sloped(b: &TimingBox) -> bool {
        b.delay_max + b.period_max / 4 <= 60
    }

    #[test]
    fn a_prediction_of_the_measured_contract_counts_what_qualify_counted() {
        // Arrivals 10 steps after the sample, every 7th command late (40).
        let rows: Vec<TimingRow> = (0..200u64)
            .map(|k| {
                let d = if k % 7 == 3 { 40 } else { 20 };
                row(k, Status::Applied, 100 * k, d, 100)
            })
            .collect();
        let q = qualify(&rows, RT, &sloped, 1e-6, 1.0);
        let ds = deliveries(&rows, RT, &|_| Some(10));
        assert!(ds.iter().all(|d| d.periods == 1));
        let same = predict(&ds, RT, &sloped, q.estimate.seconds, 1.0);
        assert_eq!(same.outside, q.outside);
        assert_eq!(same.predicted.episodes, q.estimate.episodes);
        assert!(q.outside > 0);
        // A shorter period leaves room for the late ones (40 + 15 <= 60);
        // an earlier deadline gives more slack (30) but not enough for
        // them (35 late).
        let shorter = Contract {
            period_steps: 100,
            delay_steps: 20,
        };
        let short = Contract {
            period_steps: 60,
            ..shorter
        };
        assert_eq!(predict(&ds, short, &sloped, 1.0, 1.0).outside, 0);
        let early = Contract {
            period_steps: 100,
            delay_steps: 5,
        };
        let e = predict(&ds, early, &sloped, 1.0, 1.0);
        assert_eq!(e.slack.late_steps, 30);
        assert_eq!(e.outside, q.outside);
    }
}
