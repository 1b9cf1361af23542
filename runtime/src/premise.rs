//! The verified region of the paper's premise for a scenario: whether a
//! measured timing box (periods and input delays of every command) lies
//! where invariance was verified for every admissible plant.

use crate::Scenario;
use tauguard_core::monitor::TimingBox;

/// A check of timing boxes against the verified region.
pub type BoxCheck = Box<dyn Fn(&TimingBox) -> bool>;

/// The verified-region check of `scn`, when one can be computed for its
/// law and bounds.
pub fn verifier(scn: &Scenario) -> Option<BoxCheck> {
    let _ = scn;
    None
}
