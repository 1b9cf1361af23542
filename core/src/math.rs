//! The few transcendental functions the core needs, from `libm` so that
//! they exist without std and give the same bits on every target.

/// `sin(x)`.
#[inline]
pub fn sin(x: f64) -> f64 {
    libm::sin(x)
}

/// `cos(x)`.
#[inline]
pub fn cos(x: f64) -> f64 {
    libm::cos(x)
}

/// `sqrt(x)`, correctly rounded (IEEE 754).
#[inline]
pub fn sqrt(x: f64) -> f64 {
    libm::sqrt(x)
}
