//! A `#![no_std]` static library over tauguard-core: the control law and
//! the plant model a microcontroller would run, exported with C linkage so
//! the linker keeps them.

#![no_std]

use tauguard_core::control::{bfa, bfsat};
use tauguard_core::theory::{tau_star, Divisions};

/// BFA at `x` for barrier `eps`.
#[no_mangle]
pub extern "C" fn tg_bfa(x: f64, eps: f64) -> f64 {
    bfa(x, eps)
}

/// BFSAT at `x`.
#[no_mangle]
pub extern "C" fn tg_bfsat(x: f64, eps: f64, c1: f64) -> f64 {
    bfsat(x, eps, c1)
}

/// `tau*` of `(eps, c1, g2)`.
#[no_mangle]
pub extern "C" fn tg_tau_star(eps: f64, c1: f64, g2: f64) -> f64 {
    tau_star(eps, c1, g2)
}

/// The division (1..=4) of `x`.
#[no_mangle]
pub extern "C" fn tg_division(x: f64, eps: f64, c1: f64, dbar: f64) -> u8 {
    Divisions::new(eps, c1, dbar).classify(x).number()
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
