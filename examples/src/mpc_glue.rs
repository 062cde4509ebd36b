//! The seam where the MPC controller of mpc-runtime plugs into the host tool: an adapter that
//! implements the host [`Controller`] trait, and the TOML configuration of every option.
//!
//! A `--config` file sets any subset of [`ControllerOptions`]' fields; the others keep the
//! robot's preset (`--print-config` prints the preset whole). `--solver`, when given,
//! overrides `solver_type`. With `friction_compensation = true` the two-input model is used, its passive
//! joint bounded by `friction_compensation_on_inactive_joint`.

use crate::controller::{
    BudgetClock, Controller, Prediction, SolveOutcome, SolverChoice, StepTiming,
};
use crate::model::{Robot, State};
use generated::PendulumParams;
use mpc_runtime::controller::ControlStatus;
use mpc_runtime::nlp::{Clock, ModelledClock, StdClock};
use mpc_runtime::OcpModel;
use pendulum_controller::estimator::Disturbed;
use pendulum_controller::{
    Controller as Mpc, ControllerOptions, Estimator, QpBackend, QpSolverKind, SolverType,
};
use std::time::Instant;

/// Shooting nodes: the seed's `N_horizon`, a generation-time constant.
pub const SHOOTING_NODES: usize = 20;

/// Dense-QP capacity of a one-input controller: inputs plus one slack per velocity-bound row.
const DENSE_VARIABLES_1: usize = SHOOTING_NODES + 2 * SHOOTING_NODES;
/// The same for the two-input (friction compensation) controller.
const DENSE_VARIABLES_2: usize = 2 * SHOOTING_NODES + 2 * SHOOTING_NODES;

/// The options of a one-input controller.
pub type Options1 = ControllerOptions<f64, 1, SHOOTING_NODES>;
/// The options of a two-input controller.
pub type Options2 = ControllerOptions<f64, 2, SHOOTING_NODES>;

/// The clock an [`MpcController`] budgets its solves with.
enum HostClock {
    Wall(StdClock),
    Modelled(ModelledClock),
}

impl HostClock {
    fn new(kind: BudgetClock) -> Self {
        match kind {
            BudgetClock::Wall => HostClock::Wall(StdClock::default()),
            BudgetClock::Modelled => HostClock::Modelled(ModelledClock::default()),
        }
    }
}

impl Clock for HostClock {
    fn micros(&self) -> u64 {
        match self {
            HostClock::Wall(c) => c.micros(),
            HostClock::Modelled(c) => c.micros(),
        }
    }

    fn charge(&self, us: u64) {
        match self {
            HostClock::Wall(c) => c.charge(us),
            HostClock::Modelled(c) => c.charge(us),
        }
    }
}

/// The host adapter around the no_std controller.
pub struct MpcController<M, const NU: usize, const NZ: usize>
where
    M: OcpModel<f64, 4, NU>,
{
    inner: Mpc<f64, M, QpBackend<f64, NU, SHOOTING_NODES, NZ>, NU, SHOOTING_NODES>,
    options: ControllerOptions<f64, NU, SHOOTING_NODES>,
    model: M,
    clock: HostClock,
    budget_clock: BudgetClock,
    prediction_model: PredictionModel,
    timing: Option<StepTiming>,
    /// Time of the last call that solved (or tried to), the start of the prediction.
    solve_t: Option<f64>,
}

impl<M, const NU: usize, const NZ: usize> MpcController<M, NU, NZ>
where
    M: OcpModel<f64, 4, NU> + Clone + Send,
{
    /// Builds the controller; an invalid option is named in the error.
    pub fn new(
        options: ControllerOptions<f64, NU, SHOOTING_NODES>,
        model: M,
        budget_clock: BudgetClock,
        prediction_model: PredictionModel,
    ) -> Result<Self, String> {
        let inner = Mpc::with_options(options.clone(), model.clone()).map_err(|e| e.to_string())?;
        Ok(Self {
            inner,
            options,
            model,
            clock: HostClock::new(budget_clock),
            budget_clock,
            prediction_model,
            timing: None,
            solve_t: None,
        })
    }

    /// The wrapped controller.
    pub fn inner(
        &self,
    ) -> &Mpc<f64, M, QpBackend<f64, NU, SHOOTING_NODES, NZ>, NU, SHOOTING_NODES> {
        &self.inner
    }
}

impl<M, const NU: usize, const NZ: usize> Controller for MpcController<M, NU, NZ>
where
    M: OcpModel<f64, 4, NU> + Clone + Send,
{
    fn name(&self) -> String {
        "mpc".into()
    }

    fn settings(&self) -> String {
        let o = &self.options;
        let solver = match o.solver_type {
            SolverType::Sqp => "SQP",
            SolverType::SqpRti => "SQP-RTI",
            SolverType::Ddp => "DDP",
        };
        let qp = match o.qp_solver {
            QpSolverKind::FullCondensingActiveSet => "dense active set".to_string(),
            QpSolverKind::PartialCondensingIpm { block_size } => {
                format!("Riccati IPM, block {block_size}")
            }
        };
        let damping = if o.levenberg_marquardt > 0.0 {
            format!(", Levenberg-Marquardt {}", o.levenberg_marquardt)
        } else {
            String::new()
        };
        format!(
            "MPC {solver}, N={SHOOTING_NODES}, T={} s, every {} ms, {qp}{damping}{}{}, budget {} ms ({} clock)",
            o.prediction_horizon,
            o.mpc_cycle_dt * 1e3,
            if o.wrap_angle { ", wrap_angle" } else { "" },
            estimation_settings(o),
            o.max_solve_time * 1e3,
            self.budget_clock.name()
        )
    }

    fn control(&mut self, x: &State, t: f64) -> [f64; 2] {
        let start = Instant::now();
        let own_start = self.clock.micros();
        let u = self.inner.control(x, t, &self.clock);
        let us = start.elapsed().as_secs_f64() * 1e6;
        let own_us = self.clock.micros().saturating_sub(own_start) as f64;
        let status = self.inner.last_status();
        self.timing = match status {
            ControlStatus::Held => None,
            _ => {
                if !matches!(
                    status,
                    ControlStatus::InvalidMeasurement | ControlStatus::OutOfRange
                ) {
                    self.solve_t = Some(t);
                }
                let outcome = match status {
                    ControlStatus::Solved(_) => SolveOutcome::Solved,
                    _ => SolveOutcome::Failed,
                };
                let rti = self.options.solver_type == SolverType::SqpRti;
                Some(StepTiming {
                    prepare_us: None,
                    feedback_us: rti.then_some(us),
                    solve_us: (!rti).then_some(us),
                    qp_iterations: Some(self.inner.last_qp_iterations()),
                    nlp_iterations: Some(self.inner.stats().iterations),
                    outcome: Some(outcome),
                    budget_used_us: Some(own_us),
                })
            }
        };
        u
    }

    fn after_output(&mut self) {
        if self.options.solver_type == SolverType::SqpRti {
            let start = Instant::now();
            self.inner.prepare(&self.clock);
            let us = start.elapsed().as_secs_f64() * 1e6;
            if let Some(t) = self.timing.as_mut() {
                t.prepare_us = Some(us);
            }
        }
    }

    fn reset(&mut self) {
        // A rebuilt controller is exactly a just-built one (solver warm starts included).
        if let Ok(inner) = Mpc::with_options(self.options.clone(), self.model.clone()) {
            self.inner = inner;
        }
        self.timing = None;
        self.solve_t = None;
    }

    fn last_timing(&self) -> Option<StepTiming> {
        self.timing
    }

    fn rule_warning(&self) -> Option<String> {
        self.options.friction_compensation.then(|| {
            format!(
                "friction compensation is on: up to {} N m on the passive joint, which bends the \
                 competition's rule of exactly 0 (allowed only as a declared exception)",
                self.options.friction_compensation_on_inactive_joint
            )
        })
    }

    fn status(&self) -> Option<String> {
        Some(format!("{:?}", self.inner.last_status()))
    }

    fn prediction(&self) -> Option<Prediction> {
        let t0 = self.solve_t?;
        let w = self.inner.prediction();
        let active = self.options.actuation.active_joint();
        let mut t = vec![t0];
        for dt in self.options.grid() {
            t.push(t.last().copied().unwrap_or(t0) + dt);
        }
        let mut x: Vec<State> = w.x.to_vec();
        x.push(w.x_n);
        let u =
            w.u.iter()
                .map(|u| {
                    let mut tau = [0.0; 2];
                    if NU == 1 {
                        tau[active] = u[0];
                    } else {
                        tau.copy_from_slice(&u[..2]);
                    }
                    tau
                })
                .collect();
        Some(Prediction { t, x, u })
    }

    fn options(&self) -> Option<toml::Table> {
        let mut table = toml::Table::try_from(&self.options).ok()?;
        table.insert(
            PREDICTION_MODEL_KEY.into(),
            toml::Value::try_from(self.prediction_model).ok()?,
        );
        Some(table)
    }
}

/// A covariance option in a settings line: its diagonal, `diag(a, b, ..)`, or every row when an
/// entry off the diagonal is not zero.
fn covariance_text<const K: usize>(m: &[[f64; K]; K]) -> String {
    let list = |v: &mut dyn Iterator<Item = f64>| {
        v.map(|x| format!("{x:e}")).collect::<Vec<_>>().join(", ")
    };
    let diagonal = (0..K).all(|i| (0..K).all(|j| i == j || m[i][j] == 0.0));
    if diagonal {
        format!("diag({})", list(&mut (0..K).map(|i| m[i][i])))
    } else {
        let rows: Vec<String> = m
            .iter()
            .map(|r| format!("[{}]", list(&mut r.iter().copied())))
            .collect();
        format!("[{}]", rows.join(", "))
    }
}

/// The estimation options in a settings line: empty when off.
fn estimation_settings<const NU: usize>(o: &ControllerOptions<f64, NU, SHOOTING_NODES>) -> String {
    let mut text = String::new();
    if o.estimator == Estimator::Ekf {
        text.push_str(if o.disturbance_estimation {
            ", EKF + disturbance"
        } else {
            ", EKF"
        });
        text.push_str(&format!(
            " (Q {} /s, R {}",
            covariance_text(&o.process_noise),
            covariance_text(&o.measurement_noise)
        ));
        if o.disturbance_estimation {
            text.push_str(&format!(", W {} /s", covariance_text(&o.disturbance_noise)));
        }
        text.push(')');
    }
    if o.parameter_estimation {
        text.push_str(", parameters identified online");
    }
    if o.delay_compensation > 0.0 {
        text.push_str(&format!(
            ", delay compensation {} ms",
            o.delay_compensation * 1e3
        ));
    }
    if o.delay_estimation > 0.0 {
        text.push_str(&format!(
            ", delay estimated up to {} ms",
            o.delay_estimation * 1e3
        ));
    }
    text
}

/// The estimator a run selects on the command line (`--estimator`), over the preset and
/// `--config`: sets the options `estimator` and `disturbance_estimation`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum EstimatorChoice {
    /// The measurement as it comes.
    None,
    /// The extended Kalman filter on the prediction model.
    Ekf,
    /// The filter with a disturbance torque per joint, added to the prediction (offset-free).
    EkfDisturbance,
}

impl EstimatorChoice {
    /// The `--config` TOML text `config_toml` with this choice's options set.
    pub fn apply(self, config_toml: Option<&str>) -> Result<String, String> {
        let mut table: toml::Table = match config_toml {
            Some(text) => text
                .parse()
                .map_err(|e| format!("invalid MPC config: {e}"))?,
            None => toml::Table::new(),
        };
        let estimator = match self {
            EstimatorChoice::None => Estimator::None,
            EstimatorChoice::Ekf | EstimatorChoice::EkfDisturbance => Estimator::Ekf,
        };
        table.insert(
            "estimator".into(),
            toml::Value::try_from(estimator).map_err(|e| e.to_string())?,
        );
        table.insert(
            "disturbance_estimation".into(),
            toml::Value::Boolean(self == EstimatorChoice::EkfDisturbance),
        );
        toml::to_string(&table).map_err(|e| e.to_string())
    }
}

/// The option sets a run can start from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Preset {
    /// Our tuning (the default): the submission at 500 Hz, a longer acrobot horizon.
    #[default]
    Tuned,
    /// The seed's submission as published (`docs/seed-controller.md` §5).
    Seed,
    /// What we would run on the real robot: its identified model, its limits kept with margin.
    Hardware,
}

/// The model the controller predicts with (its parameters; the key `prediction_model` of a
/// config file).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PredictionModel {
    /// Model 1.1, the simulation stage's plant (no friction, no motor inertia).
    #[serde(rename = "model_1_1")]
    Model11,
    /// Model 1.0, the identified robot (damping, Coulomb friction, motor inertia).
    #[serde(rename = "model_1_0")]
    Model10,
}

impl PredictionModel {
    /// The model's parameter vector.
    pub fn params(self) -> [f64; generated::NP] {
        match self {
            PredictionModel::Model11 => PendulumParams::<f64>::model_1_1().to_array(),
            PredictionModel::Model10 => PendulumParams::<f64>::model_1_0().to_array(),
        }
    }

    /// The model a preset predicts with.
    pub fn of(preset: Preset) -> Self {
        match preset {
            Preset::Hardware => PredictionModel::Model10,
            Preset::Tuned | Preset::Seed => PredictionModel::Model11,
        }
    }
}

/// The config-file key of the prediction model.
const PREDICTION_MODEL_KEY: &str = "prediction_model";

/// The options of `preset` for `robot`. With `solver`, the preset made for it where there is one (the tuned acrobot's SQP-RTI,
/// [`Options1::tuned_acrobot_rti`]), else the preset with that solver.
pub fn preset_options(robot: Robot, preset: Preset, solver: Option<SolverChoice>) -> Options1 {
    let mut o = match (robot, preset, solver) {
        (Robot::Acrobot, Preset::Tuned, Some(SolverChoice::SqpRti)) => {
            Options1::tuned_acrobot_rti()
        }
        (Robot::Acrobot, Preset::Tuned, _) => Options1::tuned_acrobot(),
        (Robot::Pendubot, Preset::Tuned, _) => Options1::tuned_pendubot(),
        (Robot::Acrobot, Preset::Seed, _) => Options1::acrobot(),
        (Robot::Pendubot, Preset::Seed, _) => Options1::pendubot(),
        (Robot::Acrobot, Preset::Hardware, _) => Options1::hardware_acrobot(),
        (Robot::Pendubot, Preset::Hardware, _) => Options1::hardware_pendubot(),
    };
    if let Some(solver) = solver {
        o.solver_type = solver_type(solver);
    }
    o
}

/// The default options of a robot: the tuned preset.
pub fn preset(robot: Robot) -> Options1 {
    preset_options(robot, Preset::Tuned, None)
}

/// The solver a run uses: `choice` if given, else the preset's.
pub fn solver_used(robot: Robot, preset: Preset, choice: Option<SolverChoice>) -> SolverChoice {
    choice.unwrap_or(match preset_options(robot, preset, None).solver_type {
        SolverType::Sqp => SolverChoice::Sqp,
        SolverType::SqpRti => SolverChoice::SqpRti,
        SolverType::Ddp => SolverChoice::Ddp,
    })
}

fn solver_type(solver: SolverChoice) -> SolverType {
    match solver {
        SolverChoice::Sqp => SolverType::Sqp,
        SolverChoice::SqpRti => SolverType::SqpRti,
        SolverChoice::Ddp => SolverType::Ddp,
    }
}

/// The option naming the actuated joint, which follows from `--robot`.
const ACTUATION_KEY: &str = "actuation";

/// The options for `robot` with the `--config` TOML text laid over the preset (for `solver`).
fn merged_table(
    robot: Robot,
    preset: Preset,
    solver: Option<SolverChoice>,
    config_toml: Option<&str>,
) -> Result<toml::Table, String> {
    let mut table =
        toml::Table::try_from(preset_options(robot, preset, solver)).map_err(|e| e.to_string())?;
    table.insert(
        PREDICTION_MODEL_KEY.into(),
        toml::Value::try_from(PredictionModel::of(preset)).map_err(|e| e.to_string())?,
    );
    if let Some(text) = config_toml {
        let user: toml::Table = text
            .parse()
            .map_err(|e| format!("invalid MPC config: {e}"))?;
        for (key, value) in user {
            let Some(preset_value) = table.get(&key) else {
                return Err(format!("invalid MPC config: unknown option `{key}`"));
            };
            // The actuated joint follows from the robot: a file may only repeat it.
            if key == ACTUATION_KEY && &value != preset_value {
                return Err(format!(
                    "invalid MPC config: `{ACTUATION_KEY} = {value}` does not match --robot \
                     {robot}, whose actuated joint is {preset_value}; the actuated joint follows \
                     from the robot: drop `{ACTUATION_KEY}` from the file"
                ));
            }
            table.insert(key, value);
        }
    }
    Ok(table)
}

/// Build the MPC controller for `robot` with `solver`, from the `--config` TOML text or the
/// preset, its budget on the modelled clock.
pub fn build_mpc(
    robot: Robot,
    solver: Option<SolverChoice>,
    preset: Preset,
    config_toml: Option<&str>,
) -> Result<Box<dyn Controller>, String> {
    build_mpc_with(robot, solver, preset, config_toml, BudgetClock::Modelled)
}

/// [`build_mpc`] with its budget on `clock`.
pub fn build_mpc_with(
    robot: Robot,
    solver: Option<SolverChoice>,
    preset: Preset,
    config_toml: Option<&str>,
    clock: BudgetClock,
) -> Result<Box<dyn Controller>, String> {
    let mut table = merged_table(robot, preset, solver, config_toml)?;
    let prediction_model: PredictionModel = table
        .remove(PREDICTION_MODEL_KEY)
        .map(|v| v.try_into())
        .transpose()
        .map_err(|e| format!("invalid MPC config: option `{PREDICTION_MODEL_KEY}`: {e}"))?
        .unwrap_or(PredictionModel::of(preset));
    let flag = |key: &str| table.get(key).and_then(|v| v.as_bool()).unwrap_or(false);
    let two_inputs = flag("friction_compensation");
    let disturbed = flag("disturbance_estimation");
    let identified = flag("parameter_estimation");
    let params = prediction_model.params();
    let invalid = |e: toml::de::Error| format!("invalid MPC config: {e}");
    if two_inputs {
        // One weight per input: a single `r` applies to both.
        if let Some(toml::Value::Array(r)) = table.get("r").cloned() {
            if r.len() == 1 {
                table.insert(
                    "r".into(),
                    toml::Value::Array(vec![r[0].clone(), r[0].clone()]),
                );
            }
        }
        let mut options: Options2 = table.try_into().map_err(invalid)?;
        if let Some(solver) = solver {
            options.solver_type = solver_type(solver);
        }
        if disturbed {
            return boxed_disturbed::<2, DENSE_VARIABLES_2>(options, clock, prediction_model);
        }
        let model = generated::two_input::Model { p: params };
        boxed::<_, 2, DENSE_VARIABLES_2>(options, model, clock, prediction_model)
    } else {
        let mut options: Options1 = table.try_into().map_err(invalid)?;
        if let Some(solver) = solver {
            options.solver_type = solver_type(solver);
        }
        if disturbed {
            return boxed_disturbed::<1, DENSE_VARIABLES_1>(options, clock, prediction_model);
        }
        let (o, c, m) = (options, clock, prediction_model);
        match (robot, prediction_model) {
            // The identification changes the damping and the motor inertia, which the `*_sim`
            // modules fold: it predicts with the modules that fold only the Coulomb friction.
            (Robot::Acrobot, PredictionModel::Model11) if identified => {
                boxed::<_, 1, DENSE_VARIABLES_1>(
                    o,
                    generated::acrobot_sim_identified::Model { p: params },
                    c,
                    m,
                )
            }
            (Robot::Pendubot, PredictionModel::Model11) if identified => {
                boxed::<_, 1, DENSE_VARIABLES_1>(
                    o,
                    generated::pendubot_sim_identified::Model { p: params },
                    c,
                    m,
                )
            }
            // Model 1.1's zero friction and motor inertia are folded into the `*_sim` modules.
            (Robot::Acrobot, PredictionModel::Model11) => boxed::<_, 1, DENSE_VARIABLES_1>(
                o,
                generated::acrobot_sim::Model { p: params },
                c,
                m,
            ),
            (Robot::Pendubot, PredictionModel::Model11) => boxed::<_, 1, DENSE_VARIABLES_1>(
                o,
                generated::pendubot_sim::Model { p: params },
                c,
                m,
            ),
            (Robot::Acrobot, PredictionModel::Model10) => boxed::<_, 1, DENSE_VARIABLES_1>(
                o,
                generated::acrobot_robot::Model { p: params },
                c,
                m,
            ),
            (Robot::Pendubot, PredictionModel::Model10) => boxed::<_, 1, DENSE_VARIABLES_1>(
                o,
                generated::pendubot_robot::Model { p: params },
                c,
                m,
            ),
        }
    }
}

/// An [`MpcController`] for offset-free MPC: its prediction model adds the estimated
/// disturbance torques on both joints to the inputs' torques, so it is built on the generated
/// model of both joint torques with the prediction model's parameters and friction.
fn boxed_disturbed<const NU: usize, const NZ: usize>(
    options: ControllerOptions<f64, NU, SHOOTING_NODES>,
    clock: BudgetClock,
    prediction_model: PredictionModel,
) -> Result<Box<dyn Controller>, String> {
    let p = prediction_model.params();
    let actuation = options.actuation;
    match prediction_model {
        PredictionModel::Model11 => boxed::<_, NU, NZ>(
            options,
            Disturbed::new(generated::two_input::Model { p }, actuation),
            clock,
            prediction_model,
        ),
        PredictionModel::Model10 => boxed::<_, NU, NZ>(
            options,
            Disturbed::new(generated::two_input_robot::Model { p }, actuation),
            clock,
            prediction_model,
        ),
    }
}

/// An [`MpcController`] of `model`, boxed as a host controller. Never inlined: the controller
/// is built on the stack (about 190 KB, copied a few times), and with every model's arm inlined
/// into [`build_mpc_with`] its frame outgrew the 2 MiB stack of a worker thread.
#[inline(never)]
fn boxed<M, const NU: usize, const NZ: usize>(
    options: ControllerOptions<f64, NU, SHOOTING_NODES>,
    model: M,
    clock: BudgetClock,
    prediction_model: PredictionModel,
) -> Result<Box<dyn Controller>, String>
where
    M: OcpModel<f64, 4, NU> + Clone + Send + 'static,
{
    Ok(Box::new(MpcController::<M, NU, NZ>::new(
        options,
        model,
        clock,
        prediction_model,
    )?))
}

/// The MPC preset for `robot` (for `solver`) as a TOML document with every option.
pub fn default_mpc_config(
    robot: Robot,
    preset: Preset,
    solver: Option<SolverChoice>,
) -> Result<String, String> {
    toml::to_string(&merged_table(robot, preset, solver, None)?).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printed_config_round_trips_and_partial_configs_overlay_the_preset() {
        let printed = default_mpc_config(Robot::Pendubot, Preset::Tuned, None).unwrap();
        let mut table = merged_table(Robot::Pendubot, Preset::Tuned, None, Some(&printed)).unwrap();
        assert_eq!(
            table.remove(PREDICTION_MODEL_KEY).unwrap().as_str(),
            Some("model_1_1")
        );
        let back: Options1 = table.try_into().unwrap();
        assert_eq!(back, preset(Robot::Pendubot));
        let mut table = merged_table(
            Robot::Acrobot,
            Preset::Tuned,
            None,
            Some("wrap_angle = true\nmpc_cycle_dt = 0.002"),
        )
        .unwrap();
        table.remove(PREDICTION_MODEL_KEY);
        let o: Options1 = table.try_into().unwrap();
        assert!(o.wrap_angle);
        assert_eq!(o.mpc_cycle_dt, 0.002);
        assert_eq!(o.r, Options1::tuned_acrobot().r);
    }

    #[test]
    fn the_tuned_acrobot_run_as_sqp_rti_is_damped_and_its_sqp_is_not() {
        let rti = preset_options(Robot::Acrobot, Preset::Tuned, Some(SolverChoice::SqpRti));
        assert_eq!(rti, Options1::tuned_acrobot_rti());
        assert_eq!(rti.solver_type, SolverType::SqpRti);
        assert!(rti.levenberg_marquardt > 0.0);
        let sqp = preset_options(Robot::Acrobot, Preset::Tuned, None);
        assert_eq!(sqp.solver_type, SolverType::Sqp);
        assert_eq!(sqp.levenberg_marquardt, 0.0);
        // Another solver is the preset with that solver, nothing else changed.
        let ddp = preset_options(Robot::Pendubot, Preset::Seed, Some(SolverChoice::Ddp));
        assert_eq!(
            ddp,
            Options1 {
                solver_type: SolverType::Ddp,
                ..Options1::pendubot()
            }
        );
        // `--print-config --solver sqp-rti` prints the preset that runs.
        let printed =
            default_mpc_config(Robot::Acrobot, Preset::Tuned, Some(SolverChoice::SqpRti)).unwrap();
        let mut table = merged_table(Robot::Acrobot, Preset::Tuned, None, Some(&printed)).unwrap();
        table.remove(PREDICTION_MODEL_KEY);
        let back: Options1 = table.try_into().unwrap();
        assert_eq!(back, rti);
    }

    #[test]
    fn bad_configs_name_the_problem() {
        let e = build_mpc(
            Robot::Pendubot,
            Some(SolverChoice::SqpRti),
            Preset::Tuned,
            Some("horizon = 3"),
        )
        .err()
        .unwrap();
        assert!(e.contains("horizon"), "{e}");
        let e = build_mpc(
            Robot::Pendubot,
            Some(SolverChoice::SqpRti),
            Preset::Tuned,
            Some("prediction_horizon = -1.0"),
        )
        .err()
        .unwrap();
        assert!(e.contains("prediction_horizon"), "{e}");
        let e = build_mpc(
            Robot::Pendubot,
            Some(SolverChoice::SqpRti),
            Preset::Tuned,
            Some("q = [1.0, 2.0]"),
        )
        .err()
        .unwrap();
        assert!(e.contains("q") || e.contains("array"), "{e}");
        assert!(build_mpc(Robot::Acrobot, Some(SolverChoice::Ddp), Preset::Seed, None).is_ok());
        assert!(build_mpc(
            Robot::Pendubot,
            Some(SolverChoice::Sqp),
            Preset::Tuned,
            Some("friction_compensation = true")
        )
        .is_ok());
    }
    fn build_err(robot: Robot, config: &str) -> String {
        build_mpc(robot, None, Preset::Tuned, Some(config))
            .err()
            .unwrap_or_else(|| panic!("{config} was accepted"))
    }

    #[test]
    fn actuation_follows_from_the_robot() {
        let e = build_err(Robot::Pendubot, "actuation = \"elbow\"");
        assert!(e.contains("`actuation = \"elbow\"`"), "{e}");
        assert!(e.contains("--robot pendubot"), "{e}");
        let e = build_err(Robot::Acrobot, "actuation = \"shoulder\"");
        assert!(e.contains("actuation") && e.contains("acrobot"), "{e}");
        // The two-input model takes the actuated joint from the same option.
        let e = build_err(
            Robot::Pendubot,
            "friction_compensation = true\nactuation = \"elbow\"",
        );
        assert!(e.contains("actuation"), "{e}");
        // Repeating the robot's own joint (as --print-config does) is fine.
        for (robot, joint) in [(Robot::Pendubot, "shoulder"), (Robot::Acrobot, "elbow")] {
            let config = format!("actuation = \"{joint}\"");
            assert!(build_mpc(robot, None, Preset::Tuned, Some(&config)).is_ok());
        }
    }

    #[test]
    fn torques_are_bounded_by_the_motor_and_the_rules() {
        let e = build_err(Robot::Pendubot, "torque_limit = 100.0");
        assert!(e.contains("torque_limit") && e.contains("motor"), "{e}");
        let e = build_err(
            Robot::Pendubot,
            "friction_compensation = true\nfriction_compensation_on_inactive_joint = 1e300",
        );
        assert!(
            e.contains("friction_compensation_on_inactive_joint") && e.contains("0.5"),
            "{e}"
        );
    }

    #[test]
    fn the_estimator_flag_overrides_the_config_and_is_named_in_the_settings() {
        let config = EstimatorChoice::EkfDisturbance
            .apply(Some("estimator = \"none\"\ndelay_compensation = 0.02"))
            .unwrap();
        let c = build_mpc(Robot::Pendubot, None, Preset::Tuned, Some(&config)).unwrap();
        let settings = c.settings();
        assert!(
            settings.contains("EKF + disturbance") && settings.contains("delay compensation 20 ms"),
            "{settings}"
        );
        // The noise model is named: a full matrix row by row, a diagonal one by its diagonal.
        let config = "process_noise = [[1.0, 0.5, 0.0, 0.0], [0.5, 1.0, 0.0, 0.0], \
                      [0.0, 0.0, 3.0, 0.0], [0.0, 0.0, 0.0, 3.0]]\n\
                      measurement_noise = [[1e-6, 0.0, 0.0, 0.0], [0.0, 1e-6, 0.0, 0.0], \
                      [0.0, 0.0, 0.25, 0.0], [0.0, 0.0, 0.0, 0.25]]";
        let c = build_mpc(Robot::Pendubot, None, Preset::Tuned, Some(config)).unwrap();
        let settings = c.settings();
        assert!(
            settings.contains("Q [[1e0, 5e-1, 0e0, 0e0], [5e-1, 1e0, 0e0, 0e0], [0e0, 0e0, 3e0, 0e0], [0e0, 0e0, 0e0, 3e0]] /s")
                && settings.contains("R diag(1e-6, 1e-6, 2.5e-1, 2.5e-1))"),
            "{settings}"
        );
        for preset in [Preset::Tuned, Preset::Hardware] {
            let config = EstimatorChoice::None.apply(None).unwrap();
            let c = build_mpc(Robot::Acrobot, None, preset, Some(&config)).unwrap();
            assert!(!c.settings().contains("EKF"), "{}", c.settings());
            let c = build_mpc(Robot::Acrobot, None, preset, None).unwrap();
            assert!(c.settings().contains(", EKF (Q diag("), "{}", c.settings());
        }
        let e = build_err(Robot::Pendubot, "measurement_noise = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, -1.0]]");
        assert!(
            e.contains("measurement_noise") && e.contains("positive definite"),
            "{e}"
        );
        let e = build_err(
            Robot::Pendubot,
            "disturbance_estimation = true\nestimator = \"none\"",
        );
        assert!(e.contains("disturbance_estimation"), "{e}");
    }

    #[test]
    fn friction_compensation_comes_with_a_warning() {
        let plain = build_mpc(Robot::Pendubot, None, Preset::Tuned, None).unwrap();
        assert_eq!(plain.rule_warning(), None);
        let bent = build_mpc(
            Robot::Pendubot,
            None,
            Preset::Tuned,
            Some("friction_compensation = true\nfriction_compensation_on_inactive_joint = 0.25"),
        )
        .unwrap();
        let w = bent.rule_warning().unwrap();
        assert!(w.contains("0.25 N m") && w.contains("passive joint"), "{w}");
    }
}
