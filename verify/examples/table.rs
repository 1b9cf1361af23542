//! Prints the table of docs/THEORY.md ("Worst case over every admissible
//! plant"): for each shipped scenario's law and declared bounds, tau* and the
//! exact zero-delay limit of each set (every x0 in Div 3 u Div 4), in
//! seconds and in tau*, and whether tau* is sufficient for Div 4.
//! `cargo run --release -p tauguard-verify --example table`

use tauguard_verify::{period_limits, tau_star_check, AtLimit, Law, Problem, Sufficiency};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    // (scenario, law, eps, c1, g1, g2, dbar), as in scenarios/*.toml
    let cases = [
        ("samg1", Law::Bfa { eps: 0.01 }, 0.01, 5.0, 1.0, 1.5, 4.4),
        ("lvb-bfa", Law::Bfa { eps: 0.5 }, 0.5, 7.5, 1.0, 1.0, 3.0),
        (
            "lvb-linear",
            Law::Linear { k: 17.0, c1: 7.5 },
            0.5,
            7.5,
            1.0,
            1.0,
            3.0,
        ),
        (
            "ic-0.201, ic-201",
            Law::Bfsat { eps: 0.01, c1: 5.0 },
            0.01,
            5.0,
            1.0,
            1.5,
            4.4,
        ),
        ("dc-motor", Law::Bfa { eps: 0.5 }, 0.5, 2.0, 5.0, 5.0, 0.8),
        (
            "tau-star-insufficient",
            Law::Bfa { eps: 0.01 },
            0.01,
            0.51,
            2.0,
            2.0,
            0.5,
        ),
    ];
    println!("| scenario | tau* | Div 4 | Div 3 u Div 4 | barrier | tau* sufficient for Div 4 |");
    println!("|---|---|---|---|---|---|");
    for (name, law, eps, c1, g1, g2, dbar) in cases {
        let p = Problem::new(law, eps, c1, g1, g2, dbar, 0.0)?;
        let ts = tau_star_check(&p)?;
        let l = period_limits(&p)?;
        let cell = |i: usize| {
            let at = match l[i].at_limit {
                AtLimit::Kept => "<=",
                AtLimit::Left => "<",
                AtLimit::Unknown => "~",
            };
            format!(
                "{at} {:.5e} ({:.3} tau*)",
                l[i].value,
                l[i].value / ts.tau_star
            )
        };
        println!(
            "| {name} | {:.5e} | {} | {} | {} | {} |",
            ts.tau_star,
            cell(0),
            cell(1),
            cell(2),
            match ts.sufficiency {
                Sufficiency::Sufficient => "yes",
                Sufficiency::Insufficient => "**no**",
                Sufficiency::Undecided => "undecided",
            }
        );
    }
    Ok(())
}
