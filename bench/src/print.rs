//! Human-readable tables of summaries and of a scenario's theory.

use tauguard::engine::Summary;
use tauguard::theory;
use tauguard::Scenario;

/// Print the scenario's warnings, loudly, to stderr.
pub fn warnings(scn: &Scenario) {
    for w in &scn.warnings {
        eprintln!("WARNING: {w}");
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.6e}"))
}

/// Print a summary table and the verdict.
pub fn summary(s: &Summary) {
    println!("scenario      {} ({}, law {})", s.scenario, s.mode, s.law);
    println!(
        "tau           {:.6e} s   tau* {}   tau/tau* {}",
        s.tau,
        opt(s.tau_star),
        s.tau_over_tau_star
            .map_or("-".into(), |r| format!("{r:.4}"))
    );
    println!(
        "bounds        eps {:.6e}   Div3uDiv4 {}   Div4 {}",
        s.eps,
        opt(s.div34_bound),
        opt(s.final_set_bound)
    );
    println!("max |x|       {:.9e}  (every plant step)", s.max_abs_x);
    println!(
        "u             max |u| {:.6}   mean |u| {:.6}   rms {:.6}   max gain {}",
        s.max_abs_u,
        s.mean_abs_u,
        s.rms_u,
        s.max_gain.map_or("-".into(), |g| format!("{g:.4}"))
    );
    if let Some(e) = s.first_entry_div34 {
        println!(
            "Div 3 u Div 4 first entry k = {} t = {:.6} s; left after: {}",
            e.k, e.t, s.left_div34_after_entry
        );
    }
    if let Some(d) = s.samples_per_division {
        println!(
            "samples/div   Div1 {}  Div2 {}  Div3 {}  Div4 {}",
            d[0], d[1], d[2], d[3]
        );
    }
    println!(
        "loop          {} samples, {} plant steps in {:.3} s ({:.1} M steps/s, {:.1}x real time)",
        s.samples,
        s.plant_steps,
        s.wall_seconds,
        s.steps_per_second / 1e6,
        s.realtime_factor
    );
    println!("verdict       {}", s.verdict());
}

/// Print what the theory says of a scenario.
pub fn theory_of(scn: &Scenario) {
    println!("scenario {}: {}", scn.name, scn.description);
    println!(
        "  law {:?}, eps {}, tau {} ({} plant steps of h = {}), {} samples over {} s",
        scn.law, scn.eps, scn.tau, scn.steps_per_sample, scn.plant.h, scn.samples, scn.duration
    );
    println!(
        "  bounds g1 {} g2 {} dbar {}",
        scn.bounds.g1, scn.bounds.g2, scn.bounds.dbar
    );
    if let (Some(c1), Some(d)) = (scn.c1, scn.divisions()) {
        let f = theory::bound_forms(scn.eps, c1, scn.bounds.g2, Some(scn.bounds.dbar));
        println!(
            "  tau* = eps/(g2 c1+1)^2 = {:.6e}  (tau/tau* = {:.4})",
            f.theorem,
            scn.tau / f.theorem
        );
        println!(
            "  Div 3 u Div 4: |x| < {:.6e}   Div 4 (final set): |x| < {:.6e}",
            d.div34_bound, d.final_set_bound
        );
        println!(
            "  x0 = {} is in Div {}",
            scn.plant.x0,
            d.classify(scn.plant.x0).number()
        );
    }
}
