//! The seam where the MPC controller of mpc-runtime plugs into the host tool: an adapter that
//! implements the host [`Controller`] trait, and the TOML configuration of every option.
//!
//! A `--config` file sets any subset of [`ControllerOptions`]' fields; the others keep the
//! robot's preset (`--print-config` prints the preset whole). `--solver`, when given,
//! overrides `solver_type`. With `friction_compensation = true` the two-input model is used, its passive
//! joint bounded by `friction_compensation_on_inactive_joint`.

use crate::controller::{Controller, Prediction, SolveOutcome, SolverChoice, StepTiming};
use crate::model::{Robot, State};
use generated::PendulumParams;
use mpc_runtime::controller::{
    ControlStatus, Controller as Mpc, ControllerOptions, QpBackend, QpSolverKind, SolverType,
};
use mpc_runtime::nlp::StdClock;
use mpc_runtime::OcpModel;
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

/// The host adapter around the no_std controller.
pub struct MpcController<M, const NU: usize, const NZ: usize>
where
    M: OcpModel<f64, 4, NU>,
{
    inner: Mpc<f64, M, QpBackend<f64, NU, SHOOTING_NODES, NZ>, NU, SHOOTING_NODES>,
    options: ControllerOptions<f64, NU, SHOOTING_NODES>,
    model: M,
    clock: StdClock,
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
    ) -> Result<Self, String> {
        let inner = Mpc::with_options(options.clone(), model.clone()).map_err(|e| e.to_string())?;
        Ok(Self {
            inner,
            options,
            model,
            clock: StdClock::default(),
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
        format!(
            "MPC {solver}, N={SHOOTING_NODES}, T={} s, every {} ms, {qp}{}",
            o.prediction_horizon,
            o.mpc_cycle_dt * 1e3,
            if o.wrap_angle { ", wrap_angle" } else { "" }
        )
    }

    fn control(&mut self, x: &State, t: f64) -> [f64; 2] {
        let start = Instant::now();
        let u = self.inner.control(x, t, &self.clock);
        let us = start.elapsed().as_secs_f64() * 1e6;
        let status = self.inner.last_status();
        self.timing = match status {
            ControlStatus::Held => None,
            _ => {
                if status != ControlStatus::InvalidMeasurement {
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
                    // The DDP solver's statistics are not exposed by the runtime.
                    nlp_iterations: (self.options.solver_type != SolverType::Ddp)
                        .then_some(self.inner.sqp().stats.iterations),
                    outcome: Some(outcome),
                })
            }
        };
        u
    }

    fn after_output(&mut self) {
        if self.options.solver_type == SolverType::SqpRti {
            let start = Instant::now();
            self.inner.prepare();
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

    fn options(&self) -> Option<serde_json::Value> {
        serde_json::to_value(&self.options).ok()
    }
}

/// The option sets a run can start from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Preset {
    /// Our tuning (the default): the submission at 500 Hz, a longer acrobot horizon.
    #[default]
    Tuned,
    /// The seed's submission as published (`realaigym.md` §5).
    Seed,
}

/// The options of `preset` for `robot`.
pub fn preset_options(robot: Robot, preset: Preset) -> Options1 {
    match (robot, preset) {
        (Robot::Acrobot, Preset::Tuned) => Options1::tuned_acrobot(),
        (Robot::Pendubot, Preset::Tuned) => Options1::tuned_pendubot(),
        (Robot::Acrobot, Preset::Seed) => Options1::acrobot(),
        (Robot::Pendubot, Preset::Seed) => Options1::pendubot(),
    }
}

/// The default options of a robot: the tuned preset.
pub fn preset(robot: Robot) -> Options1 {
    preset_options(robot, Preset::Tuned)
}

/// The solver a run uses: `choice` if given, else the preset's.
pub fn solver_used(robot: Robot, preset: Preset, choice: Option<SolverChoice>) -> SolverChoice {
    choice.unwrap_or(match preset_options(robot, preset).solver_type {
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

/// The options for `robot` with the `--config` TOML text laid over the preset.
fn merged_table(
    robot: Robot,
    preset: Preset,
    config_toml: Option<&str>,
) -> Result<toml::Table, String> {
    let mut table =
        toml::Table::try_from(preset_options(robot, preset)).map_err(|e| e.to_string())?;
    if let Some(text) = config_toml {
        let user: toml::Table = text
            .parse()
            .map_err(|e| format!("invalid MPC config: {e}"))?;
        for (key, value) in user {
            if !table.contains_key(&key) {
                return Err(format!("invalid MPC config: unknown option `{key}`"));
            }
            table.insert(key, value);
        }
    }
    Ok(table)
}

/// Build the MPC controller for `robot` with `solver`, from the `--config` TOML text or the preset.
pub fn build_mpc(
    robot: Robot,
    solver: Option<SolverChoice>,
    preset: Preset,
    config_toml: Option<&str>,
) -> Result<Box<dyn Controller>, String> {
    let mut table = merged_table(robot, preset, config_toml)?;
    let two_inputs = table
        .get("friction_compensation")
        .and_then(|v| v.as_bool())
        .unwrap_or(false);
    let params = PendulumParams::<f64>::model_1_1().to_array();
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
        let model = generated::two_input::Model { p: params };
        Ok(Box::new(MpcController::<_, 2, DENSE_VARIABLES_2>::new(
            options, model,
        )?))
    } else {
        let mut options: Options1 = table.try_into().map_err(invalid)?;
        if let Some(solver) = solver {
            options.solver_type = solver_type(solver);
        }
        match robot {
            Robot::Acrobot => {
                let model = generated::acrobot::Model { p: params };
                Ok(Box::new(MpcController::<_, 1, DENSE_VARIABLES_1>::new(
                    options, model,
                )?))
            }
            Robot::Pendubot => {
                let model = generated::pendubot::Model { p: params };
                Ok(Box::new(MpcController::<_, 1, DENSE_VARIABLES_1>::new(
                    options, model,
                )?))
            }
        }
    }
}

/// The MPC preset for `robot` as a TOML document with every option.
pub fn default_mpc_config(robot: Robot, preset: Preset) -> Result<String, String> {
    toml::to_string(&preset_options(robot, preset)).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printed_config_round_trips_and_partial_configs_overlay_the_preset() {
        let printed = default_mpc_config(Robot::Pendubot, Preset::Tuned).unwrap();
        let table = merged_table(Robot::Pendubot, Preset::Tuned, Some(&printed)).unwrap();
        let back: Options1 = table.try_into().unwrap();
        assert_eq!(back, preset(Robot::Pendubot));
        let table = merged_table(
            Robot::Acrobot,
            Preset::Tuned,
            Some("wrap_angle = true\nmpc_cycle_dt = 0.002"),
        )
        .unwrap();
        let o: Options1 = table.try_into().unwrap();
        assert!(o.wrap_angle);
        assert_eq!(o.mpc_cycle_dt, 0.002);
        assert_eq!(o.r, Options1::tuned_acrobot().r);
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
}
