//! SQP-RTI: one Gauss-Newton SQP iteration per control step, split into a preparation phase
//! that needs no measurement and a short feedback phase.

use super::sqp::SqpSolver;
use super::{has_cost_terms, has_path_constraints, linearize_unchecked, NlpStatus, OcpDefinition};
use crate::problem::OcpModel;
use crate::qp::{OcpQpSolver, QpStatus};
use crate::real::Real;

impl<T, S, const NX: usize, const NU: usize, const N: usize, const NC: usize>
    SqpSolver<T, S, NX, NU, N, NC>
where
    T: Real,
    S: OcpQpSolver<T, NX, NU, N, NC>,
{
    /// Preparation phase: moves the iterate `elapsed` seconds ahead (the time until the next
    /// feedback), linearises, builds the QP and lets the QP solver condense and factorise all that
    /// does not depend on the next measurement.
    pub(super) fn rti_prepare<M: OcpModel<T, NX, NU>>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N, NC>,
        elapsed: T,
    ) -> NlpStatus {
        self.drop_pending_multipliers();
        let x = &self.w.x[0];
        if !def.is_valid()
            || !elapsed.is_finite()
            || !has_path_constraints::<M, T, NX, NU, NC>(model, x)
            || !has_cost_terms(model, def)
        {
            return NlpStatus::InvalidInput;
        }
        self.w.shift_time(elapsed, &def.interval);
        if !self.w.is_finite() {
            return NlpStatus::NanDetected;
        }
        // The QP's data are tested by the QP solver's `prepare` (below), every entry.
        let Some(cost) = linearize_unchecked(
            model,
            def,
            &self.w,
            self.settings.levenberg_marquardt,
            &mut self.qp,
        ) else {
            return NlpStatus::NanDetected;
        };
        self.stats.cost = cost;
        match self.qp_solver.prepare(&self.qp) {
            Ok(()) => NlpStatus::Success,
            // A non-finite value of the linearisation (the model's sensitivities or cost
            // derivatives), as `linearize` reports it to a full SQP iteration.
            Err(QpStatus::NonFiniteData) => NlpStatus::NanDetected,
            Err(status) => NlpStatus::QpFailure(status),
        }
    }

    /// Feedback phase: embeds the measured state, solves the prepared QP and takes the full step.
    /// Returns the status; the input to apply is `self.w.u[0]`. The QP asks `more` before each
    /// of its iterations ([`OcpQpSolver::feedback_until`]); one it stops is a failure.
    pub(super) fn rti_feedback(
        &mut self,
        x0: &[T; NX],
        more: &mut dyn FnMut() -> bool,
    ) -> NlpStatus {
        if !x0.iter().all(|v| v.is_finite()) {
            return NlpStatus::InvalidInput;
        }
        for i in 0..NX {
            self.qp.x0[i] = x0[i] - self.w.x[0][i];
        }
        // The multipliers `pi` are left pending: a full SQP iteration started next fills them,
        // the next preparation drops them (`drop_pending_multipliers`).
        let s = self.step_at();
        let (status, pi_pending) =
            self.qp_solver
                .feedback_primal_until(&self.qp, &self.qp.x0, &mut self.sols[s], more);
        self.stats.iterations = 1;
        self.stats.qp_iterations = self.sols[s].iterations;
        if !matches!(status, QpStatus::Solved | QpStatus::MaxIterations) {
            return NlpStatus::QpFailure(status);
        }
        // The full step, taken only if it leaves the iterate finite (judged on the sums before
        // any is stored: no copy of the iterate to restore).
        let finite = super::step_is_finite(&self.w, self.step());
        if finite {
            super::add_step(&mut self.w, &self.sols[s]);
        }
        // `lam = step`, by roles.
        self.take_step_as_multipliers();
        self.pi_pending = pi_pending;
        if finite {
            NlpStatus::Success
        } else {
            NlpStatus::NanDetected
        }
    }
}
