//! The host-side controller interface, its timing report, and two test controllers.

use crate::model::{Params, Robot, State};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Outcome of the solve (if any) done in the last control step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum SolveOutcome {
    /// The solver converged or (RTI) returned a usable iterate.
    Solved,
    /// The solver failed; the controller applied its fallback.
    Failed,
}

/// What a controller reports about its last control step, for `bench`.
///
/// Every field is optional so that a controller reports what it measures: an SQP-RTI controller fills
/// `prepare_us` and `feedback_us`, a full SQP or DDP controller fills `solve_us`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepTiming {
    /// Wall time of the preparation phase run after the previous output (us).
    pub prepare_us: Option<f64>,
    /// Wall time of the feedback phase, from measurement to torque (us).
    pub feedback_us: Option<f64>,
    /// Wall time of a whole solve (SQP, DDP) (us).
    pub solve_us: Option<f64>,
    /// QP (or backward-pass) iterations summed over the step's solve.
    pub qp_iterations: Option<u32>,
    /// Outer (SQP / DDP) iterations in the step's solve.
    pub nlp_iterations: Option<u32>,
    /// Whether the solve succeeded; `None` when the controller does not say.
    pub outcome: Option<SolveOutcome>,
    /// How much of its time budget the `control` call used, on the controller's own clock (us).
    pub budget_used_us: Option<f64>,
}

/// A feedback controller as the simulator, the protocols and `serve` drive it.
pub trait Controller: Send {
    /// Short name, used in plot titles and reports.
    fn name(&self) -> String;

    /// One-line description of the settings that matter (solver, horizon, ...), for plot titles.
    fn settings(&self) -> String {
        self.name()
    }

    /// Torque for both joints from the measured state `x` at time `t` (s).
    ///
    /// Calls may jump in time and state (the competition does not call the controller during a reset).
    fn control(&mut self, x: &State, t: f64) -> [f64; 2];

    /// Forget everything learned from earlier calls (warm starts, integrators, held torques).
    fn reset(&mut self);

    /// Called once the torque returned by the last [`Controller::control`] has been handed out
    /// (in `serve`: after the answer line is flushed). An SQP-RTI controller runs its preparation here.
    fn after_output(&mut self) {}

    /// Timing and solver statistics of the last step (control plus the following `after_output`),
    /// or `None` when the controller did not solve in that step or does not time itself.
    fn last_timing(&self) -> Option<StepTiming> {
        None
    }

    /// A warning for the user when the settings bend the competition's rules (the tool prints it
    /// on stderr), `None` when they keep them.
    fn rule_warning(&self) -> Option<String> {
        None
    }

    /// The runtime's status of the last [`Controller::control`] call (for example `Solved(Success)`,
    /// `Held`, `InvalidMeasurement`), or `None` when the controller has no such status.
    fn status(&self) -> Option<String> {
        None
    }

    /// The trajectory predicted by the last solve, or `None` before the first solve (or when the
    /// controller does not predict).
    fn prediction(&self) -> Option<Prediction> {
        None
    }

    /// The options in force as a TOML table (the fields of `--print-config`), or `None` when the
    /// controller has no options.
    fn options(&self) -> Option<toml::Table> {
        None
    }
}

/// A predicted trajectory: `t.len() == x.len() == u.len() + 1`.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Prediction {
    /// Absolute time of each node (s), starting at the time of the solve.
    pub t: Vec<f64>,
    /// Predicted state on each node, the terminal one included.
    pub x: Vec<State>,
    /// Planned joint torques on each interval (N m), zero on an unactuated joint.
    pub u: Vec<[f64; 2]>,
}

/// Wrap an angle into `[-pi, pi)`.
pub fn wrap_pi(a: f64) -> f64 {
    (a + PI).rem_euclid(2.0 * PI) - PI
}

/// Wrap an angle into `[0, 2 pi)`.
pub fn wrap_2pi(a: f64) -> f64 {
    a.rem_euclid(2.0 * PI)
}

/// Outputs zero torque always: the deliberately broken controller of the tests.
#[derive(Clone, Copy, Debug, Default)]
pub struct ZeroController;

impl Controller for ZeroController {
    fn name(&self) -> String {
        "zero".into()
    }
    fn control(&mut self, _x: &State, _t: f64) -> [f64; 2] {
        [0.0; 2]
    }
    fn reset(&mut self) {}
}

/// Options of the [`PdStabiliser`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PdConfig {
    /// Proportional gains on the wrapped angle errors to upright (N m / rad).
    pub kp: [f64; 2],
    /// Derivative gains on the joint velocities (N m s / rad).
    pub kd: [f64; 2],
    /// Output clip on both joints (N m).
    pub torque_limit: f64,
}

impl Default for PdConfig {
    fn default() -> Self {
        PdConfig {
            kp: [40.0, 40.0],
            kd: [4.0, 4.0],
            torque_limit: crate::model::TORQUE_LIMIT,
        }
    }
}

impl PdConfig {
    /// Reject non-finite or negative gains and a non-positive torque limit, naming the option.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [("kp", self.kp), ("kd", self.kd)] {
            if v.iter().any(|g| !g.is_finite() || *g < 0.0) {
                return Err(format!(
                    "pd option `{name}` must be finite and >= 0, got {v:?}"
                ));
            }
        }
        if !(self.torque_limit.is_finite() && self.torque_limit > 0.0) {
            return Err(format!(
                "pd option `torque_limit` must be finite and > 0, got {}",
                self.torque_limit
            ));
        }
        Ok(())
    }
}

/// A fully actuated (rule-breaking: it drives the passive joint too) PD stabiliser to upright with
/// gravity compensation `-G(q)`, for testing the protocols and the harness only.
#[derive(Clone, Debug)]
pub struct PdStabiliser {
    params: Params,
    config: PdConfig,
}

impl PdStabiliser {
    /// A stabiliser using the plant model `params` for its gravity compensation.
    pub fn new(params: Params, config: PdConfig) -> Result<Self, String> {
        config.validate()?;
        Ok(PdStabiliser { params, config })
    }
}

impl Controller for PdStabiliser {
    fn name(&self) -> String {
        "pd".into()
    }
    fn settings(&self) -> String {
        format!(
            "PD + gravity comp., fully actuated (kp {:?}, kd {:?})",
            self.config.kp, self.config.kd
        )
    }
    fn control(&mut self, x: &State, _t: f64) -> [f64; 2] {
        if x.iter().any(|v| !v.is_finite()) {
            return [0.0; 2];
        }
        let g = self.params.gravity(x[0], x[1]);
        let err = [wrap_pi(PI - x[0]), wrap_pi(-x[1])];
        let lim = self.config.torque_limit;
        [0, 1].map(|i| {
            (self.config.kp[i] * err[i] - self.config.kd[i] * x[2 + i] - g[i]).clamp(-lim, lim)
        })
    }
    fn reset(&mut self) {}
}

/// Which controller the factory builds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// The NMPC controller of the seed paper (pendulum-controller on mpc-runtime).
    Mpc,
    /// The fully actuated PD stabiliser (breaks the rules: for testing only).
    Pd,
    /// Zero torque.
    Zero,
}

/// The NLP solver of the MPC controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum SolverChoice {
    /// Full SQP to convergence (or `nlp_max_iter`).
    Sqp,
    /// Real-time iteration: one SQP iteration per step, split into preparation and feedback.
    SqpRti,
    /// Differential dynamic programming.
    Ddp,
}

impl SolverChoice {
    /// Name as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            SolverChoice::Sqp => "sqp",
            SolverChoice::SqpRti => "sqp-rti",
            SolverChoice::Ddp => "ddp",
        }
    }
}

/// How the MPC counts its time budget (`max_solve_time`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum BudgetClock {
    /// Modelled work (`mpc_runtime::nlp::cost`), not time: the same iterations, hence the same
    /// scores, whatever the machine's load (the default of `compete`, `robustness`, `swingup`).
    #[default]
    Modelled,
    /// The wall clock, as in real-time use (`serve`, `bench`, the Python controller, the firmware).
    Wall,
}

impl BudgetClock {
    /// Lower-case name, as on the command line and in the JSON.
    pub fn name(self) -> &'static str {
        match self {
            BudgetClock::Modelled => "modelled",
            BudgetClock::Wall => "wall",
        }
    }
}

/// Everything a factory needs to build one controller.
#[derive(Clone, Debug, PartialEq)]
pub struct ControllerSpec {
    /// Which controller.
    pub kind: ControllerKind,
    /// Which robot it drives.
    pub robot: Robot,
    /// NLP solver (MPC only); `None` keeps the preset's.
    pub solver: Option<SolverChoice>,
    /// The MPC option set that `config_toml` is laid over.
    pub preset: crate::mpc_glue::Preset,
    /// Contents of the `--config` TOML file, `None` for the defaults.
    pub config_toml: Option<String>,
    /// How the MPC counts its time budget.
    pub clock: BudgetClock,
}

/// Builds controllers. The robustness benchmark builds one per worker thread and resets it before every
/// run, so a factory must be shareable across threads.
pub trait ControllerFactory: Sync {
    /// Build a controller, or say (naming the option) why the spec is invalid.
    fn build(&self, spec: &ControllerSpec) -> Result<Box<dyn Controller>, String>;
    /// The default configuration of `kind` for `robot` (with `solver`) as a TOML document
    /// (`--print-config`).
    fn default_config(
        &self,
        kind: ControllerKind,
        robot: Robot,
        preset: crate::mpc_glue::Preset,
        solver: Option<SolverChoice>,
    ) -> Result<String, String>;
}

/// The factory the command-line tool uses: the PD and zero controllers here, the MPC through
/// [`crate::mpc_glue`].
#[derive(Clone, Copy, Debug, Default)]
pub struct StandardFactory;

fn parse_pd(toml_text: Option<&str>) -> Result<PdConfig, String> {
    match toml_text {
        None => Ok(PdConfig::default()),
        Some(t) => toml::from_str(t).map_err(|e| format!("invalid pd config: {e}")),
    }
}

impl ControllerFactory for StandardFactory {
    fn build(&self, spec: &ControllerSpec) -> Result<Box<dyn Controller>, String> {
        match spec.kind {
            ControllerKind::Zero => Ok(Box::new(ZeroController)),
            ControllerKind::Pd => {
                let cfg = parse_pd(spec.config_toml.as_deref())?;
                Ok(Box::new(PdStabiliser::new(crate::model::MODEL_1_1, cfg)?))
            }
            ControllerKind::Mpc => crate::mpc_glue::build_mpc_with(
                spec.robot,
                spec.solver,
                spec.preset,
                spec.config_toml.as_deref(),
                spec.clock,
            ),
        }
    }

    fn default_config(
        &self,
        kind: ControllerKind,
        robot: Robot,
        preset: crate::mpc_glue::Preset,
        solver: Option<SolverChoice>,
    ) -> Result<String, String> {
        match kind {
            ControllerKind::Zero => Ok("# the zero controller has no options\n".into()),
            ControllerKind::Pd => toml::to_string(&PdConfig::default()).map_err(|e| e.to_string()),
            ControllerKind::Mpc => crate::mpc_glue::default_mpc_config(robot, preset, solver),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::MODEL_1_1;

    #[test]
    fn wrapping() {
        assert!((wrap_pi(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-12);
        assert!((wrap_pi(PI) + PI).abs() < 1e-12);
        assert!((wrap_2pi(-0.5) - (2.0 * PI - 0.5)).abs() < 1e-12);
    }

    #[test]
    fn pd_holds_upright_with_gravity_compensation() {
        let mut pd = PdStabiliser::new(MODEL_1_1, PdConfig::default()).unwrap();
        let u = pd.control(&[PI, 0.0, 0.0, 0.0], 0.0);
        assert!(u[0].abs() < 1e-12 && u[1].abs() < 1e-12);
        // A tilt of joint 1 is pushed back, saturating at the limit.
        let u = pd.control(&[PI - 1.0, 0.0, 0.0, 0.0], 0.0);
        assert!(u[0] > 0.0 && u[0] <= 6.0);
        assert_eq!(pd.control(&[f64::NAN, 0.0, 0.0, 0.0], 0.0), [0.0; 2]);
    }

    #[test]
    fn factory_builds_and_rejects() {
        let f = StandardFactory;
        let mut spec = ControllerSpec {
            kind: ControllerKind::Pd,
            robot: Robot::Pendubot,
            solver: Some(SolverChoice::SqpRti),
            preset: Default::default(),
            config_toml: Some("kp = [1.0, 2.0]\nkd = [0.1, 0.2]\ntorque_limit = 5.0\n".into()),
            clock: BudgetClock::Modelled,
        };
        assert!(f.build(&spec).is_ok());
        spec.config_toml = Some("kp = [-1.0, 2.0]\nkd = [0.1, 0.2]\ntorque_limit = 5.0\n".into());
        let e = f.build(&spec).err().unwrap();
        assert!(e.contains("kp"), "{e}");
        spec.config_toml = Some("kq = 1".into());
        assert!(f.build(&spec).is_err());
        let printed = f
            .default_config(ControllerKind::Pd, Robot::Acrobot, Default::default(), None)
            .unwrap();
        spec.config_toml = Some(printed);
        assert!(f.build(&spec).is_ok());
    }
}
