//! `tauguard tune`: the paper's three tasks (Remark "tasks") from one
//! relation `tau < eps/(g2 c1 + 1)^2`, plus the proof's other bound forms.

use anyhow::{bail, Result};
use tauguard::theory;

use crate::cli::TuneArgs;
use crate::json::rejected;

fn positive(name: &str, v: Option<f64>) -> Result<Option<f64>> {
    match v {
        Some(x) if !(x.is_finite() && x > 0.0) => Err(rejected(
            format!("--{name}"),
            x,
            "must be a finite number > 0",
        )),
        other => Ok(other),
    }
}

/// Solve for the missing one of eps/tau/c1 and print all three tasks.
pub fn run(a: TuneArgs) -> Result<u8> {
    let eps = positive("eps", a.eps)?;
    let tau = positive("tau", a.tau)?;
    let c1 = positive("c1", a.c1)?;
    let g2 = positive("g2", Some(a.g2))?.unwrap_or(a.g2);
    if let Some(d) = a.dbar {
        if !(d.is_finite() && d >= 0.0) {
            return Err(rejected(
                "--dbar",
                d,
                "must be a finite number >= 0 (Assumption 3)",
            ));
        }
    }
    let (eps, tau, c1, solved) = match (eps, tau, c1) {
        (Some(e), Some(t), Some(c)) => (e, t, c, None),
        (Some(e), None, Some(c)) => (e, theory::task_discretization(e, c, g2), c, Some("tau")),
        (None, Some(t), Some(c)) => (theory::task_design(t, c, g2), t, c, Some("eps")),
        (Some(e), Some(t), None) => {
            let f = theory::task_feasibility(e, t, g2, a.dbar);
            if f.c1_max <= 0.0 {
                bail!("--eps = {e}, --tau = {t}: tau >= eps, so no c1 > 0 satisfies tau < eps/(g2 c1 + 1)^2");
            }
            (e, t, f.c1_max, Some("c1"))
        }
        _ => bail!("give at least two of --eps, --tau, --c1 (plus --g2)"),
    };
    let f = theory::task_feasibility(eps, tau, g2, a.dbar);
    let forms = theory::bound_forms(eps, c1, g2, a.dbar);
    let tasks = [
        ("tau (task 1)", theory::task_discretization(eps, c1, g2)),
        ("eps (task 2)", theory::task_design(tau, c1, g2)),
        ("c1 (task 3)", f.c1_max),
        ("tau* (theorem)", forms.theorem),
    ];
    // Values a scenario would refuse are refused here too: nothing printed
    // may be inf or NaN.
    if let Some((what, v)) = tasks.iter().find(|(_, v)| !v.is_finite()) {
        bail!(
            "--eps = {eps}, --tau = {tau}, --c1 = {c1}, --g2 = {g2}: {what} comes out as {v}, not a finite number: the values are out of range for the relation"
        );
    }
    if let Some(d) = a.dbar {
        if solved != Some("c1") && d >= c1 {
            return Err(rejected(
                "--dbar",
                d,
                format!("must be < --c1 = {c1}: Assumption 3 needs dbar < c1 (a scenario with these values is rejected)"),
            ));
        }
    }
    let infeasible = solved == Some("c1") && a.dbar.is_some() && f.admissible.is_none();
    let holds = tau < forms.theorem;
    if a.json {
        let v = serde_json::json!({
            "g2": g2, "eps": eps, "tau": tau, "c1": c1, "dbar": a.dbar,
            "solved": solved,
            "tau_max": tasks[0].1,
            "eps_min": tasks[1].1,
            "c1_max": f.c1_max,
            "admissible_c1": f.admissible.map(|(lo, hi)| [lo, hi]),
            "bound_forms": {
                "theorem": forms.theorem,
                "proof_case1_imposed": forms.proof_case1_imposed,
                "proof_case1_exact": forms.proof_case1_exact,
                "proof_case2": forms.proof_case2,
                "proof_closing": forms.proof_closing,
            },
            "guarantee_holds": solved.is_none().then_some(holds),
            "feasible": !infeasible && (solved.is_some() || holds),
        });
        crate::json::print(&v)?;
        return Ok(if infeasible || (solved.is_none() && !holds) {
            tauguard::exit::VERDICT_FAILED
        } else {
            tauguard::exit::OK
        });
    }
    println!("relation   tau < eps / (g2 c1 + 1)^2   (Theorem/Proposition \"sppp\"), g2 = {g2}");
    if let Some(which) = solved {
        println!("solved for {which} (a supremum/infimum: the inequality is strict)");
    }
    println!();
    println!(
        "task 1, discretization  (eps = {eps}, c1 = {c1})  ->  tau < {:.6e} s",
        theory::task_discretization(eps, c1, g2)
    );
    println!(
        "task 2, design          (tau = {tau:.6e}, c1 = {c1})  ->  eps > {:.6e}",
        theory::task_design(tau, c1, g2)
    );
    println!(
        "task 3, feasibility     (eps = {eps}, tau = {tau:.6e})  ->  c1 < {:.6}",
        f.c1_max
    );
    match (a.dbar, f.admissible) {
        (Some(d), Some((lo, hi))) => println!("                        admissible c1 in ({lo}, {hi:.6}) (Assumption 3 needs c1 > dbar = {d})"),
        (Some(d), None) => println!("                        NO admissible c1: dbar = {d} >= c1_max (Assumption 3 needs dbar < c1)"),
        _ => {}
    }
    println!("  (the paper calls task 3 the \"minimal acceptable c1\"; the relation bounds c1 from above, see docs/THEORY.md)");
    println!();
    println!("bound forms the paper writes, for eps = {eps}, c1 = {c1}, g2 = {g2}:");
    println!(
        "  theorem        eps/(g2 c1+1)^2          {:.6e}   (enforced)",
        forms.theorem
    );
    println!(
        "  proof case 1   eps/(g2 (c1+1)^2)        {:.6e}",
        forms.proof_case1_imposed
    );
    if let Some(v) = forms.proof_case1_exact {
        println!("  proof case 1   exact, before simplif.   {v:.6e}");
    }
    if let Some(v) = forms.proof_case2 {
        println!("  proof case 2   eps/(g2 (dbar+1)^2)      {v:.6e}");
    }
    println!(
        "  proof closing  eps/(c1+1)^2             {:.6e}",
        forms.proof_closing
    );
    if solved.is_none() {
        let ts = forms.theorem;
        let ok = tau < ts;
        println!();
        println!(
            "tau = {tau:.6e} {} tau* = {ts:.6e} ({:.4} tau*): {}",
            if ok { "<" } else { ">=" },
            tau / ts,
            if ok {
                "the guarantee holds"
            } else {
                "THE GUARANTEE IS VOID"
            }
        );
        return Ok(if ok {
            tauguard::exit::OK
        } else {
            tauguard::exit::VERDICT_FAILED
        });
    }
    if let Some(d) = a.dbar {
        // Whether tau* keeps Div 4 for every plant with these bounds (the
        // exact zero-delay limit depends on g2 and dbar only).
        if let Some(w) = tauguard::premise::tau_star_warning(
            tauguard::control::LawConfig::Bfa { eps },
            eps,
            c1,
            g2,
            g2,
            d,
        ) {
            println!();
            println!("WARNING: {w}");
        }
    }
    if infeasible {
        println!();
        println!("NO admissible c1: the design is infeasible (exit 1)");
        return Ok(tauguard::exit::VERDICT_FAILED);
    }
    Ok(tauguard::exit::OK)
}
