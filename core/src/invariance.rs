//! The invariance watch: `|x|` at every plant step against the barrier
//! `eps`, the Div 3 u Div 4 bound and the final set bound, with the first
//! crossing and the count of excursions for each. Pure, allocation-free.

use crate::theory::Divisions;

/// The three levels the watch holds the state against.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Level {
    /// `|x| < eps` (the barrier set).
    Barrier,
    /// `|x| < c1/(c1+1) eps` (Div 3 u Div 4).
    Div34,
    /// `|x| < dbar/(1+dbar) eps` (Div 4, the final set).
    FinalSet,
}

impl Level {
    /// All levels, outermost first.
    pub const ALL: [Level; 3] = [Level::Barrier, Level::Div34, Level::FinalSet];
}

/// What the watch knows about one level.
///
/// A level is *armed* by the first **sample** `x_k` strictly inside it; an
/// *excursion* is a plant step after that with `|x| >= bound` that follows a
/// step inside. A state that starts outside (e.g. `x0 = 201`) has not left
/// anything until it has entered.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct LevelWatch {
    /// The bound.
    pub bound: f64,
    /// First sample `k` inside the level, if any.
    pub entered_at_sample: Option<u64>,
    /// Its time, seconds.
    pub entered_at_time: Option<f64>,
    /// Number of excursions after entry.
    pub excursions: u64,
    /// Plant step of the first excursion.
    pub first_exit_step: Option<u64>,
    outside: bool,
}

impl LevelWatch {
    fn new(bound: f64) -> Self {
        LevelWatch {
            bound,
            entered_at_sample: None,
            entered_at_time: None,
            excursions: 0,
            first_exit_step: None,
            outside: true,
        }
    }
}

/// Per-step invariance watch.
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct InvarianceWatch {
    /// Largest `|x|` over every observed plant step (and the initial state).
    pub max_abs_x: f64,
    /// Barrier, Div 3 u Div 4 and final set, in [`Level::ALL`] order; only
    /// the first [`InvarianceWatch::count`] are watched (just the barrier
    /// when the scenario has no `c1`).
    levels: [LevelWatch; 3],
    count: usize,
    /// Steps whose state was NaN or infinite.
    pub non_finite_steps: u64,
}

impl InvarianceWatch {
    /// A watch for barrier `eps` and, when known, the divisions.
    pub fn new(eps: f64, divisions: Option<Divisions>) -> Self {
        let (levels, count) = match divisions {
            Some(d) => (
                [
                    LevelWatch::new(eps),
                    LevelWatch::new(d.div34_bound),
                    LevelWatch::new(d.final_set_bound),
                ],
                3,
            ),
            None => ([LevelWatch::new(eps); 3], 1),
        };
        InvarianceWatch {
            max_abs_x: 0.0,
            levels,
            count,
            non_finite_steps: 0,
        }
    }

    /// The watch of one level, if the scenario defines it.
    pub fn level(&self, l: Level) -> Option<&LevelWatch> {
        self.levels().get(l as usize)
    }

    /// The watched levels, in [`Level::ALL`] order.
    pub fn levels(&self) -> &[LevelWatch] {
        &self.levels[..self.count]
    }

    /// Record sample `k`, taken at time `t` (arms the levels that `x_k`
    /// is inside).
    pub fn on_sample(&mut self, k: u64, t: f64, x_k: f64) {
        let a = x_k.abs();
        self.max_abs_x = self.max_abs_x.max(a);
        for l in &mut self.levels[..self.count] {
            if l.entered_at_sample.is_none() && a < l.bound {
                l.entered_at_sample = Some(k);
                l.entered_at_time = Some(t);
                l.outside = false;
            }
        }
    }

    /// Check plant step `n`'s state. Returns a bit set of the levels (bit
    /// `i` for `Level::ALL[i]`) whose excursion started at this step; 0
    /// almost always (callers may then classify the rare others).
    #[inline(always)]
    pub fn observe(&mut self, n: u64, x: f64) -> u8 {
        let a = x.abs();
        if a > self.max_abs_x {
            self.max_abs_x = a;
        }
        if !a.is_finite() {
            self.non_finite_steps += 1;
        }
        let mut started = 0u8;
        for (i, l) in self.levels[..self.count].iter_mut().enumerate() {
            // NaN compares false: `!(a < bound)` counts it as outside.
            let out = !(a < l.bound);
            if out != l.outside && l.entered_at_sample.is_some() {
                if out {
                    l.excursions += 1;
                    l.first_exit_step.get_or_insert(n);
                    started |= 1 << i;
                }
                l.outside = out;
            }
        }
        started
    }

    /// The bound under which a step changes nothing but the largest
    /// `|x|`: the tightest armed level's, when every armed level is held
    /// (infinite when none is armed), or `None` while one is outside
    /// (a return into it would change it).
    #[inline]
    pub fn quiet_limit(&self) -> Option<f64> {
        let mut lim = f64::INFINITY;
        for l in &self.levels[..self.count] {
            if l.entered_at_sample.is_some() {
                if l.outside {
                    return None;
                }
                lim = lim.min(l.bound);
            }
        }
        Some(lim)
    }

    /// Take in steps that were all finite and under
    /// [`InvarianceWatch::quiet_limit`], whose largest `|x|` is `max_abs`.
    #[inline]
    pub fn take_quiet(&mut self, max_abs: f64) {
        if max_abs > self.max_abs_x {
            self.max_abs_x = max_abs;
        }
    }

    /// Take in one interval of steps seen only through its account (an
    /// observer of the wire): the largest `|x|`, the excursions of each
    /// level that started in it and the first step of each
    /// ([`Level::ALL`] order, `u64::MAX` none), and its non-finite steps.
    /// The counts are the plant's; this watch keeps their sum.
    pub fn take_account(
        &mut self,
        max_abs_x: f64,
        exits: [u32; 3],
        first_exit: [u64; 3],
        non_finite: u32,
    ) {
        // NaN never wins a max: a NaN state is counted in non_finite.
        if max_abs_x > self.max_abs_x {
            self.max_abs_x = max_abs_x;
        }
        self.non_finite_steps += u64::from(non_finite);
        for (i, l) in self.levels[..self.count].iter_mut().enumerate() {
            if exits[i] > 0 {
                l.excursions += u64::from(exits[i]);
                if first_exit[i] != u64::MAX {
                    l.first_exit_step.get_or_insert(first_exit[i]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn watch() -> InvarianceWatch {
        InvarianceWatch::new(0.01, Some(Divisions::new(0.01, 5.0, 4.4)))
    }

    #[test]
    fn excursion_between_samples_is_seen() {
        let mut w = watch();
        w.on_sample(0, 0.0, 0.005);
        assert_eq!(w.observe(1, 0.007), 0);
        assert_eq!(w.observe(2, 0.0083), 0b100); // leaves Div 4 (0.008148...)
        assert_eq!(w.observe(3, 0.0082), 0);
        assert_eq!(w.observe(4, 0.007), 0); // back inside
        assert_eq!(w.observe(5, 0.0082), 0b100); // second excursion
        let f = w.level(Level::FinalSet).unwrap();
        assert_eq!(f.excursions, 2);
        assert_eq!(f.first_exit_step, Some(2));
        assert_eq!(w.level(Level::Barrier).unwrap().excursions, 0);
        assert_eq!(w.max_abs_x, 0.0083);
    }

    #[test]
    fn start_outside_is_not_an_exit() {
        let mut w = watch();
        w.on_sample(0, 0.0, 201.0);
        for n in 0..10 {
            w.observe(n, 201.0 - n as f64);
        }
        assert!(w.levels().iter().all(|l| l.excursions == 0));
        assert!(w.levels().iter().all(|l| l.entered_at_sample.is_none()));
        w.on_sample(7, 0.0, 0.0082);
        assert_eq!(w.level(Level::Div34).unwrap().entered_at_sample, Some(7));
        assert_eq!(w.level(Level::FinalSet).unwrap().entered_at_sample, None);
        assert_eq!(w.observe(11, 0.0095), 0b010);
        assert_eq!(w.level(Level::Div34).unwrap().first_exit_step, Some(11));
    }

    #[test]
    fn boundary_value_counts_as_outside_and_nan_is_flagged() {
        let mut w = InvarianceWatch::new(0.01, None);
        assert_eq!(w.levels().len(), 1);
        w.on_sample(0, 0.0, 0.0);
        assert_eq!(w.observe(1, 0.01), 1);
        assert_eq!(w.observe(2, f64::NAN), 0);
        assert_eq!(w.non_finite_steps, 1);
    }
}
