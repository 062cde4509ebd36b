//! A generic MPC controller around one [`NlpSolver`]: it knows the model, the OCP and the
//! solver, and nothing of what they describe.
//!
//! At every call it decides whether a solve is due (one every
//! [`mpc_cycle_dt`](MpcSettings::mpc_cycle_dt), the input held in between), starts over after a
//! jump in time (a warm start from several constant-input guesses), tells the solver the time
//! since the last solve (the shift of the warm start), runs a full solve or the real-time
//! iteration's feedback within one deadline for the whole call, falls back on the stored plan
//! when a solve fails, and clips the input to the bounds. It learns what an iteration, a
//! preparation and a feedback cost on the caller's clock, and skips what no longer fits.
//!
//! What a model's user knows beyond that (which states are angles, which guesses are worth a
//! warm start, when a prediction has diverged) comes in through [`Hooks`]; the state the solver
//! is given is the caller's estimate. The pendulum's controller (`pendulum-controller`) is one
//! user.

#[cfg(feature = "ddp")]
use crate::nlp::ddp::DdpSolver;
use crate::nlp::sqp::SqpSolver;
use crate::nlp::{
    cost, Clock, Deadline, NlpSolver, NlpStatus, OcpDefinition, SolveStats, Trajectory,
};
use crate::problem::OcpModel;
use crate::qp::{CondensingActiveSet, OcpQp, OcpQpSolution, OcpQpSolver, QpStatus, RiccatiIpm};
use crate::real::Real;

/// The scheduling and recovery settings of an [`Mpc`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MpcSettings<T> {
    /// Time between solves, s; the input is held in between (`0`: a solve at every call).
    pub mpc_cycle_dt: T,
    /// A gap between two calls longer than this (or time going backwards) is a jump: the plant
    /// was driven by someone else meanwhile, and the controller starts over, s.
    pub jump_after: T,
    /// One real-time iteration per solve (the solver's [`prepare`](NlpSolver::prepare) and
    /// [`feedback`](NlpSolver::feedback)) instead of a full solve.
    pub real_time_iteration: bool,
    /// After a (re)start, full solves from the [`Hooks::warm_start_inputs`] guesses, keeping the
    /// cheapest plausible solution, before the first control.
    pub warm_start: bool,
    /// On a failed solve keep the last good solution, apply its next input and shift it.
    pub fallback_on_solver_fail: bool,
}

/// At most this many warm-start guesses.
pub const MAX_WARM_STARTS: usize = 4;

/// Constant-input guesses of a warm start, tried in order.
#[derive(Clone, Copy, Debug)]
pub struct WarmStarts<T, const NU: usize> {
    inputs: [[T; NU]; MAX_WARM_STARTS],
    len: usize,
}

impl<T: Real, const NU: usize> WarmStarts<T, NU> {
    /// No guess.
    pub fn new() -> Self {
        Self {
            inputs: [[T::ZERO; NU]; MAX_WARM_STARTS],
            len: 0,
        }
    }

    /// Adds the guess of the constant input `u`; `false` (and nothing added) when full.
    pub fn push(&mut self, u: [T; NU]) -> bool {
        if self.len == MAX_WARM_STARTS {
            return false;
        }
        self.inputs[self.len] = u;
        self.len += 1;
        true
    }

    /// The guesses.
    pub fn as_slice(&self) -> &[[T; NU]] {
        &self.inputs[..self.len]
    }
}

impl<T: Real, const NU: usize> Default for WarmStarts<T, NU> {
    fn default() -> Self {
        Self::new()
    }
}

/// What the controller's user knows of the model beyond the OCP. Every method has a default
/// that knows nothing ([`NoHooks`]).
pub trait Hooks<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize = 0> {
    /// The constant inputs a warm start from `x` tries (default: zero input alone).
    fn warm_start_inputs(
        &self,
        _ocp: &OcpDefinition<T, NX, NU, N, NC>,
        _x: &[T; NX],
    ) -> WarmStarts<T, NU> {
        let mut guesses = WarmStarts::new();
        guesses.push([T::ZERO; NU]);
        guesses
    }

    /// Whether a solution is believable (default: yes); one that is not counts as a failed
    /// solve.
    fn is_plausible(&self, _w: &Trajectory<T, NX, NU, N>) -> bool {
        true
    }

    /// Moves a stored trajectory to the representation of the state `x` before a solve (for
    /// example angles by whole turns); default: nothing.
    fn align(&self, _x: &[T; NX], _w: &mut Trajectory<T, NX, NU, N>) {}
}

/// The hooks that know nothing of the model.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoHooks;

impl<T: Real, const NX: usize, const NU: usize, const N: usize, const NC: usize>
    Hooks<T, NX, NU, N, NC> for NoHooks
{
}

/// What happened in the last call of [`Mpc::step`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControlStatus {
    /// A solve ran and its solution is applied.
    Solved(NlpStatus),
    /// Between solves: the last input is held.
    Held,
    /// The solve failed; the stored solution's next input is applied (fallback).
    Fallback(NlpStatus),
    /// The solve failed and no fallback is available: zero input.
    Failed(NlpStatus),
    /// The measurement was not finite: zero input.
    InvalidMeasurement,
    /// The state is beyond what the controller's user plans from (a measurement without
    /// physical meaning, see [`Mpc::reject_out_of_range`]): zero input, no solve.
    OutOfRange,
}

/// What the controller expects an SQP iteration, an RTI preparation and an RTI feedback to cost
/// on the caller's clock, us (`0`: not known). They are learnt from every call; a prior given
/// before the first call ([`Mpc::expect_costs`]) lets the first call plan its budget too
/// instead of starting work of unknown cost.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Forecasts {
    /// One SQP iteration (linearisation, condensing and the QP), us.
    pub iteration_us: u64,
    /// One RTI preparation, us.
    pub preparation_us: u64,
    /// One RTI feedback, us.
    pub feedback_us: u64,
}

/// The MPC controller: model, OCP, solver and the state kept between calls.
#[derive(Clone, Debug)]
pub struct Mpc<T, M, S, const NX: usize, const NU: usize, const N: usize, const NC: usize = 0> {
    settings: MpcSettings<T>,
    ocp: OcpDefinition<T, NX, NU, N, NC>,
    model: M,
    solver: S,
    /// The last good solution (for the fallback) and whether it exists.
    stored: Trajectory<T, NX, NU, N>,
    has_stored: bool,
    /// Consecutive fallback steps taken from `stored` (it is used up after `N`).
    fallback_steps: usize,
    /// Time of the last solve and of the last call, `None` before the first.
    last_solve: Option<T>,
    last_call: Option<T>,
    /// RTI: whether the preparation for the next feedback is done.
    prepared: bool,
    /// RTI: the last preparation failed (its QP could not be condensed or factorised): the next
    /// call starts the solver again instead of preparing the same iterate once more.
    preparation_failed: bool,
    /// The interval between the last two solves: the lead time the preparation assumes.
    solve_interval: T,
    /// The input currently held.
    u_hold: [T; NU],
    last_status: ControlStatus,
    /// What an iteration, an RTI preparation and an RTI feedback have cost lately on the
    /// caller's clock ([`learn`]): the forecasts by which a call's budget decides what still
    /// fits.
    forecasts: Forecasts,
}

impl<T, M, S, const NX: usize, const NU: usize, const N: usize, const NC: usize>
    Mpc<T, M, S, NX, NU, N, NC>
where
    T: Real,
    M: OcpModel<T, NX, NU>,
    S: NlpSolver<T, NX, NU, N, NC>,
{
    /// The controller of `model` on the OCP `ocp` with `solver` (its budget, from
    /// [`NlpSolver::max_solve_time_us`], is the budget of a whole call). Inlined, so that a
    /// caller building it in place (`MaybeUninit::write`) needs no copy of it on the stack.
    #[inline(always)]
    pub fn new(
        settings: MpcSettings<T>,
        model: M,
        ocp: OcpDefinition<T, NX, NU, N, NC>,
        solver: S,
    ) -> Self {
        Self {
            ocp,
            model,
            solver,
            stored: Trajectory::constant(&[T::ZERO; NX]),
            has_stored: false,
            fallback_steps: 0,
            last_solve: None,
            last_call: None,
            prepared: false,
            preparation_failed: false,
            solve_interval: settings.mpc_cycle_dt,
            u_hold: [T::ZERO; NU],
            last_status: ControlStatus::Held,
            forecasts: Forecasts::default(),
            settings,
        }
    }

    /// [`new`](Self::new) into `slot` (a static, say): written in place instead of being
    /// returned through the caller's stack.
    pub fn new_in(
        slot: &mut core::mem::MaybeUninit<Self>,
        settings: MpcSettings<T>,
        model: M,
        ocp: OcpDefinition<T, NX, NU, N, NC>,
        solver: S,
    ) -> &mut Self {
        slot.write(Self::new(settings, model, ocp, solver))
    }

    /// The settings in force.
    pub fn settings(&self) -> &MpcSettings<T> {
        &self.settings
    }

    /// The model.
    pub fn model(&self) -> &M {
        &self.model
    }

    /// The model (its parameters may be changed in place between calls).
    pub fn model_mut(&mut self) -> &mut M {
        &mut self.model
    }

    /// The OCP the solves are given.
    pub fn ocp(&self) -> &OcpDefinition<T, NX, NU, N, NC> {
        &self.ocp
    }

    /// The OCP, to be changed between calls (a new reference, say); call
    /// [`invalidate_preparation`](Self::invalidate_preparation) if an RTI preparation made for
    /// the old one must not be used.
    pub fn ocp_mut(&mut self) -> &mut OcpDefinition<T, NX, NU, N, NC> {
        &mut self.ocp
    }

    /// Forgets the RTI preparation: the next feedback prepares again first.
    pub fn invalidate_preparation(&mut self) {
        self.prepared = false;
    }

    /// The solver (its iterate and statistics), for diagnostics.
    pub fn solver(&self) -> &S {
        &self.solver
    }

    /// The solver, to be changed in place (its settings, say, or its QP solver's).
    pub fn solver_mut(&mut self) -> &mut S {
        &mut self.solver
    }

    /// The predicted trajectory of the last solve.
    pub fn prediction(&self) -> &Trajectory<T, NX, NU, N> {
        self.solver.iterate()
    }

    /// The statistics of the last solve.
    pub fn stats(&self) -> &SolveStats<T> {
        self.solver.stats()
    }

    /// The last good solution (what a fallback applies), if there is one.
    pub fn stored(&self) -> Option<&Trajectory<T, NX, NU, N>> {
        self.has_stored.then_some(&self.stored)
    }

    /// The time of the last solve (`None` before the first and after a restart).
    pub fn last_solve(&self) -> Option<T> {
        self.last_solve
    }

    /// The time of the last call with a finite measurement (`None` before the first).
    pub fn last_call(&self) -> Option<T> {
        self.last_call
    }

    /// Status of the last call.
    pub fn last_status(&self) -> ControlStatus {
        self.last_status
    }

    /// Forgets everything learnt from earlier calls: the next call starts afresh.
    pub fn reset(&mut self) {
        self.solver.reset();
        self.has_stored = false;
        self.fallback_steps = 0;
        self.solve_interval = self.settings.mpc_cycle_dt;
        self.last_solve = None;
        self.last_call = None;
        self.prepared = false;
        self.preparation_failed = false;
        self.u_hold = [T::ZERO; NU];
        self.last_status = ControlStatus::Held;
    }

    /// Whether a call at time `t` follows a jump: the first call, time going backwards, or a
    /// gap longer than [`MpcSettings::jump_after`].
    pub fn jumped(&self, t: T) -> bool {
        match self.last_call {
            None => true,
            Some(last) => t < last || t - last > self.settings.jump_after,
        }
    }

    /// A call with a measurement that is not finite: zero input, and the RTI preparation (made
    /// for a state the plant will not be in) is dropped.
    pub fn reject_measurement(&mut self) -> [T; NU] {
        self.reject(ControlStatus::InvalidMeasurement)
    }

    /// A call with a state beyond what the user plans from (a measurement without physical
    /// meaning: speeds no plant reaches, angles whose rounding exceeds their resolution),
    /// answered at once: zero input ([`ControlStatus::OutOfRange`]), and the RTI preparation is
    /// dropped as in [`reject_measurement`](Self::reject_measurement).
    pub fn reject_out_of_range(&mut self) -> [T; NU] {
        self.reject(ControlStatus::OutOfRange)
    }

    /// Zero input with `status`, no solve, no preparation kept.
    fn reject(&mut self, status: ControlStatus) -> [T; NU] {
        self.last_status = status;
        self.prepared = false;
        [T::ZERO; NU]
    }

    /// What the controller expects the pieces of its work to cost now.
    pub fn forecasts(&self) -> Forecasts {
        self.forecasts
    }

    /// Takes `prior` as the forecasts (`0`: unknown), for example a conservative measurement
    /// on the platform before the first call: the first call then starts no work its budget
    /// cannot hold (a warm-start SQP iteration longer than the budget, say), where without a
    /// prior the costs are unknown until measured. Later calls keep learning from there.
    pub fn expect_costs(&mut self, prior: Forecasts) {
        self.forecasts = prior;
    }

    /// The input at time `t` for the state estimate `x` (finite: check it first, see
    /// [`reject_measurement`](Self::reject_measurement)). After a jump in time
    /// ([`jumped`](Self::jumped)), or with `restart` (the caller's reason), the solver starts
    /// over from `x`. Always finite and within the input bounds.
    pub fn step<C: Clock, H: Hooks<T, NX, NU, N, NC>>(
        &mut self,
        x: &[T; NX],
        t: T,
        restart: bool,
        clock: &C,
        hooks: &H,
    ) -> [T; NU] {
        self.step_since(x, t, restart, clock, hooks, clock.micros())
    }

    /// [`step`](Self::step) for a call that began at `start_us` on `clock` (its caller worked
    /// on it before: a state estimate, say): the budget counts from there.
    pub fn step_since<C: Clock, H: Hooks<T, NX, NU, N, NC>>(
        &mut self,
        x: &[T; NX],
        t: T,
        restart: bool,
        clock: &C,
        hooks: &H,
        start_us: u64,
    ) -> [T; NU] {
        let restart = restart || self.jumped(t);
        self.last_call = Some(t);
        if restart {
            self.restart(x);
        }
        let due = match self.last_solve {
            None => true,
            // A tolerance for rounding: f32 resolves only ~1e-7 |t|.
            Some(last) => {
                let slack = (self.settings.mpc_cycle_dt * T::lit(CYCLE_TOLERANCE))
                    .max(T::lit(4.0) * T::EPSILON * t.abs());
                t - last >= self.settings.mpc_cycle_dt - slack
            }
        };
        if due {
            let elapsed = self.last_solve.map_or(T::ZERO, |last| t - last);
            if elapsed > T::ZERO {
                self.solve_interval = elapsed;
            }
            self.last_solve = Some(t);
            // One budget for the whole call, warm start included.
            let mut deadline = Deadline::since(clock, start_us, self.solver.max_solve_time_us());
            deadline.expect(self.forecasts.iteration_us);
            self.solve_step(x, elapsed, restart, clock, &mut deadline, hooks);
            let f = &mut self.forecasts;
            f.iteration_us = learn(f.iteration_us, deadline.longest());
        } else {
            self.last_status = ControlStatus::Held;
        }
        self.u_hold
    }

    /// The RTI preparation for the next feedback. Call it after the input of
    /// [`step`](Self::step) has been handed out; if it is not called, `step` runs it before its
    /// feedback. `clock` is the one `step` gets: the preparation is timed on it, so that a later
    /// call knows whether a preparation still fits its budget.
    pub fn prepare<C: Clock>(&mut self, clock: &C) {
        if self.settings.real_time_iteration && !self.prepared {
            self.prepared = self.prepare_timed(clock, self.solve_interval);
        }
    }

    /// `u` made finite and clipped to the input bounds.
    pub fn clip(&self, u: &[T; NU]) -> [T; NU] {
        let mut out = [T::ZERO; NU];
        for i in 0..NU {
            let v = if u[i].is_finite() { u[i] } else { T::ZERO };
            out[i] = v.clamp(self.ocp.lbu[0][i], self.ocp.ubu[0][i]);
        }
        out
    }

    /// The forecast of an RTI preparation and feedback in one call, us.
    fn rti_step_us(&self) -> u64 {
        let f = &self.forecasts;
        f.preparation_us.saturating_add(f.feedback_us)
    }

    /// The RTI preparation, timed on `clock` for the forecast.
    fn prepare_timed<C: Clock>(&mut self, clock: &C, elapsed: T) -> bool {
        let start = clock.micros();
        let status = self.solver.prepare(&self.model, &self.ocp, elapsed, clock);
        let f = &mut self.forecasts;
        f.preparation_us = learn(f.preparation_us, clock.micros().saturating_sub(start));
        self.preparation_failed = status != NlpStatus::Success;
        !self.preparation_failed
    }

    /// After a failure the solver starts again from the measurement, with the inputs of `guess`
    /// rolled out (a consistent, finite iterate).
    fn restart_solver(&mut self, x: &[T; NX], guess: &Trajectory<T, NX, NU, N>) {
        let mut guess = *guess;
        guess.roll_out(&self.model, x, &self.ocp.interval);
        if !guess.is_finite() {
            guess = Trajectory::constant(x);
        }
        self.solver.set_guess(&guess);
        self.prepared = false;
    }

    /// Starts over from `x`: a fresh guess, no stored plan, no solve yet.
    fn restart(&mut self, x: &[T; NX]) {
        let mut guess = Trajectory::constant(x);
        guess.roll_out(&self.model, x, &self.ocp.interval);
        self.solver.set_guess(&guess);
        self.prepared = false;
        self.has_stored = false;
        self.last_solve = None;
    }

    fn solve_step<C: Clock, H: Hooks<T, NX, NU, N, NC>>(
        &mut self,
        x: &[T; NX],
        elapsed: T,
        jumped: bool,
        clock: &C,
        deadline: &mut Deadline,
        hooks: &H,
    ) {
        hooks.align(x, self.solver.iterate_mut());
        hooks.align(x, &mut self.stored);
        // RTI: the budget ran out before the preparation.
        let mut deferred = false;
        let status = if !self.settings.real_time_iteration {
            if jumped && self.settings.warm_start {
                self.warm_start(x, clock, deadline, hooks);
            }
            self.solver
                .solve_within(&self.model, &self.ocp, x, elapsed, clock, deadline)
        } else {
            if jumped && self.settings.warm_start {
                let warm = self.warm_start(x, clock, deadline, hooks);
                if warm.is_usable() && deadline.fits(clock, self.rti_step_us()) {
                    self.prepared = self.prepare_timed(clock, T::ZERO);
                }
            }
            if self.preparation_failed && !jumped {
                // The iterate the last preparation failed on would fail again (a deferred call
                // keeps it): start from the stored plan, or from the measurement.
                let guess = if self.has_stored {
                    self.stored
                } else {
                    Trajectory::constant(x)
                };
                self.restart_solver(x, &guess);
                self.preparation_failed = false;
            }
            if !self.prepared {
                if deadline.fits(clock, self.rti_step_us()) {
                    let lag = if self.has_stored { elapsed } else { T::ZERO };
                    self.prepared = self.prepare_timed(clock, lag);
                } else {
                    // Anytime: no time left for a preparation in this call.
                    deferred = true;
                }
            }
            let status = if deferred {
                NlpStatus::Timeout
            } else if self.prepared {
                let start = clock.micros();
                let status =
                    self.solver
                        .feedback_within(&self.model, &self.ocp, x, clock, deadline);
                let spent = clock.micros().saturating_sub(start);
                let f = &mut self.forecasts;
                f.feedback_us = learn(f.feedback_us, spent);
                status
            } else {
                NlpStatus::QpFailure(QpStatus::NumericalFailure)
            };
            self.prepared = false;
            status
        };
        // A QP stopped by the deadline took no step: the iterate is the one prepared, kept for
        // the next preparation as after a deferred call (no roll-out: the budget is spent).
        deferred |= status == NlpStatus::QpFailure(QpStatus::Timeout);
        // (Borrowed, not copied: only a successful call stores it.)
        let solution = self.solver.iterate();
        let ok = status.is_usable() && solution.is_finite() && hooks.is_plausible(solution);
        let fallback =
            self.settings.fallback_on_solver_fail && self.has_stored && self.fallback_steps < N;
        if ok && !deferred {
            self.stored = *solution;
            self.has_stored = true;
            self.u_hold = self.clip(&self.stored.u[0]);
            self.last_status = ControlStatus::Solved(status);
            self.fallback_steps = 0;
        } else if fallback {
            self.stored.shift_left_zero(&self.model, &self.ocp.interval);
            self.fallback_steps += 1;
            self.u_hold = self.clip(&self.stored.u[0]);
            self.last_status = ControlStatus::Fallback(status);
            if !deferred {
                // The iterate of a deferred call is kept for the preparation after it.
                let inputs = self.stored;
                self.restart_solver(x, &inputs);
            }
        } else {
            self.u_hold = [T::ZERO; NU];
            self.has_stored = false;
            if !deferred {
                self.restart_solver(x, &Trajectory::constant(x));
            }
            self.last_status = ControlStatus::Failed(status);
        }
    }

    /// The warm start after a (re)start: full solves from several constant-input guesses,
    /// keeping the cheapest plausible solution. One guess alone can stall in a symmetric local
    /// minimum (a pendulum hanging at rest).
    fn warm_start<C: Clock, H: Hooks<T, NX, NU, N, NC>>(
        &mut self,
        x: &[T; NX],
        clock: &C,
        deadline: &mut Deadline,
        hooks: &H,
    ) -> NlpStatus {
        let mut best: Option<(T, Trajectory<T, NX, NU, N>, NlpStatus)> = None;
        let guesses = hooks.warm_start_inputs(&self.ocp, x);
        for input in guesses.as_slice() {
            if best.is_some()
                && (deadline.passed(clock) || !deadline.fits(clock, deadline.forecast()))
            {
                // Anytime: the best guess so far is what there is time for. A guess whose
                // solve could not make one iteration would still cost its roll-out and its
                // first linearisation, unforecast (on the firmware's 10 ms budget, 87 000
                // counts per guess, 4 % over it after a solve that the deadline stopped).
                break;
            }
            let mut guess = Trajectory::constant(x);
            for u in guess.u.iter_mut() {
                *u = *input;
            }
            clock.charge(cost::EVALUATION_US);
            guess.roll_out(&self.model, x, &self.ocp.interval);
            if !guess.is_finite() {
                continue;
            }
            if best.is_none() && !deadline.fits(clock, self.forecasts.iteration_us) {
                // Not even one iteration fits: this guess, unsolved, is the start the next
                // iterations improve on.
                self.solver.set_guess(&guess);
                return NlpStatus::Timeout;
            }
            self.solver.set_guess(&guess);
            let status =
                self.solver
                    .solve_within(&self.model, &self.ocp, x, T::ZERO, clock, deadline);
            let cost = self.solver.stats().cost;
            let w = self.solver.iterate();
            let usable = status.is_usable() && w.is_finite() && hooks.is_plausible(w);
            if usable && best.as_ref().is_none_or(|(c, _, _)| cost < *c) {
                best = Some((cost, *w, status));
            }
        }
        match best {
            Some((_, w, status)) => {
                self.solver.set_guess(&w);
                status
            }
            None => NlpStatus::MaxIterations,
        }
    }
}

/// One of two NLP solvers, picked at run time: full SQP (or SQP-RTI) with the QP solver `S`, or
/// DDP (with the feature `ddp`). The controller owns only the one it uses.
#[derive(Clone, Debug)]
pub enum NlpBackend<T, S, const NX: usize, const NU: usize, const N: usize> {
    /// SQP and SQP-RTI.
    Sqp(SqpSolver<T, S, NX, NU, N>),
    /// Differential dynamic programming.
    #[cfg(feature = "ddp")]
    Ddp(DdpSolver<T, NX, NU, N>),
}

impl<T, S, const NX: usize, const NU: usize, const N: usize> NlpBackend<T, S, NX, NU, N> {
    /// The SQP solver, if that is the one held.
    pub fn sqp_mut(&mut self) -> Option<&mut SqpSolver<T, S, NX, NU, N>> {
        match self {
            NlpBackend::Sqp(s) => Some(s),
            #[cfg(feature = "ddp")]
            NlpBackend::Ddp(_) => None,
        }
    }
}

/// Calls `$call` on the solver an [`NlpBackend`] holds.
macro_rules! each_backend {
    ($self:expr, $s:ident => $call:expr) => {
        match $self {
            NlpBackend::Sqp($s) => $call,
            #[cfg(feature = "ddp")]
            NlpBackend::Ddp($s) => $call,
        }
    };
}

impl<T, S, const NX: usize, const NU: usize, const N: usize> NlpSolver<T, NX, NU, N>
    for NlpBackend<T, S, NX, NU, N>
where
    T: Real,
    S: OcpQpSolver<T, NX, NU, N>,
{
    fn max_solve_time_us(&self) -> u64 {
        each_backend!(self, s => s.max_solve_time_us())
    }

    fn solve_within<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N>,
        x0: &[T; NX],
        elapsed: T,
        clock: &C,
        deadline: &mut Deadline,
    ) -> NlpStatus {
        each_backend!(self, s => s.solve_within(model, def, x0, elapsed, clock, deadline))
    }

    fn prepare<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N>,
        elapsed: T,
        clock: &C,
    ) -> NlpStatus {
        each_backend!(self, s => s.prepare(model, def, elapsed, clock))
    }

    fn feedback<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N>,
        x0: &[T; NX],
        clock: &C,
    ) -> NlpStatus {
        each_backend!(self, s => s.feedback(model, def, x0, clock))
    }

    fn feedback_within<M: OcpModel<T, NX, NU>, C: Clock>(
        &mut self,
        model: &M,
        def: &OcpDefinition<T, NX, NU, N>,
        x0: &[T; NX],
        clock: &C,
        deadline: &Deadline,
    ) -> NlpStatus {
        each_backend!(self, s => s.feedback_within(model, def, x0, clock, deadline))
    }

    fn set_guess(&mut self, w: &Trajectory<T, NX, NU, N>) {
        each_backend!(self, s => NlpSolver::set_guess(s, w))
    }

    fn reset(&mut self) {
        each_backend!(self, s => NlpSolver::reset(s))
    }

    fn iterate(&self) -> &Trajectory<T, NX, NU, N> {
        each_backend!(self, s => s.iterate())
    }

    fn iterate_mut(&mut self) -> &mut Trajectory<T, NX, NU, N> {
        each_backend!(self, s => s.iterate_mut())
    }

    fn stats(&self) -> &SolveStats<T> {
        each_backend!(self, s => s.stats())
    }
}

/// One of two QP solvers, picked at run time. `NZ` is the dense variable capacity of the
/// active-set solver: `N * NU`, plus one per soft-bound row if soft bounds are used with it.
#[derive(Clone)]
pub enum QpBackend<T, const NX: usize, const NU: usize, const N: usize, const NZ: usize> {
    /// Full condensing and the dense active-set solver.
    Dense(CondensingActiveSet<T, NX, NU, N, NZ>),
    /// Partial condensing and the Riccati interior-point solver.
    Ipm(RiccatiIpm<T, NX, NU, N>),
}

impl<T: Real, const NX: usize, const NU: usize, const N: usize, const NZ: usize>
    OcpQpSolver<T, NX, NU, N> for QpBackend<T, NX, NU, N, NZ>
{
    fn prepare(&mut self, qp: &OcpQp<T, NX, NU, N>) -> Result<(), QpStatus> {
        match self {
            QpBackend::Dense(s) => s.prepare(qp),
            QpBackend::Ipm(s) => s.prepare(qp),
        }
    }

    fn feedback(
        &mut self,
        qp: &OcpQp<T, NX, NU, N>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N>,
    ) -> QpStatus {
        match self {
            QpBackend::Dense(s) => s.feedback(qp, x0, sol),
            QpBackend::Ipm(s) => s.feedback(qp, x0, sol),
        }
    }

    fn feedback_until(
        &mut self,
        qp: &OcpQp<T, NX, NU, N>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N>,
        more: &mut dyn FnMut() -> bool,
    ) -> QpStatus {
        match self {
            QpBackend::Dense(s) => s.feedback_until(qp, x0, sol, more),
            QpBackend::Ipm(s) => s.feedback_until(qp, x0, sol, more),
        }
    }

    fn feedback_primal_until(
        &mut self,
        qp: &OcpQp<T, NX, NU, N>,
        x0: &[T; NX],
        sol: &mut OcpQpSolution<T, NX, NU, N>,
        more: &mut dyn FnMut() -> bool,
    ) -> (QpStatus, bool) {
        match self {
            QpBackend::Dense(s) => s.feedback_primal_until(qp, x0, sol, more),
            QpBackend::Ipm(s) => s.feedback_primal_until(qp, x0, sol, more),
        }
    }

    fn reset(&mut self) {
        match self {
            QpBackend::Dense(s) => s.reset_working_set(),
            QpBackend::Ipm(s) => s.reset(),
        }
    }
}

/// A solve is due this fraction of a cycle early (timestamps jitter and round).
const CYCLE_TOLERANCE: f64 = 1e-3;

/// A cost forecast updated with a new measurement `us` (`0`: none): the longest lately, each
/// measurement forgetting `1 / FORGET` of the old forecast, and counting at most `SPIKE` times
/// the forecast (a one-off preemption of the host must not stop the warm starts for good). The
/// first measurement is taken as it is.
pub(crate) fn learn(forecast: u64, us: u64) -> u64 {
    const FORGET: u64 = 8;
    const SPIKE: u64 = 4;
    match (forecast, us) {
        (_, 0) => forecast,
        (0, _) => us,
        _ => us
            .min(SPIKE.saturating_mul(forecast))
            .max(forecast - forecast / FORGET),
    }
}

/// A time budget in whole microseconds, rounded up: any positive budget is at least 1 us (0 is
/// the solvers' "unlimited", which a positive budget never asks for).
pub fn seconds_to_us<T: Real>(s: T) -> u64 {
    let us = libm::ceil(s.to_f64() * 1e6);
    if us.is_finite() && us > 0.0 {
        us as u64
    } else {
        1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(feature = "ddp")]
    use crate::nlp::ddp::DdpSettings;
    use crate::nlp::sqp::SqpSettings;
    use crate::nlp::test_models::{swing_up, Pendulum, UMAX};
    use crate::nlp::NoClock;
    use crate::qp::QpSettings;

    const N: usize = 30;
    type Dense = CondensingActiveSet<f64, 2, 1, N, N>;
    type Backend = NlpBackend<f64, Dense, 2, 1, N>;
    /// The plant's step between two calls, s.
    const STEP: f64 = 0.02;

    fn settings(cycle: f64, rti: bool) -> MpcSettings<f64> {
        MpcSettings {
            mpc_cycle_dt: cycle,
            jump_after: 1.0,
            real_time_iteration: rti,
            warm_start: true,
            fallback_on_solver_fail: true,
        }
    }

    fn sqp() -> Backend {
        Backend::Sqp(SqpSolver::new(
            SqpSettings::default(),
            Dense::new(QpSettings::default()),
        ))
    }

    /// A controller of full SQP solves at every call.
    fn full_sqp() -> Mpc<f64, Pendulum, Backend, 2, 1, N> {
        Mpc::new(
            settings(0.0, false),
            Pendulum { g: 9.81 },
            swing_up(),
            sqp(),
        )
    }

    /// `steps` calls every `STEP` from hanging down; the final state.
    fn closed_loop(mpc: &mut Mpc<f64, Pendulum, Backend, 2, 1, N>, steps: usize) -> [f64; 2] {
        let plant = Pendulum { g: 9.81 };
        let mut x = [0.0, 0.0];
        for k in 0..steps {
            let u = mpc.step(&x, k as f64 * STEP, false, &NoClock, &NoHooks);
            assert!(u[0].abs() <= UMAX);
            mpc.prepare(&NoClock);
            const SUBSTEPS: usize = 10;
            for _ in 0..SUBSTEPS {
                x = plant.discrete(&x, &u, STEP / SUBSTEPS as f64);
            }
        }
        x
    }

    #[test]
    fn every_solver_swings_up_through_the_generic_controller() {
        #[cfg(feature = "ddp")]
        let ddp = [(Backend::Ddp(DdpSolver::new(DdpSettings::default())), false)];
        #[cfg(not(feature = "ddp"))]
        let ddp = [];
        for (solver, rti) in [(sqp(), false), (sqp(), true)].into_iter().chain(ddp) {
            let mut mpc = Mpc::new(settings(0.0, rti), Pendulum { g: 9.81 }, swing_up(), solver);
            let x = closed_loop(&mut mpc, 150);
            assert!(
                (x[0] - core::f64::consts::PI).abs() < 0.05 && x[1].abs() < 0.2,
                "rti {rti}: not upright: {x:?}"
            );
            assert!(matches!(mpc.last_status(), ControlStatus::Solved(_)));
        }
    }

    #[test]
    fn the_input_is_held_between_solves() {
        let mut mpc = Mpc::new(settings(0.1, true), Pendulum { g: 9.81 }, swing_up(), sqp());
        let x = [0.2, 0.0];
        let u0 = mpc.step(&x, 0.0, false, &NoClock, &NoHooks);
        assert!(matches!(mpc.last_status(), ControlStatus::Solved(_)));
        for k in 1..5 {
            let u = mpc.step(&x, k as f64 * STEP, false, &NoClock, &NoHooks);
            assert_eq!(mpc.last_status(), ControlStatus::Held);
            assert_eq!(u, u0);
        }
        mpc.step(&x, 0.1, false, &NoClock, &NoHooks);
        assert!(matches!(mpc.last_status(), ControlStatus::Solved(_)));
        // A gap beyond `jump_after` restarts: no plan, a solve at once.
        mpc.step(&x, 5.0, false, &NoClock, &NoHooks);
        assert_eq!(mpc.last_solve(), Some(5.0));
    }

    #[test]
    fn a_failed_solve_falls_back_on_the_stored_plan_or_gives_zero() {
        for fallback in [true, false] {
            let mut s = settings(0.0, false);
            s.fallback_on_solver_fail = fallback;
            let mut mpc = Mpc::new(s, Pendulum { g: 9.81 }, swing_up(), sqp());
            let x = [0.2, 0.0];
            mpc.step(&x, 0.0, false, &NoClock, &NoHooks);
            let plan = *mpc.stored().expect("a plan after a solve");
            // The model breaks: its evaluations are NaN.
            mpc.model_mut().g = f64::NAN;
            let u = mpc.step(&x, STEP, false, &NoClock, &NoHooks);
            if fallback {
                assert_eq!(
                    mpc.last_status(),
                    ControlStatus::Fallback(NlpStatus::NanDetected)
                );
                assert_eq!(u, plan.u[1]);
                assert!(u[0] != 0.0);
            } else {
                assert_eq!(
                    mpc.last_status(),
                    ControlStatus::Failed(NlpStatus::NanDetected)
                );
                assert_eq!(u, [0.0]);
                assert!(mpc.stored().is_none());
            }
        }
    }

    #[test]
    fn inputs_are_clipped_to_the_bounds_and_made_finite() {
        let mpc = Mpc::new(
            settings(0.0, false),
            Pendulum { g: 9.81 },
            swing_up(),
            sqp(),
        );
        assert_eq!(mpc.clip(&[100.0]), [UMAX]);
        assert_eq!(mpc.clip(&[-100.0]), [-UMAX]);
        assert_eq!(mpc.clip(&[f64::NAN]), [0.0]);
    }

    /// Three constant-input warm-start guesses, as the pendulum's controller tries: a push
    /// either way as well as none.
    struct Pushes;
    impl Hooks<f64, 2, 1, N> for Pushes {
        fn warm_start_inputs(
            &self,
            ocp: &OcpDefinition<f64, 2, 1, N>,
            _x: &[f64; 2],
        ) -> WarmStarts<f64, 1> {
            let mut w = WarmStarts::new();
            for push in [0.0, 0.5, -0.5] {
                assert!(w.push([push * ocp.ubu[0][0]]));
            }
            w
        }
    }

    #[test]
    fn the_warm_start_keeps_the_cheapest_of_its_guesses() {
        let x = [0.0, 0.0];
        let mut plain = full_sqp();
        plain.step(&x, 0.0, false, &NoClock, &NoHooks);
        let mut pushed = full_sqp();
        pushed.step(&x, 0.0, false, &NoClock, &Pushes);
        // From rest, a push either way finds a cheaper swing-up than the zero guess alone.
        assert!(
            pushed.stats().cost < plain.stats().cost,
            "{} vs {}",
            pushed.stats().cost,
            plain.stats().cost
        );
    }

    /// A clock that advances one microsecond at every reading: a QP iteration (one reading
    /// each, by the deadline's check) costs 1 us.
    #[derive(Default)]
    struct TickingClock(core::cell::Cell<u64>);

    impl Clock for TickingClock {
        fn micros(&self) -> u64 {
            let t = self.0.get() + 1;
            self.0.set(t);
            t
        }
    }

    #[test]
    fn a_qp_cut_by_the_deadline_falls_back_safely_and_later_calls_solve() {
        /// The call's budget in readings of the ticking clock: a few QP iterations.
        const BUDGET_US: u64 = 16;
        /// Readings after the QP stops: the feedback's own timing.
        const AFTER_QP: u64 = 1;
        let mut solver = sqp();
        if let Some(s) = solver.sqp_mut() {
            s.settings.max_solve_time_us = BUDGET_US;
        }
        let mut no_warm_start = settings(0.0, true);
        no_warm_start.warm_start = false;
        let mut mpc = Mpc::new(no_warm_start, Pendulum { g: 9.81 }, swing_up(), solver);
        let (clock, plant) = (TickingClock::default(), Pendulum { g: 9.81 });
        let mut x = [0.0, 0.0];
        let (mut cut, mut solved_after_cut, mut most_qp_iterations) = (0, 0, 0);
        for k in 0..100 {
            let start = clock.0.get();
            let u = mpc.step(&x, k as f64 * STEP, false, &clock, &NoHooks);
            let spent = clock.0.get() - start;
            assert!(spent <= BUDGET_US + AFTER_QP, "call {k}: {spent} us");
            assert!(u[0].is_finite() && u[0].abs() <= UMAX, "call {k}: {u:?}");
            most_qp_iterations = most_qp_iterations.max(mpc.stats().qp_iterations);
            match mpc.last_status() {
                ControlStatus::Fallback(NlpStatus::QpFailure(QpStatus::Timeout))
                | ControlStatus::Failed(NlpStatus::QpFailure(QpStatus::Timeout)) => cut += 1,
                ControlStatus::Solved(_) if cut > 0 => solved_after_cut += 1,
                _ => {}
            }
            mpc.prepare(&clock);
            x = plant.discrete(&x, &u, STEP);
        }
        assert!(
            cut > 0,
            "no QP was cut (most QP iterations {most_qp_iterations})"
        );
        assert!(solved_after_cut > 0, "no solve after the cuts ({cut})");
        assert!(most_qp_iterations < BUDGET_US as u32);
    }

    /// A preparation that fails (here on an iterate made non-finite) is not tried again on the
    /// same iterate: the next call starts the solver from the stored plan and solves. (Before,
    /// it answered from the stored plan, and a call with no time to prepare kept the failing
    /// iterate for the next preparation: a chain of fallbacks on the firmware.)
    #[test]
    fn the_call_after_a_failed_preparation_starts_again_and_solves() {
        let mut mpc = Mpc::new(settings(0.0, true), Pendulum { g: 9.81 }, swing_up(), sqp());
        let plant = Pendulum { g: 9.81 };
        let mut x = [0.0, 0.0];
        for k in 0..20 {
            let u = mpc.step(&x, k as f64 * STEP, false, &NoClock, &NoHooks);
            assert!(
                matches!(mpc.last_status(), ControlStatus::Solved(_)),
                "call {k}"
            );
            x = plant.discrete(&x, &u, STEP);
            if k < 19 {
                mpc.prepare(&NoClock);
            }
        }
        mpc.solver_mut().iterate_mut().x[5][0] = f64::NAN;
        mpc.prepare(&NoClock);
        let u = mpc.step(&x, 20.0 * STEP, false, &NoClock, &NoHooks);
        assert!(u[0].is_finite());
        assert!(
            matches!(mpc.last_status(), ControlStatus::Solved(_)),
            "{:?}",
            mpc.last_status()
        );
    }

    /// A prior forecast on the modelled clock: an SQP iteration costs two linearisations.
    const PRIOR: Forecasts = Forecasts {
        iteration_us: 2 * cost::LINEARIZATION_US,
        preparation_us: cost::LINEARIZATION_US,
        feedback_us: cost::QP_SOLVE_US,
    };

    /// A full-SQP controller whose solves stop at `budget_us`.
    fn budgeted_sqp(budget_us: u64) -> Mpc<f64, Pendulum, Backend, 2, 1, N> {
        let mut solver = sqp();
        if let Some(s) = solver.sqp_mut() {
            s.settings.max_solve_time_us = budget_us;
        }
        Mpc::new(
            settings(0.0, true),
            Pendulum { g: 9.81 },
            swing_up(),
            solver,
        )
    }

    /// On a clock that counts modelled work, a budget shorter than one SQP iteration: without
    /// a prior the first call's warm start starts an iteration of unknown cost and overruns
    /// the budget; with a prior that says so it answers within it, and prepares afterwards.
    #[test]
    fn a_prior_forecast_keeps_the_first_call_within_its_budget() {
        use crate::nlp::ModelledClock;
        // Less than one linearisation on the modelled clock.
        const BUDGET_US: u64 = cost::LINEARIZATION_US - 1;
        let x = [0.0, 0.0];
        let mut first_calls = [0; 2];
        for (with_prior, spent) in [false, true].into_iter().zip(first_calls.iter_mut()) {
            let mut mpc = budgeted_sqp(BUDGET_US);
            if with_prior {
                mpc.expect_costs(PRIOR);
                assert_eq!(mpc.forecasts(), PRIOR);
            }
            let clock = ModelledClock::default();
            let u = mpc.step(&x, 0.0, false, &clock, &NoHooks);
            *spent = clock.micros();
            assert!(u[0].is_finite());
            mpc.prepare(&clock);
        }
        assert!(first_calls[0] > BUDGET_US, "{first_calls:?}");
        assert!(first_calls[1] <= BUDGET_US, "{first_calls:?}");
    }

    /// The warm start's guesses after the first start only while an iteration still fits: a
    /// guess started after a solve that the deadline stopped would cost its roll-out and its
    /// first linearisation past the budget (before, the firmware's first call of the seed
    /// presets ended 4 % over its 10 ms).
    #[test]
    fn the_warm_start_tries_no_guess_it_has_no_time_for() {
        use crate::nlp::ModelledClock;
        // A few SQP iterations of the first guess on the modelled clock, then the deadline.
        const BUDGET_US: u64 = 6 * cost::LINEARIZATION_US;
        let mut mpc = budgeted_sqp(BUDGET_US);
        mpc.expect_costs(PRIOR);
        let clock = ModelledClock::default();
        let u = mpc.step(&[0.0, 0.0], 0.0, false, &clock, &Pushes);
        assert!(u[0].is_finite());
        // The first guess's solve was stopped by the deadline before it converged (the budget
        // binds) ...
        assert!(mpc.stats().kkt.max() > 1e-8, "{:?}", mpc.stats());
        // ... and the call kept it.
        assert!(clock.micros() <= BUDGET_US, "{} us", clock.micros());
    }

    #[test]
    fn any_positive_budget_is_a_budget() {
        // 0 would be unlimited: a budget rounds up to at least one microsecond.
        assert_eq!(seconds_to_us(1e-12), 1);
        assert_eq!(seconds_to_us(0.9e-6), 1);
        assert_eq!(seconds_to_us(1.5e-6), 2);
        assert_eq!(seconds_to_us(0.01), 10_000);
        assert_eq!(seconds_to_us(1e-9f32), 1);
    }

    #[test]
    fn the_forecast_keeps_the_longest_and_forgets_slowly() {
        assert_eq!(learn(0, 40), 40);
        assert_eq!(learn(40, 0), 40);
        assert_eq!(learn(40, 80), 80);
        // A spike counts at most four times the forecast.
        assert_eq!(learn(40, 1000), 160);
        // A shorter one lowers it by an eighth at most.
        assert_eq!(learn(80, 10), 70);
    }
}
