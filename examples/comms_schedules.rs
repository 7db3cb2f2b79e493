//! What the message schedule and the prediction cost and buy over the acoustic channel, one
//! table (docs/comms.md, "The paper over the channel"):
//!
//!     cargo run --release --example comms_schedules
//!
//! The paper's formation for 30 s without its scripted events, seed 1, over the EvoLogics
//! S2C 18/34 preset with no burst loss; per schedule: the broadcasts, the mean channel
//! occupancy, and the largest position error |z1| of each follower over the last 10 s.

use auvswarm::core::scenario::{self, Scenario};
use auvswarm::core::sim::Simulation;
use serde_json::{Value, json};

fn quiet_paper() -> Scenario {
    let mut s = scenario::paper();
    s.duration_s = 30.0;
    s.events.clear();
    s
}

fn acoustic(predict: &str, messages: Value) -> Value {
    json!({"model": "acoustic", "preset": "evologics-s2c-18-34", "predict": predict,
           "messages": messages})
}

fn main() -> anyhow::Result<()> {
    let periodic = |p: f64| json!({"trigger": "periodic", "period_s": p});
    let rows: Vec<(&str, Value)> = vec![
        ("ideal channel", json!({"model": "ideal"})),
        (
            "periodic 1 s, predict none",
            acoustic("none", periodic(1.0)),
        ),
        (
            "periodic 0.6 s, predict velocity",
            acoustic("velocity", periodic(0.6)),
        ),
        (
            "periodic 1 s, predict velocity",
            acoustic("velocity", periodic(1.0)),
        ),
        (
            "event (defaults: δ 0.1, floors 0.05, 1-3 s), predict velocity",
            acoustic("velocity", json!({"trigger": "event"})),
        ),
        (
            "event 0.6-3 s, δ 0, floors 0.05, predict velocity",
            acoustic(
                "velocity",
                json!({"trigger": "event", "min_interval_s": 0.6, "max_interval_s": 3.0,
                       "threshold": 0.0, "floor_rate": 0.05, "floor_pose": 0.05}),
            ),
        ),
        (
            "periodic 1 s, predict acceleration",
            acoustic("acceleration", periodic(1.0)),
        ),
    ];
    println!(
        "| messages | broadcasts | occupancy | largest \\|z1\\| over the last 10 s, per follower (m) |"
    );
    println!("|---|---|---|---|");
    for (label, comms) in rows {
        let mut s = quiet_paper();
        s.comms = serde_json::from_value(comms)?;
        let mut sim = Simulation::new(s, Some(1))?;
        sim.run_to_end();
        let summary = sim.summary();
        let errors: Vec<String> = summary
            .followers
            .iter()
            .map(|f| {
                f.max_abs_error_last_10s.map_or("-".into(), |e| {
                    format!("{:.3}", e[..3].iter().fold(0.0_f64, |m, x| m.max(x.abs())))
                })
            })
            .collect();
        let (tx, occupancy) = summary
            .comms
            .as_ref()
            .map_or(("-".into(), "-".into()), |c| {
                (
                    c.transmissions.to_string(),
                    format!("{:.1} %", c.mean_occupancy * 100.0),
                )
            });
        println!("| {label} | {tx} | {occupancy} | {} |", errors.join(", "));
    }
    Ok(())
}
