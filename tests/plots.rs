//! What the pictures promise, read back from the SVG files the real
//! commands draw: verify's region marks the `D = T` edge as the largest
//! delay analysed, not as a boundary, and draws a contract box as a box.

use std::time::Duration;

use crate::util::*;

/// The point lists of every `<polyline>` in an SVG.
fn polylines(svg: &str) -> Vec<Vec<(f64, f64)>> {
    svg.lines()
        .filter(|l| l.contains("<polyline"))
        .filter_map(|l| {
            let pts = l.split("points=\"").nth(1)?.split('"').next()?;
            Some(
                pts.split_whitespace()
                    .filter_map(|p| {
                        let (x, y) = p.split_once(',')?;
                        Some((x.parse().ok()?, y.parse().ok()?))
                    })
                    .collect(),
            )
        })
        .collect()
}

/// Why: a contract is a box of periods and delays; drawn as one point (its
/// corner) it hid what was verified, and the D = T edge read as a
/// verified boundary of the sets.
#[test]
fn verify_draws_a_contract_box_as_a_box_and_the_d_equals_t_edge_as_the_analysed_limit() {
    let _g = process_lock();
    let dir = fresh_dir("plot-region");
    let plot = dir.join("plot");
    let o = run_tauguard(
        &[
            "verify",
            "lvb-rt",
            "--contract",
            "0.06,0.12,5e-3,4e-2",
            "--grid",
            "6",
            "--plot",
            plot.to_str().unwrap(),
        ],
        Duration::from_secs(300),
    );
    assert_code(&o, 0);
    let svg = std::fs::read_to_string(plot.join("region.svg")).unwrap();
    assert!(
        svg.contains("D = T: the largest delay analysed (not a boundary)"),
        "no D = T legend"
    );
    // The box: five points, closed, two periods and two delays.
    let boxes: Vec<Vec<(f64, f64)>> = polylines(&svg)
        .into_iter()
        .filter(|p| p.len() == 5 && p[0] == p[4])
        .filter(|p| {
            let xs: std::collections::BTreeSet<i64> = p.iter().map(|q| q.0 as i64).collect();
            let ys: std::collections::BTreeSet<i64> = p.iter().map(|q| q.1 as i64).collect();
            xs.len() == 2 && ys.len() == 2
        })
        .collect();
    assert_eq!(boxes.len(), 1, "the contract box: {boxes:?}");
}
