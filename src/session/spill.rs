//! Telemetry rows a session's in-memory window (`--max-samples-kept`) let go of, kept on
//! disk instead of being lost: fixed-size little-endian records in an unnamed file in the
//! data directory's scratch space, so row `i` of the run is at byte `i × RECORD_BYTES` and a
//! download reads any stretch of them back. The file has no name (it is unlinked when
//! created), so it goes with the session's actor, crash or not; a session rebuilt by replay
//! writes it again as it replays.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

use crate::core::sim::VehicleState;

/// Bytes of one record (see [`encode`]).
pub const RECORD_BYTES: usize = 8 + 4 + 8 * 48 + 5 * 49 + 16 + 5 + 25 + 24 + 9;

/// The spilled rows of one session: run-long indices `0..rows()`.
pub struct Spill {
    out: BufWriter<File>,
    rows: u64,
    scratch: Vec<u8>,
}

impl Spill {
    /// An empty spill in `dir` (created if missing).
    pub fn create(dir: &Path) -> std::io::Result<Spill> {
        std::fs::create_dir_all(dir)?;
        Ok(Spill {
            out: BufWriter::with_capacity(1 << 16, tempfile::tempfile_in(dir)?),
            rows: 0,
            scratch: Vec::with_capacity(RECORD_BYTES),
        })
    }

    /// Rows spilled so far.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Appends rows (the next run-long indices, in order).
    pub fn append(&mut self, rows: &[VehicleState]) -> std::io::Result<()> {
        for r in rows {
            self.scratch.clear();
            encode(r, &mut self.scratch);
            self.out.write_all(&self.scratch)?;
            self.rows += 1;
        }
        Ok(())
    }

    /// Rows `from..to` (clamped to what was spilled), read back.
    pub fn read(&mut self, from: u64, to: u64) -> std::io::Result<Vec<VehicleState>> {
        use std::os::unix::fs::FileExt;
        let to = to.min(self.rows);
        if from >= to {
            return Ok(Vec::new());
        }
        // Buffered records must be in the file before they are read back.
        self.out.flush()?;
        let mut bytes = vec![0u8; (to - from) as usize * RECORD_BYTES];
        self.out
            .get_ref()
            .read_exact_at(&mut bytes, from * RECORD_BYTES as u64)?;
        Ok(bytes.chunks_exact(RECORD_BYTES).map(decode).collect())
    }

    /// The time of row `i` (for bisection over the spilled rows).
    pub fn time_of(&mut self, i: u64) -> std::io::Result<f64> {
        let row = self.read(i, i + 1)?;
        row.first()
            .map(|r| r.t)
            .ok_or_else(|| std::io::Error::other("a row past the spill"))
    }
}

fn put_f(out: &mut Vec<u8>, v: &[f64]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn put_opt6(out: &mut Vec<u8>, v: &Option<[f64; 6]>) {
    out.push(u8::from(v.is_some()));
    put_f(out, &v.unwrap_or([0.0; 6]));
}

fn put_bools(out: &mut Vec<u8>, v: &[bool]) {
    out.extend(v.iter().map(|&b| u8::from(b)));
}

/// One row as a record of exactly [`RECORD_BYTES`]; floats keep every bit.
fn encode(r: &VehicleState, out: &mut Vec<u8>) {
    put_f(out, &[r.t]);
    out.extend_from_slice(&r.vehicle.to_le_bytes());
    for a in [
        &r.eta, &r.v, &r.x2_hat, &r.dl_true, &r.dl_hat, &r.u, &r.tau_cmd, &r.tau_act,
    ] {
        put_f(out, a);
    }
    for o in [&r.z1, &r.rho, &r.lower, &r.upper, &r.s] {
        put_opt6(out, o);
    }
    put_bools(out, &[r.bound_violation, r.comm, r.active, r.faulted]);
    put_bools(out, &r.saturated);
    put_bools(out, &r.triggered);
    out.push(u8::from(r.parent.is_some()));
    out.extend_from_slice(&r.parent.unwrap_or(0).to_le_bytes());
    out.push(u8::from(r.slot.is_some()));
    put_f(out, &r.slot.unwrap_or([0.0; 3]));
    put_f(out, &r.vc);
    out.push(u8::from(r.message_age_s.is_some()));
    put_f(out, &[r.message_age_s.unwrap_or(0.0)]);
}

/// Reads a record [`encode`] wrote.
struct Reader<'a> {
    bytes: &'a [u8],
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let (head, rest) = self.bytes.split_at(N);
        self.bytes = rest;
        head.try_into().expect("split at N")
    }
    fn f(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    fn f6(&mut self) -> [f64; 6] {
        std::array::from_fn(|_| self.f())
    }
    fn f3(&mut self) -> [f64; 3] {
        std::array::from_fn(|_| self.f())
    }
    fn b(&mut self) -> bool {
        self.take::<1>()[0] != 0
    }
    fn opt6(&mut self) -> Option<[f64; 6]> {
        let some = self.b();
        let v = self.f6();
        some.then_some(v)
    }
}

fn decode(bytes: &[u8]) -> VehicleState {
    let mut r = Reader { bytes };
    let t = r.f();
    let vehicle = u32::from_le_bytes(r.take());
    let [eta, v, x2_hat, dl_true, dl_hat, u, tau_cmd, tau_act] = std::array::from_fn(|_| r.f6());
    let [z1, rho, lower, upper, s] = std::array::from_fn(|_| r.opt6());
    let [bound_violation, comm, active, faulted] = std::array::from_fn(|_| r.b());
    let saturated = std::array::from_fn(|_| r.b());
    let triggered = std::array::from_fn(|_| r.b());
    let has_parent = r.b();
    let parent = u32::from_le_bytes(r.take());
    let has_slot = r.b();
    let slot = r.f3();
    let vc = r.f3();
    let has_age = r.b();
    let age = r.f();
    VehicleState {
        t,
        vehicle,
        eta,
        v,
        x2_hat,
        dl_true,
        dl_hat,
        z1,
        rho,
        lower,
        upper,
        bound_violation,
        s,
        u,
        tau_cmd,
        tau_act,
        saturated,
        triggered,
        parent: has_parent.then_some(parent),
        comm,
        active,
        slot: has_slot.then_some(slot),
        faulted,
        vc,
        message_age_s: has_age.then_some(age),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(k: u32) -> VehicleState {
        let f = |base: f64| std::array::from_fn(|i| base + i as f64 * 0.1 + f64::from(k));
        VehicleState {
            t: 0.01 * f64::from(k),
            vehicle: k % 7,
            eta: f(1.0),
            v: f(2.0),
            x2_hat: f(3.0),
            dl_true: f(4.0),
            dl_hat: f(5.0),
            z1: Some(f(6.0)),
            rho: k.is_multiple_of(2).then(|| f(7.0)),
            lower: Some(f(-8.0)),
            upper: None,
            bound_violation: k.is_multiple_of(3),
            s: Some([
                f64::MIN_POSITIVE,
                -0.0,
                1e300,
                -1e-300,
                0.1 + 0.2,
                f64::EPSILON,
            ]),
            u: f(9.0),
            tau_cmd: f(10.0),
            tau_act: f(11.0),
            saturated: [true, false, true, false, false, true],
            triggered: [false, true, false, true, true, false],
            parent: (k % 2 == 1).then_some(k / 2),
            comm: !k.is_multiple_of(5),
            active: true,
            slot: (!k.is_multiple_of(4)).then_some([1.5, -2.5, 0.0]),
            faulted: k.is_multiple_of(2),
            vc: [0.25, -0.125, 1.0 / 3.0],
            message_age_s: (k % 3 == 1).then_some(0.1 + f64::from(k)),
        }
    }

    #[test]
    fn records_are_fixed_size_and_round_trip_every_bit() {
        let mut out = Vec::new();
        encode(&row(3), &mut out);
        assert_eq!(out.len(), RECORD_BYTES);
        let back = decode(&out);
        assert_eq!(back, row(3));
        assert_eq!(back.s.unwrap()[1].to_bits(), (-0.0f64).to_bits());
    }

    #[test]
    fn spilled_rows_read_back_by_index() {
        let dir = tempfile::tempdir().unwrap();
        let mut spill = Spill::create(dir.path()).unwrap();
        let rows: Vec<VehicleState> = (0..50).map(row).collect();
        spill.append(&rows[..20]).unwrap();
        assert_eq!(spill.read(5, 8).unwrap(), rows[5..8]);
        spill.append(&rows[20..]).unwrap();
        assert_eq!(spill.rows(), 50);
        assert_eq!(spill.read(18, 23).unwrap(), rows[18..23]);
        assert_eq!(spill.read(45, 99).unwrap(), rows[45..]);
        assert!(spill.read(50, 60).unwrap().is_empty());
        assert_eq!(spill.time_of(7).unwrap(), rows[7].t);
        // Unnamed: nothing in the directory.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
