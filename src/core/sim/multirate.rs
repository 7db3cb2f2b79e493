//! The multirate integration of a sample (`docs/integration.md`): each plant takes RK4 steps of
//! `H`, and the observers, nested in them, steps of `h` against the interpolated plant pose.
//! Followers are integrated in groups of up to [`LANE_OBSERVERS`], their observers side by side
//! in [`EsoLanes`] (one lane per follower and axis), so that a group's fractional powers fill
//! every vector lane; each lane executes the operations of one follower integrated alone, so
//! the result is the same bits whatever the group.

use super::{Failure, Follower, follower_error};
use crate::core::error::SimError;
use crate::core::math::{Vector3, Vector6};
use crate::core::observer::{EsoLanes, EsoParams, EsoPowers, LANE_OBSERVERS, LANES};
use crate::core::scenario::{IntegrationParams, IntegrationScheme, ObserverMethod, Scenario};
use crate::core::vehicle::PlantState;
use crate::core::vehicle::kinematics::{Attitude, Pose};

use super::stepping::check_finite;

/// The multirate scheme's fixed grid: `plant_steps` RK4 steps of `H = Ts / plant_steps` for the
/// plant and, nested in each, `m = n_sub / plant_steps` steps of `h = Ts / n_sub` for the
/// observer, which measures the plant pose through the cubic Hermite interpolant of the plant
/// step (pose and rate at both ends; third order, like RK4's own dense output).
pub(super) struct Multirate {
    plant_steps: u32,
    observer_method: ObserverMethod,
    m: u32,
    big_h: f64,
    h: f64,
    /// The observer's exponents, prepared once.
    powers: EsoPowers,
    /// Hermite weights `(h00, H·h10, h01, H·h11)` at `θ = k / (2m)`, k = 0..=2m: every
    /// observer stage time of a plant step.
    weights: Vec<[f64; 4]>,
}

/// One follower's plant step: where it starts and ends, for the observer's interpolant.
#[derive(Clone, Copy)]
struct PlantStep {
    x0: PlantState,
    pose0: Pose,
    eta_dot0: Vector6,
    x: PlantState,
    pose1: Pose,
    eta_dot1: Vector6,
}

impl Multirate {
    /// The grid of a scenario's multirate integration, or `None` for the coupled scheme.
    pub(super) fn of(scenario: &Scenario) -> Option<Multirate> {
        (scenario.integration.scheme == IntegrationScheme::Multirate).then(|| {
            Multirate::new(
                scenario.ts_s,
                scenario.n_sub,
                &scenario.integration,
                &scenario.observer,
            )
        })
    }

    fn new(ts: f64, n_sub: u32, integration: &IntegrationParams, eso: &EsoParams) -> Multirate {
        let plant_steps = integration.plant_steps;
        let m = n_sub / plant_steps;
        let big_h = ts / plant_steps as f64;
        let weights = (0..=2 * m)
            .map(|k| {
                let th = k as f64 / (2 * m) as f64;
                let (th2, th3) = (th * th, th * th * th);
                [
                    2.0 * th3 - 3.0 * th2 + 1.0,
                    big_h * (th3 - 2.0 * th2 + th),
                    -2.0 * th3 + 3.0 * th2,
                    big_h * (th3 - th2),
                ]
            })
            .collect();
        Multirate {
            plant_steps,
            observer_method: integration.observer_method,
            powers: eso.powers(),
            m,
            big_h,
            h: ts / n_sub as f64,
            weights,
        }
    }

    /// A group of followers over the sample ([`Multirate::integrate`]), by its AVX2 copy when
    /// `wide` (the CPU has it), else by the SSE2 copy.
    #[inline(always)]
    pub(super) fn integrate_group(
        &self,
        wide: bool,
        group: &mut [Follower],
        t: f64,
        eso_params: &EsoParams,
        vc: &Vector3,
        keep_after_failure: bool,
    ) -> Result<(), Failure> {
        #[cfg(target_arch = "x86_64")]
        if wide {
            // SAFETY: `wide` is only true when the CPU has AVX2 (`core::wide::available`).
            return unsafe { self.integrate_avx2(group, t, eso_params, vc, keep_after_failure) };
        }
        let _ = wide;
        self.integrate(group, t, eso_params, vc, keep_after_failure)
    }

    /// [`Multirate::integrate`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn integrate_avx2(
        &self,
        group: &mut [Follower],
        t: f64,
        eso_params: &EsoParams,
        vc: &Vector3,
        keep_after_failure: bool,
    ) -> Result<(), Failure> {
        self.integrate(group, t, eso_params, vc, keep_after_failure)
    }

    /// The plants and observers of a group of at most [`LANE_OBSERVERS`] followers over
    /// [t, t + Ts). The first failure in the group's order is returned; the followers before it
    /// take their new states, and those after it too when `keep_after_failure` (as when each
    /// follower is integrated on its own thread), else they keep their old ones (as when the
    /// loop stops at the failure).
    #[inline(always)]
    fn integrate(
        &self,
        group: &mut [Follower],
        t: f64,
        eso_params: &EsoParams,
        vc: &Vector3,
        keep_after_failure: bool,
    ) -> Result<(), Failure> {
        let g = group.len();
        assert!(
            (1..=LANE_OBSERVERS).contains(&g),
            "a group of {g} followers"
        );
        // Lanes computed: whole groups of eight, for the powers.
        let lanes_used = (6 * g).div_ceil(8) * 8;
        let mut failed: [Option<Failure>; LANE_OBSERVERS] = Default::default();
        let m_inv_tau: [Vector6; LANE_OBSERVERS] = std::array::from_fn(|i| {
            group
                .get(i)
                .map_or(Vector6::zeros(), |f| f.nominal.mass_inv() * f.tau_sat)
        });
        let mut eso = EsoLanes::zeros();
        for (i, f) in group.iter().enumerate() {
            eso.set(i, &f.eso);
        }
        let mut steps: [Option<PlantStep>; LANE_OBSERVERS] = [None; LANE_OBSERVERS];
        let mut pose0: [Pose; LANE_OBSERVERS] = std::array::from_fn(|i| group[i.min(g - 1)].pose);
        let mut x: [PlantState; LANE_OBSERVERS] =
            std::array::from_fn(|i| group[i.min(g - 1)].state);
        let mut x1 = [[0.0; LANES]; 3];
        let mut model = [0.0; LANES];
        let mut t_local = [0.0; LANE_OBSERVERS];
        let mut work = StepWork {
            d: [EsoLanes::zeros(); 4],
            y: EsoLanes::zeros(),
        };
        for p in 0..self.plant_steps {
            let tp = t + p as f64 * self.big_h;
            for (i, f) in group.iter().enumerate() {
                steps[i] = None;
                if failed[i].is_none() {
                    match self.plant_step(f, tp, &pose0[i], &x[i], vc) {
                        Ok(s) => steps[i] = Some(s),
                        Err(e) => failed[i] = Some(follower_error(f.id, e)),
                    }
                }
            }
            // The interpolant's ends in lanes, so that the stage poses of the whole group come
            // from one pass per stage time (lane `6 i + k`, as in `EsoLanes`).
            let mut ends = HermiteEnds::zeros();
            for (i, s) in steps.iter().enumerate().take(g) {
                if let Some(s) = s {
                    ends.set(i, s);
                }
            }
            let n = 6 * g;
            // The pose at observer step j's start is the one at the previous step's end.
            x1[2][..n].copy_from_slice(&ends.eta0[..n]);
            for j in 0..self.m {
                let tj = t + (p * self.m + j) as f64 * self.h;
                let k0 = 2 * j as usize;
                let [start, mid, end] = &mut x1;
                start[..n].copy_from_slice(&end[..n]);
                ends.at(&self.weights[k0 + 1], n, mid);
                if j + 1 == self.m {
                    end[..n].copy_from_slice(&ends.eta1[..n]);
                } else {
                    ends.at(&self.weights[k0 + 2], n, end);
                }
                for (i, f) in group.iter().enumerate() {
                    let lanes = 6 * i..6 * i + 6;
                    t_local[i] = tj - f.eso_t0;
                    // A match, not `Option::map`: a closure defined here belongs to `integrate`,
                    // which has no target feature of its own, so it would be compiled as baseline
                    // code and called from the AVX2 copy unless inlined.
                    let inputs = match &steps[i] {
                        Some(s) => {
                            let x1_start = Vector6::from_column_slice(&x1[0][lanes.clone()]);
                            Some(self.observer_model(
                                s,
                                j,
                                &x1_start,
                                &eso.x2_hat(i),
                                &m_inv_tau[i],
                                f,
                            ))
                        }
                        None => None,
                    };
                    match inputs {
                        Some(Ok(mdl)) => {
                            model[lanes].copy_from_slice(mdl.as_slice());
                            continue;
                        }
                        Some(Err(e)) => {
                            failed[i] = Some(follower_error(f.id, e));
                            steps[i] = None;
                        }
                        None => {}
                    }
                    // A failed follower's lanes measure their own estimate: zero error keeps
                    // them finite and the group's powers on their vector path.
                    for stage in x1.iter_mut() {
                        stage[lanes.clone()].copy_from_slice(&eso.x1_hat[lanes.clone()]);
                    }
                }
                self.observer_step(
                    eso_params, g, lanes_used, &t_local, &x1, &model, &mut eso, &mut work,
                );
            }
            for i in 0..g {
                if let Some(s) = &steps[i] {
                    pose0[i] = s.pose1;
                    x[i] = s.x;
                }
            }
        }
        for (i, f) in group.iter().enumerate() {
            if failed[i].is_none()
                && let Err(e) = check_finite(f.id, &x[i], &eso.get(i))
            {
                failed[i] = Some(e);
            }
        }
        let first_failure = failed.iter().position(Option::is_some);
        for (i, f) in group.iter_mut().enumerate() {
            let before_it = first_failure.is_none_or(|k| i < k);
            if failed[i].is_none() && (before_it || keep_after_failure) {
                f.state = x[i];
                f.eso = eso.get(i);
            }
        }
        match first_failure {
            Some(k) => Err(failed[k].take().expect("a failure at its index")),
            None => Ok(()),
        }
    }

    /// One RK4 step of `H` of a follower's plant from `x0` at `tp` (`pose0` its pose).
    #[inline(always)]
    fn plant_step(
        &self,
        f: &Follower,
        tp: f64,
        pose0: &Pose,
        x0: &PlantState,
        vc: &Vector3,
    ) -> Result<PlantStep, SimError> {
        let (plant, tau_sat, x0) = (&f.plant, &f.tau_sat, *x0);
        // Every pose of the step from the step's first one by angle addition (no libm call; a
        // fresh one when an angle moved more than the series takes).
        let hh = 0.5 * self.big_h;
        let k1 = plant.derivative_at(tp, pose0, &x0, tau_sat, vc);
        let y = x0 + k1 * hh;
        let k2 = plant.derivative_at(
            tp + hh,
            &pose_near(pose0, &x0.eta, &y.eta)?,
            &y,
            tau_sat,
            vc,
        );
        let y = x0 + k2 * hh;
        let k3 = plant.derivative_at(
            tp + hh,
            &pose_near(pose0, &x0.eta, &y.eta)?,
            &y,
            tau_sat,
            vc,
        );
        let y = x0 + k3 * self.big_h;
        let k4 = plant.derivative_at(
            tp + self.big_h,
            &pose_near(pose0, &x0.eta, &y.eta)?,
            &y,
            tau_sat,
            vc,
        );
        let x = x0 + (k1 + (k2 + k3) * 2.0 + k4) * (self.big_h / 6.0);
        let pose1 = pose_near(pose0, &x0.eta, &x.eta)?;
        Ok(PlantStep {
            x0,
            pose0: *pose0,
            eta_dot0: k1.eta,
            x,
            pose1,
            eta_dot1: eta_rate(&pose1, &x.v),
        })
    }

    /// The model term `F(x1, x2_hat) + G(x1) sat(τ)` that observer step `j` of a plant step
    /// holds, from the pose at its start (`x1_start`, the interpolant there).
    #[inline(always)]
    fn observer_model(
        &self,
        s: &PlantStep,
        j: u32,
        x1_start: &Vector6,
        x2_hat: &Vector6,
        m_inv_tau: &Vector6,
        f: &Follower,
    ) -> Result<Vector6, SimError> {
        let pose_start = if j == 0 {
            s.pose0
        } else {
            pose_near(&s.pose0, &s.x0.eta, x1_start)?
        };
        let (f_hat, g_tau) = f.nominal.earth_f_and_g_tau(&pose_start, x2_hat, m_inv_tau);
        Ok(f_hat + g_tau)
    }

    /// One observer step of `h` of the group's observers from `eso`, in place: `x1` holds the
    /// measured pose at the step's start, middle and end.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn observer_step(
        &self,
        eso_params: &EsoParams,
        g: usize,
        lanes_used: usize,
        t_local: &[f64; LANE_OBSERVERS],
        x1: &[[f64; LANES]; 3],
        model: &[f64; LANES],
        eso: &mut EsoLanes,
        work: &mut StepWork,
    ) {
        let (h, hh) = (self.h, 0.5 * self.h);
        let shifted =
            |dt: f64| -> [f64; LANE_OBSERVERS] { std::array::from_fn(|i| t_local[i] + dt) };
        let derivative =
            |tl: &[f64; LANE_OBSERVERS], x1: &[f64; LANES], y: &EsoLanes, d: &mut EsoLanes| {
                eso_params.derivative_lanes(&self.powers, g, lanes_used, tl, x1, y, model, d)
            };
        let t_mid = shifted(hh);
        let StepWork { d, y } = work;
        let [d1, d2, d3, d4] = d;
        derivative(t_local, &x1[0], eso, d1);
        eso.plus_scaled(d1, hh, lanes_used, y);
        derivative(&t_mid, &x1[1], y, d2);
        match self.observer_method {
            ObserverMethod::Rk4 => {
                eso.plus_scaled(d2, hh, lanes_used, y);
                derivative(&t_mid, &x1[1], y, d3);
                eso.plus_scaled(d3, h, lanes_used, y);
                derivative(&shifted(h), &x1[2], y, d4);
                eso.add_rk4_end([d1, d2, d3, d4], h, lanes_used);
            }
            ObserverMethod::Rk3 => {
                // Kutta (1901): k3 at t + h from y - h k1 + 2h k2.
                eso.plus_scaled(d1, -h, lanes_used, y);
                y.add_scaled(d2, 2.0 * h, lanes_used);
                derivative(&shifted(h), &x1[2], y, d3);
                eso.add_rk3_end([d1, d2, d3], h, lanes_used);
            }
        }
    }
}

/// The stage derivatives and stage state of an observer step, reused from step to step.
struct StepWork {
    d: [EsoLanes; 4],
    y: EsoLanes,
}

/// The pose of `eta` from `base`'s pose by angle addition, or afresh when an angle moved more
/// than the series takes.
#[inline(always)]
fn pose_near(base_pose: &Pose, base: &Vector6, eta: &Vector6) -> Result<Pose, SimError> {
    let att = base_pose
        .attitude
        .advanced(base, eta)
        .unwrap_or_else(|| Attitude::new(eta));
    Pose::of(att)
}

/// The ends of a group's plant steps, lane `6 i + k` axis `k` of follower `i`: the cubic
/// Hermite interpolant's data.
struct HermiteEnds {
    eta0: [f64; LANES],
    rate0: [f64; LANES],
    eta1: [f64; LANES],
    rate1: [f64; LANES],
}

impl HermiteEnds {
    fn zeros() -> HermiteEnds {
        HermiteEnds {
            eta0: [0.0; LANES],
            rate0: [0.0; LANES],
            eta1: [0.0; LANES],
            rate1: [0.0; LANES],
        }
    }

    /// Follower `i`'s plant step into its lanes.
    #[inline(always)]
    fn set(&mut self, i: usize, s: &PlantStep) {
        for k in 0..6 {
            self.eta0[6 * i + k] = s.x0.eta[k];
            self.rate0[6 * i + k] = s.eta_dot0[k];
            self.eta1[6 * i + k] = s.x.eta[k];
            self.rate1[6 * i + k] = s.eta_dot1[k];
        }
    }

    /// The interpolant at weights `w` (`Multirate::weights`) in the first `n` lanes of `out`.
    #[inline(always)]
    fn at(&self, w: &[f64; 4], n: usize, out: &mut [f64; LANES]) {
        let n = n.min(LANES);
        let ends = self.eta0[..n]
            .iter()
            .zip(&self.rate0[..n])
            .zip(&self.eta1[..n])
            .zip(&self.rate1[..n]);
        for (o, (((e0, r0), e1), r1)) in out[..n].iter_mut().zip(ends) {
            *o = e0 * w[0] + r0 * w[1] + e1 * w[2] + r1 * w[3];
        }
    }
}

/// `η̇ = J(η) v = [R v_lin; T ω]` at a computed pose.
#[inline(always)]
fn eta_rate(pose: &Pose, v: &Vector6) -> Vector6 {
    let lin = pose.r * Vector3::new(v[0], v[1], v[2]);
    let ang = pose.t * Vector3::new(v[3], v[4], v[5]);
    Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}
