//! Plant throughput (issue goal: ≥ 1.5 million vehicle RK4 steps per second on one core): one RK4
//! step of the paper's vehicle at h = 1 ms with the current and a fault transient active, a run of
//! consecutive steps on the integer clock, and the nominal earth-frame terms F and G that the
//! observer and controller evaluate every sub-step. Inputs are fixed and seeded. `Plant` is the
//! type the engine integrates every follower through (`Plant::derivative_at`), so these times are
//! the engine's plant path.

use std::hint::black_box;

use auvswarm::core::math::{Vector3, Vector6};
use auvswarm::core::rng::{CURRENT_STREAM, stream};
use auvswarm::core::vehicle::{
    ActuatorFault, Current, CurrentParams, Plant, PlantState, VehicleModel, VehicleParams,
    lumped_disturbance,
};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

/// Plant step h = Ts / n_sub = 1 ms (MODEL §7).
const H: f64 = 0.001;
/// Start 0.5 s after AUV-1's fault onset (10 s), inside the exponential transient of b(t).
const K0: u64 = 10_500;

struct Setup {
    plant: Plant,
    x0: PlantState,
    tau_sat: Vector6,
    vc: Vector3,
}

fn setup() -> Setup {
    let mut plant = Plant::new(VehicleModel::new(&VehicleParams::default()).unwrap());
    // AUV-1's fault of paper sec. 4.1 (MODEL §1 table).
    plant.actuators.fault = Some(ActuatorFault {
        onset_s: 10.0,
        severity: [1.0; 6],
        health: [0.5, 0.5, 0.5, 0.7, 0.7, 0.7],
        bias: [4.0; 6],
    });
    let mut current = Current::new(&CurrentParams::default());
    let mut rng = stream(1, CURRENT_STREAM);
    for _ in 0..100 {
        current.step(&mut rng, 0.01);
    }
    // AUV-1's initial state (MODEL §6, Tables 3-4).
    let x0 = PlantState::new(
        Vector6::new(10.0, 8.0, 7.0, 0.1, 0.1, 0.1),
        Vector6::new(0.1, 0.1, 0.1, 0.1, 0.1, 0.1),
    );
    let tau_sat = plant
        .actuators
        .saturate(&Vector6::new(120.0, -40.0, 25.0, 8.0, -12.0, 5.0));
    Setup {
        plant,
        x0,
        tau_sat,
        vc: current.velocity_ned(),
    }
}

fn bench_rk4(c: &mut Criterion) {
    let s = setup();
    let mut g = c.benchmark_group("plant_rk4");
    g.throughput(Throughput::Elements(1));
    g.bench_function("one_step_h1ms_current_fault", |b| {
        b.iter(|| {
            let mut x = black_box(s.x0);
            s.plant
                .step(
                    black_box(K0 as f64 * H),
                    H,
                    &mut x,
                    black_box(&s.tau_sat),
                    black_box(&s.vc),
                )
                .unwrap();
            x
        })
    });
    for n in [100u64, 1000] {
        g.throughput(Throughput::Elements(n));
        g.bench_with_input(BenchmarkId::new("consecutive_steps", n), &n, |b, &n| {
            b.iter(|| {
                let mut x = black_box(s.x0);
                for k in K0..K0 + n {
                    s.plant
                        .step(k as f64 * H, H, &mut x, &s.tau_sat, &s.vc)
                        .unwrap();
                }
                x
            })
        });
    }
    g.finish();
}

fn bench_earth(c: &mut Criterion) {
    let s = setup();
    let truth = &s.plant.model;
    let nominal = VehicleModel::new(&VehicleParams::default().nominal(0.7)).unwrap();
    let x1 = s.x0.eta;
    let x2 = auvswarm::core::vehicle::kinematics::jacobian(&x1).unwrap() * s.x0.v;
    let mut g = c.benchmark_group("earth_frame");
    g.throughput(Throughput::Elements(1));
    g.bench_function("earth_f_plus_earth_g", |b| {
        b.iter(|| {
            let f = nominal.earth_f(black_box(&x1), black_box(&x2)).unwrap();
            let gm = nominal.earth_g(black_box(&x1)).unwrap();
            f + gm * black_box(s.tau_sat)
        })
    });
    g.bench_function("lumped_disturbance", |b| {
        let tau_act = s.plant.actuator_output(&s.tau_sat, K0 as f64 * H);
        b.iter(|| {
            lumped_disturbance(
                truth,
                &nominal,
                black_box(&s.x0),
                black_box(&s.tau_sat),
                black_box(&tau_act),
                black_box(&s.vc),
                &Vector6::zeros(),
            )
            .unwrap()
        })
    });
    g.finish();
}

criterion_group!(benches, bench_rk4, bench_earth);
criterion_main!(benches);
