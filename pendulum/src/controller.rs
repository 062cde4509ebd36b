//! The swing-up and stabilisation controller of the seed paper on the generic MPC controller
//! of `mpc-runtime` ([`Mpc`]): what is the pendulum's is here.
//!
//! The state is `x = (q1, q2, dq1, dq2)` (RealAIGym's convention: hanging down is `0`, upright is
//! `(pi, 0, 0, 0)`); the output is a torque for each of the two joints. On top of the generic
//! controller: measured angles on the branch of the target (`wrap_angle`, `wrap_measurement`)
//! or the target at the whole turn nearest the raw angles (`angle_limit`), the velocity filter,
//! the estimator and the delay compensation, the push that restarts a pendulum resting away
//! from the target, the warm-start guesses and the divergence check, the PID tracking and the
//! torques on the two joints.

use crate::estimator::JOINTS;
use crate::estimator::{DelayEstimator, Ekf, EkfSettings, InputBuffer, PreparedUpdate};
use crate::identification;
#[cfg(feature = "identification")]
use crate::identification::ParameterEstimator;
use crate::options::{
    limits, Actuation, ControllerOptions, Estimator, OptionError, QpSolverKind, SolverType, NX,
};
use generated::{PendulumParams, NP};
use mpc_runtime::controller::{
    seconds_to_us, ControlStatus, Hooks, Mpc, MpcSettings, NlpBackend, WarmStarts,
};
#[cfg(feature = "lqr")]
use mpc_runtime::lqr;
#[cfg(feature = "ddp")]
use mpc_runtime::nlp::ddp::{DdpSettings, DdpSolver};
use mpc_runtime::nlp::sqp::{SqpSettings, SqpSolver};
use mpc_runtime::nlp::{Clock, OcpDefinition, SolveStats, Trajectory};
use mpc_runtime::problem::OcpModel;
use mpc_runtime::qp::{CondensingActiveSet, OcpQpSolver, QpSettings, RiccatiIpm};
use mpc_runtime::Real;

/// The QP solver chosen at run time by [`ControllerOptions::qp_solver`] (`NZ`: see
/// [`mpc_runtime::controller::QpBackend`]; `N * NU + 2 * N` for the pendulum's soft velocity
/// bounds).
pub type QpBackend<T, const NU: usize, const N: usize, const NZ: usize> =
    mpc_runtime::controller::QpBackend<T, NX, NU, N, NZ>;

/// The backend, tolerance and mode the options ask for.
pub fn qp_backend<T: Real, const NU: usize, const N: usize, const NZ: usize>(
    options: &ControllerOptions<T, NU, N>,
) -> QpBackend<T, NU, N, NZ> {
    let settings = QpSettings {
        tolerance: options.qp_solver_tolerance,
        mode: options.hpipm_mode,
        ..QpSettings::default()
    };
    match options.qp_solver {
        QpSolverKind::FullCondensingActiveSet => {
            QpBackend::Dense(CondensingActiveSet::new(settings))
        }
        QpSolverKind::PartialCondensingIpm { block_size } => {
            QpBackend::Ipm(RiccatiIpm::new(settings, block_size))
        }
    }
}

/// The generic controller the pendulum's runs on: one solver, SQP (or SQP-RTI) with the QP
/// solver `S`, or DDP.
pub type PendulumMpc<T, M, S, const NU: usize, const N: usize> =
    Mpc<T, M, NlpBackend<T, S, NX, NU, N>, NX, NU, N>;

/// The controller: options, the generic controller and the pendulum's state kept between calls.
pub struct Controller<T, M, S, const NU: usize, const N: usize> {
    options: ControllerOptions<T, NU, N>,
    mpc: PendulumMpc<T, M, S, NU, N>,
    /// The last measurement as the solver saw it (angles on their branch).
    last_measured: [T; NX],
    /// The state handed to the solver at the last call (after estimation and delay).
    solver_state: [T; NX],
    /// Since when the state rests away from the target, and whether this call restarts for it.
    stall_since: Option<T>,
    unstick: bool,
    pid_integral: T,
    /// The inputs applied, for the delay compensation and the filter's time update.
    inputs: InputBuffer<T, NU>,
    /// The state estimator (`estimator = ekf`) and its noise model.
    ekf: Ekf<T>,
    ekf_settings: EkfSettings<T>,
    /// The time of the last call that ran the filter and the time since the call before it
    /// (the step the next call is predicted at), `None` after a jump or a rejected call.
    filter_step: Option<(T, T)>,
    /// The filter's next step made in [`prepare`](Self::prepare), once the torque is out.
    filter_ahead: Option<FilterAhead<T>>,
    /// The online delay estimate (`delay_estimation`).
    delay: DelayEstimator<T>,
    /// The delay the state was predicted over at the last call, s (the filter's time line
    /// lags the call's by it).
    delay_used: T,
    /// The online identification of the model's parameters (`parameter_estimation`), and the
    /// time line of its last sample (the filter's).
    /// (Left out of the build without the feature `identification`: 384 B of the
    /// firmware's static RAM.)
    #[cfg(feature = "identification")]
    identification: ParameterEstimator<T>,
    #[cfg(feature = "identification")]
    identified_at: Option<T>,
}

impl<T, M, const NU: usize, const N: usize, const NZ: usize>
    Controller<T, M, QpBackend<T, NU, N, NZ>, NU, N>
where
    T: Real,
    M: OcpModel<T, NX, NU>,
{
    /// Builds the controller with the QP solver its options name.
    pub fn with_options(
        options: ControllerOptions<T, NU, N>,
        model: M,
    ) -> Result<Self, OptionError> {
        let qp = qp_backend(&options);
        Self::new(options, model, qp)
    }
}

/// The filter's step for the next call, made ahead (the RTI split of `docs/estimator.md` §3):
/// the time update from the call at `from_call` to the one predicted at `t`, on the filter's
/// time line `delay` behind, and the part of the measurement update that needs no measurement.
#[derive(Clone, Copy, Debug)]
struct FilterAhead<T> {
    from_call: T,
    t: T,
    delay: T,
    update: PreparedUpdate<T>,
}

/// A call is the one a step was prepared for if its time is the predicted one to within this
/// many units of `T`'s rounding of the times (`4 eps |t|`, the rounding of the times the
/// step is the difference of; any other step is predicted again from scratch).
const STEP_ROUNDING: f64 = 4.0;

impl<T: Real> FilterAhead<T> {
    /// Whether the call at `t`, the last one at `last`, with the delay `delay` is the one this
    /// step was made for.
    fn holds(&self, last: T, t: T, delay: T) -> bool {
        let slack = T::lit(STEP_ROUNDING) * T::EPSILON * t.abs();
        self.from_call == last && self.delay == delay && (t - self.t).abs() <= slack
    }
}

/// What the pendulum knows beyond the OCP, for one call.
struct PendulumHooks<T> {
    /// The call restarts for a stall: standing still is what got it stuck.
    unstick: bool,
    /// Speeds beyond this mean a diverged prediction, rad/s.
    divergence_limit: T,
}

impl<T: Real, const NU: usize, const N: usize> Hooks<T, NX, NU, N> for PendulumHooks<T> {
    /// None, and a constant push either way: one guess alone can stall in the symmetric local
    /// minimum of a pendulum hanging at rest.
    fn warm_start_inputs(
        &self,
        ocp: &OcpDefinition<T, NX, NU, N>,
        _x: &[T; NX],
    ) -> WarmStarts<T, NU> {
        // Fractions of the input bound that the guesses push with.
        const PUSHES: [f64; 3] = [0.0, 0.5, -0.5];
        let mut guesses = WarmStarts::new();
        for push in PUSHES {
            if self.unstick && push == 0.0 {
                continue;
            }
            let mut u = [T::ZERO; NU];
            for (i, ui) in u.iter_mut().enumerate() {
                *ui = T::lit(push) * ocp.ubu[0][i];
            }
            guesses.push(u);
        }
        guesses
    }

    /// A prediction whose speeds far exceed the bounds has diverged (the linearisation was too
    /// far off).
    fn is_plausible(&self, w: &Trajectory<T, NX, NU, N>) -> bool {
        let limit = self.divergence_limit;
        (0..=N).all(|k| w.node(k)[2].abs() <= limit && w.node(k)[3].abs() <= limit)
    }

    /// Shifts the angles by whole turns so that node 0 is within `pi` of the measurement (the
    /// measurement may have been wrapped).
    fn align(&self, x: &[T; NX], w: &mut Trajectory<T, NX, NU, N>) {
        let two_pi = T::lit(core::f64::consts::TAU);
        for i in 0..2 {
            let turns = ((x[i] - w.x[0][i]) / two_pi + T::lit(0.5)).floor();
            if turns != T::ZERO {
                let shift = turns * two_pi;
                for node in w.x.iter_mut() {
                    node[i] += shift;
                }
                w.x_n[i] += shift;
            }
        }
    }
}

impl<T, M, S, const NU: usize, const N: usize> Controller<T, M, S, NU, N>
where
    T: Real,
    M: OcpModel<T, NX, NU>,
    S: OcpQpSolver<T, NX, NU, N>,
{
    /// Builds the controller; rejects invalid options with an error naming the option.
    pub fn new(
        options: ControllerOptions<T, NU, N>,
        model: M,
        qp_solver: S,
    ) -> Result<Self, OptionError> {
        let (model, ocp) = Self::checked(&options, model)?;
        Ok(Self::assemble(options, model, ocp, || qp_solver))
    }

    /// [`new`](Self::new) into `slot` (a static, say): the controller is written in place
    /// instead of being returned through the caller's stack (a `Result` of the whole controller
    /// there would be a copy of it, 30 KB on the firmware).
    pub fn new_in(
        slot: &mut core::mem::MaybeUninit<Self>,
        options: ControllerOptions<T, NU, N>,
        model: M,
        qp_solver: S,
    ) -> Result<&mut Self, OptionError> {
        Self::new_in_with(slot, options, model, || qp_solver)
    }

    /// [`new_in`](Self::new_in) with the QP solver made by `qp_solver` where the NLP solver
    /// holds it (not at all for DDP), so that it is not also a temporary on the caller's stack
    /// (the firmware's build stack 46 KB -> see its README).
    pub fn new_in_with(
        slot: &mut core::mem::MaybeUninit<Self>,
        options: ControllerOptions<T, NU, N>,
        model: M,
        qp_solver: impl FnOnce() -> S,
    ) -> Result<&mut Self, OptionError> {
        let (model, ocp) = Self::checked(&options, model)?;
        Ok(slot.write(Self::assemble(options, model, ocp, qp_solver)))
    }

    /// The options checked, the model prepared and the OCP built from them.
    fn checked(
        options: &ControllerOptions<T, NU, N>,
        model: M,
    ) -> Result<(M, OcpDefinition<T, NX, NU, N>), OptionError> {
        options.validate()?;
        let ocp = options.ocp();
        if !ocp.is_valid() {
            return Err(OptionError::Invalid("prediction_horizon"));
        }
        let mut model = model;
        if options.disturbance_estimation && !model.set_disturbance(&[T::ZERO; JOINTS]) {
            // The prediction model takes no joint torques to add the estimate to.
            return Err(OptionError::Invalid("disturbance_estimation"));
        }
        if cfg!(feature = "identification")
            && options.parameter_estimation
            && !takes_parameters(&mut model)
        {
            return Err(OptionError::Invalid("parameter_estimation"));
        }
        #[cfg(feature = "lqr")]
        let mut ocp = ocp;
        // Without the feature `lqr`, `validate` refused the option.
        #[cfg(feature = "lqr")]
        if options.use_lqr_for_terminal_cost {
            // At the upright target the cost-to-go is the same whatever turn `aim` picks: the
            // model is periodic in the angles.
            ocp.p_terminal = lqr::terminal_weight(&model, &ocp)
                .map_err(|_| OptionError::Invalid("use_lqr_for_terminal_cost"))?;
        }
        Ok((model, ocp))
    }

    /// The controller from checked parts.
    #[inline(always)]
    fn assemble(
        options: ControllerOptions<T, NU, N>,
        model: M,
        ocp: OcpDefinition<T, NX, NU, N>,
        qp_solver: impl FnOnce() -> S,
    ) -> Self {
        let budget_us = seconds_to_us(options.max_solve_time);
        // Any model will do when the option is off: the estimator is then never used.
        #[cfg(feature = "identification")]
        let nominal = model.parameters::<NP>().unwrap_or([T::ZERO; NP]);
        // Several missed cycles mean the plant was driven by someone else meanwhile (at least
        // as many 2 ms simulator steps, `docs/protocols.md`).
        const MISSED_CYCLES: f64 = 5.0;
        const SIMULATOR_STEP: f64 = 0.002;
        let settings = MpcSettings {
            mpc_cycle_dt: options.mpc_cycle_dt,
            jump_after: (options.mpc_cycle_dt * T::lit(MISSED_CYCLES))
                .max(T::lit(MISSED_CYCLES * SIMULATOR_STEP)),
            real_time_iteration: options.solver_type == SolverType::SqpRti,
            // The warm start is full SQP solves; DDP starts from its roll-out.
            warm_start: options.warm_start && options.solver_type != SolverType::Ddp,
            fallback_on_solver_fail: options.fallback_on_solver_fail,
        };
        Self {
            // The solver built where it goes (no temporary of it on the stack).
            mpc: Mpc::new(
                settings,
                model,
                ocp,
                match options.solver_type {
                    #[cfg(feature = "ddp")]
                    SolverType::Ddp => NlpBackend::Ddp(DdpSolver::new(DdpSettings {
                        nlp_max_iter: options.nlp_max_iter,
                        max_solve_time_us: budget_us,
                        ..DdpSettings::default()
                    })),
                    // Without the feature `ddp`, `validate` refused `Ddp`.
                    _ => NlpBackend::Sqp(SqpSolver::new(
                        SqpSettings {
                            nlp_max_iter: options.nlp_max_iter,
                            levenberg_marquardt: options.levenberg_marquardt,
                            max_solve_time_us: budget_us,
                            ..SqpSettings::default()
                        },
                        qp_solver(),
                    )),
                },
            ),
            last_measured: [T::ZERO; NX],
            solver_state: [T::ZERO; NX],
            stall_since: None,
            unstick: false,
            pid_integral: T::ZERO,
            inputs: InputBuffer::new(),
            ekf: Ekf::new(),
            ekf_settings: options.ekf_settings(),
            filter_step: None,
            filter_ahead: None,
            delay: DelayEstimator::new(),
            delay_used: options.delay_compensation,
            #[cfg(feature = "identification")]
            identification: ParameterEstimator::new(&nominal),
            #[cfg(feature = "identification")]
            identified_at: None,
            options,
        }
    }

    /// The options in force.
    pub fn options(&self) -> &ControllerOptions<T, NU, N> {
        &self.options
    }

    /// The generic controller underneath (its solver, stored plan and statuses).
    pub fn mpc(&self) -> &PendulumMpc<T, M, S, NU, N> {
        &self.mpc
    }

    /// The generic controller underneath, to be changed in place (its solver's settings, say).
    pub fn mpc_mut(&mut self) -> &mut PendulumMpc<T, M, S, NU, N> {
        // The model may change: the filter's step made ahead predicted with this one.
        self.filter_ahead = None;
        &mut self.mpc
    }

    /// The model (its parameters may be changed in place between calls).
    pub fn model_mut(&mut self) -> &mut M {
        self.filter_ahead = None;
        self.mpc.model_mut()
    }

    /// The model (its parameters and, with `disturbance_estimation`, the estimated disturbance).
    pub fn model(&self) -> &M {
        self.mpc.model()
    }

    /// The predicted trajectory of the last solve.
    pub fn prediction(&self) -> &Trajectory<T, NX, NU, N> {
        self.mpc.prediction()
    }

    /// Statistics of the last solve (iterations, QP iterations, cost).
    pub fn stats(&self) -> &SolveStats<T> {
        self.mpc.stats()
    }

    /// QP iterations of the last solve.
    pub fn last_qp_iterations(&self) -> u32 {
        self.mpc.stats().qp_iterations
    }

    /// Status of the last call.
    pub fn last_status(&self) -> ControlStatus {
        self.mpc.last_status()
    }

    /// Forgets everything learnt from earlier calls: the next call starts afresh.
    pub fn reset(&mut self) {
        self.mpc.reset();
        self.stall_since = None;
        self.unstick = false;
        self.pid_integral = T::ZERO;
        self.mpc.ocp_mut().set_x_ref(&self.options.x_target);
        self.inputs.clear();
        self.ekf.reset();
        self.filter_step = None;
        self.filter_ahead = None;
        self.delay = DelayEstimator::new();
        #[cfg(feature = "identification")]
        if self.options.parameter_estimation {
            let nominal = self.identification.nominal();
            self.mpc.model_mut().set_parameters(&nominal);
            self.identification = ParameterEstimator::new(&nominal);
            self.identified_at = None;
        }
        if self.options.disturbance_estimation {
            self.mpc.model_mut().set_disturbance(&[T::ZERO; JOINTS]);
        }
    }

    /// The estimator (its state, disturbance and covariance), for diagnostics.
    pub fn estimator(&self) -> &Ekf<T> {
        &self.ekf
    }

    /// The state the solver was given at the last call: the measurement, filtered
    /// (`estimator`) and predicted over `delay_compensation`.
    pub fn solver_state(&self) -> &[T; NX] {
        &self.solver_state
    }

    /// The delay the measurements are predicted forward over, s: `delay_compensation` plus,
    /// with `delay_estimation`, the delay estimated online (`docs/estimator.md` §2).
    pub fn delay(&self) -> T {
        let estimated = if self.options.delay_estimation > T::ZERO {
            self.delay.delay(self.options.delay_estimation)
        } else {
            T::ZERO
        };
        self.options.delay_compensation + estimated
    }

    /// The online delay estimator (`delay_estimation`), for diagnostics.
    pub fn delay_estimator(&self) -> &DelayEstimator<T> {
        &self.delay
    }

    /// The upright target the solves aim at now (`x_target`, or with an angle window the one
    /// nearest the raw angles).
    pub fn target(&self) -> &[T; NX] {
        &self.mpc.ocp().x_ref_n
    }

    /// The torque for both joints at time `t` for the measured state `x`. Always finite and
    /// within the bounds; exactly zero on the passive joint unless friction compensation is on.
    pub fn control<C: Clock>(&mut self, x: &[T; NX], t: T, clock: &C) -> [T; 2] {
        // The budget counts from here: the estimate below is part of the call.
        let start_us = clock.micros();
        if !x.iter().all(|v| v.is_finite()) || !t.is_finite() {
            self.forget_filter_step();
            let u = self.mpc.reject_measurement();
            if t.is_finite() {
                // Zero torque is what the plant gets now.
                self.inputs.push(t, u);
            }
            return [T::ZERO; 2];
        }
        if !is_physical(x) {
            // Nothing to plan from: answered at once, within any budget.
            self.forget_filter_step();
            let u = self.mpc.reject_out_of_range();
            self.inputs.push(t, u);
            return [T::ZERO; 2];
        }
        let jumped = self.mpc.jumped(t);
        let mut x = self.measured_state(x, jumped);
        // Without the feature `delay-estimation`, `validate` refused the option (and this code
        // is left out of the build).
        #[cfg(feature = "delay-estimation")]
        if self.options.delay_estimation > T::ZERO {
            let longest = self.options.delay_estimation;
            self.delay
                .update(self.mpc.model(), &self.inputs, &x, t, longest, jumped);
        }
        if !jumped {
            self.filter_velocities(&mut x, t);
        }
        self.last_measured = x;
        let x = self.estimate(&x, t, jumped);
        self.solver_state = x;
        // A pendulum resting away from the target sits in a local minimum of the short-horizon
        // problem: start over from a push, as after a jump.
        self.unstick = !jumped && self.stalled(&x, t);
        let jumped = jumped || self.unstick;
        if self.options.angle_limit.is_finite() {
            // The target follows the raw angles, which the limit checks judge.
            let measured = self.last_measured;
            self.aim(&measured, jumped);
        }
        if jumped {
            self.pid_integral = T::ZERO;
        }
        // Soft bounds may be exceeded a little, a diverged iterate exceeds them many times over.
        // A plan from a state already faster than the bounds (a spin after a reset) is judged
        // against that state's speed: otherwise every plan from it is refused and the
        // pendulum, given zero torque, spins on.
        const DIVERGENCE_FACTOR: f64 = 2.0;
        let fastest = x[JOINTS..].iter().fold(
            self.options
                .velocity_max
                .max(self.options.velocity_max_final),
            |m, v| m.max(v.abs()),
        );
        let hooks = PendulumHooks {
            unstick: self.unstick,
            divergence_limit: T::lit(DIVERGENCE_FACTOR) * fastest,
        };
        let held = self.mpc.step_since(&x, t, jumped, clock, &hooks, start_us);
        if self.mpc.last_status() != ControlStatus::Held {
            self.pid_integral = T::ZERO;
        }
        let u = if self.options.pd_tracking {
            self.pid(&x, t)
        } else {
            held
        };
        self.inputs.push(t, u);
        self.torques(&u)
    }

    /// The state the solver is given for the measurement `z` at time `t`
    /// (`docs/estimator.md`): filtered by the EKF on the measurement's (delayed) time line, then
    /// predicted over `delay_compensation` (plus the estimated delay, with `delay_estimation`)
    /// with the inputs applied meanwhile. After a jump the inputs before it are unknown
    /// (someone else drove the plant) and the filter starts over.
    fn estimate(&mut self, z: &[T; NX], t: T, jumped: bool) -> [T; NX] {
        let delay = self.delay();
        let delay_before = core::mem::replace(&mut self.delay_used, delay);
        if jumped {
            self.inputs.clear();
        }
        let mut x = *z;
        if self.options.estimator == Estimator::Ekf {
            let settings = self.ekf_settings;
            let last = self.mpc.last_call().filter(|_| !jumped);
            let ok = match last {
                Some(last) if self.ekf.started() => {
                    // (Borrowed: the step made ahead is not copied.)
                    match self
                        .filter_ahead
                        .as_ref()
                        .filter(|a| a.holds(last, t, delay))
                    {
                        // Made in `prepare`: only the mean's correction is left.
                        Some(ahead) => self.ekf.finish_update(&ahead.update, z),
                        None => {
                            let (ekf, model) = (&mut self.ekf, self.mpc.model());
                            let mut ok = true;
                            self.inputs
                                .for_each_piece(last - delay_before, t - delay, |u, dt| {
                                    ok = ok && ekf.predict(model, u, dt, &settings);
                                });
                            ok && self.ekf.update(z, &settings)
                        }
                    }
                }
                _ => false,
            };
            self.filter_ahead = None;
            if !ok {
                self.ekf.restart(z, &settings);
            }
            // The next call is expected one such step later.
            self.filter_step = last.map(|last| (t, t - last));
            x = self.ekf.state();
            if self.options.disturbance_estimation {
                self.mpc
                    .model_mut()
                    .set_disturbance(&self.ekf.disturbance());
            }
        }
        // Without the feature `identification`, `validate` refused the option (and this code
        // is left out of the build).
        #[cfg(feature = "identification")]
        if self.options.parameter_estimation {
            // The measured angles, on the filter's time line.
            self.identify(&[z[0], z[1]], t - delay, jumped);
        }
        if delay > T::ZERO {
            x = self.inputs.predict(self.mpc.model(), &x, t - delay, t);
        }
        x
    }

    /// One sample of the online identification (`parameter_estimation`): the filtered state
    /// `x` at time `at` (the filter's time line) with the mean torques applied since the last
    /// sample; the prediction model then follows the estimate.
    #[cfg(feature = "identification")]
    fn identify(&mut self, q: &[T; 2], at: T, jumped: bool) {
        let since = self.identified_at.replace(at);
        let mut impulse = [T::ZERO; 2];
        let mut covered = T::ZERO;
        match since {
            Some(from) if !jumped && at > from => {
                let actuation = self.options.actuation;
                self.inputs.for_each_piece(from, at, |u, dt| {
                    for (j, tau) in torques_of(actuation, u).iter().enumerate() {
                        impulse[j] += *tau * dt;
                    }
                    covered += dt;
                });
            }
            _ => self.identification.restart(),
        }
        // The input buffer must know the inputs over (nearly) the whole step.
        const KNOWN_INPUTS: f64 = 0.99;
        let dt = at - since.unwrap_or(at);
        if covered > T::ZERO && covered >= T::lit(KNOWN_INPUTS) * dt {
            self.identification
                .update(q, &impulse.map(|i| i / covered), dt);
        } else {
            // Starts the sample history at `q`.
            self.identification.restart();
            self.identification.update(q, &[T::ZERO; 2], T::ONE);
        }
        let p = self.identification.parameters();
        self.mpc.model_mut().set_parameters(&p);
    }

    /// SQP-RTI: the preparation phase for the next feedback. Call it after the torque of
    /// [`control`](Self::control) has been handed out; if it is not called, `control` runs it
    /// before its feedback.
    /// `clock` is the one `control` gets: the preparation is timed on it, so that a later call
    /// knows whether a preparation still fits its budget.
    /// With the filter (`estimator = ekf`) it also makes the filter's next step but for the
    /// measurement's correction (the time update to the next call, predicted one step like the
    /// last later, the gain and the covariance): the next call then only corrects the mean with
    /// its measurement, unless it comes at another time or after a jump, a rejected
    /// measurement or a change of the model, where it filters from scratch.
    pub fn prepare<C: Clock>(&mut self, clock: &C) {
        self.mpc.prepare(clock);
        self.prepare_filter();
    }

    /// The filter's step for the next call, made ahead (see [`prepare`](Self::prepare)).
    fn prepare_filter(&mut self) {
        self.filter_ahead = None;
        let Some((from_call, step)) = self.filter_step else {
            return;
        };
        if self.options.estimator != Estimator::Ekf
            || !self.ekf.started()
            || self.mpc.last_call() != Some(from_call)
        {
            return;
        }
        let settings = self.ekf_settings;
        let delay = self.delay_used;
        let t = next_call(from_call, step, self.options.mpc_cycle_dt);
        let mut ekf = self.ekf;
        let model = self.mpc.model();
        let mut ok = true;
        self.inputs
            .for_each_piece(from_call - delay, t - delay, |u, dt| {
                ok = ok && ekf.predict(model, u, dt, &settings);
            });
        if ok {
            self.filter_ahead = ekf.prepare_update(&settings).map(|update| FilterAhead {
                from_call,
                t,
                delay,
                update,
            });
        }
    }

    /// A call without the filter's step: the inputs change under the step made ahead.
    fn forget_filter_step(&mut self) {
        self.filter_step = None;
        self.filter_ahead = None;
    }

    /// The measurement as the solver sees it: with `wrap_angle` or `wrap_measurement`, each
    /// angle is taken within `pi` of its target, so that the cost never asks for extra turns.
    /// With hysteresis: an angle stays on the branch of the previous measurement while it is
    /// within `1.5 pi` of the target, so that it does not flip sides at every crossing of the
    /// bottom.
    fn measured_state(&self, x: &[T; NX], jumped: bool) -> [T; NX] {
        // How far past the half turn an angle may go before it is taken back.
        const HYSTERESIS: f64 = 1.5 * core::f64::consts::PI;
        let mut x = *x;
        if self.options.angle_limit.is_finite()
            || !(self.options.wrap_angle || self.options.wrap_measurement)
        {
            return x;
        }
        for i in 0..2 {
            let target = self.options.x_target[i];
            let nearest = target + wrap_pi(x[i] - target);
            let continued = self.last_measured[i] + wrap_pi(x[i] - self.last_measured[i]);
            x[i] = if !jumped && (continued - target).abs() <= T::lit(HYSTERESIS) {
                continued
            } else {
                nearest
            };
        }
        x
    }

    /// With an angle window: the upright target for this measurement, at the whole turn nearest
    /// each measured angle among the targets at least half a turn inside the window. The
    /// current target is kept while the angle is within `HYSTERESIS` of it, so that it does not
    /// flip at every crossing of the bottom.
    fn aim(&mut self, x: &[T; NX], jumped: bool) {
        // How far past the half turn an angle may go before the target moves a turn.
        const HYSTERESIS: f64 = 1.5 * core::f64::consts::PI;
        let two_pi = T::lit(core::f64::consts::TAU);
        let room = self.options.angle_limit - T::lit(core::f64::consts::PI);
        let mut changed = false;
        for i in 0..2 {
            let base = self.options.x_target[i];
            let current = self.mpc.ocp().x_ref_n[i];
            let keep =
                !jumped && current.abs() <= room && (x[i] - current).abs() <= T::lit(HYSTERESIS);
            if keep {
                continue;
            }
            // The turns whose target has its half turn of room, and the nearest of them (a
            // clamp, not a search: the measurement may be any finite number).
            let fewest = -((room + base) / two_pi).floor();
            let most = ((room - base) / two_pi).floor();
            let nearest = ((x[i] - base) / two_pi + T::lit(0.5)).floor();
            let turns = if fewest <= most {
                nearest.max(fewest).min(most)
            } else {
                // No turn has room (a target far outside the window): the one nearest zero.
                (-base / two_pi + T::lit(0.5)).floor()
            };
            let target = base + turns * two_pi;
            if target != current {
                let ocp = self.mpc.ocp_mut();
                for x_ref in ocp.x_ref.iter_mut() {
                    x_ref[i] = target;
                }
                ocp.x_ref_n[i] = target;
                changed = true;
            }
        }
        if changed {
            // The prepared QP aimed elsewhere.
            self.mpc.invalidate_preparation();
        }
    }

    /// True once the state has rested away from the target for a while.
    fn stalled(&mut self, x: &[T; NX], t: T) -> bool {
        // Slower than this on both joints is at rest, rad/s.
        const REST_SPEED: f64 = 0.5;
        // Farther than this from the target on either angle is away, rad.
        const AWAY: f64 = 0.5;
        // Resting away this long is a stall, s.
        const STALL_TIME: f64 = 0.5;
        let resting = x[2].abs() < T::lit(REST_SPEED) && x[3].abs() < T::lit(REST_SPEED);
        let away = (0..2).any(|i| wrap_pi(x[i] - self.options.x_target[i]).abs() > T::lit(AWAY));
        if !(resting && away) {
            self.stall_since = None;
            return false;
        }
        let since = *self.stall_since.get_or_insert(t);
        if t - since > T::lit(STALL_TIME) {
            self.stall_since = None;
            return true;
        }
        false
    }

    /// Blends the measured velocities with the ones the last solution predicted for time `t`
    /// (`velocity_filter` is the prediction's weight): a model-based low-pass against noise.
    fn filter_velocities(&self, x: &mut [T; NX], t: T) {
        let beta = self.options.velocity_filter;
        if beta == T::ZERO {
            return;
        }
        let (Some(stored), Some(last)) = (self.mpc.stored(), self.mpc.last_solve()) else {
            return;
        };
        let mut predicted = *stored;
        predicted.shift_time(t - last, &self.mpc.ocp().interval);
        for i in 2..NX {
            x[i] = (T::ONE - beta) * x[i] + beta * predicted.x[0][i];
        }
    }

    /// PID on the active joint toward the predicted state at the current time.
    fn pid(&mut self, x: &[T; NX], t: T) -> [T; NU] {
        let since = self.mpc.last_solve().map_or(T::ZERO, |s| t - s);
        let mut target = *self.prediction();
        target.shift_time(since, &self.mpc.ocp().interval);
        let j = self.options.actuation.active_joint();
        let e = target.x[0][j] - x[j];
        let de = target.x[0][2 + j] - x[2 + j];
        self.pid_integral += e * self.options.outer_cycle_dt;
        let mut u = [T::ZERO; NU];
        let index = if NU == 1 { 0 } else { j };
        u[index] = self.options.pd_kp * e
            + self.options.pd_kd * de
            + self.options.pd_ki * self.pid_integral;
        self.mpc.clip(&u)
    }

    /// The joint torques of an input.
    fn torques(&self, u: &[T; NU]) -> [T; 2] {
        torques_of(self.options.actuation, u)
    }
}

/// The time of the call after the one at `t`, `step` after the one before: one step on, or the
/// next multiple of the cycle `cycle` where that is the same time to rounding (a caller that
/// takes its times as `k dt`, as the simulation and the firmware do, rounds them so: the filter's
/// step made ahead is then the one the call would make, to the last bit).
fn next_call<T: Real>(t: T, step: T, cycle: T) -> T {
    let next = t + step;
    if cycle > T::ZERO {
        let on_cycle = ((t / cycle + T::lit(0.5)).floor() + T::ONE) * cycle;
        if (on_cycle - next).abs() <= T::lit(STEP_ROUNDING) * T::EPSILON * next.abs() {
            return on_cycle;
        }
    }
    next
}

/// The joint torques of the inputs `u` (one input: the active joint's).
fn torques_of<T: Real, const NU: usize>(actuation: Actuation, u: &[T; NU]) -> [T; 2] {
    let mut tau = [T::ZERO; 2];
    if NU == 1 {
        tau[actuation.active_joint()] = u[0];
    } else {
        for (i, t) in tau.iter_mut().enumerate().take(NU.min(2)) {
            *t = u[i];
        }
    }
    tau
}

/// Whether `model` takes new values of the parameters the identification changes (a module
/// with them folded at build time does not); it is left at its own parameters.
fn takes_parameters<T: Real, M: OcpModel<T, NX, NU>, const NU: usize>(model: &mut M) -> bool {
    let Some(nominal) = model.parameters::<NP>() else {
        return false;
    };
    let mut probe = PendulumParams::from_array(&nominal);
    probe.b1 += T::lit(identification::DAMPING_PRIOR);
    model.set_parameters(&probe.to_array()) && model.set_parameters(&nominal)
}

/// Whether the measured state `x` has a physical meaning to plan from: speeds within
/// [`limits::MAX_MEASURED_SPEED`] and raw angles that `T` still resolves to
/// [`limits::ANGLE_RESOLUTION`].
fn is_physical<T: Real>(x: &[T; NX]) -> bool {
    let resolution = T::lit(limits::ANGLE_RESOLUTION);
    let speed = T::lit(limits::MAX_MEASURED_SPEED);
    x[..JOINTS]
        .iter()
        .all(|q| q.abs() * T::EPSILON <= resolution)
        && x[JOINTS..].iter().all(|v| v.abs() <= speed)
}

/// `a` wrapped into `[-pi, pi)`.
pub fn wrap_pi<T: Real>(a: T) -> T {
    let two_pi = T::lit(core::f64::consts::TAU);
    let pi = T::lit(core::f64::consts::PI);
    let w = a - two_pi * ((a + pi) / two_pi).floor();
    // Rounding can land exactly on the open end.
    if w >= pi {
        w - two_pi
    } else if w < -pi {
        w + two_pi
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The filter's step made in `prepare` and finished by the next call gives the estimates
    /// of the whole step in the call, to the last bit, with and without delay compensation; it
    /// is used at every ordinary step, and a call at another time or after a rejected
    /// measurement filters from scratch.
    #[test]
    fn the_filter_step_made_ahead_is_the_whole_step() {
        use mpc_runtime::nlp::NoClock;
        const N: usize = 20;
        const NZ: usize = N + 2 * N;
        // A step that is exact in binary, and the simulator's, whose multiples round.
        const STEPS_DT: [f64; 2] = [1.0 / 512.0, 0.002];
        const STEPS: usize = 400;
        type C =
            Controller<f64, generated::acrobot_robot::Model<f64>, QpBackend<f64, 1, N, NZ>, 1, N>;
        let p = PendulumParams::<f64>::model_1_0().to_array();
        let mut delayed = ControllerOptions::<f64, 1, N>::hardware_acrobot();
        delayed.delay_compensation = 0.005;
        for (mut o, dt) in [ControllerOptions::hardware_acrobot(), delayed]
            .into_iter()
            .flat_map(|o| STEPS_DT.map(|dt| (o.clone(), dt)))
        {
            o.solver_type = SolverType::SqpRti;
            o.mpc_cycle_dt = dt;
            let build = || C::with_options(o.clone(), generated::acrobot_robot::Model { p });
            let (mut ahead, mut whole) = (build().unwrap(), build().unwrap());
            let mut x = [0.0; NX];
            let mut used = 0;
            for k in 0..STEPS {
                // One call late, and one rejected measurement.
                let t = if k > 200 { k + 1 } else { k } as f64 * dt;
                let z = if k == 300 { [f64::NAN; NX] } else { x };
                whole.filter_ahead = None;
                let last = ahead.mpc.last_call();
                let h = ahead
                    .filter_ahead
                    .is_some_and(|a| z[0].is_finite() && a.holds(last.unwrap(), t, ahead.delay()));
                used += usize::from(h);
                let tau = ahead.control(&z, t, &NoClock);
                assert_eq!(tau, whole.control(&z, t, &NoClock), "step {k}");
                assert_eq!(ahead.solver_state(), whole.solver_state(), "step {k}");
                assert_eq!(
                    ahead.estimator().covariance(),
                    whole.estimator().covariance(),
                    "step {k}"
                );
                ahead.prepare(&NoClock);
                whole.prepare(&NoClock);
                let a = ahead.mpc.model().continuous(&x, &[tau[1]]);
                for i in 0..NX {
                    x[i] += dt * a[i];
                }
            }
            // Not at the first two calls (no step to predict from), the late one and the next
            // (predicted a step as long as the late one's), the rejected one and the two after
            // it (the first filters from the call before the rejected one, the next is
            // predicted two steps on).
            assert_eq!(used, STEPS - 7);
        }
    }

    #[test]
    fn wrap_pi_maps_into_the_half_open_interval() {
        for k in -5..=5 {
            for &a in &[0.0, 1.0, -3.0, 3.1, core::f64::consts::PI] {
                let w = wrap_pi(a + k as f64 * core::f64::consts::TAU);
                assert!(
                    (-core::f64::consts::PI..core::f64::consts::PI).contains(&w),
                    "{a} {k} -> {w}"
                );
                assert!((libm::sin(w) - libm::sin(a)).abs() < 1e-9);
            }
        }
    }
}
