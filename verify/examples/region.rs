//! Prints the verified region of samg1 (from its own x0 = 0.005) on a grid
//! of periods: the boundary D_max(T) per set, with its bracket.
//! `cargo run --release -p tauguard-verify --example region`

use tauguard_verify::{region, Initial, Law, Problem, Resolution};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let p = Problem::new(Law::Bfa { eps: 0.01 }, 0.01, 5.0, 1.0, 1.5, 4.4, 0.0)?.with_initial(
        Initial::Interval {
            lo: 0.005,
            hi: 0.005,
        },
    )?;
    let periods: Vec<f64> = (1..=8).map(|i| i as f64 * 0.5e-4).collect();
    let t0 = std::time::Instant::now();
    let r = region(&p, &periods, Resolution::default())?;
    println!("period        Div 4 D_max              Div 3 u Div 4 D_max      barrier D_max");
    for pt in &r.points {
        print!("{:.3e}", pt.period);
        for l in &pt.delay {
            print!("   [{:.4e}, {:.4e}]", l.lower, l.upper);
        }
        println!();
    }
    eprintln!("({:?})", t0.elapsed());
    Ok(())
}
