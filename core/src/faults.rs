//! Timing-fault injection, seeded and deterministic: which samples get a
//! stretched period, a delayed actuation, a dropped command, a duplicated
//! or out-of-order command. The plan is a pure function of (seed, k), so
//! the plant and controller processes compute the same faults without
//! talking about them, and a run reproduces exactly.

/// One kind of fault: when it strikes and how large it is.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct FaultRule {
    /// Strike each sample with this probability (seeded).
    #[cfg_attr(feature = "serde", serde(default))]
    pub probability: Option<f64>,
    /// Or strike every n-th sample (k = n-1, 2n-1, ...).
    #[cfg_attr(feature = "serde", serde(default))]
    pub every: Option<u64>,
    /// Size, as a fraction of `tau*` (stretch and delay).
    #[cfg_attr(feature = "serde", serde(default))]
    pub by: Option<f64>,
    /// With `by`: sizes uniform in `[by, by_max]`.
    #[cfg_attr(feature = "serde", serde(default))]
    pub by_max: Option<f64>,
}

/// `[faults]` of a scenario.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct FaultsSection {
    /// Seed of the plan (default 1).
    #[cfg_attr(feature = "serde", serde(default))]
    pub seed: Option<u64>,
    /// Stretched periods: the hold of u_k lasts `tau + by tau*`.
    #[cfg_attr(feature = "serde", serde(default))]
    pub stretch: Option<FaultRule>,
    /// Delayed samples: u_k takes effect `by tau*` after t_k (u_{k-1} holds meanwhile).
    #[cfg_attr(feature = "serde", serde(default))]
    pub delay: Option<FaultRule>,
    /// Dropped samples: u_k never arrives; u_{k-1} holds another period.
    #[cfg_attr(feature = "serde", serde(default))]
    pub drop: Option<FaultRule>,
    /// Duplicated commands: u_k is delivered twice.
    #[cfg_attr(feature = "serde", serde(default))]
    pub duplicate: Option<FaultRule>,
    /// Out-of-order commands: a stale u_{k-2} arrives before u_k.
    #[cfg_attr(feature = "serde", serde(default))]
    pub reorder: Option<FaultRule>,
}

impl FaultsSection {
    /// Whether any fault is configured.
    pub fn any(&self) -> bool {
        self.stretch.is_some()
            || self.delay.is_some()
            || self.drop.is_some()
            || self.duplicate.is_some()
            || self.reorder.is_some()
    }
}

/// The faults of one sample.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct SampleFaults {
    /// Extra plant steps the hold of u_k lasts.
    pub stretch_steps: u64,
    /// Plant steps after t_k at which u_k takes effect.
    pub delay_steps: u64,
    /// u_k is lost.
    pub drop: bool,
    /// u_k is delivered twice.
    pub duplicate: bool,
    /// A stale u_{k-2} arrives before u_k.
    pub reorder: bool,
}

impl SampleFaults {
    /// Whether nothing strikes.
    pub fn is_none(&self) -> bool {
        *self == SampleFaults::default()
    }
}

/// The deterministic plan of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultPlan {
    spec: FaultsSection,
    seed: u64,
    /// `tau*` in plant steps (sizes are fractions of it).
    tau_star_steps: f64,
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

impl FaultPlan {
    /// A plan with no faults.
    pub fn none() -> Self {
        FaultPlan {
            spec: FaultsSection::default(),
            seed: 0,
            tau_star_steps: 0.0,
        }
    }

    /// The plan of `spec`, sizes relative to `tau_star_steps`.
    pub fn new(spec: FaultsSection, tau_star_steps: f64) -> Self {
        FaultPlan {
            seed: spec.seed.unwrap_or(1),
            spec,
            tau_star_steps,
        }
    }

    /// Whether the plan injects anything.
    pub fn is_empty(&self) -> bool {
        !self.spec.any()
    }

    /// A uniform number in [0, 1) for (k, kind, salt).
    fn uniform(&self, k: u64, kind: u64, salt: u64) -> f64 {
        let h = splitmix(
            self.seed
                ^ splitmix(k.wrapping_mul(0x2545_f491_4f6c_dd1d) ^ (kind << 56) ^ (salt << 48)),
        );
        (h >> 11) as f64 / (1u64 << 53) as f64
    }

    fn strikes(&self, r: &FaultRule, k: u64, kind: u64) -> bool {
        match (r.probability, r.every) {
            (Some(p), _) => self.uniform(k, kind, 0) < p,
            (None, Some(n)) if n > 0 => (k + 1).is_multiple_of(n),
            _ => false,
        }
    }

    fn size(&self, r: &FaultRule, k: u64, kind: u64) -> u64 {
        let lo = r.by.unwrap_or(0.0);
        let frac = match r.by_max {
            Some(hi) => lo + (hi - lo) * self.uniform(k, kind, 1),
            None => lo,
        };
        libm::round(frac * self.tau_star_steps) as u64
    }

    /// The faults of sample `k`.
    pub fn at(&self, k: u64) -> SampleFaults {
        if self.is_empty() {
            return SampleFaults::default();
        }
        let mut f = SampleFaults::default();
        if let Some(r) = &self.spec.stretch {
            if self.strikes(r, k, 1) {
                f.stretch_steps = self.size(r, k, 1);
            }
        }
        if let Some(r) = &self.spec.delay {
            if self.strikes(r, k, 2) {
                f.delay_steps = self.size(r, k, 2);
            }
        }
        if let Some(r) = &self.spec.drop {
            f.drop = self.strikes(r, k, 3);
        }
        if let Some(r) = &self.spec.duplicate {
            f.duplicate = self.strikes(r, k, 4);
        }
        if let Some(r) = &self.spec.reorder {
            // A stale command needs two before it.
            f.reorder = k > 1 && self.strikes(r, k, 5);
        }
        f
    }
}

/// One `faults.csv` row: a fault injected at sample k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FaultRow {
    /// Sample index.
    pub k: u64,
    /// Plant step of the sample.
    pub step: u64,
    /// The faults.
    pub faults: SampleFaults,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rule(p: f64) -> Option<FaultRule> {
        Some(FaultRule {
            probability: Some(p),
            ..Default::default()
        })
    }

    #[test]
    fn the_plan_is_deterministic_and_matches_its_probability() {
        let spec = FaultsSection {
            seed: Some(7),
            drop: rule(0.1),
            duplicate: rule(0.05),
            ..Default::default()
        };
        let a = FaultPlan::new(spec, 138.4);
        let b = FaultPlan::new(spec, 138.4);
        let drops = (0..100_000).filter(|&k| a.at(k).drop).count();
        assert!((9_000..11_000).contains(&drops), "{drops}");
        assert!((0..1000).all(|k| a.at(k) == b.at(k)));
        let c = FaultPlan::new(
            FaultsSection {
                seed: Some(8),
                ..spec
            },
            138.4,
        );
        assert!(
            (0..1000).any(|k| a.at(k) != c.at(k)),
            "another seed, another plan"
        );
        // kinds are independent draws
        let both = (0..100_000)
            .filter(|&k| a.at(k).drop && a.at(k).duplicate)
            .count();
        assert!((300..700).contains(&both), "{both}");
    }

    #[test]
    fn every_and_sizes() {
        let spec = FaultsSection {
            stretch: Some(FaultRule {
                every: Some(10),
                by: Some(0.5),
                ..Default::default()
            }),
            delay: Some(FaultRule {
                probability: Some(1.0),
                by: Some(0.1),
                by_max: Some(0.3),
                ..Default::default()
            }),
            ..Default::default()
        };
        let p = FaultPlan::new(spec, 100.0);
        assert_eq!(p.at(9).stretch_steps, 50);
        assert_eq!(p.at(8).stretch_steps, 0);
        assert!((0..1000).all(|k| (10..=30).contains(&p.at(k).delay_steps)));
        assert!(FaultPlan::none().at(3).is_none());
    }
}
