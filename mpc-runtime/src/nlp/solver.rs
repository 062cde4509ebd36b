//! One calling convention for every NLP solver: [`NlpSolver`], implemented by SQP, SQP-RTI
//! (the same [`SqpSolver`], called through [`prepare`](NlpSolver::prepare) and
//! [`feedback`](NlpSolver::feedback)) and DDP.
//!
//! Between two control steps the solver is told the time that passed (`elapsed`): moving the
//! iterate ahead on the grid by it, the warm start of the next step, is the solver's job, not
//! the caller's.

use super::sqp::SqpSolver;
use super::{cost, Clock, Deadline, NlpStatus, OcpDefinition, SolveStats, Trajectory};
use crate::problem::OcpModel;
use crate::qp::OcpQpSolver;
use crate::real::Real;

/// An NLP solver of the OCP `def` for model `M`: a full solve within a deadline, the real-time
/// iteration's two phases, warm start and reset, the iterate and the statistics.
pub trait NlpSolver<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize = 0>
{
    /// The time budget of one [`solve`](Self::solve), us (`0`: none).
    fn max_solve_time_us(&self) -> u64;

    /// Moves the iterate `elapsed` seconds ahead (the time since the last solve; `0` keeps it
    /// where it is), then iterates to convergence, the iteration limit or `deadline` (shared
    /// with other work of the same call). The iterate is left at the best point reached.
    fn solve_within<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N, NC>,
        x0: &[T; NX],
        elapsed: T,
        clock: &C,
        deadline: &mut Deadline,
    ) -> NlpStatus;

    /// [`solve_within`](Self::solve_within) the solver's own budget
    /// ([`max_solve_time_us`](Self::max_solve_time_us)).
    fn solve<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N, NC>,
        x0: &[T; NX],
        elapsed: T,
        clock: &C,
    ) -> NlpStatus {
        let mut deadline = Deadline::after(clock, self.max_solve_time_us());
        self.solve_within(model, def, x0, elapsed, clock, &mut deadline)
    }

    /// The real-time iteration's preparation phase, which needs no measurement: moves the
    /// iterate `elapsed` seconds ahead (the time until the next feedback) and does all the work
    /// that does not depend on the next initial state, charged to `clock`.
    fn prepare<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N, NC>,
        elapsed: T,
        clock: &C,
    ) -> NlpStatus;

    /// The real-time iteration's feedback phase for the measured initial state `x0`, after a
    /// successful [`prepare`](Self::prepare) with the same `model` and `def`; its work is
    /// charged to `clock`. The input to apply is `self.iterate().u[0]`.
    fn feedback<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N, NC>,
        x0: &[T; NX],
        clock: &C,
    ) -> NlpStatus;

    /// [`feedback`](Self::feedback) within `deadline` (the call's): a QP whose iterations
    /// would run past it stops ([`QpStatus::Timeout`](crate::qp::QpStatus::Timeout)) and the
    /// feedback fails with that status, its step not taken. The default ignores the deadline
    /// (DDP's feedback is a solve within the solver's own budget).
    fn feedback_within<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N, NC>,
        x0: &[T; NX],
        clock: &C,
        deadline: &Deadline,
    ) -> NlpStatus {
        let _ = deadline;
        self.feedback(model, def, x0, clock)
    }

    /// Sets the iterate (the warm start of the next solve) and clears the multipliers.
    fn set_guess(&mut self, w: &Trajectory<T, NX, NU, N>);

    /// Forgets what earlier solves taught the solver (multipliers, the QP solver's working set
    /// or warm start); settings and the iterate stay.
    fn reset(&mut self);

    /// The current iterate (the solution after a solve).
    fn iterate(&self) -> &Trajectory<T, NX, NU, N>;

    /// The current iterate, to be changed in place (for example moved by whole turns of an
    /// angle); the multipliers stay.
    fn iterate_mut(&mut self) -> &mut Trajectory<T, NX, NU, N>;

    /// Statistics of the last solve (or feedback).
    fn stats(&self) -> &SolveStats<T>;
}

/// The methods SQP and DDP implement alike: the budget, the full solve (shift, then the
/// solver's own iterations, `iterate_within`), the iterate and the statistics.
macro_rules! common_solver_methods {
    ($nc:tt) => {
        fn max_solve_time_us(&self) -> u64 {
            self.settings.max_solve_time_us
        }

        fn solve_within<M: OcpModel<T, NX, NU>, C: Clock>(
            &mut self,
            model: &M,
            def: &OcpDefinition<T, NX, NU, N, $nc>,
            x0: &[T; NX],
            elapsed: T,
            clock: &C,
            deadline: &mut Deadline,
        ) -> NlpStatus {
            self.w.shift_time(elapsed, &def.interval);
            self.iterate_within(model, def, x0, clock, deadline)
        }

        fn iterate(&self) -> &Trajectory<T, NX, NU, N> {
            &self.w
        }

        fn iterate_mut(&mut self) -> &mut Trajectory<T, NX, NU, N> {
            &mut self.w
        }

        fn stats(&self) -> &SolveStats<T> {
            &self.stats
        }
    };
}

impl<T, S, const NX: usize, const NU: usize, const N: usize, const NC: usize>
    NlpSolver<T, NX, NU, N, NC> for SqpSolver<T, S, NX, NU, N, NC>
where
    T: Real,
    S: OcpQpSolver<T, NX, NU, N, NC>,
{
    common_solver_methods!(NC);

    /// Shifts, linearises, builds the QP and lets the QP solver condense and factorise.
    fn prepare<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N, NC>,
        elapsed: T,
        clock: &C,
    ) -> NlpStatus {
        clock.charge(cost::LINEARIZATION_US);
        self.rti_prepare(model, def, elapsed)
    }

    /// Embeds `x0`, solves the prepared QP and takes the full step (one SQP iteration).
    fn feedback<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        _model: &M,
        _def: &OcpDefinition<T, NX, NU, N, NC>,
        x0: &[T; NX],
        clock: &C,
    ) -> NlpStatus {
        self.feedback_within(_model, _def, x0, clock, &Deadline::NONE)
    }

    /// [`feedback`](NlpSolver::feedback) with the QP's iterations stopped at `deadline`.
    fn feedback_within<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        _model: &M,
        _def: &OcpDefinition<T, NX, NU, N, NC>,
        x0: &[T; NX],
        clock: &C,
        deadline: &Deadline,
    ) -> NlpStatus {
        // An iteration starts only if the longest of this call or of the last calls fits (the
        // work before the first iteration, the warm start, can be shorter than an iteration),
        // with as much again left for the work after the last one (the expansion, the step).
        let forecast = self.qp_iteration_us;
        let mut qp_deadline = deadline.nested(clock, forecast);
        qp_deadline.expect(forecast);
        let status = self.rti_feedback(x0, &mut || qp_deadline.allows(clock));
        self.qp_iteration_us =
            crate::controller::learn(self.qp_iteration_us, qp_deadline.longest());
        clock.charge(
            cost::QP_SOLVE_US + cost::QP_ITERATION_US * u64::from(self.stats.qp_iterations),
        );
        status
    }

    fn set_guess(&mut self, w: &Trajectory<T, NX, NU, N>) {
        SqpSolver::set_guess(self, w);
    }

    fn reset(&mut self) {
        self.qp_solver.reset();
        let w = self.w;
        SqpSolver::set_guess(self, &w);
    }
}

/// DDP through the trait (feature `ddp`).
#[cfg(feature = "ddp")]
mod ddp_solver {
    use super::*;
    use crate::nlp::ddp::DdpSolver;
    use crate::nlp::has_cost_terms;

    impl<T: Real, const NX: usize, const NU: usize, const N: usize> NlpSolver<T, NX, NU, N>
        for DdpSolver<T, NX, NU, N>
    {
        common_solver_methods!(0);

        /// DDP has no measurement-free half of an iteration (its backward pass starts from the
        /// roll-out from `x0`): the preparation only shifts the iterate.
        fn prepare<M: OcpModel<T, NX, NU>, C: Clock>(
            &mut self,
            model: &M,
            def: &OcpDefinition<T, NX, NU, N>,
            elapsed: T,
            _clock: &C,
        ) -> NlpStatus {
            if !def.is_valid() || !elapsed.is_finite() || !has_cost_terms(model, def) {
                return NlpStatus::InvalidInput;
            }
            self.w.shift_time(elapsed, &def.interval);
            NlpStatus::Success
        }

        /// The whole solve from the prepared (shifted) iterate, within the solver's own budget.
        fn feedback<M: OcpModel<T, NX, NU>, C: Clock>(
            &mut self,
            model: &M,
            def: &OcpDefinition<T, NX, NU, N>,
            x0: &[T; NX],
            clock: &C,
        ) -> NlpStatus {
            let mut deadline = Deadline::after(clock, self.max_solve_time_us());
            self.iterate_within(model, def, x0, clock, &mut deadline)
        }

        fn set_guess(&mut self, w: &Trajectory<T, NX, NU, N>) {
            DdpSolver::set_guess(self, w);
        }

        fn reset(&mut self) {
            let w = self.w;
            DdpSolver::set_guess(self, &w);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(feature = "ddp")]
    use crate::nlp::ddp::{DdpSettings, DdpSolver};
    use crate::nlp::sqp::SqpSettings;
    use crate::nlp::test_models::{swing_up, DoubleIntegrator, Pendulum, UMAX};
    use crate::nlp::NoClock;
    use crate::qp::{CondensingActiveSet, OcpQpSolution, QpStatus};

    const N: usize = 30;
    type Sqp = SqpSolver<f64, CondensingActiveSet<f64, 2, 1, N, N>, 2, 1, N>;
    /// The plant's step between two control calls, s.
    const STEP: f64 = 0.02;

    #[test]
    fn sqp_with_the_shift_inside_gives_the_iterate_of_the_manual_shift() {
        let model = Pendulum { g: 9.81 };
        let def = swing_up();
        let mut sqp = Sqp::new(SqpSettings::default(), Default::default());
        assert_eq!(
            sqp.solve(&model, &def, &[0.3, 0.0], 0.0, &NoClock),
            NlpStatus::Success
        );
        // Half an interval later, from a state near the predicted one.
        let elapsed = 0.5 * def.interval[0];
        let x = [0.31, 0.05];
        let mut manual = sqp.clone();
        manual.w.shift_time(elapsed, &def.interval);
        let mut none = Deadline::NONE;
        let status = manual.iterate_within(&model, &def, &x, &NoClock, &mut none);
        let inside = sqp.solve(&model, &def, &x, elapsed, &NoClock);
        assert_eq!(inside, status);
        assert_eq!(sqp.w.u, manual.w.u);
        assert_eq!(sqp.w.x, manual.w.x);
        // The shift matters: without it the first iterations differ.
        let once = SqpSettings {
            nlp_max_iter: 1,
            ..SqpSettings::default()
        };
        let mut a = Sqp::new(once, Default::default());
        let mut b = Sqp::new(once, Default::default());
        a.set_guess(&sqp.w);
        b.set_guess(&sqp.w);
        a.solve(&model, &def, &x, elapsed, &NoClock);
        b.solve(&model, &def, &x, 0.0, &NoClock);
        assert_ne!(a.w.u, b.w.u);
    }

    /// A closed loop through the trait: a control call every `STEP` on the explicit-Euler
    /// pendulum, the solver told the time since the last call; returns the final state.
    fn closed_loop<S: NlpSolver<f64, 2, 1, N>>(
        solver: &mut S,
        rti: bool,
        steps: usize,
    ) -> [f64; 2] {
        let model = Pendulum { g: 9.81 };
        let def = swing_up();
        let mut x = [0.0, 0.0];
        let mut elapsed = 0.0;
        // Start from a converged solve, as a controller's warm start does.
        assert!(solver.solve(&model, &def, &x, 0.0, &NoClock).is_usable());
        for _ in 0..steps {
            let status = if rti {
                assert_eq!(
                    solver.prepare(&model, &def, elapsed, &NoClock),
                    NlpStatus::Success
                );
                solver.feedback(&model, &def, &x, &NoClock)
            } else {
                solver.solve(&model, &def, &x, elapsed, &NoClock)
            };
            assert!(status.is_usable(), "{status:?}");
            let u = solver.iterate().u[0];
            assert!(u[0].abs() <= UMAX + 1e-9);
            // The plant: the model, in steps finer than the intervals.
            const SUBSTEPS: usize = 10;
            for _ in 0..SUBSTEPS {
                x = model.discrete(&x, &u, STEP / SUBSTEPS as f64);
            }
            elapsed = STEP;
        }
        x
    }

    fn assert_upright(x: [f64; 2]) {
        assert!(
            (x[0] - core::f64::consts::PI).abs() < 0.05 && x[1].abs() < 0.2,
            "not upright: {x:?}"
        );
    }

    #[test]
    fn every_solver_swings_the_pendulum_up_through_the_trait() {
        let steps = 150;
        let mut sqp = Sqp::new(SqpSettings::default(), Default::default());
        assert_upright(closed_loop(&mut sqp, false, steps));
        let mut rti = Sqp::new(SqpSettings::default(), Default::default());
        assert_upright(closed_loop(&mut rti, true, steps));
    }

    #[cfg(feature = "ddp")]
    #[test]
    fn ddp_swings_the_pendulum_up_through_the_trait() {
        let steps = 150;
        let mut ddp = DdpSolver::<f64, 2, 1, N>::new(DdpSettings::default());
        assert_upright(closed_loop(&mut ddp, false, steps));
        let mut ddp = DdpSolver::<f64, 2, 1, N>::new(DdpSettings::default());
        assert_upright(closed_loop(&mut ddp, true, steps));
    }

    /// The RTI feedback leaves the dynamics multipliers of its QP pending: a full SQP iteration
    /// started next fills them (from that QP) as a full QP solve has them; the next preparation
    /// (whose feedback replaces them) sets them to zero instead of filling them.
    #[test]
    fn the_rti_multipliers_are_filled_by_a_solve_and_dropped_by_a_preparation() {
        let (model, def) = (Pendulum { g: 9.81 }, swing_up());
        let x = [0.3, 0.1];
        let mut rti = Sqp::new(SqpSettings::default(), Default::default());
        assert!(rti.solve(&model, &def, &x, 0.0, &NoClock).is_usable());
        assert_eq!(rti.prepare(&model, &def, 0.0, &NoClock), NlpStatus::Success);
        let qp = rti.qp().clone();
        let x1 = [0.31, 0.12];
        assert!(rti.feedback(&model, &def, &x1, &NoClock).is_usable());
        assert!(rti.pi_pending);
        // The same QP solved in full by a solver of its own.
        let mut reference = CondensingActiveSet::<f64, 2, 1, N, N>::default();
        let mut full = OcpQpSolution::new();
        assert!(reference.prepare(&qp).is_ok());
        assert_eq!(
            reference.feedback(&qp, &rti.qp().x0, &mut full),
            QpStatus::Solved
        );
        let mut solve_next = rti.clone();
        solve_next.complete_multipliers();
        assert!(!solve_next.pi_pending);
        assert_eq!(
            rti.prepare(&model, &def, STEP, &NoClock),
            NlpStatus::Success
        );
        assert!(!rti.pi_pending);
        assert!(rti.lam().pi.iter().flatten().all(|p| *p == 0.0));
        let worst = solve_next
            .lam()
            .pi
            .iter()
            .flatten()
            .zip(full.pi.iter().flatten())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-9, "pi differs by {worst}");
        assert!(full.pi.iter().flatten().any(|p| p.abs() > 1e-6));
    }

    #[test]
    fn reset_keeps_the_iterate_and_a_solve_after_it_converges_again() {
        let def = swing_up();
        let x0 = [1.0, -0.5];
        let mut sqp = Sqp::new(SqpSettings::default(), Default::default());
        assert_eq!(
            sqp.solve(&DoubleIntegrator, &def, &x0, 0.0, &NoClock),
            NlpStatus::Success
        );
        let w = *sqp.iterate();
        NlpSolver::reset(&mut sqp);
        assert!(sqp.lam().lam_u.iter().flatten().all(|&l| l == 0.0));
        assert_eq!(sqp.iterate().u, w.u);
        assert_eq!(
            sqp.solve(&DoubleIntegrator, &def, &x0, 0.0, &NoClock),
            NlpStatus::Success
        );
        // The multipliers were forgotten: an iteration restores them, at the same solution.
        assert!(sqp.stats().iterations >= 1, "{:?}", sqp.stats());
        for k in 0..N {
            assert!((sqp.iterate().u[k][0] - w.u[k][0]).abs() < 1e-9, "k = {k}");
        }
    }

    #[test]
    fn the_preparation_rejects_a_non_finite_elapsed_time() {
        let model = Pendulum { g: 9.81 };
        let def = swing_up();
        let mut sqp = Sqp::new(SqpSettings::default(), Default::default());
        assert_eq!(
            sqp.prepare(&model, &def, f64::NAN, &NoClock),
            NlpStatus::InvalidInput
        );
        #[cfg(feature = "ddp")]
        {
            let mut ddp = DdpSolver::<f64, 2, 1, N>::new(DdpSettings::default());
            assert_eq!(
                ddp.prepare(&model, &def, f64::NAN, &NoClock),
                NlpStatus::InvalidInput
            );
        }
    }
}
