//! Gauss-Newton SQP with an L1-merit backtracking line search (and, in [`super::rti`], its
//! real-time iteration).

use super::{
    apply_step, blend_multipliers, cost, cost_slope, evaluate, has_cost_terms,
    has_path_constraints, kkt_residual, linearize, max_multiplier, Clock, Deadline, Evaluation,
    NlpStatus, OcpDefinition, SolveStats, Trajectory,
};
use crate::problem::OcpModel;
use crate::qp::{OcpQp, OcpQpSolution, OcpQpSolver, QpStatus};
use crate::real::Real;

/// Merit changes within this many machine epsilons of its value are rounding, not ascent.
const ROUNDING_EPSILONS: f64 = 10.0;

/// Settings of the SQP solver.
#[derive(Clone, Copy, Debug)]
pub struct SqpSettings<T> {
    /// Maximum number of SQP iterations (the seed's `Nlp_max_iter`).
    pub nlp_max_iter: u32,
    /// Tolerance on the KKT residual (infinity norm).
    pub kkt_tolerance: T,
    /// Levenberg-Marquardt regularisation added to every Hessian diagonal.
    pub levenberg_marquardt: T,
    /// Time budget in microseconds (the seed's `max_solve_time`); `0` means none.
    pub max_solve_time_us: u64,
    /// Armijo sufficient-decrease constant of the line search.
    pub armijo: T,
    /// Smallest step length the line search tries before giving up.
    pub min_step: T,
}

impl<T: Real> Default for SqpSettings<T> {
    fn default() -> Self {
        Self {
            nlp_max_iter: 500,
            kkt_tolerance: T::lit(1e-8),
            levenberg_marquardt: T::ZERO,
            max_solve_time_us: 0,
            armijo: T::lit(1e-4),
            min_step: T::lit(1e-6),
        }
    }
}

/// The SQP and SQP-RTI solver: the iterate, its multipliers, the QP and its solver, all sized at
/// compile time and reused by every solve.
#[derive(Clone, Debug)]
pub struct SqpSolver<T, S, const NX: usize, const NU: usize, const N: usize, const NC: usize = 0> {
    /// Settings.
    pub settings: SqpSettings<T>,
    /// The QP solver.
    pub qp_solver: S,
    /// The current iterate (the solution after a solve).
    pub w: Trajectory<T, NX, NU, N>,
    /// The NLP multipliers (dynamics and bounds) at `w` ([`Self::lam`]) and the QP's step:
    /// `sols[lam_at]` and the other one. An RTI feedback's step, taken in full, becomes the
    /// multipliers by swapping the roles (no copy of the solution).
    pub(super) sols: [OcpQpSolution<T, NX, NU, N, NC>; 2],
    /// Which of `sols` holds the multipliers (0 or 1).
    lam_at: usize,
    /// Statistics of the last solve.
    pub stats: SolveStats<T>,
    pub(super) qp: OcpQp<T, NX, NU, N, NC>,
    trial: Trajectory<T, NX, NU, N>,
    merit_penalty: T,
    /// The forecast of one QP iteration of an RTI feedback from earlier calls, us (`0`: none;
    /// see [`crate::controller::learn`]).
    pub(super) qp_iteration_us: u64,
    /// Whether `lam.pi` is still to be filled from `qp` (after an RTI feedback).
    pub(super) pi_pending: bool,
}

impl<T, S, const NX: usize, const NU: usize, const N: usize, const NC: usize>
    SqpSolver<T, S, NX, NU, N, NC>
where
    T: Real,
    S: OcpQpSolver<T, NX, NU, N, NC>,
{
    /// A solver with a zero initial guess.
    pub fn new(settings: SqpSettings<T>, qp_solver: S) -> Self {
        let zero = [T::ZERO; NX];
        Self {
            settings,
            qp_solver,
            w: Trajectory::constant(&zero),
            sols: [OcpQpSolution::new(); 2],
            lam_at: 0,
            stats: SolveStats::default(),
            qp: OcpQp::new(),
            trial: Trajectory::constant(&zero),
            merit_penalty: T::ZERO,
            qp_iteration_us: 0,
            pi_pending: false,
        }
    }

    /// The NLP multipliers (dynamics and bounds) at the iterate. After an RTI feedback the
    /// dynamics multipliers `pi` are filled only by a solve that follows it (the feedback needs
    /// none of them: [`OcpQpSolver::feedback_primal_until`]); the next preparation, whose
    /// feedback replaces the multipliers, sets them to zero instead.
    pub fn lam(&self) -> &OcpQpSolution<T, NX, NU, N, NC> {
        &self.sols[self.lam_at]
    }

    /// Index in `sols` of the QP's step (the one that is not the multipliers).
    pub(super) fn step_at(&self) -> usize {
        1 - self.lam_at
    }

    /// The QP's step of the last solve or feedback.
    pub(super) fn step(&self) -> &OcpQpSolution<T, NX, NU, N, NC> {
        &self.sols[self.step_at()]
    }

    /// The step's buffer becomes the multipliers (after a full step: `lam = step`, without
    /// copying it); the old multipliers' buffer is the next step's.
    pub(super) fn take_step_as_multipliers(&mut self) {
        self.lam_at = self.step_at();
    }

    /// Sets the initial guess and clears the multipliers.
    pub(super) fn set_guess(&mut self, w: &Trajectory<T, NX, NU, N>) {
        self.w = *w;
        self.sols[self.lam_at] = OcpQpSolution::new();
        self.pi_pending = false;
        self.merit_penalty = T::ZERO;
    }

    /// Fills `lam.pi` if an RTI feedback left it (before `qp` is linearised anew).
    pub(super) fn complete_multipliers(&mut self) {
        if self.pi_pending {
            self.sols[self.lam_at].fill_pi(&self.qp);
            self.pi_pending = false;
        }
    }

    /// Zeroes `lam.pi` if an RTI feedback left it, instead of filling it: for an RTI
    /// preparation, which linearises anew (the QP `pi` would come from is then gone) and whose
    /// feedback replaces the multipliers with its step, so that only a full SQP iteration
    /// started instead of that feedback could read them (its KKT test and merit penalty; it
    /// starts from `pi = 0` then, as after a new guess). Filling them took 4 000 of the
    /// Cortex-M4F's 146 000 instructions of a preparation.
    pub(super) fn drop_pending_multipliers(&mut self) {
        if self.pi_pending {
            self.sols[self.lam_at].pi = [[T::ZERO; NX]; N];
            self.pi_pending = false;
        }
    }

    /// The QP of the last linearisation.
    pub fn qp(&self) -> &OcpQp<T, NX, NU, N, NC> {
        &self.qp
    }

    /// Runs SQP iterations from the current iterate until the KKT residual is below tolerance,
    /// the iteration limit or `deadline`. The iterate is left at the best point reached
    /// ([`NlpSolver::solve_within`](super::NlpSolver::solve_within) shifts it first).
    pub(super) fn iterate_within<M, C>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N, NC>,
        x0: &[T; NX],
        clock: &C,
        deadline: &mut Deadline,
    ) -> NlpStatus
    where
        M: OcpModel<T, NX, NU>,
        C: Clock,
    {
        self.stats = SolveStats::default();
        self.complete_multipliers();
        if !def.accepts(x0)
            || !has_path_constraints::<M, T, NX, NU, NC>(model, x0)
            || !has_cost_terms(model, def)
        {
            return NlpStatus::InvalidInput;
        }
        if !self.w.is_finite() {
            self.w = Trajectory::constant(x0);
            self.sols[self.lam_at] = OcpQpSolution::new();
            self.pi_pending = false;
        }
        let mut current: Option<Evaluation<T>> = None;
        for iter in 0..=self.settings.nlp_max_iter {
            clock.charge(cost::LINEARIZATION_US);
            let Some(cost) = linearize(
                model,
                def,
                &self.w,
                self.settings.levenberg_marquardt,
                &mut self.qp,
            ) else {
                return NlpStatus::NanDetected;
            };
            self.stats.cost = cost;
            for i in 0..NX {
                self.qp.x0[i] = x0[i] - self.w.x[0][i];
            }
            self.stats.kkt = kkt_residual(&self.qp, def, &self.w, x0, self.lam());
            if self.stats.kkt.max() <= self.settings.kkt_tolerance {
                return NlpStatus::Success;
            }
            if iter == self.settings.nlp_max_iter {
                break;
            }
            if !deadline.allows(clock) {
                return NlpStatus::Timeout;
            }
            // The QP keeps the slack the iteration's start kept (an iteration's forecast: what
            // a caller after the solve, an RTI step after a warm start, counts on); on a
            // modelled clock, which does not advance inside the QP, it is never cut.
            let mut qp_deadline = deadline.nested(clock, deadline.forecast());
            let s = self.step_at();
            let status = self
                .qp_solver
                .solve_until(&self.qp, &mut self.sols[s], &mut || {
                    qp_deadline.allows(clock)
                });
            let qp_iterations = self.sols[s].iterations;
            self.stats.qp_iterations += qp_iterations;
            clock.charge(cost::QP_SOLVE_US + cost::QP_ITERATION_US * u64::from(qp_iterations));
            if status == QpStatus::Timeout {
                // The budget ran out inside the QP: the iterate (the best so far) stays, and the
                // caller's forecast of an iteration learns that this one did not fit.
                deadline.cut(clock);
                return NlpStatus::Timeout;
            }
            if !matches!(status, QpStatus::Solved | QpStatus::MaxIterations) {
                return NlpStatus::QpFailure(status);
            }
            let here = match current {
                Some(e) => e,
                None => evaluate(model, def, &self.w, x0),
            };
            match self.line_search(model, def, x0, &here, clock) {
                Some((alpha, e)) => {
                    core::mem::swap(&mut self.w, &mut self.trial);
                    let [a, b] = &mut self.sols;
                    let (lam, step) = if self.lam_at == 0 { (a, &*b) } else { (b, &*a) };
                    blend_multipliers(lam, step, alpha);
                    current = Some(e);
                }
                None => return NlpStatus::MinStep,
            }
            self.stats.iterations = iter + 1;
        }
        NlpStatus::MaxIterations
    }

    /// Backtracking on the L1 merit function `cost + soft penalty + mu * violation`; leaves the
    /// accepted point in `self.trial`.
    fn line_search<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N, NC>,
        x0: &[T; NX],
        here: &Evaluation<T>,
        clock: &C,
    ) -> Option<(T, Evaluation<T>)> {
        // The penalty must exceed the multipliers for the QP step to descend the merit.
        let needed = T::lit(1.1) * max_multiplier(self.step());
        self.merit_penalty = self.merit_penalty.max(needed);
        let mu = self.merit_penalty;
        let merit = |e: &Evaluation<T>| e.cost + e.soft_penalty + mu * e.violation;
        let merit0 = merit(here);
        let slope = (cost_slope(&self.qp, self.step()) - mu * here.violation).min(T::ZERO);
        // Near convergence the merit changes by less than its rounding error.
        let rounding = T::lit(ROUNDING_EPSILONS) * T::EPSILON * merit0.abs();
        let mut alpha = T::ONE;
        while alpha >= self.settings.min_step {
            apply_step(&self.w, &self.sols[1 - self.lam_at], alpha, &mut self.trial);
            clock.charge(cost::EVALUATION_US);
            let e = evaluate(model, def, &self.trial, x0);
            let m = merit(&e);
            if m.is_finite() && m <= merit0 + self.settings.armijo * alpha * slope + rounding {
                return Some((alpha, e));
            }
            alpha *= T::lit(0.5);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(feature = "ddp")]
    use crate::nlp::ddp::{DdpSettings, DdpSolver};
    use crate::nlp::test_models::{DoubleIntegrator, Pendulum};
    use crate::nlp::{NlpSolver, NoClock};
    use crate::qp::CondensingActiveSet;

    const N: usize = 30;
    type Dense = CondensingActiveSet<f64, 2, 1, N, N>;

    /// The finite-horizon LQR by the backward Riccati recursion, rolled out from `x0`.
    fn lqr(def: &OcpDefinition<f64, 2, 1, N>, x0: [f64; 2]) -> [f64; N] {
        let dt = def.interval[0];
        let a = [[1.0, dt], [0.0, 1.0]];
        let b = [0.5 * dt * dt, dt];
        let mut p = def.p_terminal;
        p[0][0] += def.q_terminal[0];
        p[1][1] += def.q_terminal[1];
        let mut gains = [[0.0; 2]; N];
        for k in (0..N).rev() {
            // K = (R + B'PB)^-1 B'PA, P = Q + A'PA - A'PB K.
            let pb = [
                p[0][0] * b[0] + p[0][1] * b[1],
                p[1][0] * b[0] + p[1][1] * b[1],
            ];
            let s = def.r[0] + b[0] * pb[0] + b[1] * pb[1];
            let bpa = [
                pb[0] * a[0][0] + pb[1] * a[1][0],
                pb[0] * a[0][1] + pb[1] * a[1][1],
            ];
            let kk = [bpa[0] / s, bpa[1] / s];
            gains[k] = kk;
            let mut pa = [[0.0; 2]; 2];
            for i in 0..2 {
                for j in 0..2 {
                    pa[i][j] = p[i][0] * a[0][j] + p[i][1] * a[1][j];
                }
            }
            let mut next = [[0.0; 2]; 2];
            for i in 0..2 {
                for j in 0..2 {
                    let apa = a[0][i] * pa[0][j] + a[1][i] * pa[1][j];
                    next[i][j] = def.q[i] * f64::from(u8::from(i == j)) + apa - bpa[i] * kk[j];
                }
            }
            p = next;
        }
        let mut x = x0;
        let mut u = [0.0; N];
        for k in 0..N {
            u[k] = -(gains[k][0] * x[0] + gains[k][1] * x[1]);
            x = [x[0] + dt * x[1] + 0.5 * dt * dt * u[k], x[1] + dt * u[k]];
        }
        u
    }

    #[test]
    fn unconstrained_linear_quadratic_gives_the_lqr_solution() {
        let mut def = OcpDefinition::<f64, 2, 1, N>::new(3.0);
        def.q = [2.0, 0.5];
        def.r = [0.1];
        def.q_terminal = [20.0, 5.0];
        let x0 = [1.0, -0.5];
        let mut sqp = SqpSolver::new(SqpSettings::default(), Dense::default());
        let status = sqp.solve(&DoubleIntegrator, &def, &x0, 0.0, &NoClock);
        assert_eq!(status, NlpStatus::Success);
        assert!(sqp.stats.iterations <= 2, "{:?}", sqp.stats);
        let reference = lqr(&def, x0);
        for k in 0..N {
            assert!((sqp.w.u[k][0] - reference[k]).abs() < 1e-9, "k = {k}");
        }
    }

    /// With the infinite-horizon cost-to-go as the terminal weight (`lqr::terminal_weight`),
    /// the finite horizon's plan is the infinite horizon's: every input is the stationary LQR
    /// gain's on the plan's own state, and a full terminal matrix enters as the recursion says.
    #[test]
    fn the_riccati_terminal_weight_makes_the_horizon_infinite() {
        let mut def = OcpDefinition::<f64, 2, 1, N>::new(3.0);
        def.q = [2.0, 0.5];
        def.r = [0.1];
        def.q_terminal = [0.0, 0.0];
        def.p_terminal = crate::lqr::terminal_weight(&DoubleIntegrator, &def).unwrap();
        assert!(def.p_terminal[0][1] != 0.0 && def.is_valid());
        let x0 = [1.0, -0.5];
        let mut sqp = SqpSolver::new(SqpSettings::default(), Dense::default());
        assert_eq!(
            sqp.solve(&DoubleIntegrator, &def, &x0, 0.0, &NoClock),
            NlpStatus::Success
        );
        let reference = lqr(&def, x0);
        let (p, dt) = (def.p_terminal, def.interval[0]);
        let (a, b) = ([[1.0, dt], [0.0, 1.0]], [0.5 * dt * dt, dt]);
        let pb = [
            p[0][0] * b[0] + p[0][1] * b[1],
            p[1][0] * b[0] + p[1][1] * b[1],
        ];
        let s = def.r[0] + b[0] * pb[0] + b[1] * pb[1];
        let gain = [
            (pb[0] * a[0][0] + pb[1] * a[1][0]) / s,
            (pb[0] * a[0][1] + pb[1] * a[1][1]) / s,
        ];
        for k in 0..N {
            let x = sqp.w.x[k];
            let stationary = -(gain[0] * x[0] + gain[1] * x[1]);
            assert!((sqp.w.u[k][0] - reference[k]).abs() < 1e-9, "k = {k}");
            assert!((sqp.w.u[k][0] - stationary).abs() < 1e-8, "k = {k}");
        }
        // Not symmetric: refused.
        def.p_terminal[0][1] += 1.0;
        assert!(!def.is_valid());
    }

    fn pendulum_swing_up() -> OcpDefinition<f64, 2, 1, N> {
        let mut def = OcpDefinition::new(1.5);
        def.set_x_ref(&[core::f64::consts::PI, 0.0]);
        def.q = [1.0, 0.1];
        def.r = [0.05];
        def.q_terminal = [50.0, 5.0];
        def
    }

    /// References and bounds differ from node to node: each node's own bound holds (and binds
    /// where the run without it goes past), each stage's input reference pulls its input, and a
    /// single bad node makes the definition invalid.
    #[test]
    fn references_and_bounds_are_per_node() {
        let model = Pendulum { g: 9.81 };
        let x0 = [0.3, 0.0];
        let free = pendulum_swing_up();
        let mut sqp = SqpSolver::new(SqpSettings::default(), Dense::default());
        assert_eq!(
            sqp.solve(&model, &free, &x0, 0.0, &NoClock),
            NlpStatus::Success
        );
        let u_free = sqp.w.u;
        // A bound on the stages 5..10 only, tighter than what the free run uses there.
        let mut def = pendulum_swing_up();
        let cap = 0.5 * (5..10).map(|k| u_free[k][0].abs()).fold(0.0, f64::max);
        assert!(cap > 0.1, "the free run hardly moves: {u_free:?}");
        for k in 5..10 {
            def.lbu[k] = [-cap];
            def.ubu[k] = [cap];
        }
        let mut sqp = SqpSolver::new(SqpSettings::default(), Dense::default());
        assert_eq!(
            sqp.solve(&model, &def, &x0, 0.0, &NoClock),
            NlpStatus::Success
        );
        let u = sqp.w.u;
        assert!((5..10).all(|k| u[k][0].abs() <= cap + 1e-9), "{u:?}");
        assert!(
            (5..10).any(|k| (u[k][0].abs() - cap).abs() < 1e-9),
            "no bound active"
        );
        assert!((0..N)
            .filter(|k| !(5..10).contains(k))
            .any(|k| u[k][0].abs() > cap));
        // An input reference on one stage, with a weight that dominates there.
        let mut def = pendulum_swing_up();
        def.r = [1e4];
        def.u_ref[3] = [0.7];
        let mut sqp = SqpSolver::new(SqpSettings::default(), Dense::default());
        assert_eq!(
            sqp.solve(&model, &def, &x0, 0.0, &NoClock),
            NlpStatus::Success
        );
        assert!((sqp.w.u[3][0] - 0.7).abs() < 1e-2, "{:?}", sqp.w.u[3]);
        assert!(sqp.w.u[4][0].abs() < 1e-2, "{:?}", sqp.w.u[4]);
        // One node out of order is enough to refuse the definition.
        let mut bad = pendulum_swing_up();
        bad.lbx[7] = [1.0, f64::NEG_INFINITY];
        bad.ubx[7] = [0.0, f64::INFINITY];
        assert!(!bad.is_valid());
        let mut bad = pendulum_swing_up();
        bad.x_ref[N - 1][1] = f64::NAN;
        assert!(!bad.is_valid());
    }

    /// A soft bound that the optimum violates neither keeps the KKT residual up (the violated
    /// row's multiplier equals the penalty's slope there, which is what complementarity asks of
    /// it) nor stalls the line search (its slope includes the penalty's): SQP converges, with
    /// either QP solver, to the same optimum. Before, it ran to 500 iterations.
    #[test]
    fn sqp_converges_with_a_soft_bound_violated_at_the_optimum() {
        let model = Pendulum { g: 9.81 };
        let x0 = [0.3, 0.0];
        let mut sqp = SqpSolver::new(SqpSettings::default(), Dense::default());
        let free = pendulum_swing_up();
        assert_eq!(
            sqp.solve(&model, &free, &x0, 0.0, &NoClock),
            NlpStatus::Success
        );
        let fastest = sqp.w.x.iter().map(|x| x[1].abs()).fold(0.0, f64::max);
        let mut def = pendulum_swing_up();
        let cap = 0.5 * fastest;
        def.set_state_bounds([f64::NEG_INFINITY, -cap], [f64::INFINITY, cap], true);
        def.soft = [false, true];
        def.soft_linear = 0.5;
        def.soft_quadratic = 5.0;
        type Soft = CondensingActiveSet<f64, 2, 1, N, { crate::qp::dense_variables(N, 1, 1, 0) }>;
        let mut sqp = SqpSolver::new(SqpSettings::default(), Soft::default());
        let status = sqp.solve(&model, &def, &x0, 0.0, &NoClock);
        assert_eq!(status, NlpStatus::Success, "{:?}", sqp.stats);
        assert!(sqp.stats.kkt.max() <= 1e-8, "{:?}", sqp.stats.kkt);
        let over = sqp.w.x.iter().map(|x| x[1].abs()).fold(0.0, f64::max) - 0.5 * fastest;
        assert!(
            over > 1e-3,
            "the soft bound is not violated at the optimum: {over}"
        );
        let mut ipm = SqpSolver::new(
            SqpSettings::default(),
            crate::qp::RiccatiIpm::<f64, 2, 1, N>::default(),
        );
        let status = ipm.solve(&model, &def, &x0, 0.0, &NoClock);
        assert_eq!(status, NlpStatus::Success, "{:?}", ipm.stats);
        for k in 0..N {
            assert!((ipm.w.u[k][0] - sqp.w.u[k][0]).abs() < 1e-6, "k = {k}");
        }
    }

    #[cfg(feature = "ddp")]
    #[test]
    fn sqp_converges_and_meets_ddp_at_the_same_optimum() {
        let model = Pendulum { g: 9.81 };
        // With the diagonal terminal weight, and with the LQR cost-to-go at upright added.
        let mut with_lqr = pendulum_swing_up();
        with_lqr.p_terminal = crate::lqr::terminal_weight(&model, &with_lqr).unwrap();
        let mut first_inputs = [0.0; 2];
        for (i, def) in [pendulum_swing_up(), with_lqr].into_iter().enumerate() {
            let x0 = [0.3, 0.0];
            let mut sqp = SqpSolver::new(SqpSettings::default(), Dense::default());
            assert_eq!(
                sqp.solve(&model, &def, &x0, 0.0, &NoClock),
                NlpStatus::Success
            );
            assert!(sqp.stats.kkt.max() <= 1e-8);
            let mut ddp = DdpSolver::<f64, 2, 1, N>::new(DdpSettings::default());
            assert_eq!(
                ddp.solve(&model, &def, &x0, 0.0, &NoClock),
                NlpStatus::Success
            );
            for k in 0..N {
                assert!((sqp.w.u[k][0] - ddp.w.u[k][0]).abs() < 1e-6, "k = {k}");
            }
            first_inputs[i] = sqp.w.u[0][0];
        }
        // The terminal matrix matters.
        assert!(
            (first_inputs[0] - first_inputs[1]).abs() > 1e-3,
            "{first_inputs:?}"
        );
    }

    #[test]
    fn rti_iterations_from_a_fixed_state_converge_to_the_sqp_solution() {
        let model = Pendulum { g: 9.81 };
        let def = pendulum_swing_up();
        let x0 = [0.3, 0.0];
        // A tight reference: the RTI fixed point is the exact one.
        let tight = SqpSettings {
            kkt_tolerance: 1e-12,
            ..SqpSettings::default()
        };
        let mut sqp = SqpSolver::new(tight, Dense::default());
        let status = sqp.solve(&model, &def, &x0, 0.0, &NoClock);
        assert_eq!(status, NlpStatus::Success, "{:?}", sqp.stats);
        let mut rti = SqpSolver::new(SqpSettings::default(), Dense::default());
        for _ in 0..100 {
            assert_eq!(rti.prepare(&model, &def, 0.0, &NoClock), NlpStatus::Success);
            assert_eq!(
                rti.feedback(&model, &def, &x0, &NoClock),
                NlpStatus::Success
            );
        }
        for k in 0..N {
            assert!(
                (rti.w.u[k][0] - sqp.w.u[k][0]).abs() < 1e-8,
                "k = {k}: {} vs {}; cost {} vs {}",
                rti.w.u[k][0],
                sqp.w.u[k][0],
                rti.stats.cost,
                sqp.stats.cost
            );
        }
    }

    #[test]
    fn non_finite_input_is_an_error_status() {
        let model = Pendulum { g: 9.81 };
        let mut def = pendulum_swing_up();
        let mut sqp = SqpSolver::new(SqpSettings::default(), Dense::default());
        assert_eq!(
            sqp.solve(&model, &def, &[f64::NAN, 0.0], 0.0, &NoClock),
            NlpStatus::InvalidInput
        );
        assert_eq!(
            sqp.feedback(&model, &def, &[0.0, f64::INFINITY], &NoClock),
            NlpStatus::InvalidInput
        );
        def.q[0] = f64::NAN;
        assert_eq!(
            sqp.solve(&model, &def, &[0.0, 0.0], 0.0, &NoClock),
            NlpStatus::InvalidInput
        );
        let bad = Pendulum { g: f64::NAN };
        let def = pendulum_swing_up();
        assert_eq!(
            sqp.solve(&bad, &def, &[0.1, 0.0], 0.0, &NoClock),
            NlpStatus::NanDetected
        );
    }
}
