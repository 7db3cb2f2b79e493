//! DESIGN convention 2 and issue 3 item 6: no heap allocation inside a step. A counting global
//! allocator watches this thread while the plant, actuators, current, external force and the
//! earth-frame terms run for many steps.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use auvswarm::core::math::{Vector3, Vector6};
use auvswarm::core::rng::{CURRENT_STREAM, stream};
use auvswarm::core::vehicle::{
    ActuatorFault, Current, CurrentParams, ExternalForce, Plant, PlantState, VehicleModel,
    VehicleParams, lumped_disturbance,
};

struct Counting;

thread_local! {
    static WATCH: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards every call to the system allocator unchanged; only counts on this thread.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // `try_with` because the thread-locals may already be gone while a thread shuts down.
        let _ = WATCH.try_with(|w| {
            if w.get() {
                let _ = COUNT.try_with(|c| c.set(c.get() + 1));
            }
        });
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn a_plant_step_allocates_nothing() {
    let mut plant = Plant::new(VehicleModel::new(&VehicleParams::default()).unwrap());
    plant.actuators.fault = Some(ActuatorFault {
        onset_s: 0.05,
        severity: [1.0, 2.0, 1.0, 1.0, 1.0, 1.0],
        health: [0.5; 6],
        bias: [4.0; 6],
    });
    plant.external = Some(ExternalForce {
        amplitude: [5.0, 0.0, 0.0, 0.0, 0.0, 1.0],
        omega: [1.0; 6],
        ..ExternalForce::default()
    });
    let nominal = VehicleModel::new(&VehicleParams::default().nominal(0.7)).unwrap();
    let mut current = Current::new(&CurrentParams::default());
    let mut rng = stream(5, CURRENT_STREAM);
    let mut x = PlantState::new(
        Vector6::new(0.0, 0.0, 0.0, 0.1, 0.1, 0.1),
        Vector6::repeat(0.1),
    );
    let tau_sat = plant
        .actuators
        .saturate(&Vector6::new(500.0, 20.0, 0.0, 0.0, 0.0, 3.0));
    let h = 0.001;
    let mut sink = 0.0;

    WATCH.with(|w| w.set(true));
    for sample in 0..100u64 {
        let vc: Vector3 = current.velocity_ned();
        for sub in 0..10u64 {
            let k = sample * 10 + sub;
            plant.step(k as f64 * h, h, &mut x, &tau_sat, &vc).unwrap();
        }
        let t = sample as f64 * 0.01;
        let tau_act = plant.actuator_output(&tau_sat, t);
        let f = nominal.earth_f(&x.eta, &x.v).unwrap();
        let g = nominal.earth_g(&x.eta).unwrap();
        let dl = lumped_disturbance(
            &plant.model,
            &nominal,
            &x,
            &tau_sat,
            &tau_act,
            &vc,
            &Vector6::zeros(),
        )
        .unwrap();
        sink += f[0] + g[(0, 0)] + dl[0];
        current.step(&mut rng, 0.01);
    }
    WATCH.with(|w| w.set(false));

    assert!(sink.is_finite() && x.is_finite());
    assert_eq!(
        COUNT.with(|c| c.get()),
        0,
        "heap allocations inside the step loop"
    );
}
