//! `tauguard map SCENARIO --x KNOB=LO..HI:N --y KNOB=LO..HI:N`: the grid's
//! cells run in process on every core (tauguard::map), written as map.csv,
//! map.json and a heatmap, with the scaling from one core to all.

use std::io::Write;
use std::time::Instant;

use anyhow::{anyhow, Result};
use serde_json::json;
use tauguard::map::{run_cell, run_map, Axis, Cell};

use crate::cli::MapArgs;
use crate::command::coded;

/// Cells per second of `cells` cells spread over the map, run on one
/// thread.
fn one_core_rate(scn: &tauguard::Scenario, x: &Axis, y: &Axis, cells: usize) -> Result<f64> {
    let start = Instant::now();
    let total = x.n * y.n;
    for c in (0..cells).map(|s| s * total / cells) {
        let (i, j) = (c % x.n, c / x.n);
        run_cell(scn, (x.knob, x.value(i)), (y.knob, y.value(j))).map_err(|e| anyhow!(e))?;
    }
    Ok(cells as f64 / start.elapsed().as_secs_f64())
}

/// Run the map.
pub fn run(a: MapArgs) -> Result<u8> {
    let mut overrides = a.set.clone();
    if let Some(d) = a.duration {
        overrides.push(("duration".into(), format!("{d:e}")));
    }
    let scn = tauguard::Scenario::from_arg_with(&a.scenario, &overrides)?;
    if a.x.knob == a.y.knob {
        anyhow::bail!("--x and --y both vary {}: give two knobs", a.x.knob.name());
    }
    // --threads is 1..=cores (cli::parse_threads).
    let threads = a.threads.unwrap_or_else(crate::cli::cores);
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| tauguard::records::default_run_dir("map"));
    crate::command::prepare_out("--out", &out, a.force)?;
    let total = a.x.n * a.y.n;
    eprintln!(
        "map of {}: {} x {} = {total} cells of {} s simulated, on {threads} thread(s)",
        scn.name, a.x.n, a.y.n, scn.duration
    );
    // Progress: on a terminal one line redrawn about every 2 %; else (a
    // pipe, a log file) a line of its own every 10 %.
    let tty = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let step = (total / if tty { 50 } else { 10 }).max(1);
    let progress = |done: usize, total: usize| {
        if done.is_multiple_of(step) || done == total {
            if tty {
                eprint!("\rcells {done}/{total}");
            } else {
                eprintln!("cells {done}/{total}");
            }
            let _ = std::io::stderr().flush();
        }
    };
    let start = Instant::now();
    let cells: Vec<Cell> = run_map(&scn, &a.x, &a.y, threads, &progress).map_err(|e| anyhow!(e))?;
    let all_rate = total as f64 / start.elapsed().as_secs_f64();
    if tty {
        eprintln!();
    }
    // The scaling: a few of the same cells again on one thread.
    let sample = total.min(2 * threads).max(1);
    let one_rate = one_core_rate(&scn, &a.x, &a.y, sample)?;
    // Writing the map's files is an i/o failure (exit 7), the file named.
    let io = |e: std::io::Error| coded(tauguard::exit::IO, e.to_string());
    let mut csv = String::from("x,y,tau,tau_star,barrier,div34,div4,max_abs_over_eps\n");
    for c in &cells {
        csv += &format!(
            "{},{},{},{},{},{},{},{}\n",
            c.x,
            c.y,
            c.tau,
            c.tau_star.map_or(String::new(), |t| t.to_string()),
            c.barrier,
            c.div34,
            c.div4,
            c.max_abs_over_eps
        );
    }
    tauguard::records::write_atomic(&out.join("map.csv"), csv.as_bytes()).map_err(io)?;
    let doc = json!({
        "scenario": scn.name,
        "duration": scn.duration,
        "x": a.x,
        "y": a.y,
        "tau_star": scn.tau_star(),
        "cells": cells,
        "scaling": {
            "threads": threads,
            "cells_per_second_one_core": one_rate,
            "cells_per_second_all_cores": all_rate,
            "speedup": all_rate / one_rate,
        },
    });
    tauguard::records::write_json(&out.join("map.json"), &doc).map_err(io)?;
    let svg = out.join("map.svg");
    let title = format!(
        "{}: the set kept at every plant step, {} x {}",
        scn.name,
        a.x.knob.name(),
        a.y.knob.name()
    );
    if let Err(e) = tauguard_plot::map::map(&svg, &title, &a.x, &a.y, &cells, scn.tau_star()) {
        eprintln!("warning: no heatmap: {e}");
    }
    let kept = cells.iter().filter(|c| c.div4).count();
    println!(
        "cells         {total}: Div 4 kept in {kept}, left in {}",
        total - kept
    );
    println!(
        "scaling       {one_rate:.2} cells/s on 1 core, {all_rate:.2} cells/s on {threads} ({:.2}x)",
        all_rate / one_rate
    );
    println!("map           {}", out.join("map.csv").display());
    println!("              {}", out.join("map.json").display());
    println!("              {}", svg.display());
    Ok(tauguard::exit::OK)
}
