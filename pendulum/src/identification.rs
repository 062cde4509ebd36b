//! Online identification of the prediction model's parameters (`parameter_estimation`,
//! `docs/estimator.md` §6).
//!
//! The equations of motion (`docs/model.md` §2) are linear in seven lumped parameters,
//! `theta = (I1 + m2 l1^2, I2, m2 r2, m1 r1 + m2 l1, Ir, b1, b2)`, with `m1`, `m2`, `l1`, `gr`
//! and `g` known. In momentum form, with `h = M(q) dq` and the joint torques `tau`,
//!
//! `dh/dt = tau + G(q) - F(dq) + (dM/dt - C) dq`,
//!
//! both `h = W1(x) theta` and the right-hand side `tau + W2(x) theta` are linear in `theta`,
//! so no acceleration is needed: over one step, `(W1_k - W1_{k-1}) / dt - (W2_k + W2_{k-1}) / 2`
//! times `theta` is the torque applied over the step (trapezoid rule; exact to the plant's
//! integration error). A first-order low-pass of both sides tames measurement noise, and
//! recursive least squares from the nominal parameters, leaving out samples with outlying
//! residuals (torque pulses the model does not have), gives the estimate. It maps back to the model's
//! parameters with the masses and lengths kept: `I2`, `r2 = (m2 r2) / m2`,
//! `I1 = (I1 + m2 l1^2) - m2 l1^2`, `r1 = (m1 r1 + m2 l1 - m2 l1) / m1`, `Ir`, `b1`, `b2`, each
//! kept within [`RELATIVE_RANGE`] of the nominal value (the physical ones) or its own range.

use crate::options::NX;
use generated::{PendulumParams, NP};
use mpc_runtime::Real;

/// Number of lumped parameters.
pub const LUMPED: usize = 7;

/// Corner frequency of the low-pass on both sides of the regression, 1/s.
pub const FILTER_RATE: f64 = 20.0;

/// Standard deviation of the regression's torque error, N m: what the model does not have
/// (torque noise and pulses, friction) as the regression sees it. Measured on the robustness
/// benchmark (`docs/estimator.md` §6): 0.05 let the torque noise and response criteria fall
/// to 38 % and 57 %; 0.5 keeps them.
pub const TORQUE_ERROR: f64 = 0.5;

/// Samples whose residual is beyond this many predicted standard deviations are left out (a
/// torque pulse, a collision: not the parameters). Clipping them to the bound instead (Huber)
/// let the robustness benchmark's perturbations pass 6 of 10 quick-grid runs, against 10 of 10
/// (`docs/estimator.md` §6).
pub const OUTLIER_BOUND: f64 = 3.0;

/// Prior standard deviation of the four inertial parameters, relative to the nominal value.
pub const INERTIAL_PRIOR: f64 = 0.3;

/// Prior standard deviation of the motor inertia `Ir`, kg m^2 (the robustness sweep's
/// largest value, `docs/protocols.md` §4).
pub const MOTOR_INERTIA_PRIOR: f64 = 1e-4;

/// Prior standard deviation of the viscous damping, N m s (the robustness sweep's largest
/// magnitude).
pub const DAMPING_PRIOR: f64 = 0.1;

/// The mapped inertias and centre-of-mass distances stay within this factor range of nominal.
pub const RELATIVE_RANGE: (f64, f64) = (0.5, 1.5);

/// The estimated damping stays within `+-` this, N m s.
pub const DAMPING_RANGE: f64 = 0.2;

/// The estimated motor inertia stays within `[0, MOTOR_INERTIA_RANGE]`, kg m^2.
pub const MOTOR_INERTIA_RANGE: f64 = 5e-4;

/// Recursive least squares on the lumped parameters (see the module docs).
#[derive(Clone, Copy, Debug)]
pub struct ParameterEstimator<T> {
    nominal: [T; NP],
    theta: [T; LUMPED],
    covariance: [[T; LUMPED]; LUMPED],
    /// The last sample and the step into it.
    last: Option<Sample<T>>,
    /// The filtered regression rows and torques.
    rows: [[T; LUMPED]; 2],
    torque: [T; 2],
}

/// A sample of the angles, with the step that led to it when known.
#[derive(Clone, Copy, Debug)]
struct Sample<T> {
    q: [T; 2],
    step: Option<Step<T>>,
}

/// One step between samples: mean velocity, mean torque, length.
#[derive(Clone, Copy, Debug)]
struct Step<T> {
    v: [T; 2],
    tau: [T; 2],
    dt: T,
}

/// `W1` (momentum) and `W2` (right-hand side) at one state, two rows each.
#[derive(Clone, Copy, Debug)]
struct Regressors<T> {
    momentum: [[T; LUMPED]; 2],
    force: [[T; LUMPED]; 2],
}

impl<T: Real> ParameterEstimator<T> {
    /// The estimator at the model's parameters `nominal` (`generated::PendulumParams` order),
    /// their prior uncertainty as the constants above say.
    pub fn new(nominal: &[T; NP]) -> Self {
        let theta = lumped(nominal);
        let mut covariance = [[T::ZERO; LUMPED]; LUMPED];
        for (i, row) in covariance.iter_mut().enumerate() {
            let sd = match i {
                0..=3 => T::lit(INERTIAL_PRIOR) * theta[i],
                4 => T::lit(MOTOR_INERTIA_PRIOR),
                _ => T::lit(DAMPING_PRIOR),
            };
            row[i] = sd * sd;
        }
        Self {
            nominal: *nominal,
            theta,
            covariance,
            last: None,
            rows: [[T::ZERO; LUMPED]; 2],
            torque: [T::ZERO; 2],
        }
    }

    /// Forgets the sample history (after a jump in time or state), keeping the estimate.
    pub fn restart(&mut self) {
        self.last = None;
        self.rows = [[T::ZERO; LUMPED]; 2];
        self.torque = [T::ZERO; 2];
    }

    /// The parameters it started from.
    pub fn nominal(&self) -> [T; NP] {
        self.nominal
    }

    /// The lumped parameters `theta` (see the module docs).
    pub fn lumped(&self) -> &[T; LUMPED] {
        &self.theta
    }

    /// One sample: the measured angles `q` now and the joint torques `tau` applied (on
    /// average) over the `dt` seconds since the last sample. Only angles are used (they are
    /// precise where velocities are noisy): the velocity over each step is its angle change
    /// over `dt`, the regression is centred on the sample before this one, and its first
    /// two samples after [`new`](Self::new) or [`restart`](Self::restart) only start the
    /// history. A sample that is not finite, or a non-positive `dt`, restarts it.
    pub fn update(&mut self, q: &[T; 2], tau: &[T; 2], dt: T) {
        let usable = dt > T::ZERO && q.iter().chain(tau).all(|v| v.is_finite()) && dt.is_finite();
        if !usable {
            self.restart();
            return;
        }
        let Some(before) = self.last else {
            self.last = Some(Sample { q: *q, step: None });
            return;
        };
        // The step into this sample: its mean velocity (the angles' change, whole turns
        // aside), torque and length.
        let mut v = [T::ZERO; 2];
        for j in 0..2 {
            v[j] = crate::controller::wrap_pi(q[j] - before.q[j]) / dt;
        }
        let step = Step { v, tau: *tau, dt };
        self.last = Some(Sample {
            q: *q,
            step: Some(step),
        });
        let Some(previous) = before.step else {
            return;
        };
        // The momentum at the two steps' midpoints, the forces at the sample between them.
        let half = T::lit(0.5);
        let mid = |a: &[T; 2], b: &[T; 2]| [half * (a[0] + b[0]), half * (a[1] + b[1])];
        let q_before = [
            before.q[0] - previous.v[0] * previous.dt,
            before.q[1] - previous.v[1] * previous.dt,
        ];
        let at = |q: [T; 2], v: [T; 2]| [q[0], q[1], v[0], v[1]];
        let first = regressors(&at(mid(&q_before, &before.q), previous.v), &self.nominal);
        let second = regressors(&at(mid(&before.q, q), v), &self.nominal);
        let centre = regressors(&at(before.q, mid(&previous.v, &v)), &self.nominal);
        let span = half * (previous.dt + dt);
        let a = (T::lit(FILTER_RATE) * span).min(T::ONE);
        for r in 0..2 {
            for k in 0..LUMPED {
                let raw =
                    (second.momentum[r][k] - first.momentum[r][k]) / span - centre.force[r][k];
                self.rows[r][k] += a * (raw - self.rows[r][k]);
            }
            let applied = half * (previous.tau[r] * previous.dt + tau[r] * dt) / span;
            self.torque[r] += a * (applied - self.torque[r]);
        }
        let mut next = *self;
        for r in 0..2 {
            next.absorb(&self.rows[r], self.torque[r]);
        }
        // A step that leaves the estimate or its covariance not finite is dropped.
        let finite = next.theta.iter().all(|v| v.is_finite())
            && next.covariance.iter().flatten().all(|v| v.is_finite());
        if finite {
            self.theta = next.theta;
            self.covariance = next.covariance;
        }
    }

    /// One scalar least-squares update with regressor `phi` and measured torque `y`.
    fn absorb(&mut self, phi: &[T; LUMPED], y: T) {
        let mut p_phi = [T::ZERO; LUMPED];
        for (i, row) in self.covariance.iter().enumerate() {
            p_phi[i] = dot(row, phi);
        }
        let error = T::lit(TORQUE_ERROR);
        let s = error * error + dot(phi, &p_phi);
        let bound = T::lit(OUTLIER_BOUND) * s.sqrt();
        let e = y - dot(phi, &self.theta);
        if !(e.abs() <= bound) {
            // An outlier: a torque that did not come from the model's terms.
            return;
        }
        for i in 0..LUMPED {
            self.theta[i] += p_phi[i] / s * e;
            for j in 0..LUMPED {
                self.covariance[i][j] -= p_phi[i] * p_phi[j] / s;
            }
        }
    }

    /// The model's parameters from the estimate (`generated::PendulumParams` order): the
    /// masses, lengths, friction and the rest as given, the others mapped from `theta` and
    /// kept within their ranges.
    pub fn parameters(&self) -> [T; NP] {
        let nominal = PendulumParams::from_array(&self.nominal);
        let mut p = nominal;
        let t = &self.theta;
        let within = |v: T, nominal: T| {
            v.clamp(
                T::lit(RELATIVE_RANGE.0) * nominal,
                T::lit(RELATIVE_RANGE.1) * nominal,
            )
        };
        let m2_l1 = nominal.m2 * nominal.l1;
        p.i1 = within(t[0] - m2_l1 * nominal.l1, nominal.i1);
        p.i2 = within(t[1], nominal.i2);
        p.r2 = within(t[2] / nominal.m2, nominal.r2);
        p.r1 = within((t[3] - m2_l1) / nominal.m1, nominal.r1);
        p.ir = t[4].clamp(T::ZERO, T::lit(MOTOR_INERTIA_RANGE));
        let damping = T::lit(DAMPING_RANGE);
        p.b1 = t[5].clamp(-damping, damping);
        p.b2 = t[6].clamp(-damping, damping);
        p.to_array()
    }
}

fn dot<T: Real>(a: &[T; LUMPED], b: &[T; LUMPED]) -> T {
    a.iter().zip(b).fold(T::ZERO, |s, (x, y)| s + *x * *y)
}

/// The lumped parameters of a parameter vector.
pub fn lumped<T: Real>(p: &[T; NP]) -> [T; LUMPED] {
    let p = PendulumParams::from_array(p);
    [
        p.i1 + p.m2 * p.l1 * p.l1,
        p.i2,
        p.m2 * p.r2,
        p.m1 * p.r1 + p.m2 * p.l1,
        p.ir,
        p.b1,
        p.b2,
    ]
}

/// `W1` and `W2` at `x` (`docs/model.md` §2, columns in `theta` order).
fn regressors<T: Real>(x: &[T; NX], p: &[T; NP]) -> Regressors<T> {
    let p = PendulumParams::from_array(p);
    let (l1, gr, g) = (p.l1, p.gr, p.g);
    let [q1, q2, v1, v2] = *x;
    let (s2, c2) = q2.sin_cos();
    let s1 = q1.sin();
    let s12 = (q1 + q2).sin();
    let z = T::ZERO;
    let two = T::lit(2.0);
    Regressors {
        // h = M dq: M11 = theta0 + theta1 + 2 l1 theta2 c2 + (gr^2 + 1) theta4,
        // M12 = theta1 + l1 theta2 c2 - gr theta4, M22 = theta1 + gr^2 theta4.
        momentum: [
            [
                v1,
                v1 + v2,
                l1 * c2 * (two * v1 + v2),
                z,
                (gr * gr + T::ONE) * v1 - gr * v2,
                z,
                z,
            ],
            [z, v1 + v2, l1 * c2 * v1, z, gr * gr * v2 - gr * v1, z, z],
        ],
        // G - F + (dM/dt - C) dq, whose first row's velocity terms cancel.
        force: [
            [z, z, -g * s12, -g * s1, z, -v1, z],
            [z, z, -g * s12 - l1 * s2 * v1 * (v1 + v2), z, z, z, -v2],
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nominal() -> [f64; NP] {
        PendulumParams::<f64>::model_1_1().to_array()
    }

    /// The plant: both joints driven, RK4 at 2 ms (`docs/protocols.md` §1).
    fn step(x: &[f64; NX], tau: &[f64; 2], p: &[f64; NP]) -> [f64; NX] {
        generated::two_input::rk4(x, tau, p, 0.002)
    }

    /// A swing of `seconds` under a varied elbow torque, fed to `est` as the controller does:
    /// each state with the torque applied over the step that led to it.
    fn excite(est: &mut ParameterEstimator<f64>, plant: &[f64; NP], seconds: f64) {
        let mut x = [0.1, 0.0, 0.0, 0.0];
        let mut applied = [0.0; 2];
        for k in 0..(seconds / 0.002) as usize {
            est.update(&[x[0], x[1]], &applied, 0.002);
            let t = k as f64 * 0.002;
            applied = [0.0, 2.0 * (5.0 * t).sin() + (13.0 * t).cos()];
            x = step(&x, &applied, plant);
        }
    }

    #[test]
    fn the_nominal_plant_keeps_the_nominal_estimate() {
        let p = nominal();
        let mut est = ParameterEstimator::new(&p);
        excite(&mut est, &p, 3.0);
        // Within 0.1 %: velocities from angle differences are second-order accurate in the
        // 2 ms step (the parameters' own scale is 1e-2 to 1e-1).
        assert_close(est.lumped(), &lumped(&p), 1e-3);
    }

    /// Within `relative` of the inertial parameters, and of the prior uncertainty for the
    /// motor inertia and the damping (nominally zero).
    fn assert_close(estimate: &[f64; LUMPED], truth: &[f64; LUMPED], relative: f64) {
        let scale = [
            truth[0],
            truth[1],
            truth[2],
            truth[3],
            MOTOR_INERTIA_PRIOR,
            DAMPING_PRIOR,
            DAMPING_PRIOR,
        ];
        for i in 0..LUMPED {
            assert!(
                (estimate[i] - truth[i]).abs() <= relative * scale[i],
                "{i}: {estimate:?} against {truth:?}"
            );
        }
    }

    /// The robustness benchmark's kind of model error (`docs/protocols.md` §4): a plant with
    /// `m2 r2` 20 % high, `I1` 20 % low and shoulder damping is identified within a few
    /// percent in 5 s of excitation, and the model's dynamics then match the plant's.
    #[test]
    fn a_wrong_model_is_identified() {
        let p = nominal();
        let mut plant = PendulumParams::from_array(&p);
        plant.r2 *= 1.2;
        plant.i1 *= 0.8;
        plant.b1 = 0.05;
        let plant = plant.to_array();
        let mut est = ParameterEstimator::new(&p);
        excite(&mut est, &plant, 5.0);
        assert_close(est.lumped(), &lumped(&plant), 0.03);
        let model = est.parameters();
        for x in [[0.3, -0.5, 1.0, -2.0], [2.5, 1.0, -3.0, 4.0]] {
            let a = generated::two_input::dynamics(&x, &[0.0, 1.0], &model);
            let b = generated::two_input::dynamics(&x, &[0.0, 1.0], &plant);
            for i in 2..NX {
                assert!(
                    (a[i] - b[i]).abs() <= 0.03 * b[i].abs().max(1.0),
                    "{a:?} {b:?}"
                );
            }
        }
        // And the same samples without the restart pairing: a broken history changes nothing.
        let before = *est.lumped();
        est.update(&[f64::NAN, 0.0], &[0.0; 2], 0.002);
        assert_eq!(est.lumped(), &before);
    }
}
