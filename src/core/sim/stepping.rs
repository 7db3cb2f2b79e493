//! The sample's two stages: control of every follower in tree order, parents first (MODEL §5),
//! then plant and observer integrated together over the sample with n_sub RK4 sub-steps under
//! the held command (MODEL §7), shared among threads for large swarms (the followers do not
//! interact within a sample, so the result does not depend on it).

use std::ops::Range;

use rayon::prelude::*;

use super::{Failure, Follower, Simulation, TriggerFiring, follower_error};
use crate::core::control::FollowerSignals;
use crate::core::error::SimError;
use crate::core::formation::{LEADER, formation_error};
use crate::core::integrate::rk4_step;
use crate::core::math::{Vector3, Vector6};
use crate::core::observer::{EsoParams, EsoPowers, EsoState};
use crate::core::scenario::{
    IntegrationParams, IntegrationScheme, LostBehaviour, ObserverMethod, Scenario,
};
use crate::core::vehicle::PlantState;
use crate::core::vehicle::kinematics::{Attitude, Pose};

/// Plant and observer of one follower, integrated as one state so they share each stage's pose.
#[derive(Clone, Copy)]
struct OdeState {
    plant: PlantState,
    eso: EsoState,
}

impl std::ops::Add for OdeState {
    type Output = OdeState;
    #[inline]
    fn add(self, o: OdeState) -> OdeState {
        OdeState {
            plant: self.plant + o.plant,
            eso: self.eso + o.eso,
        }
    }
}

impl std::ops::Mul<f64> for OdeState {
    type Output = OdeState;
    #[inline]
    fn mul(self, k: f64) -> OdeState {
        OdeState {
            plant: self.plant * k,
            eso: self.eso * k,
        }
    }
}

impl Simulation {
    /// Control at sample time `t`: the held command of every follower.
    pub(super) fn control(&mut self, t: f64) -> Result<(), Failure> {
        let (eta_d, eta_d_dot, eta_d_ddot) = self.leader.evaluate(t);
        // Control in tree order, parents first (MODEL §5), then the vehicles out of formation.
        let leader = (eta_d, eta_d_dot, eta_d_ddot);
        // What each follower's control needs of its own state alone, on threads for a swarm:
        // its pose and, in formation, the nominal model's F and G there.
        let wide = crate::core::wide::available();
        each_follower(&mut self.followers, |f| {
            #[cfg(target_arch = "x86_64")]
            if wide {
                // SAFETY: the CPU has AVX2 (`core::wide::available`).
                unsafe { f.prepare_control_avx2() };
                return Ok(());
            }
            f.prepare_control();
            Ok(())
        })?;
        // Tree order is breadth first, so each level of the tree is a run of `order` whose
        // followers need only the levels above: a wide level is shared among threads, every
        // follower computing exactly what it would in the serial loop.
        let parallel = self.followers.len() >= PARALLEL_FOLLOWERS && !serial_control_forced();
        for level in 0..self.levels.len() {
            let members = self.levels[level].members.clone();
            if parallel && members.len() >= PARALLEL_LEVEL {
                let refs: Vec<ParentReference> = members
                    .clone()
                    .map(|oi| self.parent_reference(self.order[oi], t, &leader))
                    .collect();
                let by_index = &self.levels[level].by_index;
                let ts = self.ts;
                let mut outcomes: Vec<(usize, Result<(), Failure>)> =
                    pick_mut(&mut self.followers, by_index.iter().map(|&(i, _)| i))
                        .into_par_iter()
                        .zip(by_index.par_iter())
                        .map(|(f, &(_, pos))| (pos, control_follower(f, t, ts, &refs[pos])))
                        .collect();
                outcomes.sort_unstable_by_key(|&(pos, _)| pos);
                // In tree order, as the serial loop: each age is counted, and the first
                // failure is the one reported.
                for ((_, outcome), (oi, r)) in outcomes.into_iter().zip(members.zip(&refs)) {
                    if let Some(age) = r.age {
                        self.note_message_age(self.order[oi], age);
                    }
                    outcome?;
                }
            } else {
                for oi in members {
                    let i = self.order[oi];
                    let r = self.parent_reference(i, t, &leader);
                    if let Some(age) = r.age {
                        self.note_message_age(i, age);
                    }
                    control_follower(&mut self.followers[i], t, self.ts, &r)?;
                }
            }
        }
        let lost = self.scenario.reconfiguration.lost_behaviour;
        for f in self.followers.iter_mut().filter(|f| !f.active()) {
            if let Some(e) = f.pose_error.take() {
                return Err(follower_error(f.id, e));
            }
            f.triggered = [false; 6];
            f.z1 = None;
            f.diag = None;
            f.message_age = None;
            if lost == LostBehaviour::Drift {
                f.tau_cmd = Vector6::zeros();
            }
            f.tau_sat = f.plant.actuators.saturate(&f.tau_cmd);
        }
        self.fired.extend(
            self.followers
                .iter()
                .filter(|f| f.triggered.contains(&true))
                .map(|f| TriggerFiring {
                    vehicle: f.id,
                    channels: f.triggered,
                }),
        );
        Ok(())
    }

    /// What follower `i` is measured against at `t` (eq. 15-16): its parent's pose, rate,
    /// acceleration estimate and slot, or the virtual leader's `(eta_d, eta_d_dot,
    /// eta_d_ddot)` at the origin of the slot frame. Over the acoustic channel these come from
    /// the newest message received, whose age is the last value; on the ideal channel they
    /// are the parent's own, and the age is `None`.
    pub(super) fn parent_reference(
        &self,
        i: usize,
        t: f64,
        leader: &(Vector6, Vector6, Vector6),
    ) -> ParentReference {
        let parent_index = self.parent_index.get(i).copied().flatten();
        let parent = parent_index.map_or(LEADER, |pi| self.followers[pi].id);
        if let Some((eta, rate, accel, slot, age)) = self.received_parent(i, parent_index, t) {
            return ParentReference {
                parent,
                eta,
                rate,
                accel,
                slot,
                age: Some(age),
            };
        }
        let Some(pi) = parent_index else {
            return ParentReference {
                parent,
                eta: leader.0,
                rate: leader.1,
                accel: leader.2,
                slot: [0.0; 3],
                age: None,
            };
        };
        let p = &self.followers[pi];
        ParentReference {
            parent,
            eta: p.state.eta,
            rate: p.eso.x2_hat,
            accel: p.accel_est,
            slot: p.slot.unwrap_or([0.0; 3]),
            age: None,
        }
    }

    /// Plant and observer of every follower from `t` to `t + Ts` under the held commands and the
    /// current `vc` (m/s, NED) held over the sample.
    pub(super) fn integrate(&mut self, t: f64, vc: &Vector3) -> Result<(), Failure> {
        let vc = *vc;
        let n_sub = self.scenario.n_sub;
        let (h, eso_params) = (self.h, &self.eso_params);
        let (multirate, wide) = (self.multirate.as_ref(), crate::core::wide::available());
        each_follower(&mut self.followers, |f| {
            integrate_one(multirate, wide, f, t, h, n_sub, eso_params, &vc)
        })
    }
}

/// What a follower is controlled against (`Simulation::parent_reference`).
pub(super) struct ParentReference {
    /// The parent's id, `LEADER` for the virtual leader.
    pub parent: u32,
    /// Its pose `x1`, m and rad.
    pub eta: Vector6,
    /// Its earth-frame rate `x2`.
    pub rate: Vector6,
    /// Its acceleration estimate of this sample.
    pub accel: Vector6,
    /// Its slot in the formation frame, m.
    pub slot: [f64; 3],
    /// The age of the message it came in, s; `None` on the ideal channel.
    pub age: Option<f64>,
}

/// One level of the tree, kept with it (`Simulation::set_tree`).
pub(super) struct TreeLevel {
    /// Its positions in the tree order (breadth first: a level is a run of it).
    members: Range<usize>,
    /// `(follower index, position in the level)`, ascending by index: the order in which its
    /// followers are borrowed at once when the level is shared among threads.
    by_index: Vec<(usize, usize)>,
}

impl TreeLevel {
    /// The levels of a breadth-first `order` (follower indices), given each follower's parent.
    pub(super) fn of(order: &[usize], parent_index: &[Option<usize>]) -> Vec<TreeLevel> {
        let mut depth = vec![0usize; parent_index.len()];
        for &i in order {
            depth[i] = parent_index[i].map_or(0, |p| depth[p] + 1);
        }
        let mut start = 0;
        order
            .chunk_by(|&a, &b| depth[a] == depth[b])
            .map(|run| {
                let members = start..start + run.len();
                start = members.end;
                let mut by_index: Vec<(usize, usize)> =
                    run.iter().enumerate().map(|(pos, &i)| (i, pos)).collect();
                by_index.sort_unstable();
                TreeLevel { members, by_index }
            })
            .collect()
    }
}

/// Levels of the tree narrower than this are controlled serially even in a large swarm: a
/// fork-join costs about as much as ten followers' control (at 8, the ten-wide levels of a
/// 100-follower grid ran 10 % slower shared than serial).
const PARALLEL_LEVEL: usize = 16;

/// One follower's control at `t` against `r` (the loop body of `Simulation::control`).
#[inline(always)]
fn control_follower(f: &mut Follower, t: f64, ts: f64, r: &ParentReference) -> Result<(), Failure> {
    f.message_age = r.age;
    if let Some(e) = f.pose_error.take() {
        return Err(follower_error(f.id, e));
    }
    let slot = f.slot.unwrap_or([0.0; 3]);
    let z1 = formation_error(&f.state.eta, &slot, &r.eta, &r.slot);
    let z2 = f.eso.x2_hat - r.rate;
    let (f_hat, g) = (f.model_f, f.model_g);
    let signals = FollowerSignals {
        t,
        z1,
        z2,
        f: f_hat,
        g,
        dl_hat: f.eso.dl_hat,
        parent_accel: r.accel,
        a_id: 1.0,
    };
    let out = f
        .controller
        .compute(&signals, ts)
        .map_err(|e| follower_error(f.id, e))?;
    f.tau_cmd = out.tau_cmd;
    f.u = out.u;
    f.triggered = out.triggered;
    f.tau_sat = f.plant.actuators.saturate(&f.tau_cmd);
    f.accel_est = f_hat + g * f.tau_sat + f.eso.dl_hat;
    f.z1 = Some(z1);
    f.diag = Some(out.diag);
    Ok(())
}

/// True in tests that compare the serial control loop with the level-parallel one.
#[inline(always)]
fn serial_control_forced() -> bool {
    #[cfg(test)]
    if tests::SERIAL_CONTROL.load(std::sync::atomic::Ordering::Relaxed) {
        return true;
    }
    false
}

/// `followers[i]` for each of the ascending, distinct `indices`, mutably at once.
fn pick_mut(
    mut followers: &mut [Follower],
    indices: impl ExactSizeIterator<Item = usize>,
) -> Vec<&mut Follower> {
    let mut out = Vec::with_capacity(indices.len());
    let mut offset = 0;
    for i in indices {
        let (f, rest) = std::mem::take(&mut followers)[i - offset..]
            .split_first_mut()
            .expect("a follower index in range");
        out.push(f);
        followers = rest;
        offset = i + 1;
    }
    out
}

/// One follower over the sample under its scheme, by the AVX2 copy of the integration when
/// `wide` (the CPU has it), else by the SSE2 copy.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn integrate_one(
    multirate: Option<&Multirate>,
    wide: bool,
    f: &mut Follower,
    t: f64,
    h: f64,
    n_sub: u32,
    eso_params: &EsoParams,
    vc: &Vector3,
) -> Result<(), Failure> {
    #[cfg(target_arch = "x86_64")]
    if wide {
        // SAFETY: `wide` is only true when the CPU has AVX2 (`core::wide::available`).
        return unsafe {
            match multirate {
                Some(grid) => grid.integrate_avx2(f, t, eso_params, vc),
                None => integrate_follower_avx2(f, t, h, n_sub, eso_params, vc),
            }
        };
    }
    let _ = wide;
    match multirate {
        Some(grid) => grid.integrate(f, t, eso_params, vc),
        None => integrate_follower(f, t, h, n_sub, eso_params, vc),
    }
}

/// [`integrate_follower`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn integrate_follower_avx2(
    f: &mut Follower,
    t: f64,
    h: f64,
    n_sub: u32,
    eso_params: &EsoParams,
    vc: &Vector3,
) -> Result<(), Failure> {
    integrate_follower(f, t, h, n_sub, eso_params, vc)
}

/// `step` on every follower over one sample, shared among threads from [`PARALLEL_FOLLOWERS`]
/// on: followers do not interact over [t, t + Ts), so each integrates alone, bit for bit as in
/// the serial loop, and the first failure in scenario order is the one reported.
#[inline(always)]
pub(super) fn each_follower<F>(followers: &mut [Follower], step: F) -> Result<(), Failure>
where
    F: Fn(&mut Follower) -> Result<(), Failure> + Sync,
{
    if followers.len() < PARALLEL_FOLLOWERS {
        return followers.iter_mut().try_for_each(step);
    }
    let first_failure = followers
        .par_iter_mut()
        .enumerate()
        .filter_map(|(i, f)| step(f).err().map(|e| (i, e)))
        .min_by_key(|(i, _)| *i);
    match first_failure {
        Some((_, e)) => Err(e),
        None => Ok(()),
    }
}

/// `Err(Diverged)` naming the follower unless its new plant and observer states are finite.
#[inline]
fn check_finite(id: u32, plant: &PlantState, eso: &EsoState) -> Result<(), Failure> {
    if !plant.is_finite() {
        return Err(follower_error(
            id,
            SimError::Diverged("non-finite vehicle state".into()),
        ));
    }
    if !eso.is_finite() {
        return Err(follower_error(
            id,
            SimError::Diverged("non-finite observer state".into()),
        ));
    }
    Ok(())
}

/// From this many followers the plant and observer integration of a sample is shared among
/// threads (below it, the work of a sample is too small to pay for the hand-off).
pub const PARALLEL_FOLLOWERS: usize = 32;

/// One follower's plant and observer over [t, t + Ts): `n_sub` RK4 steps of `h`.
// Inlined into both loops: as a call the paper scenario ran 13 % slower (0.54 s against 0.47 s).
#[inline(always)]
fn integrate_follower(
    f: &mut Follower,
    t: f64,
    h: f64,
    n_sub: u32,
    eso_params: &EsoParams,
    vc: &Vector3,
) -> Result<(), Failure> {
    let vc = *vc;
    let mut y = OdeState {
        plant: f.state,
        eso: f.eso,
    };
    let (plant, nominal, tau_sat, eso_t0) = (&f.plant, &f.nominal, f.tau_sat, f.eso_t0);
    let m_inv_tau = nominal.mass_inv() * tau_sat;
    for j in 0..n_sub {
        let tj = t + j as f64 * h;
        rk4_step(
            |ts, y: &OdeState| {
                // The observer measures x1 = η, so plant and observer share the pose.
                let x1 = y.plant.eta;
                let pose = Pose::new(&x1)?;
                let plant = plant.derivative_at(ts, &pose, &y.plant, &tau_sat, &vc);
                let (f_hat, g_tau) = nominal.earth_f_and_g_tau(&pose, &y.eso.x2_hat, &m_inv_tau);
                let eso = eso_params.derivative(ts - eso_t0, &x1, &y.eso, &f_hat, &g_tau);
                Ok(OdeState { plant, eso })
            },
            tj,
            h,
            &mut y,
        )
        .map_err(|e| follower_error(f.id, e))?;
    }
    check_finite(f.id, &y.plant, &y.eso)?;
    f.state = y.plant;
    f.eso = y.eso;
    Ok(())
}

/// The multirate scheme's fixed grid: `plant_steps` RK4 steps of `H = Ts / plant_steps` for the
/// plant and, nested in each, `m = n_sub / plant_steps` RK4 steps of `h = Ts / n_sub` for the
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

    /// [`Multirate::integrate`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn integrate_avx2(
        &self,
        f: &mut Follower,
        t: f64,
        eso_params: &EsoParams,
        vc: &Vector3,
    ) -> Result<(), Failure> {
        self.integrate(f, t, eso_params, vc)
    }

    /// One follower's plant and observer over [t, t + Ts).
    #[inline(always)]
    fn integrate(
        &self,
        f: &mut Follower,
        t: f64,
        eso_params: &EsoParams,
        vc: &Vector3,
    ) -> Result<(), Failure> {
        let (plant, nominal, tau_sat, eso_t0) = (&f.plant, &f.nominal, f.tau_sat, f.eso_t0);
        let m_inv_tau = nominal.mass_inv() * tau_sat;
        let mut x = f.state;
        let mut eso = f.eso;
        let id = f.id;
        let err = |e: SimError| follower_error(id, e);
        let mut pose0 = f.pose;
        for p in 0..self.plant_steps {
            let tp = t + p as f64 * self.big_h;
            let x0 = x;
            // Every pose of the step from the step's first one by angle addition (no libm
            // call; a fresh one when an angle moved more than the series takes).
            let hh = 0.5 * self.big_h;
            let k1 = plant.derivative_at(tp, &pose0, &x0, &tau_sat, vc);
            let y = x0 + k1 * hh;
            let k2 = plant.derivative_at(
                tp + hh,
                &pose_near(&pose0, &x0.eta, &y.eta).map_err(err)?,
                &y,
                &tau_sat,
                vc,
            );
            let y = x0 + k2 * hh;
            let k3 = plant.derivative_at(
                tp + hh,
                &pose_near(&pose0, &x0.eta, &y.eta).map_err(err)?,
                &y,
                &tau_sat,
                vc,
            );
            let y = x0 + k3 * self.big_h;
            let k4 = plant.derivative_at(
                tp + self.big_h,
                &pose_near(&pose0, &x0.eta, &y.eta).map_err(err)?,
                &y,
                &tau_sat,
                vc,
            );
            x = x0 + (k1 + (k2 + k3) * 2.0 + k4) * (self.big_h / 6.0);
            let pose1 = pose_near(&pose0, &x0.eta, &x.eta).map_err(err)?;
            let eta_dot0 = k1.eta;
            let eta_dot1 = eta_rate(&pose1, &x.v);
            let at = |k: usize| hermite(&self.weights[k], &x0.eta, &eta_dot0, &x.eta, &eta_dot1);
            for j in 0..self.m {
                let tj = t + (p * self.m + j) as f64 * self.h;
                let k0 = 2 * j as usize;
                let (x1_start, pose_start) = if j == 0 {
                    (x0.eta, pose0)
                } else {
                    let e = at(k0);
                    (e, pose_near(&pose0, &x0.eta, &e).map_err(err)?)
                };
                let (f_hat, g_tau) =
                    nominal.earth_f_and_g_tau(&pose_start, &eso.x2_hat, &m_inv_tau);
                let model = f_hat + g_tau;
                let (x1_mid, x1_end) =
                    (at(k0 + 1), if j + 1 == self.m { x.eta } else { at(k0 + 2) });
                let tl = tj - eso_t0;
                let (h, hh) = (self.h, 0.5 * self.h);
                let e0 = eso;
                let d1 = eso_params.derivative_fixed(&self.powers, tl, &x1_start, &e0, &model);
                let d2 = eso_params.derivative_fixed(
                    &self.powers,
                    tl + hh,
                    &x1_mid,
                    &(e0 + d1 * hh),
                    &model,
                );
                eso = match self.observer_method {
                    ObserverMethod::Rk4 => {
                        let d3 = eso_params.derivative_fixed(
                            &self.powers,
                            tl + hh,
                            &x1_mid,
                            &(e0 + d2 * hh),
                            &model,
                        );
                        let d4 = eso_params.derivative_fixed(
                            &self.powers,
                            tl + h,
                            &x1_end,
                            &(e0 + d3 * h),
                            &model,
                        );
                        e0 + (d1 + (d2 + d3) * 2.0 + d4) * (h / 6.0)
                    }
                    ObserverMethod::Rk3 => {
                        // Kutta (1901): k3 at t + h from y - h k1 + 2h k2.
                        let y3 = e0 + d1 * (-h) + d2 * (2.0 * h);
                        let d3 =
                            eso_params.derivative_fixed(&self.powers, tl + h, &x1_end, &y3, &model);
                        e0 + (d1 + d2 * 4.0 + d3) * (h / 6.0)
                    }
                };
            }
            pose0 = pose1;
        }
        check_finite(id, &x, &eso)?;
        f.state = x;
        f.eso = eso;
        Ok(())
    }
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

/// The cubic Hermite interpolant of a plant step at weights `w` (`Multirate::weights`).
#[inline(always)]
fn hermite(
    w: &[f64; 4],
    eta0: &Vector6,
    rate0: &Vector6,
    eta1: &Vector6,
    rate1: &Vector6,
) -> Vector6 {
    eta0 * w[0] + rate0 * w[1] + eta1 * w[2] + rate1 * w[3]
}

/// `η̇ = J(η) v = [R v_lin; T ω]` at a computed pose.
#[inline(always)]
fn eta_rate(pose: &Pose, v: &Vector6) -> Vector6 {
    let lin = pose.r * Vector3::new(v[0], v[1], v[2]);
    let ang = pose.t * Vector3::new(v[3], v[4], v[5]);
    Vector6::new(lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::*;
    use crate::core::scenario;
    use std::sync::atomic::{AtomicBool, Ordering};

    /// Set, control runs its serial loop whatever the swarm (tests only: both ways give the
    /// same bits, so other tests running meanwhile are not affected).
    pub(super) static SERIAL_CONTROL: AtomicBool = AtomicBool::new(false);

    /// Control shared among threads level by level gives the serial loop's bits, for a swarm
    /// whose tree has levels wide enough to be shared, over the acoustic channel too.
    #[test]
    fn level_parallel_control_gives_the_serial_bits() {
        let run = |s: &scenario::Scenario, serial: bool| {
            SERIAL_CONTROL.store(serial, Ordering::Relaxed);
            let mut sim = Simulation::new(s.clone(), None).expect("the swarm validates");
            let widest = (sim.levels.iter())
                .map(|l| l.members.len())
                .max()
                .unwrap_or(0);
            assert!(widest >= PARALLEL_LEVEL, "widest level {widest}");
            sim.run_to_end();
            SERIAL_CONTROL.store(false, Ordering::Relaxed);
            assert_ne!(sim.summary().outcome.verdict(), "failed");
            (
                serde_json::to_string(sim.telemetry()).unwrap(),
                serde_json::to_string(&sim.summary().followers).unwrap(),
            )
        };
        let swarm = |n| {
            let mut s = scenario::swarm(n);
            s.duration_s = 0.5;
            s.integration.scheme = IntegrationScheme::Multirate;
            s.integration.observer_method = ObserverMethod::Rk3;
            s
        };
        // A 16 by 16 grid: Prim's tree has levels up to 16 wide.
        let s = swarm(256);
        assert_eq!(run(&s, true), run(&s, false));
        // The acoustic channel takes up to 100 followers; all of them children of the leader
        // make one level of 100.
        let mut s = swarm(100);
        let acoustic: scenario::Scenario =
            serde_json::from_str(include_str!("../../../api/scenarios/paper-acoustic.json"))
                .expect("the acoustic scenario parses");
        s.comms = acoustic.comms;
        let parents: serde_json::Map<String, serde_json::Value> =
            (1..=100).map(|id| (id.to_string(), 0.into())).collect();
        s.tree =
            serde_json::from_value(serde_json::json!({"kind": "explicit", "parents": parents}))
                .expect("an explicit tree");
        assert_eq!(run(&s, true), run(&s, false));
    }

    /// Both copies of the integration give the same bits, under every scheme, on the paper's
    /// followers forming up and across the observer's switching time (1 s).
    #[test]
    fn the_avx2_copy_gives_the_sse2_bits() {
        if !crate::core::wide::available() {
            return;
        }
        let schemes = [
            IntegrationParams::default(),
            IntegrationParams {
                scheme: IntegrationScheme::Multirate,
                ..IntegrationParams::default()
            },
            IntegrationParams {
                scheme: IntegrationScheme::Multirate,
                observer_method: ObserverMethod::Rk3,
                ..IntegrationParams::default()
            },
        ];
        for integration in schemes {
            let mut s = scenario::paper();
            s.duration_s = 2.5;
            s.integration = integration;
            let mut sim = Simulation::new(s, None).expect("the paper scenario validates");
            let vc = Vector3::new(0.3, -0.2, 0.05);
            let mut compared = 0;
            while !sim.is_done() {
                let t = sim.time();
                let (h, n_sub, eso) = (sim.h, sim.scenario.n_sub, sim.eso_params.clone());
                let grid = sim.multirate.as_ref();
                for f in sim.followers.iter_mut() {
                    let (x, e) = (f.state, f.eso);
                    assert!(integrate_one(grid, false, f, t, h, n_sub, &eso, &vc).is_ok());
                    let narrow = (f.state, f.eso);
                    (f.state, f.eso) = (x, e);
                    assert!(integrate_one(grid, true, f, t, h, n_sub, &eso, &vc).is_ok());
                    let bits = |v: &Vector6| v.map(f64::to_bits);
                    for (a, b) in [
                        (narrow.0.eta, f.state.eta),
                        (narrow.0.v, f.state.v),
                        (narrow.1.x1_hat, f.eso.x1_hat),
                        (narrow.1.x2_hat, f.eso.x2_hat),
                        (narrow.1.dl_hat, f.eso.dl_hat),
                    ] {
                        assert_eq!(bits(&a), bits(&b), "t = {t}");
                    }
                    (f.state, f.eso) = (x, e);
                    compared += 1;
                }
                sim.step();
            }
            assert_eq!(compared, 5 * 250);
        }
    }
}
