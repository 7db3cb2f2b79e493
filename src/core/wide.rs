//! The run-time choice of the engine's AVX2 copies. The hot loops (the integration of a sample,
//! the controllers, the per-sample statistics) are compiled twice, for the x86-64 baseline
//! (SSE2, two lanes) and for AVX2 (four lanes), and the CPU picks one when the run starts.
//! Both copies execute the same IEEE-754 additions, multiplications and divisions in the same
//! order: Rust never contracts them into fused multiply-adds, and enabling AVX2 does not enable
//! FMA, so the results are the same bits (`sim::stepping` tests the integration's two copies
//! against each other, and the golden hashes hold on either).
//!
//! Each copy is a `#[target_feature(enable = "avx2")]` function whose body calls the
//! `#[inline(always)]` baseline one: what that inlines is compiled anew for AVX2, what it
//! calls out of line stays baseline code (so the hot callees are `#[inline(always)]` too).

/// True when the CPU runs the AVX2 copies.
#[inline]
pub fn available() -> bool {
    #[cfg(test)]
    if tests::NARROW_ONLY.load(std::sync::atomic::Ordering::Relaxed) {
        return false;
    }
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

#[cfg(test)]
mod tests {
    use std::sync::atomic::{AtomicBool, Ordering};

    use crate::core::scenario::{self, IntegrationParams, IntegrationScheme, ObserverMethod};
    use crate::core::sim::Simulation;

    /// Set, the engine takes its baseline copies (tests only: both copies give the same bits,
    /// so other tests running meanwhile are not affected).
    pub(super) static NARROW_ONLY: AtomicBool = AtomicBool::new(false);

    /// The bits of every number of every telemetry row of a run.
    fn bits_of(s: &scenario::Scenario) -> Vec<u64> {
        let mut sim = Simulation::new(s.clone(), None).expect("the scenario validates");
        sim.run_to_end();
        let mut out = Vec::new();
        for r in sim.telemetry() {
            for a in [
                r.eta, r.v, r.x2_hat, r.dl_true, r.dl_hat, r.u, r.tau_cmd, r.tau_act,
            ] {
                out.extend(a.map(f64::to_bits));
            }
            out.extend(r.z1.unwrap_or([f64::NAN; 6]).map(f64::to_bits));
            out.extend(r.s.unwrap_or([f64::NAN; 6]).map(f64::to_bits));
        }
        out
    }

    /// The AVX2 and the baseline copies of the whole sample (the controllers, the statistics,
    /// the integration, the observer's powers) give the same bits: under every scheme, with
    /// both controllers, and for a swarm on threads.
    #[test]
    fn both_copies_give_the_same_bits() {
        if !super::available() {
            return;
        }
        let multirate = |observer_method| IntegrationParams {
            scheme: IntegrationScheme::Multirate,
            observer_method,
            ..IntegrationParams::default()
        };
        let mut cases = Vec::new();
        for integration in [
            IntegrationParams::default(),
            multirate(ObserverMethod::Rk4),
            multirate(ObserverMethod::Rk3),
        ] {
            let mut s = scenario::paper();
            s.duration_s = 2.0;
            s.integration = integration;
            cases.push(s.clone());
            s.controller = serde_json::from_str(r#"{"kind": "ftitsmc"}"#).unwrap();
            cases.push(s);
        }
        let mut s = scenario::swarm(40);
        s.duration_s = 0.5;
        s.integration = multirate(ObserverMethod::Rk3);
        cases.push(s);
        for s in &cases {
            let wide = bits_of(s);
            NARROW_ONLY.store(true, Ordering::Relaxed);
            let narrow = bits_of(s);
            NARROW_ONLY.store(false, Ordering::Relaxed);
            assert!(wide.len() > 1000);
            assert!(
                wide == narrow,
                "{} ({:?}): the copies differ",
                s.name,
                s.integration
            );
        }
    }
}
