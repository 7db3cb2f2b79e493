//! The report (issue 13 §3): outcome counts, Wilson intervals and paired comparisons on
//! hand-made records whose answers are known, and a deterministic report of a real sweep.

use std::path::Path;

use auvswarm::sweep::record::{Metrics, RunRecord};
use auvswarm::sweep::report;
use auvswarm::sweep::{Plan, SweepSpec};
use serde_json::json;

fn plan() -> Plan {
    let spec = json!({
        "base": {"preset": "paper"}, "controllers": ["ppfntsmc", "ftitsmc"],
        "seeds": {"from": 1, "count": 10},
        "parameters": [{"pointer": "/current/mu", "values": [1.0, 2.0]}]
    });
    Plan::new(SweepSpec::from_json(&spec.to_string()).unwrap()).unwrap()
}

/// Records for every run of `plan()`: at point 0 ppfntsmc settles at 2 + seed/10 s and holds
/// on every seed, ftitsmc settles at 3 s on seeds 1-8 (held) and never on 9-10 (violated).
fn records(plan: &Plan) -> Vec<RunRecord> {
    (0..plan.runs())
        .map(|i| {
            let run = plan.run(i).unwrap();
            let ppf = run.controller == "ppfntsmc";
            let settled = ppf || run.seed <= 8;
            let settling = if ppf {
                2.0 + run.seed as f64 / 10.0
            } else {
                3.0
            };
            RunRecord {
                index: run.index,
                point: run.point,
                seed: run.seed,
                controller: run.controller.clone(),
                values: run.values.clone(),
                outcome: if settled { "held" } else { "violated" }.into(),
                reason: None,
                metrics: Metrics {
                    settling_time_s: settled.then_some(settling),
                    bound_exits: u64::from(!settled),
                    ..Metrics::default()
                },
                wall_time_s: 0.0,
                summary: None,
            }
        })
        .collect()
}

#[test]
fn groups_count_outcomes_with_wilson_intervals() {
    let plan = plan();
    let r = report::build(&plan, &records(&plan));
    assert_eq!(r.runs, 40);
    assert_eq!(r.groups.len(), 4);
    assert_eq!(r.outcomes["held"], 36);
    assert_eq!(r.outcomes["violated"], 4);
    let ftitsmc = &r.groups[1];
    assert_eq!((ftitsmc.controller.as_str(), ftitsmc.point), ("ftitsmc", 0));
    assert_eq!(ftitsmc.parameters["/current/mu"], json!(1.0));
    assert_eq!(ftitsmc.outcomes["held"], 8);
    assert_eq!(ftitsmc.success_rate, 0.8);
    // Wilson 95 % for 8 of 10: 0.4902 to 0.9433 (Newcombe 1998's formula, by hand).
    let (lo, hi) = ftitsmc.success_ci95;
    assert!(
        (lo - 0.4902).abs() < 1e-4 && (hi - 0.9433).abs() < 1e-4,
        "{lo} {hi}"
    );
    let s = ftitsmc.metrics["settling_time_s"].as_ref().unwrap();
    assert_eq!((s.n, s.p50, s.mean), (8, 3.0, 3.0));
    let ppf = r.groups[0].metrics["settling_time_s"].as_ref().unwrap();
    // 2.1, 2.2, ..., 3.0: median 2.55.
    assert!((ppf.p50 - 2.55).abs() < 1e-12);
    assert!(ppf.median_ci95.0 <= 2.55 && 2.55 <= ppf.median_ci95.1);
}

#[test]
fn paired_comparison_matches_seeds_and_counts_who_settles_faster() {
    let plan = plan();
    let r = report::build(&plan, &records(&plan));
    assert_eq!(r.comparisons.len(), 2);
    let c = &r.comparisons[0];
    assert_eq!(
        (c.a.as_str(), c.b.as_str(), c.point),
        ("ppfntsmc", "ftitsmc", 0)
    );
    assert_eq!(
        (c.seeds, c.both_settled, c.only_a_settled, c.only_b_settled),
        (10, 8, 2, 0)
    );
    assert_eq!((c.only_a_held, c.only_b_held), (2, 0));
    // Seeds 1-8: a − b = (2 + s/10) − 3 = −0.9 ... −0.2, all faster; median −0.55.
    assert_eq!(c.fraction_a_faster, Some(1.0));
    assert!((c.median_difference_s.unwrap() + 0.55).abs() < 1e-12);
    let (lo, hi) = c.median_difference_ci95.unwrap();
    assert!(lo <= -0.55 && (-0.55..0.0).contains(&hi), "{lo} {hi}");
    let md = report::markdown(&r);
    assert!(
        md.contains("| ftitsmc | /current/mu = 1.0 | 10 | 8 | 2 | 0 | 0 | 0.800 [0.490, 0.943] |"),
        "{md}"
    );
    assert!(
        md.contains("| ppfntsmc vs ftitsmc | /current/mu = 1.0 | 10 | 8 | 100.0 % | -0.550 ["),
        "{md}"
    );
}

#[test]
fn a_real_sweeps_report_is_the_same_for_one_and_two_threads() {
    let plan = auvswarm::cli::sweep::load_plan(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("api/sweeps/small.json"),
    )
    .unwrap();
    let mut outputs = Vec::new();
    for jobs in [1, 2] {
        let dir = tempfile::tempdir().unwrap();
        let opts = auvswarm::sweep::runner::RunOptions {
            jobs,
            progress: auvswarm::sweep::runner::Progress::Quiet,
            only: None,
            write_telemetry: false,
        };
        let rep = auvswarm::sweep::runner::run_sweep(&plan, dir.path(), &opts).unwrap();
        auvswarm::sweep::runner::write_outputs(dir.path(), &plan, &rep.records).unwrap();
        let json = std::fs::read(dir.path().join("report.json")).unwrap();
        let md = std::fs::read(dir.path().join("report.md")).unwrap();
        outputs.push((json, md));
    }
    assert_eq!(outputs[0], outputs[1]);
    let report: serde_json::Value = serde_json::from_slice(&outputs[0].0).unwrap();
    assert_eq!(report["runs"], 12);
    assert_eq!(report["groups"].as_array().unwrap().len(), 4);
}
