//! Stored golden hashes of the paper run (PPFNTSMC and FTITSMC, seed 1, and PPFNTSMC under
//! both multirate schemes): any change in the numbers the engine produces, or in the summary it
//! reports, shows here even when every tolerance-based acceptance test still passes (a speed-up
//! of the engine keeps them all).
//!
//! The trajectory hash covers every telemetry row's numbers bit for bit; the summary hash covers
//! `summary.json` as serialised (wall time left out). When a change of results is intended,
//! regenerate with
//!
//!     AUVSWARM_BLESS=1 cargo test --test core golden
//!
//! and say in the commit why the numbers moved.

use std::collections::BTreeMap;
use std::path::PathBuf;

use sha2::{Digest, Sha256};

use super::engine_paper::{Run, paper, paper_ftitsmc, paper_with};

fn golden_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/golden/paper.json")
}

fn hex(d: impl AsRef<[u8]>) -> String {
    d.as_ref().iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 over the bits of every number in every telemetry row, in a fixed field order.
fn trajectory_hash(run: &Run) -> String {
    let mut h = Sha256::new();
    let mut put = |xs: &[f64]| {
        for x in xs {
            h.update(x.to_bits().to_le_bytes());
        }
    };
    for r in &run.telemetry {
        put(&[r.t, f64::from(r.vehicle)]);
        // NaN stands for a value that does not apply, so the hash reads as it did when the
        // row carried NaN there.
        let gap = |x: Option<[f64; 6]>| x.unwrap_or([f64::NAN; 6]);
        for a in [
            r.eta,
            r.v,
            r.x2_hat,
            r.dl_true,
            r.dl_hat,
            gap(r.z1),
            gap(r.rho),
            gap(r.lower),
            gap(r.upper),
            gap(r.s),
            r.u,
            r.tau_cmd,
            r.tau_act,
        ] {
            put(&a);
        }
        put(&r.vc);
        put(&[
            f64::from(r.trigger_bits()),
            r.parent.map_or(-1.0, f64::from),
            f64::from(u8::from(r.active)),
        ]);
    }
    hex(h.finalize())
}

fn summary_hash(run: &Run) -> String {
    let mut s = run.summary.clone();
    s.wall_time_s = None;
    hex(Sha256::digest(
        serde_json::to_vec(&s).expect("summary serialises"),
    ))
}

fn measured() -> BTreeMap<String, String> {
    let mut m = BTreeMap::new();
    for (name, run) in [("ppfntsmc", paper()), ("ftitsmc", paper_ftitsmc())] {
        m.insert(format!("{name}.trajectory"), trajectory_hash(run));
        m.insert(format!("{name}.summary"), summary_hash(run));
    }
    for scheme in ["multirate", "multirate-rk3"] {
        let run = paper_with(scheme);
        m.insert(format!("{scheme}.trajectory"), trajectory_hash(&run));
        m.insert(format!("{scheme}.summary"), summary_hash(&run));
    }
    m
}

#[test]
fn paper_run_matches_the_stored_golden_hashes() {
    let now = measured();
    if std::env::var_os("AUVSWARM_BLESS").is_some() {
        let text = serde_json::to_string_pretty(&now).expect("hashes serialise") + "\n";
        std::fs::create_dir_all(golden_path().parent().unwrap()).unwrap();
        std::fs::write(golden_path(), text).expect("golden file is writable");
        return;
    }
    let stored: BTreeMap<String, String> = serde_json::from_str(
        &std::fs::read_to_string(golden_path()).expect("tests/golden/paper.json exists"),
    )
    .expect("golden file is JSON");
    let changed: Vec<_> = now
        .iter()
        .filter(|(k, v)| stored.get(*k) != Some(v))
        .map(|(k, _)| k.as_str())
        .collect();
    assert!(
        changed.is_empty(),
        "the paper run's results changed ({}): if intended, regenerate with \
         `AUVSWARM_BLESS=1 cargo test --test core golden` and say why in the commit",
        changed.join(", ")
    );
}
