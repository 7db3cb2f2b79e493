//! `telemetry.csv`: the one CSV form of vehicle-state rows (`core::sim::VehicleState`), written
//! by `auvswarm run`, the server's telemetry downloads and sweeps that keep telemetry. Floats in
//! their shortest round-trip form (Żmij), so the file carries every bit.

use std::fmt::Write as _;

use crate::core::sim::VehicleState;

/// The CSV header of [`write_telemetry_csv`].
pub fn telemetry_header() -> String {
    let mut h = String::from("t,vehicle,x,y,z,phi,theta,psi,u,v,w,p,q,r");
    for group in [
        "x2_hat", "dl_true", "dl_hat", "z1", "rho", "lower", "upper", "s", "u_cmd", "tau_cmd",
        "tau_act",
    ] {
        for k in 1..=6 {
            let _ = write!(h, ",{group}_{k}");
        }
    }
    for k in 1..=6 {
        let _ = write!(h, ",trig_{k}");
    }
    h.push_str(",parent,active,vc_n,vc_e,vc_d,bound_violation,comm,faulted,slot_n,slot_e,slot_d");
    for k in 1..=6 {
        let _ = write!(h, ",sat_{k}");
    }
    h.push_str(",message_age_s");
    h
}

fn flag(out: &mut String, on: bool) {
    out.push_str(if on { ",1" } else { ",0" });
}

fn num(out: &mut String, digits: &mut zmij::Buffer, x: f64) {
    // Shortest round-trip form (Żmij), so the CSV carries every bit at a fraction of the cost
    // of `Display`; a non-finite value stays empty.
    out.push(',');
    if x.is_finite() {
        out.push_str(digits.format_finite(x));
    }
}

/// Writes telemetry rows as CSV (one row per sample and follower).
pub fn write_telemetry_csv<'a>(
    w: &mut impl std::io::Write,
    rows: impl Iterator<Item = &'a VehicleState>,
) -> std::io::Result<()> {
    writeln!(w, "{}", telemetry_header())?;
    write_telemetry_csv_rows(w, rows)
}

/// The rows of [`write_telemetry_csv`] without its header, so a download can send the file
/// in pieces: the header line, then each piece's rows, is the same bytes.
pub fn write_telemetry_csv_rows<'a>(
    w: &mut impl std::io::Write,
    rows: impl Iterator<Item = &'a VehicleState>,
) -> std::io::Result<()> {
    // Rows go out in blocks larger than a `BufWriter`'s buffer, which passes such writes
    // straight through: no copy of every row into it and one write call per block.
    let mut block = String::with_capacity(8192);
    let mut digits = zmij::Buffer::new();
    for r in rows {
        format_row(&mut block, &mut digits, r);
        if block.len() >= WRITE_BLOCK_BYTES {
            w.write_all(block.as_bytes())?;
            block.clear();
        }
    }
    if !block.is_empty() {
        w.write_all(block.as_bytes())?;
    }
    Ok(())
}

/// The text [`write_telemetry_csv_rows`] formats before each write (64 KiB).
const WRITE_BLOCK_BYTES: usize = 64 << 10;

/// Rows formatted per block on the thread pool, written in order.
const CSV_BLOCK_ROWS: usize = 4096;

/// [`write_telemetry_csv`] of kept rows, the same bytes, with the formatting (most of the
/// cost of `run --out`) shared among threads.
pub fn write_telemetry_csv_parallel(
    w: &mut impl std::io::Write,
    rows: &std::collections::VecDeque<VehicleState>,
) -> std::io::Result<()> {
    use rayon::prelude::*;
    writeln!(w, "{}", telemetry_header())?;
    let (a, b) = rows.as_slices();
    let blocks: Vec<&[VehicleState]> = a
        .chunks(CSV_BLOCK_ROWS)
        .chain(b.chunks(CSV_BLOCK_ROWS))
        .collect();
    // A bounded window of formatted blocks at a time, so memory stays a few blocks' text.
    for window in blocks.chunks(4 * rayon::current_num_threads().max(1)) {
        let texts: Vec<String> = window
            .par_iter()
            .map(|block| {
                let mut text = String::with_capacity(block.len() * 900);
                let mut digits = zmij::Buffer::new();
                for r in *block {
                    format_row(&mut text, &mut digits, r);
                }
                text
            })
            .collect();
        for t in texts {
            w.write_all(t.as_bytes())?;
        }
    }
    Ok(())
}

/// Appends one telemetry row and its newline.
fn format_row(line: &mut String, digits: &mut zmij::Buffer, r: &VehicleState) {
    line.push_str(digits.format_finite(r.t));
    let _ = write!(line, ",{}", r.vehicle);
    for group in [&r.eta, &r.v, &r.x2_hat, &r.dl_true, &r.dl_hat] {
        for x in group {
            num(line, digits, *x);
        }
    }
    for group in [&r.z1, &r.rho, &r.lower, &r.upper, &r.s] {
        match group {
            Some(xs) => xs.iter().for_each(|x| num(line, digits, *x)),
            None => line.push_str(",,,,,,"),
        }
    }
    for group in [&r.u, &r.tau_cmd, &r.tau_act] {
        for x in group {
            num(line, digits, *x);
        }
    }
    for on in r.triggered {
        flag(line, on);
    }
    match r.parent {
        Some(p) => {
            let _ = write!(line, ",{p}");
        }
        None => line.push(','),
    }
    flag(line, r.active);
    for x in r.vc {
        num(line, digits, x);
    }
    flag(line, r.bound_violation);
    flag(line, r.comm);
    flag(line, r.faulted);
    match r.slot {
        Some(slot) => slot.iter().for_each(|x| num(line, digits, *x)),
        None => line.push_str(",,,"),
    }
    for on in r.saturated {
        flag(line, on);
    }
    match r.message_age_s {
        Some(age) => num(line, digits, age),
        None => line.push(','),
    }
    line.push('\n');
}
