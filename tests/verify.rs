//! `tauguard verify`: the limits for every admissible plant, through the
//! binary (the crate's own tests derive every limit by hand; these check
//! the command reports them and exits by them).

use std::time::Duration;

use crate::util::*;

fn verify(args: &[&str], code: i32) -> String {
    let mut a = vec!["verify"];
    a.extend_from_slice(args);
    let out = run_tauguard(&a, Duration::from_secs(240));
    assert_code(&out, code);
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn the_paper_rate_rigs_timing_is_verified_and_the_paper_limit_reported() {
    let _g = process_lock();
    let dir = fresh_dir("verify-cli");
    let text = verify(
        &["samg1-rt", "--plot", dir.to_str().unwrap(), "--grid", "3"],
        0,
    );
    // Div 4 with zero delay, every plant: eps/(g2 (1+dbar)^2) =
    // 0.01/(1.5 * 5.4^2) = 2.286237e-4 s, the proof's Case 2.
    assert!(text.contains("Div 4            2.286237e-4 s"), "{text}");
    // At T = 100 us the Div 4 corner allows (sqrt(228.6 us) - 10 us^0.5)^2
    // = 26.2 us of delay.
    assert!(text.contains("Div 4            2.62175"), "{text}");
    assert!(text.contains("VERIFIED      every set"), "{text}");
    assert!(dir.join("region.svg").exists());
    // A contract box with more delay than the corner allows is not.
    let text = verify(&["samg1-rt", "--contract", "1e-4,1e-4,2e-5,3e-5"], 1);
    assert!(text.contains("Div 4            NOT VERIFIED"), "{text}");
}

#[test]
fn the_counterexample_to_tau_star_is_reported_and_refused() {
    let _g = process_lock();
    let text = verify(&["tau-star-insufficient"], 1);
    // eps/(g2 (1+dbar)^2) = 0.01/(2 * 1.5^2) = 2.222222e-3 < tau* = 2.450740e-3
    assert!(
        text.contains("WARNING       tau* = 2.450740e-3 does not keep Div 4"),
        "{text}"
    );
    assert!(text.contains("choose tau <= 2.222222e-3"), "{text}");
    assert!(text.contains("Div 4            NOT VERIFIED"), "{text}");
    // a malformed contract names the flag and the rule
    let out = run_tauguard(
        &["verify", "samg1", "--contract", "1e-4,2e-4"],
        Duration::from_secs(30),
    );
    assert_code(&out, 2);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--contract = 1e-4,2e-4: four numbers"),
        "{err}"
    );
}

#[test]
fn check_and_tune_warn_when_tau_star_is_not_sufficient() {
    let _g = process_lock();
    let out = run_tauguard(&["check", "tau-star-insufficient"], Duration::from_secs(60));
    assert_code(&out, 0);
    let all = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        all.contains("does not keep Div 4 for every admissible plant"),
        "{all}"
    );
    // the verified zero-delay Div 4 limit beside tau*: 0.01/(2 * 1.5^2)
    assert!(all.contains("Div 4 2.2222e-3 s (0.907 tau*)"), "{all}");
    let out = run_tauguard(
        &[
            "tune", "--eps", "0.01", "--c1", "0.51", "--g2", "2", "--dbar", "0.5",
        ],
        Duration::from_secs(30),
    );
    assert_code(&out, 0);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("WARNING: tau* = 2.450740e-3 does not keep Div 4"),
        "{text}"
    );
    // samg1's bounds are not in that regime: no warning
    let out = run_tauguard(
        &[
            "tune", "--eps", "0.01", "--c1", "5", "--g2", "1.5", "--dbar", "4.4",
        ],
        Duration::from_secs(30),
    );
    assert!(!String::from_utf8_lossy(&out.stdout).contains("WARNING"));
}
