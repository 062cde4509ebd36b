//! Gauss-Newton differential dynamic programming with constraints.
//!
//! Input bounds are enforced inside the backward pass: each stage solves its box-constrained
//! quadratic model by projected Newton and keeps feedback only on the free inputs (Box-DDP,
//! Tassa et al. 2014). State bounds enter through a Powell-Hestenes-Rockafellar augmented
//! Lagrangian outer loop (hard bounds) or as their L1 + L2 penalty (soft bounds). acados' DDP
//! accepts no inequality constraints; this one does.

use super::{
    cost, has_cost_terms, stage_value, Clock, Deadline, NlpStatus, OcpDefinition, SolveStats,
    Trajectory,
};
use crate::problem::OcpModel;
use crate::real::Real;

/// Settings of the DDP solver.
#[derive(Clone, Copy, Debug)]
pub struct DdpSettings<T> {
    /// Maximum number of DDP iterations over all outer iterations (the seed's `Nlp_max_iter`).
    pub nlp_max_iter: u32,
    /// Tolerance on the projected gradient of the cost with respect to the inputs.
    pub tolerance: T,
    /// Tolerance on the state-bound violation.
    pub constraint_tolerance: T,
    /// Time budget in microseconds; `0` means none.
    pub max_solve_time_us: u64,
    /// Initial regularisation of the input Hessians.
    pub regularization: T,
    /// Initial augmented-Lagrangian penalty.
    pub penalty: T,
    /// Factor by which the penalty grows when the violation does not shrink enough.
    pub penalty_growth: T,
    /// Smallest step length of the forward-pass line search.
    pub min_step: T,
}

impl<T: Real> Default for DdpSettings<T> {
    fn default() -> Self {
        Self {
            nlp_max_iter: 500,
            tolerance: T::lit(1e-8),
            constraint_tolerance: T::lit(1e-6),
            max_solve_time_us: 0,
            regularization: T::lit(1e-9),
            penalty: T::lit(10.0),
            penalty_growth: T::lit(10.0),
            min_step: T::lit(1e-6),
        }
    }
}

/// Multipliers of the state bounds of one node (lower and upper, both non-negative).
#[derive(Clone, Copy, Debug)]
struct BoundMultipliers<T, const NX: usize> {
    lower: [T; NX],
    upper: [T; NX],
}

/// The DDP solver and its memory.
#[derive(Clone, Debug)]
pub struct DdpSolver<T, const NX: usize, const NU: usize, const N: usize> {
    /// Settings.
    pub settings: DdpSettings<T>,
    /// The current iterate (always dynamically consistent from `x0`).
    pub w: Trajectory<T, NX, NU, N>,
    /// Statistics of the last solve.
    pub stats: SolveStats<T>,
    trial: Trajectory<T, NX, NU, N>,
    feedforward: [[T; NU]; N],
    gain: [[[T; NX]; NU]; N],
    multipliers: [BoundMultipliers<T, NX>; N],
    multipliers_n: BoundMultipliers<T, NX>,
    penalty: T,
    regularization: T,
}

/// Quadratic model of a scalar function of the state: gradient and Hessian.
struct Quadratic<T, const NX: usize> {
    grad: [T; NX],
    hess: [[T; NX]; NX],
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize> DdpSolver<T, NX, NU, N> {
    /// A solver with a zero initial guess.
    pub fn new(settings: DdpSettings<T>) -> Self {
        let zero = [T::ZERO; NX];
        let none = BoundMultipliers {
            lower: [T::ZERO; NX],
            upper: [T::ZERO; NX],
        };
        Self {
            settings,
            w: Trajectory::constant(&zero),
            stats: SolveStats::default(),
            trial: Trajectory::constant(&zero),
            feedforward: [[T::ZERO; NU]; N],
            gain: [[[T::ZERO; NX]; NU]; N],
            multipliers: [none; N],
            multipliers_n: none,
            penalty: settings.penalty,
            regularization: settings.regularization,
        }
    }

    /// Sets the initial input guess (states are rolled out at the next solve) and clears the
    /// bound multipliers.
    pub(super) fn set_guess(&mut self, w: &Trajectory<T, NX, NU, N>) {
        self.w = *w;
        let none = BoundMultipliers {
            lower: [T::ZERO; NX],
            upper: [T::ZERO; NX],
        };
        self.multipliers = [none; N];
        self.multipliers_n = none;
        self.penalty = self.settings.penalty;
    }

    /// Solves from the current inputs for the initial state `x0` within `deadline`
    /// ([`NlpSolver::solve_within`](super::NlpSolver::solve_within) shifts the iterate first).
    pub(super) fn iterate_within<M, C>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N>,
        x0: &[T; NX],
        clock: &C,
        deadline: &mut Deadline,
    ) -> NlpStatus
    where
        M: OcpModel<T, NX, NU>,
        C: Clock,
    {
        self.stats = SolveStats::default();
        if !def.accepts(x0) || !has_cost_terms(model, def) {
            return NlpStatus::InvalidInput;
        }
        for k in 0..N {
            for i in 0..NU {
                let u = self.w.u[k][i];
                self.w.u[k][i] =
                    if u.is_finite() { u } else { T::ZERO }.clamp(def.lbu[k][i], def.ubu[k][i]);
            }
        }
        self.w.roll_out(model, x0, &def.interval);
        if !self.w.is_finite() {
            return NlpStatus::NanDetected;
        }
        self.regularization = self.settings.regularization;
        let mut cost = self.total_cost(model, def, &self.w);
        let mut violation = self.violation(def, &self.w);
        let mut iterations = 0u32;
        loop {
            // Inner loop: DDP on the augmented Lagrangian with fixed multipliers.
            let mut converged = false;
            while iterations < self.settings.nlp_max_iter {
                if !deadline.allows(clock) {
                    self.stats.iterations = iterations;
                    return NlpStatus::Timeout;
                }
                iterations += 1;
                clock.charge(cost::BACKWARD_PASS_US + cost::EVALUATION_US);
                let Some((gradient, expected)) = self.backward_pass(model, def) else {
                    self.regularization = (self.regularization * T::lit(10.0)).max(T::lit(1e-6));
                    if self.regularization > T::lit(1e10) {
                        self.stats.iterations = iterations;
                        return NlpStatus::NanDetected;
                    }
                    continue;
                };
                if gradient <= self.settings.tolerance {
                    converged = true;
                    break;
                }
                match self.forward_pass(model, def, x0, cost, expected) {
                    Some(new_cost) => {
                        core::mem::swap(&mut self.w, &mut self.trial);
                        cost = new_cost;
                        self.regularization =
                            (self.regularization * T::lit(0.3)).max(self.settings.regularization);
                    }
                    None => {
                        self.regularization =
                            (self.regularization * T::lit(10.0)).max(T::lit(1e-6));
                        if self.regularization > T::lit(1e10) {
                            self.stats.iterations = iterations;
                            self.stats.cost = cost;
                            return NlpStatus::MinStep;
                        }
                    }
                }
            }
            self.stats.iterations = iterations;
            self.stats.cost = cost;
            let new_violation = self.violation(def, &self.w);
            self.stats.kkt.inequality = new_violation;
            if converged && new_violation <= self.settings.constraint_tolerance {
                return NlpStatus::Success;
            }
            if !converged {
                return NlpStatus::MaxIterations;
            }
            // Outer loop: first-order multiplier update, penalty growth on slow progress.
            self.update_multipliers(def);
            if new_violation > T::lit(0.25) * violation {
                self.penalty *= self.settings.penalty_growth;
            }
            violation = new_violation;
            cost = self.total_cost(model, def, &self.w);
        }
    }

    /// The augmented-Lagrangian terms of one node: value, and gradient and Hessian added into `q`.
    #[allow(clippy::too_many_arguments)]
    fn bound_terms(
        &self,
        def: &OcpDefinition<T, NX, NU, N>,
        x: &[T; NX],
        lb: &[T; NX],
        ub: &[T; NX],
        mult: &BoundMultipliers<T, NX>,
        mut q: Option<&mut Quadratic<T, NX>>,
    ) -> T {
        let rho = self.penalty;
        let half = T::lit(0.5);
        let mut value = T::ZERO;
        for i in 0..NX {
            if def.soft[i] {
                let over = x[i] - ub[i];
                let under = lb[i] - x[i];
                let (v, sign) = if over > T::ZERO {
                    (over, T::ONE)
                } else if under > T::ZERO {
                    (under, -T::ONE)
                } else {
                    continue;
                };
                value += def.soft_linear * v + half * def.soft_quadratic * v * v;
                if let Some(q) = q.as_deref_mut() {
                    q.grad[i] += sign * (def.soft_linear + def.soft_quadratic * v);
                    q.hess[i][i] += def.soft_quadratic;
                }
                continue;
            }
            if ub[i].is_finite() {
                let s = (x[i] - ub[i] + mult.upper[i] / rho).max(T::ZERO);
                value += half * rho * s * s - half * mult.upper[i] * mult.upper[i] / rho;
                if s > T::ZERO {
                    if let Some(q) = q.as_deref_mut() {
                        q.grad[i] += rho * s;
                        q.hess[i][i] += rho;
                    }
                }
            }
            if lb[i].is_finite() {
                let s = (lb[i] - x[i] + mult.lower[i] / rho).max(T::ZERO);
                value += half * rho * s * s - half * mult.lower[i] * mult.lower[i] / rho;
                if s > T::ZERO {
                    if let Some(q) = q.as_deref_mut() {
                        q.grad[i] -= rho * s;
                        q.hess[i][i] += rho;
                    }
                }
            }
        }
        value
    }

    /// Cost plus augmented-Lagrangian terms of a trajectory.
    fn total_cost<M: OcpModel<T, NX, NU>>(
        &self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N>,
        w: &Trajectory<T, NX, NU, N>,
    ) -> T {
        let mut cost = T::ZERO;
        for k in 0..N {
            cost += stage_value(model, def, k, &w.x[k], &w.u[k]);
            if k > 0 {
                cost += self.bound_terms(
                    def,
                    &w.x[k],
                    &def.lbx[k],
                    &def.ubx[k],
                    &self.multipliers[k],
                    None,
                );
            }
        }
        cost += def.terminal_quadratic(model, &w.x_n).value;
        cost += self.bound_terms(
            def,
            &w.x_n,
            &def.lbx_n,
            &def.ubx_n,
            &self.multipliers_n,
            None,
        );
        cost
    }

    /// The largest violation of a hard state bound.
    fn violation(&self, def: &OcpDefinition<T, NX, NU, N>, w: &Trajectory<T, NX, NU, N>) -> T {
        let mut v = T::ZERO;
        for k in 0..=N {
            let (x, lb, ub) = if k < N {
                (&w.x[k], &def.lbx[k], &def.ubx[k])
            } else {
                (&w.x_n, &def.lbx_n, &def.ubx_n)
            };
            if k == 0 {
                continue;
            }
            for i in 0..NX {
                if !def.soft[i] {
                    v = v.max(lb[i] - x[i]).max(x[i] - ub[i]);
                }
            }
        }
        v
    }

    fn update_multipliers(&mut self, def: &OcpDefinition<T, NX, NU, N>) {
        let rho = self.penalty;
        let update = |m: &mut BoundMultipliers<T, NX>, x: &[T; NX], lb: &[T; NX], ub: &[T; NX]| {
            for i in 0..NX {
                if ub[i].is_finite() {
                    m.upper[i] = (m.upper[i] + rho * (x[i] - ub[i])).max(T::ZERO);
                }
                if lb[i].is_finite() {
                    m.lower[i] = (m.lower[i] + rho * (lb[i] - x[i])).max(T::ZERO);
                }
            }
        };
        for k in 1..N {
            update(
                &mut self.multipliers[k],
                &self.w.x[k],
                &def.lbx[k],
                &def.ubx[k],
            );
        }
        update(&mut self.multipliers_n, &self.w.x_n, &def.lbx_n, &def.ubx_n);
    }

    /// The backward pass: gains, the projected gradient (infinity norm) and the expected cost
    /// reduction terms `(k' Qu, 1/2 k' Quu k)` summed over stages; `None` when a stage's input
    /// Hessian is not positive definite.
    fn backward_pass<M: OcpModel<T, NX, NU>>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N>,
    ) -> Option<(T, (T, T))> {
        let term = def.terminal_quadratic(model, &self.w.x_n);
        let mut v = Quadratic {
            grad: term.grad,
            hess: term.hess,
        };
        self.bound_terms(
            def,
            &self.w.x_n,
            &def.lbx_n,
            &def.ubx_n,
            &self.multipliers_n,
            Some(&mut v),
        );
        let mut gradient = T::ZERO;
        let mut expected = (T::ZERO, T::ZERO);
        for k in (0..N).rev() {
            let x = self.w.x[k];
            let u = self.w.u[k];
            let sens = model.discrete_sensitivity(&x, &u, def.interval[k]);
            let (a, b) = (&sens.a, &sens.b);
            let scale = def.scaling[k];
            let stage = model.stage_term(def.stage_cost, &x, &u, &def.x_ref[k], &def.q);
            let mut l = match &stage {
                Some(st) => Quadratic {
                    grad: st.grad_x,
                    hess: st.hess_xx,
                },
                None => {
                    let sq = model.state_cost(def.stage_cost, &x, &def.x_ref[k], &def.q);
                    Quadratic {
                        grad: sq.grad,
                        hess: sq.hess,
                    }
                }
            };
            for i in 0..NX {
                l.grad[i] *= scale;
                for j in 0..NX {
                    l.hess[i][j] *= scale;
                }
            }
            if k > 0 {
                self.bound_terms(
                    def,
                    &x,
                    &def.lbx[k],
                    &def.ubx[k],
                    &self.multipliers[k],
                    Some(&mut l),
                );
            }
            // vxx_a = Vxx A, vxx_b = Vxx B.
            let mut vxx_a = [[T::ZERO; NX]; NX];
            let mut vxx_b = [[T::ZERO; NU]; NX];
            for i in 0..NX {
                for j in 0..NX {
                    let mut s = T::ZERO;
                    for m in 0..NX {
                        s += v.hess[i][m] * a[m][j];
                    }
                    vxx_a[i][j] = s;
                }
                for j in 0..NU {
                    let mut s = T::ZERO;
                    for m in 0..NX {
                        s += v.hess[i][m] * b[m][j];
                    }
                    vxx_b[i][j] = s;
                }
            }
            let mut qx = l.grad;
            let mut qxx = l.hess;
            for i in 0..NX {
                for m in 0..NX {
                    qx[i] += a[m][i] * v.grad[m];
                }
                for j in 0..NX {
                    let mut s = T::ZERO;
                    for m in 0..NX {
                        s += a[m][i] * vxx_a[m][j];
                    }
                    qxx[i][j] += s;
                }
            }
            let mut qu = [T::ZERO; NU];
            let mut quu = [[T::ZERO; NU]; NU];
            let mut qux = [[T::ZERO; NX]; NU];
            for i in 0..NU {
                match &stage {
                    Some(st) => {
                        qu[i] = scale * st.grad_u[i];
                        for j in 0..NU {
                            quu[i][j] = scale * st.hess_uu[i][j];
                        }
                        quu[i][i] += self.regularization;
                    }
                    None => {
                        qu[i] = scale * def.r[i] * (u[i] - def.u_ref[k][i]);
                        quu[i][i] = scale * def.r[i] + self.regularization;
                    }
                }
                for m in 0..NX {
                    qu[i] += b[m][i] * v.grad[m];
                }
                for j in 0..NU {
                    let mut s = T::ZERO;
                    for m in 0..NX {
                        s += b[m][i] * vxx_b[m][j];
                    }
                    quu[i][j] += s;
                }
                for j in 0..NX {
                    let mut s = T::ZERO;
                    for m in 0..NX {
                        s += b[m][i] * vxx_a[m][j];
                    }
                    qux[i][j] = match &stage {
                        Some(st) => scale * st.hess_xu[j][i] + s,
                        None => s,
                    };
                }
            }
            let mut lo = [T::ZERO; NU];
            let mut hi = [T::ZERO; NU];
            for i in 0..NU {
                lo[i] = def.lbu[k][i] - u[i];
                hi[i] = def.ubu[k][i] - u[i];
            }
            let (du, free) = box_qp(&quu, &qu, &lo, &hi, &self.feedforward[k])?;
            // Projected gradient at the nominal inputs.
            for i in 0..NU {
                let g = qu[i];
                let blocked =
                    (lo[i] >= T::ZERO && g > T::ZERO) || (hi[i] <= T::ZERO && g < T::ZERO);
                if !blocked {
                    gradient = gradient.max(g.abs());
                }
            }
            let gain = free_gain(&quu, &qux, &free)?;
            self.feedforward[k] = du;
            self.gain[k] = gain;
            // Value function update.
            let mut quu_k = [T::ZERO; NU];
            for i in 0..NU {
                for j in 0..NU {
                    quu_k[i] += quu[i][j] * du[j];
                }
                expected.0 += du[i] * qu[i];
                expected.1 += T::lit(0.5) * du[i] * quu_k[i];
            }
            for i in 0..NX {
                let mut g = qx[i];
                for j in 0..NU {
                    g += gain[j][i] * (quu_k[j] + qu[j]) + qux[j][i] * du[j];
                }
                v.grad[i] = g;
            }
            for i in 0..NX {
                for j in 0..NX {
                    let mut h = qxx[i][j];
                    for m in 0..NU {
                        let mut kq = T::ZERO;
                        for n in 0..NU {
                            kq += quu[m][n] * gain[n][j];
                        }
                        h += gain[m][i] * kq + gain[m][i] * qux[m][j] + qux[m][i] * gain[m][j];
                    }
                    v.hess[i][j] = h;
                }
            }
            for i in 0..NX {
                for j in 0..i {
                    let s = T::lit(0.5) * (v.hess[i][j] + v.hess[j][i]);
                    v.hess[i][j] = s;
                    v.hess[j][i] = s;
                }
            }
            if !v.grad.iter().all(|g| g.is_finite()) {
                return None;
            }
        }
        Some((gradient, expected))
    }

    /// Forward pass with a backtracking line search; the accepted trajectory is left in
    /// `self.trial` and its cost returned.
    fn forward_pass<M: OcpModel<T, NX, NU>>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N>,
        x0: &[T; NX],
        cost: T,
        expected: (T, T),
    ) -> Option<T> {
        let mut alpha = T::ONE;
        while alpha >= self.settings.min_step {
            let mut x = *x0;
            for k in 0..N {
                self.trial.x[k] = x;
                for i in 0..NU {
                    let mut u = self.w.u[k][i] + alpha * self.feedforward[k][i];
                    for j in 0..NX {
                        u += self.gain[k][i][j] * (x[j] - self.w.x[k][j]);
                    }
                    self.trial.u[k][i] = u.clamp(def.lbu[k][i], def.ubu[k][i]);
                }
                x = model.discrete(&x, &self.trial.u[k], def.interval[k]);
            }
            self.trial.x_n = x;
            let new_cost = self.total_cost(model, def, &self.trial);
            let predicted = -(alpha * expected.0 + alpha * alpha * expected.1);
            let decrease = cost - new_cost;
            if new_cost.is_finite()
                && (decrease > T::lit(1e-4) * predicted.max(T::ZERO)
                    || (decrease >= T::ZERO && predicted <= T::EPSILON * cost.abs()))
            {
                return Some(new_cost);
            }
            alpha *= T::lit(0.5);
        }
        None
    }
}

/// Cholesky factorisation of the sub-matrix of `h` on the `free` indices (others get an
/// identity row); `None` if not positive definite.
fn masked_cholesky<T: Real, const NU: usize>(
    h: &[[T; NU]; NU],
    free: &[bool; NU],
) -> Option<[[T; NU]; NU]> {
    let mut l = [[T::ZERO; NU]; NU];
    for i in 0..NU {
        if !free[i] {
            l[i][i] = T::ONE;
            continue;
        }
        for j in 0..=i {
            if !free[j] {
                continue;
            }
            let mut s = h[i][j];
            for m in 0..j {
                s -= l[i][m] * l[j][m];
            }
            if i == j {
                if !(s > T::ZERO) {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    Some(l)
}

/// Solves `L L' z = rhs` on the free indices (`z = 0` elsewhere).
fn masked_solve<T: Real, const NU: usize>(
    l: &[[T; NU]; NU],
    free: &[bool; NU],
    rhs: &[T; NU],
) -> [T; NU] {
    let mut z = [T::ZERO; NU];
    for i in 0..NU {
        if free[i] {
            let mut s = rhs[i];
            for m in 0..i {
                s -= l[i][m] * z[m];
            }
            z[i] = s / l[i][i];
        }
    }
    for i in (0..NU).rev() {
        if free[i] {
            let mut s = z[i];
            for m in i + 1..NU {
                s -= l[m][i] * z[m];
            }
            z[i] = s / l[i][i];
        } else {
            z[i] = T::ZERO;
        }
    }
    z
}

/// Projected Newton on `min 1/2 d' H d + g' d, lo <= d <= hi` from the warm start `d0`.
/// Returns the minimiser and which inputs are free (not at a bound pushing outward).
fn box_qp<T: Real, const NU: usize>(
    h: &[[T; NU]; NU],
    g: &[T; NU],
    lo: &[T; NU],
    hi: &[T; NU],
    d0: &[T; NU],
) -> Option<([T; NU], [bool; NU])> {
    let model = |d: &[T; NU]| {
        let mut v = T::ZERO;
        for i in 0..NU {
            let mut hd = T::ZERO;
            for j in 0..NU {
                hd += h[i][j] * d[j];
            }
            v += d[i] * (g[i] + T::lit(0.5) * hd);
        }
        v
    };
    let mut d = [T::ZERO; NU];
    for i in 0..NU {
        d[i] = if d0[i].is_finite() { d0[i] } else { T::ZERO }.clamp(lo[i], hi[i]);
    }
    let mut free = [true; NU];
    // A handful of iterations suffices for the one or two inputs of the pendulum.
    const MAX_ITERATIONS: usize = 30;
    for _ in 0..MAX_ITERATIONS {
        let mut grad = *g;
        for i in 0..NU {
            for j in 0..NU {
                grad[i] += h[i][j] * d[j];
            }
        }
        for i in 0..NU {
            free[i] =
                !((d[i] <= lo[i] && grad[i] > T::ZERO) || (d[i] >= hi[i] && grad[i] < T::ZERO));
        }
        let l = masked_cholesky(h, &free)?;
        let mut neg = [T::ZERO; NU];
        for i in 0..NU {
            neg[i] = -grad[i];
        }
        let step = masked_solve(&l, &free, &neg);
        if step.iter().all(|s| s.abs() <= T::EPSILON * T::lit(1e3)) {
            break;
        }
        let value = model(&d);
        let mut alpha = T::ONE;
        let mut moved = false;
        while alpha > T::lit(1e-10) {
            let mut trial = d;
            for i in 0..NU {
                trial[i] = (d[i] + alpha * step[i]).clamp(lo[i], hi[i]);
            }
            if model(&trial) <= value {
                moved = trial != d;
                d = trial;
                break;
            }
            alpha *= T::lit(0.5);
        }
        if !moved {
            break;
        }
    }
    // Final free set at the solution.
    let mut grad = *g;
    for i in 0..NU {
        for j in 0..NU {
            grad[i] += h[i][j] * d[j];
        }
        free[i] = !((d[i] <= lo[i] && grad[i] >= T::ZERO) || (d[i] >= hi[i] && grad[i] <= T::ZERO));
    }
    Some((d, free))
}

/// Feedback gains on the free inputs: `K_F = -H_FF^{-1} Qux_F`, zero rows for clamped inputs.
fn free_gain<T: Real, const NX: usize, const NU: usize>(
    h: &[[T; NU]; NU],
    qux: &[[T; NX]; NU],
    free: &[bool; NU],
) -> Option<[[T; NX]; NU]> {
    let l = masked_cholesky(h, free)?;
    let mut gain = [[T::ZERO; NX]; NU];
    for j in 0..NX {
        let mut rhs = [T::ZERO; NU];
        for i in 0..NU {
            rhs[i] = -qux[i][j];
        }
        let col = masked_solve(&l, free, &rhs);
        for i in 0..NU {
            gain[i][j] = col[i];
        }
    }
    Some(gain)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nlp::test_models::Pendulum;
    use crate::nlp::{NlpSolver, NoClock};

    const N: usize = 40;
    const UMAX: f64 = 8.0;

    fn swing_up() -> OcpDefinition<f64, 2, 1, N> {
        let mut def = OcpDefinition::new(2.0);
        def.set_x_ref(&[core::f64::consts::PI, 0.0]);
        def.q = [1.0, 0.1];
        def.r = [0.01];
        def.q_terminal = [100.0, 10.0];
        def.set_input_bounds([-UMAX], [UMAX]);
        def
    }

    #[test]
    fn converges_and_respects_input_bounds() {
        let model = Pendulum { g: 9.81 };
        let def = swing_up();
        let mut ddp = DdpSolver::<f64, 2, 1, N>::new(DdpSettings::default());
        let status = ddp.solve(&model, &def, &[0.0, 0.0], 0.0, &NoClock);
        assert_eq!(status, NlpStatus::Success, "{:?}", ddp.stats);
        assert!(ddp.w.u.iter().all(|u| u[0].abs() <= UMAX + 1e-12));
        // The bound is active somewhere: a weak pendulum must pump.
        assert!(ddp.w.u.iter().any(|u| u[0].abs() > UMAX - 1e-9));
        assert!(
            (ddp.w.x_n[0] - core::f64::consts::PI).abs() < 0.3,
            "{:?}",
            ddp.w.x_n
        );
    }

    #[test]
    fn respects_state_bounds_through_the_augmented_lagrangian() {
        let model = Pendulum { g: 9.81 };
        let mut def = swing_up();
        def.set_state_bounds([-10.0, -2.5], [10.0, 2.5], false);
        let mut ddp = DdpSolver::<f64, 2, 1, N>::new(DdpSettings::default());
        let status = ddp.solve(&model, &def, &[0.0, 0.0], 0.0, &NoClock);
        assert_eq!(status, NlpStatus::Success, "{:?}", ddp.stats);
        for k in 1..N {
            assert!(
                ddp.w.x[k][1].abs() <= 2.5 + 1e-6,
                "node {k}: {:?}",
                ddp.w.x[k]
            );
        }
        // Without the bound the optimum would exceed it.
        let mut free = DdpSolver::<f64, 2, 1, N>::new(DdpSettings::default());
        free.solve(&model, &swing_up(), &[0.0, 0.0], 0.0, &NoClock);
        let peak = free.w.x.iter().map(|x| x[1].abs()).fold(0.0, f64::max);
        assert!(peak > 2.5, "unconstrained peak speed {peak}");
    }

    #[test]
    fn box_qp_matches_enumeration() {
        let h = [[2.0, 0.5], [0.5, 1.0]];
        for &(g0, g1) in &[(1.0, -3.0), (-5.0, -5.0), (0.1, 0.2), (4.0, 4.0)] {
            let g = [g0, g1];
            let (lo, hi) = ([-1.0, -1.0], [1.0, 1.0]);
            let (d, _) = box_qp(&h, &g, &lo, &hi, &[0.0, 0.0]).unwrap();
            // Brute-force minimum on a fine grid.
            let f = |a: f64, b: f64| {
                0.5 * (h[0][0] * a * a + 2.0 * h[0][1] * a * b + h[1][1] * b * b) + g0 * a + g1 * b
            };
            let mut best = f64::INFINITY;
            for i in 0..=400 {
                for j in 0..=400 {
                    best = best.min(f(-1.0 + i as f64 / 200.0, -1.0 + j as f64 / 200.0));
                }
            }
            assert!(f(d[0], d[1]) <= best + 1e-9, "g = {g:?}: {d:?}");
        }
    }
}
