//! What the controller knows of the state between measurement and solve (`docs/estimator.md`):
//! the ring buffer of the inputs it applied, the delay compensation that predicts a delayed
//! measurement forward through them, and an extended Kalman filter on the controller's own
//! prediction model, optionally with a constant disturbance torque per joint (offset-free MPC).
//!
//! Everything here is `no_std`, allocation-free and generic over [`Real`]; the derivatives are the
//! generated model's sensitivities ([`OcpModel::discrete_sensitivity`],
//! [`OcpModel::disturbed_sensitivity`]).

use crate::controller::wrap_pi;
use crate::options::{Actuation, NX};
use mpc_runtime::problem::{CostTerm, OcpModel, Sensitivity, StateQuadratic};
use mpc_runtime::Real;

/// Entries of the input ring buffer: the delay window covers `INPUT_BUFFER_LEN` calls, 128 ms
/// at 1 kHz, more than the longest `delay_compensation` (`docs/estimator.md` §2).
pub const INPUT_BUFFER_LEN: usize = 128;

/// Joints of the double pendulum: the number of joint torques a disturbance acts on.
pub const JOINTS: usize = 2;

/// States of the filter: the pendulum's and one disturbance torque per joint.
pub const NE: usize = NX + JOINTS;

/// The inputs the controller applied, with the time from which each was held: a fixed-size ring
/// buffer (the oldest entry is overwritten when it is full).
#[derive(Clone, Copy, Debug)]
pub struct InputBuffer<T, const NU: usize> {
    t: [T; INPUT_BUFFER_LEN],
    u: [[T; NU]; INPUT_BUFFER_LEN],
    start: usize,
    len: usize,
}

impl<T: Real, const NU: usize> Default for InputBuffer<T, NU> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real, const NU: usize> InputBuffer<T, NU> {
    /// An empty buffer.
    pub fn new() -> Self {
        Self {
            t: [T::ZERO; INPUT_BUFFER_LEN],
            u: [[T::ZERO; NU]; INPUT_BUFFER_LEN],
            start: 0,
            len: 0,
        }
    }

    /// Forgets every entry.
    pub fn clear(&mut self) {
        self.start = 0;
        self.len = 0;
    }

    /// Number of entries held.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether no entry is held.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Records that `u` is applied from time `t` on. Times must increase; an entry at or before
    /// the last one's time replaces the entries from that time on.
    pub fn push(&mut self, t: T, u: [T; NU]) {
        while self.len > 0 && !(self.entry(self.len - 1).0 < t) {
            self.len -= 1;
        }
        let slot = if self.len < INPUT_BUFFER_LEN {
            self.len += 1;
            (self.start + self.len - 1) % INPUT_BUFFER_LEN
        } else {
            let slot = self.start;
            self.start = (self.start + 1) % INPUT_BUFFER_LEN;
            slot
        };
        self.t[slot] = t;
        self.u[slot] = u;
    }

    /// Entry `i`, the oldest first.
    fn entry(&self, i: usize) -> (T, &[T; NU]) {
        let slot = (self.start + i) % INPUT_BUFFER_LEN;
        (self.t[slot], &self.u[slot])
    }

    /// Cuts `[from, to]` into the pieces over which one input was held and calls `step(u, dt)`
    /// for each, in time order. Before the oldest entry the input is taken as zero; the newest
    /// entry is held until `to`.
    pub fn for_each_piece(&self, from: T, to: T, mut step: impl FnMut(&[T; NU], T)) {
        let zero = [T::ZERO; NU];
        let first = if self.len == 0 {
            to
        } else {
            self.entry(0).0.min(to)
        };
        if first > from {
            step(&zero, first - from);
        }
        // The entries before the newest one that begins by `from` end by then: the scan starts
        // there, back from the newest entry (the window is mostly the last few).
        let mut start = self.len;
        while start > 0 && self.entry(start - 1).0 > from {
            start -= 1;
        }
        for i in start.saturating_sub(1)..self.len {
            let (begin, u) = self.entry(i);
            let end = if i + 1 < self.len {
                self.entry(i + 1).0.min(to)
            } else {
                to
            };
            let lo = begin.max(from);
            if end > lo {
                step(u, end - lo);
            }
        }
    }

    /// The state at time `to` predicted from the state `x` at time `from` through `model` with
    /// the inputs applied in between: the delay compensation (`docs/estimator.md` §2).
    pub fn predict<M: OcpModel<T, NX, NU>>(
        &self,
        model: &M,
        x: &[T; NX],
        from: T,
        to: T,
    ) -> [T; NX] {
        let mut x = *x;
        self.for_each_piece(from, to, |u, dt| x = model.discrete(&x, u, dt));
        x
    }

    /// `out[k]`: the integral of the input from `times[k]` to `to`, for `times` in decreasing
    /// order and none after `to`; `None` when one reaches before the oldest entry (what was
    /// applied then is unknown). One scan back from the newest entry for all of them.
    pub fn integrals_back<const K: usize>(&self, to: T, times: &[T; K]) -> Option<[[T; NU]; K]> {
        let mut out = [[T::ZERO; NU]; K];
        if self.len == 0 {
            return None;
        }
        let mut i = self.len - 1;
        while i > 0 && self.entry(i).0 >= to {
            i -= 1;
        }
        // `acc` is the integral from `end` to `to`; entry `i` is held over `[begin_i, end]`.
        let mut acc = [T::ZERO; NU];
        let mut end = to;
        for (k, &from) in times.iter().enumerate() {
            if from > end || from < self.entry(0).0 {
                return None;
            }
            while self.entry(i).0 > from {
                let (begin, u) = self.entry(i);
                for (a, v) in acc.iter_mut().zip(u) {
                    *a += *v * (end - begin);
                }
                end = begin;
                i -= 1;
            }
            let u = self.entry(i).1;
            for c in 0..NU {
                out[k][c] = acc[c] + u[c] * (end - from);
            }
        }
        Some(out)
    }
}

/// Candidate delays of the [`DelayEstimator`]: `j / (DELAY_CANDIDATES - 1)` of the longest
/// delay for `j = 0 .. DELAY_CANDIDATES` (2 ms apart for the robustness benchmark's 40 ms,
/// one per 500 Hz call; `docs/estimator.md` §2).
pub const DELAY_CANDIDATES: usize = 21;

/// Memory of the delay estimator, s: each candidate's squared prediction error is an
/// exponentially weighted sum over about this long (`docs/estimator.md` §2).
pub const DELAY_MEMORY: f64 = 0.5;

/// A candidate delay replaces the estimate only when its error is below this fraction of the
/// estimate's, so that unmodelled effects do not make the estimate wander (`docs/estimator.md`
/// §2).
pub const DELAY_SWITCH_RATIO: f64 = 0.8;

/// ... and only when its error is below the estimate's by at least this much, (rad/s)^2 (ten
/// calls' velocity errors of 3 mrad/s): while the inputs are steady, every candidate predicts
/// alike and rounding must not choose among them (`docs/estimator.md` §2).
pub const DELAY_EVIDENCE: f64 = 1e-4;

/// Online estimate of the measurement delay (`delay_estimation`, `docs/estimator.md` §2): for
/// each candidate delay `d`, how well the model predicts each measurement from the previous one
/// with the inputs applied `d` earlier. A delayed measurement `z(t) = x(t - d)` follows the
/// inputs of `d` ago; the candidate whose inputs explain the measured velocities best is the
/// delay.
#[derive(Clone, Copy, Debug)]
pub struct DelayEstimator<T> {
    error: [T; DELAY_CANDIDATES],
    chosen: usize,
    last: Option<([T; NX], T)>,
}

impl<T: Real> Default for DelayEstimator<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real> DelayEstimator<T> {
    /// No delay estimated yet (the estimate is zero).
    pub fn new() -> Self {
        Self {
            error: [T::ZERO; DELAY_CANDIDATES],
            chosen: 0,
            last: None,
        }
    }

    /// The estimated delay, s, for candidates spread over `[0, longest]`.
    pub fn delay(&self, longest: T) -> T {
        longest * T::lit(self.chosen as f64 / (DELAY_CANDIDATES - 1) as f64)
    }

    /// Each candidate's weighted sum of squared velocity prediction errors, (rad/s)^2, the
    /// shortest delay first: for diagnostics.
    pub fn errors(&self) -> &[T; DELAY_CANDIDATES] {
        &self.error
    }

    /// Feeds the measurement `z` at time `t`, with `inputs` the inputs applied before `t`.
    /// After a jump (`jumped`: someone else drove the plant) the measurement only starts the
    /// next comparison; the estimate and its errors are kept (the delay outlives a reset).
    pub fn update<M: OcpModel<T, NX, NU>, const NU: usize>(
        &mut self,
        model: &M,
        inputs: &InputBuffer<T, NU>,
        z: &[T; NX],
        t: T,
        longest: T,
        jumped: bool,
    ) {
        let last = self.last.replace((*z, t));
        let Some((z0, t0)) = last.filter(|_| !jumped) else {
            return;
        };
        let dt = t - t0;
        if !(dt > T::ZERO) {
            return;
        }
        // Candidate j's window is [t0 - d_j, t - d_j]: its mean input from two integrals back
        // to the window's ends.
        let spacing = longest / T::lit((DELAY_CANDIDATES - 1) as f64);
        let delays: [T; DELAY_CANDIDATES] = core::array::from_fn(|j| spacing * T::lit(j as f64));
        let (Some(to_start), Some(to_end)) = (
            inputs.integrals_back(t, &delays.map(|d| t0 - d)),
            inputs.integrals_back(t, &delays.map(|d| t - d)),
        ) else {
            return;
        };
        let means: [[T; NU]; DELAY_CANDIDATES] = core::array::from_fn(|j| {
            core::array::from_fn(|c| (to_start[j][c] - to_end[j][c]) / dt)
        });
        // The prediction with the undelayed inputs, and its change for another candidate's.
        let s = model.discrete_sensitivity(&z0, &means[0], dt);
        let forget = (T::ONE - dt / T::lit(DELAY_MEMORY)).max(T::ZERO);
        for (error, mean) in self.error.iter_mut().zip(&means) {
            let mut e = T::ZERO;
            // The velocities: the inputs act on them first.
            for i in NX / 2..NX {
                let mut predicted = s.x_next[i];
                for c in 0..NU {
                    predicted += s.b[i][c] * (mean[c] - means[0][c]);
                }
                let r = z[i] - predicted;
                e += r * r;
            }
            *error = forget * *error + e;
        }
        if !self.error.iter().all(|e| e.is_finite()) {
            *self = Self::new();
            return;
        }
        let mut best = 0;
        for j in 1..DELAY_CANDIDATES {
            if self.error[j] < self.error[best] {
                best = j;
            }
        }
        let current = self.error[self.chosen];
        if self.error[best] < T::lit(DELAY_SWITCH_RATIO) * current
            && current - self.error[best] > T::lit(DELAY_EVIDENCE)
        {
            self.chosen = best;
        }
    }
}

/// The noise model of the filter (the controller's options `process_noise`,
/// `measurement_noise`, `disturbance_noise`, `disturbance_estimation`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EkfSettings<T> {
    /// Covariance of the state's process noise per second.
    pub process_noise: [[T; NX]; NX],
    /// Covariance of the measurement noise.
    pub measurement_noise: [[T; NX]; NX],
    /// Covariance of the disturbances' random walk per second, (N m)^2 / s.
    pub disturbance_noise: [[T; JOINTS]; JOINTS],
    /// Whether the disturbance states are estimated (otherwise they stay exactly zero).
    pub disturbance: bool,
}

impl<T> EkfSettings<T> {
    /// How many of the filter's states are estimated: all [`NE`], or without the disturbance
    /// the pendulum's [`NX`] (the disturbance's covariance rows are zero then and stay so: the
    /// products leave them out, with the same sums in the rest, since their terms are zeros).
    fn estimated(&self) -> usize {
        if self.disturbance {
            NE
        } else {
            NX
        }
    }
}

/// Standard deviation of the disturbance torque before any measurement, N m: the size of the
/// Coulomb friction and the torque errors the robustness benchmark sweeps (`docs/estimator.md`
/// §3).
pub const INITIAL_DISTURBANCE_SIGMA: f64 = 0.3;

/// The extended Kalman filter of `docs/estimator.md` §3 on the state `(x, d)`: `x` the
/// pendulum's state, `d` a constant disturbance torque per joint.
#[derive(Clone, Copy, Debug)]
pub struct Ekf<T> {
    x: [T; NE],
    p: [[T; NE]; NE],
    started: bool,
}

impl<T: Real> Default for Ekf<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Real> Ekf<T> {
    /// A filter that starts at its first measurement, with zero disturbance.
    pub fn new() -> Self {
        Self {
            x: [T::ZERO; NE],
            p: [[T::ZERO; NE]; NE],
            started: false,
        }
    }

    /// Whether the filter has started (it has seen a measurement since [`reset`](Self::reset)).
    pub fn started(&self) -> bool {
        self.started
    }

    /// Forgets everything, the disturbance estimate included.
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// Starts over at the measurement `z` (its covariance the measurement noise's), keeping the
    /// disturbance estimate and its variance: a jump moves the state, not the model error.
    pub fn restart(&mut self, z: &[T; NX], settings: &EkfSettings<T>) {
        let sigma = T::lit(INITIAL_DISTURBANCE_SIGMA);
        let keep = self.started && settings.disturbance;
        let mut p = [[T::ZERO; NE]; NE];
        for i in 0..NX {
            p[i][..NX].copy_from_slice(&settings.measurement_noise[i]);
        }
        for i in NX..NE {
            for j in NX..NE {
                p[i][j] = if keep {
                    self.p[i][j]
                } else if settings.disturbance && i == j {
                    sigma * sigma
                } else {
                    T::ZERO
                };
            }
            if !keep {
                self.x[i] = T::ZERO;
            }
        }
        self.x[..NX].copy_from_slice(z);
        self.p = p;
        self.started = true;
    }

    /// The estimated state.
    pub fn state(&self) -> [T; NX] {
        let mut x = [T::ZERO; NX];
        x.copy_from_slice(&self.x[..NX]);
        x
    }

    /// The estimated disturbance torque on each joint, N m.
    pub fn disturbance(&self) -> [T; JOINTS] {
        let mut d = [T::ZERO; JOINTS];
        d.copy_from_slice(&self.x[NX..]);
        d
    }

    /// The covariance of the estimate, `(x, d)` order.
    pub fn covariance(&self) -> &[[T; NE]; NE] {
        &self.p
    }

    /// The time update over `dt` with the input `u` held: `x, d <- F(x, u + d)`,
    /// `P <- F P F^T + Q dt`. Returns `false` (and leaves the filter unchanged) if the model has
    /// no disturbance sensitivity while the disturbance is estimated, or the result is not finite.
    pub fn predict<M: OcpModel<T, NX, NU>, const NU: usize>(
        &mut self,
        model: &M,
        u: &[T; NU],
        dt: T,
        settings: &EkfSettings<T>,
    ) -> bool {
        let x = self.state();
        let (s, dd): (Sensitivity<T, NX, NU>, [[T; JOINTS]; NX]) = if settings.disturbance {
            match model.disturbed_sensitivity(&x, u, &self.disturbance(), dt) {
                Some(v) => v,
                None => return false,
            }
        } else {
            (
                model.discrete_sensitivity(&x, u, dt),
                [[T::ZERO; JOINTS]; NX],
            )
        };
        // F = [[A, D], [0, I]].
        let mut f = [[T::ZERO; NE]; NE];
        for i in 0..NX {
            f[i][..NX].copy_from_slice(&s.a[i]);
            f[i][NX..].copy_from_slice(&dd[i]);
        }
        for i in NX..NE {
            f[i][i] = T::ONE;
        }
        let n = settings.estimated();
        let fp = mul(&f, &self.p, n);
        let mut p = mul_transposed(&fp, &f, n);
        for i in 0..NX {
            for j in 0..NX {
                p[i][j] += settings.process_noise[i][j] * dt;
            }
        }
        if settings.disturbance {
            for i in 0..JOINTS {
                for j in 0..JOINTS {
                    p[NX + i][NX + j] += settings.disturbance_noise[i][j] * dt;
                }
            }
        }
        symmetrize(&mut p, n);
        if !s.x_next.iter().all(|v| v.is_finite()) || !all_finite(&p) {
            return false;
        }
        self.x[..NX].copy_from_slice(&s.x_next);
        self.p = p;
        true
    }

    /// The measurement update with the measured state `z` (all four states measured, angles on
    /// any branch: the estimate's angles are moved to the measurement's branch first), in
    /// Joseph form. Returns `false` (and leaves the filter unchanged) if the innovation
    /// covariance is not positive definite or the result is not finite. The same as
    /// [`prepare_update`](Self::prepare_update) followed by
    /// [`finish_update`](Self::finish_update).
    pub fn update(&mut self, z: &[T; NX], settings: &EkfSettings<T>) -> bool {
        match self.prepare_update(settings) {
            Some(prepared) => self.finish_update(&prepared, z),
            None => false,
        }
    }

    /// The part of the measurement update that does not depend on the measurement: the gain
    /// and the updated covariance (`None` if the innovation covariance is not positive definite
    /// or the updated covariance is not finite: the update would fail whatever the
    /// measurement). Made after the filter's time update, it lets the call that has the
    /// measurement do only the mean's correction ([`finish_update`](Self::finish_update): the
    /// RTI split of `docs/estimator.md` §3).
    pub fn prepare_update(&self, settings: &EkfSettings<T>) -> Option<PreparedUpdate<T>> {
        // S = H P H^T + R with H = [I 0].
        let mut s = [[T::ZERO; NX]; NX];
        for i in 0..NX {
            for j in 0..NX {
                s[i][j] = self.p[i][j] + settings.measurement_noise[i][j];
            }
        }
        let l = cholesky(&s)?;
        // K^T = S^-1 H P, one column of P's first NX rows at a time.
        let n = settings.estimated();
        let mut kt = [[T::ZERO; NE]; NX];
        for c in 0..n {
            let mut col = [T::ZERO; NX];
            for r in 0..NX {
                col[r] = self.p[r][c];
            }
            let y = cholesky_solve(&l, &col);
            for r in 0..NX {
                kt[r][c] = y[r];
            }
        }
        // Joseph form: P = (I - K H) P (I - K H)^T + K R K^T.
        let mut ikh = [[T::ZERO; NE]; NE];
        for i in 0..NE {
            ikh[i][i] = T::ONE;
        }
        for i in 0..n {
            for r in 0..NX {
                ikh[i][r] -= kt[r][i];
            }
        }
        let mut p = mul_transposed(&mul(&ikh, &self.p, n), &ikh, n);
        for i in 0..n {
            for j in 0..n {
                let mut krk = T::ZERO;
                for a in 0..NX {
                    for b in 0..NX {
                        krk += kt[a][i] * settings.measurement_noise[a][b] * kt[b][j];
                    }
                }
                p[i][j] += krk;
            }
        }
        symmetrize(&mut p, n);
        if !all_finite(&p) {
            return None;
        }
        Some(PreparedUpdate { x: self.x, kt, p })
    }

    /// The measurement update with the measured state `z` from its part made beforehand by
    /// [`prepare_update`](Self::prepare_update) (on this filter or a copy of it after the same
    /// time update): `x = x_pred + K (z - H x_pred)`, the covariance the prepared one. Returns
    /// `false` (and leaves the filter unchanged) if the result is not finite.
    pub fn finish_update(&mut self, prepared: &PreparedUpdate<T>, z: &[T; NX]) -> bool {
        let mut x = prepared.x;
        for i in 0..2 {
            x[i] = z[i] - wrap_pi(z[i] - x[i]);
        }
        let kt = &prepared.kt;
        for i in 0..NE {
            let mut dx = T::ZERO;
            for r in 0..NX {
                dx += kt[r][i] * (z[r] - x[r]);
            }
            x[i] += dx;
        }
        if !x.iter().all(|v| v.is_finite()) {
            return false;
        }
        self.x = x;
        self.p = prepared.p;
        true
    }
}

/// What [`Ekf::prepare_update`] made of the measurement update before the measurement: the
/// predicted state, the gain and the updated covariance.
#[derive(Clone, Copy, Debug)]
pub struct PreparedUpdate<T> {
    /// The predicted state `(x, d)`.
    x: [T; NE],
    /// The gain, transposed: `K^T`, one row per measured state.
    kt: [[T; NE]; NX],
    /// The covariance after the update.
    p: [[T; NE]; NE],
}

/// `a b` for square matrices, only its leading `n x n` block computed (the rest zero): exact
/// where the terms beyond `n` are zeros, as they are with a covariance zero beyond its
/// leading `n x n` block. (Out of line: one copy for the time and the measurement update.)
#[inline(never)]
fn mul<T: Real, const K: usize>(a: &[[T; K]; K], b: &[[T; K]; K], n: usize) -> [[T; K]; K] {
    let mut c = [[T::ZERO; K]; K];
    for i in 0..n {
        for k in 0..n {
            let aik = a[i][k];
            if aik != T::ZERO {
                for j in 0..n {
                    c[i][j] += aik * b[k][j];
                }
            }
        }
    }
    c
}

/// `a b^T` for square matrices zero outside the leading `n x n` block (see [`mul`]).
#[inline(never)]
fn mul_transposed<T: Real, const K: usize>(
    a: &[[T; K]; K],
    b: &[[T; K]; K],
    n: usize,
) -> [[T; K]; K] {
    let mut c = [[T::ZERO; K]; K];
    for i in 0..n {
        for j in 0..n {
            let mut s = T::ZERO;
            for k in 0..n {
                s += a[i][k] * b[j][k];
            }
            c[i][j] = s;
        }
    }
    c
}

/// The leading `n x n` block of `p` made symmetric.
fn symmetrize<T: Real, const K: usize>(p: &mut [[T; K]; K], n: usize) {
    let half = T::lit(0.5);
    for i in 0..n {
        for j in i + 1..n {
            let v = half * (p[i][j] + p[j][i]);
            p[i][j] = v;
            p[j][i] = v;
        }
    }
}

fn all_finite<T: Real, const K: usize>(p: &[[T; K]; K]) -> bool {
    p.iter().flatten().all(|v| v.is_finite())
}

/// The lower Cholesky factor `L` of `a = L L^T`, `None` unless every pivot is positive and
/// finite (the lower triangle of `a` is used).
pub fn cholesky<T: Real, const K: usize>(a: &[[T; K]; K]) -> Option<[[T; K]; K]> {
    factor(a).ok()
}

/// The lower Cholesky factor of `a`, or the first pivot that is not positive and finite.
fn factor<T: Real, const K: usize>(a: &[[T; K]; K]) -> Result<[[T; K]; K], T> {
    let mut l = [[T::ZERO; K]; K];
    for j in 0..K {
        let mut d = a[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if !(d > T::ZERO) || !d.is_finite() {
            return Err(d);
        }
        let ljj = d.sqrt();
        l[j][j] = ljj;
        for i in j + 1..K {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / ljj;
        }
    }
    Ok(l)
}

/// Solves `L L^T y = b`.
fn cholesky_solve<T: Real, const K: usize>(l: &[[T; K]; K], b: &[T; K]) -> [T; K] {
    let mut y = *b;
    for i in 0..K {
        for k in 0..i {
            let v = l[i][k] * y[k];
            y[i] -= v;
        }
        y[i] /= l[i][i];
    }
    for i in (0..K).rev() {
        for k in i + 1..K {
            let v = l[k][i] * y[k];
            y[i] -= v;
        }
        y[i] /= l[i][i];
    }
    y
}

/// Why a covariance option is not one: `(value, what)`, where `value` is the asymmetry
/// `a[i][j] - a[j][i]` or, for a symmetric matrix, the first pivot of the Cholesky
/// factorisation that is not positive. `None` for a symmetric positive definite matrix.
pub fn covariance_defect<T: Real, const K: usize>(a: &[[T; K]; K]) -> Option<(f64, bool)> {
    for i in 0..K {
        for j in 0..i {
            let d = a[i][j].to_f64() - a[j][i].to_f64();
            if d != 0.0 || !d.is_finite() {
                return Some((d, false));
            }
        }
    }
    let mut f = [[0.0f64; K]; K];
    for i in 0..K {
        for j in 0..K {
            f[i][j] = a[i][j].to_f64();
        }
    }
    // The first bad pivot of the factorisation, in f64 whatever `T` is.
    factor(&f).err().map(|d| (d, true))
}

/// A model that adds a constant disturbance torque per joint to the torques of its inputs, built
/// on a model `E` of both joint torques (inputs = joint torques, `B = I`, as the generated
/// `two_input` modules): the prediction model of offset-free MPC (`docs/estimator.md` §3). With
/// `NU = 1` the input drives the joint `actuation` names; with `NU = 2` the inputs are the joint
/// torques. The disturbance on the passive joint enters the prediction only: the controller's
/// torque there stays whatever its bounds allow (exactly 0 without friction compensation).
#[derive(Clone, Copy, Debug)]
pub struct Disturbed<T, E> {
    /// The model of both joint torques.
    pub joints: E,
    /// Which joint a single input drives.
    pub actuation: Actuation,
    /// The disturbance torque on each joint, N m.
    pub disturbance: [T; JOINTS],
}

impl<T: Real, E> Disturbed<T, E> {
    /// The model `joints` with no disturbance yet.
    pub fn new(joints: E, actuation: Actuation) -> Self {
        Self {
            joints,
            actuation,
            disturbance: [T::ZERO; JOINTS],
        }
    }

    /// The joint that input `k` drives.
    fn joint_of<const NU: usize>(&self, k: usize) -> usize {
        if NU == 1 {
            self.actuation.active_joint()
        } else {
            k
        }
    }

    /// The step of the joint-torque model at the torques of `u` and `d`, with the sensitivities
    /// to `u` (the columns of the joints the inputs drive) and to `d` (all of them).
    #[allow(clippy::type_complexity)]
    fn joint_sensitivity<const NU: usize>(
        &self,
        x: &[T; NX],
        u: &[T; NU],
        d: &[T; JOINTS],
        dt: T,
    ) -> (Sensitivity<T, NX, NU>, [[T; JOINTS]; NX])
    where
        E: OcpModel<T, NX, JOINTS>,
    {
        let s = self.joints.discrete_sensitivity(x, &self.torques(u, d), dt);
        let mut b = [[T::ZERO; NU]; NX];
        for (i, row) in b.iter_mut().enumerate() {
            for (k, bik) in row.iter_mut().enumerate() {
                *bik = s.b[i][self.joint_of::<NU>(k)];
            }
        }
        let step = Sensitivity {
            x_next: s.x_next,
            a: s.a,
            b,
        };
        (step, s.b)
    }

    /// The joint torques of the input `u` with the disturbance `d`.
    fn torques<const NU: usize>(&self, u: &[T; NU], d: &[T; JOINTS]) -> [T; JOINTS] {
        let mut tau = *d;
        for (k, uk) in u.iter().enumerate().take(JOINTS) {
            tau[self.joint_of::<NU>(k)] += *uk;
        }
        tau
    }
}

impl<T: Real, E: OcpModel<T, NX, JOINTS>, const NU: usize> OcpModel<T, NX, NU> for Disturbed<T, E> {
    fn continuous(&self, x: &[T; NX], u: &[T; NU]) -> [T; NX] {
        self.joints
            .continuous(x, &self.torques(u, &self.disturbance))
    }

    fn discrete(&self, x: &[T; NX], u: &[T; NU], dt: T) -> [T; NX] {
        self.joints
            .discrete(x, &self.torques(u, &self.disturbance), dt)
    }

    fn discrete_sensitivity(&self, x: &[T; NX], u: &[T; NU], dt: T) -> Sensitivity<T, NX, NU> {
        self.joint_sensitivity(x, u, &self.disturbance, dt).0
    }

    fn cost_terms(&self) -> usize {
        self.joints.cost_terms()
    }

    fn state_cost(
        &self,
        term: CostTerm,
        x: &[T; NX],
        x_ref: &[T; NX],
        w: &[T; NX],
    ) -> StateQuadratic<T, NX> {
        self.joints.state_cost(term, x, x_ref, w)
    }

    /// A torque per joint: `ND = JOINTS` (`None` for any other dimension).
    fn disturbed_sensitivity<const ND: usize>(
        &self,
        x: &[T; NX],
        u: &[T; NU],
        d: &[T; ND],
        dt: T,
    ) -> Option<(Sensitivity<T, NX, NU>, [[T; ND]; NX])> {
        let d: &[T; JOINTS] = d.as_slice().try_into().ok()?;
        let (step, dd) = self.joint_sensitivity(x, u, d, dt);
        let mut out = [[T::ZERO; ND]; NX];
        for (row, dd_row) in out.iter_mut().zip(&dd) {
            row.copy_from_slice(dd_row);
        }
        Some((step, out))
    }

    /// A torque per joint: `ND = JOINTS` (`false` for any other dimension).
    fn set_disturbance<const ND: usize>(&mut self, d: &[T; ND]) -> bool {
        match d.as_slice().try_into() {
            Ok(d) => {
                self.disturbance = d;
                true
            }
            Err(_) => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear test model `x_next = x + dt (A x + B (u + d))` with a double integrator per
    /// joint, both joints driven.
    #[derive(Clone, Copy)]
    struct Integrators;

    impl OcpModel<f64, NX, 2> for Integrators {
        fn continuous(&self, x: &[f64; NX], u: &[f64; 2]) -> [f64; NX] {
            [x[2], x[3], u[0], u[1]]
        }
        fn discrete(&self, x: &[f64; NX], u: &[f64; 2], dt: f64) -> [f64; NX] {
            self.discrete_sensitivity(x, u, dt).x_next
        }
        fn discrete_sensitivity(
            &self,
            x: &[f64; NX],
            u: &[f64; 2],
            dt: f64,
        ) -> Sensitivity<f64, NX, 2> {
            let h = 0.5 * dt * dt;
            Sensitivity {
                x_next: [
                    x[0] + dt * x[2] + h * u[0],
                    x[1] + dt * x[3] + h * u[1],
                    x[2] + dt * u[0],
                    x[3] + dt * u[1],
                ],
                a: [
                    [1.0, 0.0, dt, 0.0],
                    [0.0, 1.0, 0.0, dt],
                    [0.0, 0.0, 1.0, 0.0],
                    [0.0, 0.0, 0.0, 1.0],
                ],
                b: [[h, 0.0], [0.0, h], [dt, 0.0], [0.0, dt]],
            }
        }
        fn cost_terms(&self) -> usize {
            1
        }
        fn state_cost(
            &self,
            _: CostTerm,
            _: &[f64; NX],
            _: &[f64; NX],
            _: &[f64; NX],
        ) -> StateQuadratic<f64, NX> {
            StateQuadratic {
                value: 0.0,
                grad: [0.0; NX],
                hess: [[0.0; NX]; NX],
            }
        }
    }

    #[test]
    fn the_buffer_cuts_a_window_into_held_pieces() {
        let mut b = InputBuffer::<f64, 1>::new();
        b.push(1.0, [10.0]);
        b.push(2.0, [20.0]);
        b.push(3.0, [30.0]);
        let mut pieces = [(0.0, 0.0); 8];
        let mut n = 0;
        b.for_each_piece(0.5, 3.5, |u, dt| {
            pieces[n] = (u[0], dt);
            n += 1;
        });
        assert_eq!(
            &pieces[..n],
            &[(0.0, 0.5), (10.0, 1.0), (20.0, 1.0), (30.0, 0.5)]
        );
        n = 0;
        b.for_each_piece(1.5, 2.25, |u, dt| {
            pieces[n] = (u[0], dt);
            n += 1;
        });
        assert_eq!(&pieces[..n], &[(10.0, 0.5), (20.0, 0.25)]);
        // A push back in time replaces the later entries; a full buffer drops the oldest.
        b.push(2.0, [-1.0]);
        assert_eq!(b.len(), 2);
        for k in 0..2 * INPUT_BUFFER_LEN {
            b.push(10.0 + k as f64, [k as f64]);
        }
        assert_eq!(b.len(), INPUT_BUFFER_LEN);
        assert_eq!(b.entry(0).0, 10.0 + INPUT_BUFFER_LEN as f64);
    }

    #[test]
    fn the_buffer_integrates_its_inputs_back_from_a_time() {
        let mut b = InputBuffer::<f64, 1>::new();
        assert_eq!(b.integrals_back(1.0, &[0.5]), None);
        b.push(1.0, [10.0]);
        b.push(2.0, [20.0]);
        b.push(3.0, [30.0]);
        // Back from past the newest entry: within one piece, across two, to the oldest's start.
        let i = b.integrals_back(3.5, &[3.25, 2.5, 2.0, 1.0]).unwrap();
        assert_eq!(
            i,
            [[7.5], [15.0 + 10.0], [15.0 + 20.0], [15.0 + 20.0 + 10.0]]
        );
        // From inside a piece, and a time equal to `to`.
        let i = b.integrals_back(2.5, &[2.5, 1.5]).unwrap();
        assert_eq!(i, [[0.0], [10.0 + 5.0]]);
        // Before the oldest entry nothing is known; times must not pass `to`.
        assert_eq!(b.integrals_back(3.5, &[2.0, 0.5]), None);
        assert_eq!(b.integrals_back(2.0, &[2.5]), None);
    }

    #[test]
    fn covariances_must_be_symmetric_positive_definite() {
        assert_eq!(covariance_defect(&[[1.0, 0.5], [0.5, 1.0]]), None);
        assert_eq!(
            covariance_defect(&[[1.0, 0.5], [0.4, 1.0]]),
            Some((0.4 - 0.5, false))
        );
        assert_eq!(
            covariance_defect(&[[1.0, 0.0], [0.0, 0.0]]),
            Some((0.0, true))
        );
        let (pivot, _) = covariance_defect(&[[1.0, 2.0], [2.0, 1.0]]).unwrap();
        assert_eq!(pivot, -3.0);
        assert!(covariance_defect(&[[f64::NAN]]).is_some());
    }

    #[test]
    fn the_disturbance_is_found_on_a_linear_model() {
        // Plant: the integrators with 0.5 on joint 1 and -0.2 on joint 2; the filter sees the
        // exact state at 500 Hz.
        let plant = Disturbed {
            joints: Integrators,
            actuation: Actuation::Shoulder,
            disturbance: [0.5, -0.2],
        };
        let model = Disturbed::<f64, _>::new(Integrators, Actuation::Shoulder);
        let settings = EkfSettings {
            process_noise: diag4([1e-8, 1e-8, 1e-6, 1e-6]),
            measurement_noise: diag4([1e-8, 1e-8, 1e-6, 1e-6]),
            disturbance_noise: [[1e-2, 0.0], [0.0, 1e-2]],
            disturbance: true,
        };
        let mut ekf = Ekf::new();
        let mut x = [0.0; NX];
        ekf.restart(&x, &settings);
        for k in 0..500 {
            let u = [libm::sin(k as f64 * 0.01)];
            x = plant.discrete(&x, &u, 0.002);
            assert!(ekf.predict(&model, &u, 0.002, &settings));
            assert!(ekf.update(&x, &settings));
        }
        let d = ekf.disturbance();
        assert!(
            (d[0] - 0.5).abs() < 0.01 && (d[1] + 0.2).abs() < 0.01,
            "{d:?}"
        );
        // Without disturbance states the estimate stays exactly zero.
        let plain = EkfSettings {
            disturbance: false,
            ..settings
        };
        ekf.reset();
        ekf.restart(&x, &plain);
        for _ in 0..10 {
            assert!(ekf.predict(&model, &[0.0], 0.002, &plain));
            assert!(ekf.update(&x, &plain));
        }
        assert_eq!(ekf.disturbance(), [0.0, 0.0]);
    }

    /// The update made in two parts, before and after the measurement (the RTI split), is the
    /// whole update to the last bit, on the same filter or on a copy predicted alike; a prepared
    /// part that cannot be made is an update that fails.
    #[test]
    fn the_split_update_is_the_whole_update() {
        let model = Disturbed::<f64, _>::new(Integrators, Actuation::Elbow);
        let settings = EkfSettings {
            process_noise: diag4([1e-6, 2e-6, 1e-3, 3e-3]),
            measurement_noise: diag4([1e-5, 1e-5, 1e-3, 2e-3]),
            disturbance_noise: [[1e-2, 0.0], [0.0, 2e-2]],
            disturbance: true,
        };
        let mut whole = Ekf::new();
        whole.restart(&[0.1, -0.2, 0.3, 0.4], &settings);
        let mut split = whole;
        for k in 0..50 {
            let u = [libm::cos(k as f64 * 0.1)];
            // Angles on another branch than the estimate's, speeds off the prediction.
            let z = [
                0.1 + k as f64 * 0.01 + core::f64::consts::TAU,
                -0.2 - k as f64 * 0.02,
                0.3 + libm::sin(k as f64),
                0.4 - libm::sin(k as f64),
            ];
            assert!(whole.predict(&model, &u, 0.002, &settings));
            assert!(whole.update(&z, &settings));
            // The split one prepares on a copy predicted ahead, then corrects with `z`.
            let mut ahead = split;
            assert!(ahead.predict(&model, &u, 0.002, &settings));
            let prepared = ahead.prepare_update(&settings).unwrap();
            assert!(split.finish_update(&prepared, &z));
            assert_eq!(split.x, whole.x, "step {k}");
            assert_eq!(split.p, whole.p, "step {k}");
        }
        // A measurement that is not finite leaves the filter as it was.
        let prepared = split.prepare_update(&settings).unwrap();
        let before = split.x;
        assert!(!split.finish_update(&prepared, &[f64::NAN, 0.0, 0.0, 0.0]));
        assert_eq!(split.x, before);
        // An innovation covariance that is not positive definite: nothing to prepare.
        let bad = EkfSettings {
            measurement_noise: diag4([-1.0, 1e-5, 1e-3, 1e-3]),
            ..settings
        };
        assert!(split.prepare_update(&bad).is_none());
        assert!(!split.update(&[0.0; NX], &bad));
    }

    pub(crate) fn diag4(v: [f64; 4]) -> [[f64; 4]; 4] {
        let mut m = [[0.0; 4]; 4];
        for i in 0..4 {
            m[i][i] = v[i];
        }
        m
    }
}
