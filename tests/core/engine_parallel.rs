//! Large swarms integrate their followers on several threads; the result must not depend on
//! how many (nor on whether the serial path ran).

use auvswarm::core::scenario;
use auvswarm::core::sim::{PARALLEL_FOLLOWERS, Simulation};

fn telemetry_json(threads: usize, followers: usize) -> String {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut s = scenario::swarm(followers);
        s.duration_s = 0.2;
        let mut sim = Simulation::new(s, Some(5)).unwrap();
        sim.run_to_end();
        assert!(!sim.is_done() || sim.summary().outcome.verdict() != "failed");
        serde_json::to_string(sim.telemetry()).unwrap()
    })
}

#[test]
fn a_large_swarm_gives_the_same_bits_on_one_thread_or_four() {
    let n = PARALLEL_FOLLOWERS + 8;
    let one = telemetry_json(1, n);
    assert_eq!(one, telemetry_json(4, n));
    assert_eq!(one, telemetry_json(2, n));
}
