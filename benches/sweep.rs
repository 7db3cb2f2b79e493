//! A sweep's own cost per run (issue 13, Speed: at most 5 % over `Simulation::run_to_end`):
//! the same paper run (20 s simulated) three ways — the engine alone, `run_one` (build and
//! validate the run's scenario, run it, take its record), and a whole four-run `run_sweep`
//! per run (claiming the directory, writing each record atomically, then runs.csv and the
//! report). Compare the three lines' times.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use auvswarm::core::sim::Simulation;
use auvswarm::sweep::runner::{Progress, RunOptions, run_one, run_sweep};
use auvswarm::sweep::{Plan, SweepSpec};

const SPEC: &str = r#"{
  "base": {"preset": "paper"},
  "seeds": {"from": 1, "count": 4},
  "parameters": [{"pointer": "/duration_s", "values": [20]}]
}"#;

fn sweep_overhead(c: &mut Criterion) {
    let plan = Plan::new(SweepSpec::from_json(SPEC).expect("spec")).expect("plan");
    let (_, scenario) = plan.build(0).expect("run 0");
    let mut g = c.benchmark_group("sweep_overhead_20s_paper");
    g.sample_size(10);
    g.bench_function("engine_run_to_end", |b| {
        b.iter(|| {
            let mut sim = Simulation::new(scenario.clone(), None).unwrap();
            sim.run_to_end();
            black_box(sim.summary().outcome)
        })
    });
    let scratch = tempfile::tempdir().expect("temp dir");
    g.bench_function("sweep_run_one", |b| {
        b.iter(|| black_box(run_one(&plan, 0, scratch.path(), false).outcome))
    });
    g.throughput(criterion::Throughput::Elements(plan.runs()));
    g.bench_function("sweep_run_sweep_4_runs_1_job", |b| {
        b.iter_batched(
            || tempfile::tempdir().expect("temp dir"),
            |dir| {
                let opts = RunOptions {
                    jobs: 1,
                    progress: Progress::Quiet,
                    only: None,
                    write_telemetry: false,
                };
                black_box(run_sweep(&plan, dir.path(), &opts).expect("sweep").ran)
            },
            criterion::BatchSize::PerIteration,
        )
    });
    g.finish();
}

criterion_group!(benches, sweep_overhead);
criterion_main!(benches);
