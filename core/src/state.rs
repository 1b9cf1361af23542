//! The plant's state as fixed-capacity plain data (`n <= MAX_DIM`, no
//! allocation): what a vector plant measures, what the wire carries, what
//! a controller of a vector plant reads. The paper's plant is `n = 1`.

/// The largest state dimension the runtime carries.
pub const MAX_DIM: usize = 8;

/// A state vector of dimension `dim <= MAX_DIM`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateVec {
    dim: usize,
    v: [f64; MAX_DIM],
}

impl Default for StateVec {
    fn default() -> Self {
        StateVec::scalar(0.0)
    }
}

impl StateVec {
    /// A scalar state.
    #[inline]
    pub fn scalar(x: f64) -> Self {
        let mut v = [0.0; MAX_DIM];
        v[0] = x;
        StateVec { dim: 1, v }
    }

    /// The state of `x` (`None` when longer than [`MAX_DIM`] or empty).
    pub fn from_slice(x: &[f64]) -> Option<Self> {
        if x.is_empty() || x.len() > MAX_DIM {
            return None;
        }
        let mut v = [0.0; MAX_DIM];
        v[..x.len()].copy_from_slice(x);
        Some(StateVec { dim: x.len(), v })
    }

    /// The dimension.
    #[inline]
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The components.
    #[inline]
    pub fn as_slice(&self) -> &[f64] {
        &self.v[..self.dim]
    }

    /// The components, mutable.
    #[inline]
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.v[..self.dim]
    }

    /// The full fixed-size array (components past `dim` are 0), for the wire.
    #[inline]
    pub fn raw(&self) -> [f64; MAX_DIM] {
        self.v
    }

    /// From the wire: `dim` components of `raw` (`None` when `dim` is out
    /// of range).
    pub fn from_raw(dim: usize, raw: [f64; MAX_DIM]) -> Option<Self> {
        (1..=MAX_DIM).contains(&dim).then(|| {
            let mut v = raw;
            v[dim..].iter_mut().for_each(|c| *c = 0.0);
            StateVec { dim, v }
        })
    }

    /// Whether every component is finite.
    pub fn is_finite(&self) -> bool {
        self.as_slice().iter().all(|c| c.is_finite())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_keep_their_dimension_and_reject_the_impossible() {
        let s = StateVec::from_slice(&[1.0, -2.0]).unwrap();
        assert_eq!((s.dim(), s.as_slice()), (2, &[1.0, -2.0][..]));
        assert_eq!(s.raw()[2..], [0.0; 6]);
        assert!(StateVec::from_slice(&[]).is_none());
        assert!(StateVec::from_slice(&[0.0; 9]).is_none());
        assert!(StateVec::from_raw(0, [0.0; MAX_DIM]).is_none());
        assert!(StateVec::from_raw(9, [0.0; MAX_DIM]).is_none());
        let r = StateVec::from_raw(1, [3.0; MAX_DIM]).unwrap();
        assert_eq!(r.raw(), StateVec::scalar(3.0).raw());
        assert!(!StateVec::from_slice(&[f64::NAN]).unwrap().is_finite());
    }
}
