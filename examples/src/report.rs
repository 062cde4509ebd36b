//! The data the command-line tool prints with `--json`, built here so that the CLI and the Python
//! package (`examples/python`) report exactly the same fields.

use crate::competition::{self, RunResult, Stage};
use crate::controller::{BudgetClock, ControllerFactory, ControllerSpec};
use crate::model::Robot;
use crate::robustness::RobustnessResult;
use rayon::prelude::*;
use serde_json::{json, Value};

/// One result as is, several as `{"robot": "both", "results": [...]}`.
pub fn single_or_both(mut v: Vec<Value>) -> Value {
    if v.len() == 1 {
        v.remove(0)
    } else {
        json!({ "robot": "both", "results": v })
    }
}

/// The competition runs of one robot, one per seed.
#[derive(Clone, Debug)]
pub struct Competition {
    /// Robot driven.
    pub robot: Robot,
    /// The competition stage.
    pub stage: Stage,
    /// How the controller counted its time budget.
    pub clock: BudgetClock,
    /// The controller's settings line.
    pub settings: String,
    /// Seeds of the reset schedules, in the order of `runs`.
    pub seeds: Vec<u64>,
    /// One run per seed (the trajectory kept for the first only).
    pub runs: Vec<RunResult>,
}

/// What [`Competition::run_with`] calls as each run ends.
pub type RunHook<'a> = dyn Fn(u64, &RunResult) -> Result<(), String> + Sync + 'a;

impl Competition {
    /// Run the competition on `stage` for every seed in parallel, each with a freshly built
    /// controller.
    pub fn run(
        factory: &dyn ControllerFactory,
        spec: &ControllerSpec,
        stage: Stage,
        seeds: &[u64],
    ) -> Result<Self, String> {
        Self::run_with(factory, spec, stage, seeds, &|_, _| Ok(()))
    }

    /// [`Competition::run`], calling `each` with every run as it ends (to write its files);
    /// the trajectories of all runs but the first are then dropped, so that memory stays flat
    /// over many seeds.
    pub fn run_with(
        factory: &dyn ControllerFactory,
        spec: &ControllerSpec,
        stage: Stage,
        seeds: &[u64],
        each: &RunHook,
    ) -> Result<Self, String> {
        if seeds.is_empty() {
            return Err("the competition needs at least one seed".into());
        }
        let settings = factory.build(spec)?.settings();
        let runs: Vec<RunResult> = seeds
            .par_iter()
            .enumerate()
            .map(|(i, seed)| {
                let mut c = factory.build(spec)?;
                let mut r = competition::compete_stage(c.as_mut(), spec.robot, stage, *seed);
                each(*seed, &r)?;
                if i > 0 {
                    r.trajectory = Default::default();
                }
                Ok(r)
            })
            .collect::<Result<_, String>>()?;
        Ok(Competition {
            robot: spec.robot,
            stage,
            clock: spec.clock,
            settings,
            seeds: seeds.to_vec(),
            runs,
        })
    }

    /// Mean score over the seeds.
    pub fn mean_score(&self) -> f64 {
        self.runs.iter().map(|r| r.score).sum::<f64>() / self.runs.len() as f64
    }

    /// Mean uptime over the seeds (s).
    pub fn mean_uptime(&self) -> f64 {
        self.runs.iter().map(|r| r.uptime_s).sum::<f64>() / self.runs.len() as f64
    }

    /// The `compete --json` object of this robot.
    pub fn to_json(&self) -> Value {
        let runs = &self.runs;
        json!({
            "robot": self.robot.name(), "stage": self.stage, "budget_clock": self.clock,
            "controller": self.settings,
            "seeds": self.seeds, "score": self.mean_score(), "uptime_s": self.mean_uptime(),
            "limit_violations": runs.iter().map(|r| r.violation_resets).collect::<Vec<_>>(),
            "safety_stops": runs.iter().map(|r| r.safety_stop).collect::<Vec<_>>(),
            "diverged": runs.iter().map(|r| r.diverged()).collect::<Vec<_>>(),
            "scores": runs.iter().map(|r| r.score).collect::<Vec<_>>(),
            "uptimes_s": runs.iter().map(|r| r.uptime_s).collect::<Vec<_>>(),
            "swingups": runs.iter().map(|r| r.swingups).collect::<Vec<_>>(),
            "max_passive_torque": runs.iter().map(|r| r.max_passive_torque).fold(0.0, f64::max),
        })
    }
}

/// The `robustness --json` object of one robot's result.
pub fn robustness_json(r: &RobustnessResult, seed: u64, quick: bool, clock: BudgetClock) -> Value {
    let mut crit = serde_json::Map::new();
    for c in &r.criteria {
        crit.insert(
            c.criterion.name().into(),
            json!({
                "score": c.score,
                "passed": c.levels.iter().map(|l| l.passed).collect::<Vec<_>>(),
                "levels": c.levels,
            }),
        );
    }
    json!({
        "robot": r.robot.name(), "controller": r.controller, "seed": seed,
        "quick": quick, "budget_clock": clock, "overall": r.overall, "criteria": crit,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{ControllerKind, StandardFactory};

    #[test]
    fn competition_json_has_the_cli_fields() {
        let spec = ControllerSpec {
            kind: ControllerKind::Zero,
            robot: Robot::Pendubot,
            solver: None,
            preset: Default::default(),
            config_toml: None,
            clock: BudgetClock::Modelled,
        };
        let c = Competition::run(&StandardFactory, &spec, Stage::Sim, &[0, 1]).unwrap();
        let v = c.to_json();
        assert_eq!(v["robot"], "pendubot");
        assert_eq!(v["seeds"], json!([0, 1]));
        assert_eq!(v["scores"].as_array().unwrap().len(), 2);
        assert_eq!(v["score"].as_f64().unwrap(), c.mean_score());
        assert!(Competition::run(&StandardFactory, &spec, Stage::Sim, &[]).is_err());
        let hw = Competition::run(&StandardFactory, &spec, Stage::Hardware, &[0]).unwrap();
        let v = hw.to_json();
        assert_eq!(v["stage"], "hardware");
        let violations = v["limit_violations"].as_array().unwrap();
        assert_eq!(violations.len(), 1);
        assert_eq!(
            violations[0].as_u64(),
            Some(hw.runs[0].violation_resets as u64)
        );
        assert_eq!(v["safety_stops"].as_array().unwrap().len(), 1);
        let both = single_or_both(vec![v.clone(), v.clone()]);
        assert_eq!(both["robot"], "both");
        assert_eq!(single_or_both(vec![v.clone()]), v);
    }
}
