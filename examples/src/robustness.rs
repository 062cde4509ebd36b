//! RealAIGym's robustness benchmark (`docs/protocols.md` §4): six criteria, each a grid of levels
//! with repetitions and a pass rule, on model 1.0 with `Ir = b = cf = 0`, 10 s runs from hanging
//! down.

use crate::controller::{wrap_2pi, wrap_pi, ControllerFactory, ControllerSpec};
use crate::model::{Params, Robot, State, DT, TORQUE_LIMIT};
use crate::sim::{Perturbation, Pulse, SimConfig, Simulator};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::PI;

/// Length of one benchmark run (s).
pub const RUN_TIME: f64 = 10.0;
/// Levels per criterion (and values per model-parameter sweep).
pub const LEVELS: usize = 21;
/// Levels per criterion with `--quick`.
pub const QUICK_LEVELS: usize = 5;
/// Runs per level of the noise criteria.
pub const NOISE_REPETITIONS: usize = 10;
/// Runs of the perturbation criterion.
pub const PERTURBATION_RUNS: usize = 50;
/// Runs of the perturbation criterion with `--quick`.
pub const QUICK_PERTURBATION_RUNS: usize = 10;
/// Success tolerance on `(q1, q2, dq1, dq2)` around upright.
pub const SUCCESS_TOLERANCE: [f64; 4] = [0.35, 0.35, 1.0, 1.0];
/// Range of the velocity-noise sigma (rad/s).
pub const VELOCITY_NOISE_RANGE: [f64; 2] = [0.0, 0.5];
/// Range of the torque-noise sigma (N m).
pub const TORQUE_NOISE_RANGE: [f64; 2] = [0.0, 1.1];
/// Range of the responsiveness `k_resp`.
pub const RESPONSIVENESS_RANGE: [f64; 2] = [0.1, 2.0];
/// Range of the measurement delay (s).
pub const DELAY_RANGE: [f64; 2] = [0.0, 0.04];
/// Gaussian torque pulses per joint in a perturbation run.
pub const PULSES_PER_JOINT: usize = 3;
/// Range of a pulse's width sigma (s).
pub const PULSE_WIDTH_RANGE: [f64; 2] = [0.05, 0.1];
/// Range of a pulse's absolute amplitude (N m).
pub const PULSE_AMPLITUDE_RANGE: [f64; 2] = [0.5, 5.0];
/// Minimum distance between the centres of the pulses on one joint (s).
pub const PULSE_MIN_SEPARATION: f64 = 1.0;

/// `n` evenly spaced values from `a` to `b` inclusive, as numpy's `linspace` computes them.
pub fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![a];
    }
    let step = (b - a) / (n - 1) as f64;
    (0..n)
        .map(|i| if i == n - 1 { b } else { a + i as f64 * step })
        .collect()
}

/// The six criteria.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Criterion {
    /// Model inaccuracy: plant parameters varied one at a time.
    Model,
    /// Gaussian noise on the measured velocities.
    VelocityNoise,
    /// Gaussian noise on the applied torque.
    TorqueNoise,
    /// Motor responsiveness `k_resp`.
    TorqueResponse,
    /// Delay of the whole measured state.
    Delay,
    /// Random Gaussian torque pulses on both joints.
    Perturbation,
}

/// How the runs of a criterion become its score.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PassRule {
    /// Score = successful runs / all runs (one run per level).
    EveryRun,
    /// A level passes when more than half of its runs succeed; score = passed levels / levels.
    Majority,
}

impl Criterion {
    /// All six, in the order of §4.
    pub const ALL: [Criterion; 6] = [
        Criterion::Model,
        Criterion::VelocityNoise,
        Criterion::TorqueNoise,
        Criterion::TorqueResponse,
        Criterion::Delay,
        Criterion::Perturbation,
    ];

    /// Name as on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Model => "model",
            Criterion::VelocityNoise => "velocity-noise",
            Criterion::TorqueNoise => "torque-noise",
            Criterion::TorqueResponse => "torque-response",
            Criterion::Delay => "delay",
            Criterion::Perturbation => "perturbation",
        }
    }

    /// Human-readable title.
    pub fn title(self) -> &'static str {
        match self {
            Criterion::Model => "Model inaccuracy",
            Criterion::VelocityNoise => "Velocity noise",
            Criterion::TorqueNoise => "Torque noise",
            Criterion::TorqueResponse => "Torque response",
            Criterion::Delay => "Time delay",
            Criterion::Perturbation => "Perturbations",
        }
    }

    /// Axis label of the criterion's level, with its unit.
    pub fn level_label(self) -> &'static str {
        match self {
            Criterion::Model => "parameter value",
            Criterion::VelocityNoise => "velocity noise sigma [rad/s]",
            Criterion::TorqueNoise => "torque noise sigma [N m]",
            Criterion::TorqueResponse => "responsiveness k_resp [-]",
            Criterion::Delay => "measurement delay [s]",
            Criterion::Perturbation => "run index [-]",
        }
    }

    fn index(self) -> u64 {
        Criterion::ALL.iter().position(|c| *c == self).unwrap_or(0) as u64
    }
}

/// A plant parameter swept by the model-inaccuracy criterion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelParam {
    /// Motor inertia `Ir`, absolute.
    Ir,
    /// `m1 r1`, as a factor on the nominal value, through `r1`.
    M1r1,
    /// `I1`, factor.
    I1,
    /// `b1`, absolute.
    B1,
    /// `cf1`, absolute.
    Cf1,
    /// `m2 r2`, factor, through `r2`.
    M2r2,
    /// `m2` alone, factor.
    M2,
    /// `I2`, factor.
    I2,
    /// `b2`, absolute.
    B2,
    /// `cf2`, absolute.
    Cf2,
}

/// Range of a multiplicative sweep.
pub const FACTOR_RANGE: [f64; 2] = [0.75, 1.25];
/// Range of the motor-inertia sweep (kg m^2).
pub const IR_RANGE: [f64; 2] = [0.0, 1e-4];
/// Range of the damping sweeps (N m s).
pub const DAMPING_RANGE: [f64; 2] = [-0.1, 0.1];
/// Range of the Coulomb friction sweeps (N m).
pub const COULOMB_RANGE: [f64; 2] = [-0.2, 0.2];

impl ModelParam {
    /// The swept parameters, in the order of §4.
    pub const ALL: [ModelParam; 10] = [
        ModelParam::Ir,
        ModelParam::M1r1,
        ModelParam::I1,
        ModelParam::B1,
        ModelParam::Cf1,
        ModelParam::M2r2,
        ModelParam::M2,
        ModelParam::I2,
        ModelParam::B2,
        ModelParam::Cf2,
    ];

    /// Name.
    pub fn name(self) -> &'static str {
        match self {
            ModelParam::Ir => "Ir",
            ModelParam::M1r1 => "m1r1",
            ModelParam::I1 => "I1",
            ModelParam::B1 => "b1",
            ModelParam::Cf1 => "cf1",
            ModelParam::M2r2 => "m2r2",
            ModelParam::M2 => "m2",
            ModelParam::I2 => "I2",
            ModelParam::B2 => "b2",
            ModelParam::Cf2 => "cf2",
        }
    }

    /// Axis label with unit.
    pub fn label(self) -> &'static str {
        match self {
            ModelParam::Ir => "Ir [kg m^2]",
            ModelParam::M1r1 => "m1 r1 [x nominal]",
            ModelParam::I1 => "I1 [x nominal]",
            ModelParam::B1 => "b1 [N m s]",
            ModelParam::Cf1 => "cf1 [N m]",
            ModelParam::M2r2 => "m2 r2 [x nominal]",
            ModelParam::M2 => "m2 [x nominal]",
            ModelParam::I2 => "I2 [x nominal]",
            ModelParam::B2 => "b2 [N m s]",
            ModelParam::Cf2 => "cf2 [N m]",
        }
    }

    /// Range of the sweep.
    pub fn range(self) -> [f64; 2] {
        match self {
            ModelParam::Ir => IR_RANGE,
            ModelParam::B1 | ModelParam::B2 => DAMPING_RANGE,
            ModelParam::Cf1 | ModelParam::Cf2 => COULOMB_RANGE,
            _ => FACTOR_RANGE,
        }
    }

    /// The nominal plant with this parameter set to `v` (absolute or factor, see [`ModelParam::range`]).
    pub fn apply(self, nominal: &Params, v: f64) -> Params {
        let mut p = *nominal;
        match self {
            ModelParam::Ir => p.ir = v,
            // m1 r1 scaled by v with m1 fixed: r1 scaled by v.
            ModelParam::M1r1 => p.r[0] = v * nominal.r[0],
            ModelParam::I1 => p.inertia[0] = v * nominal.inertia[0],
            ModelParam::B1 => p.b[0] = v,
            ModelParam::Cf1 => p.cf[0] = v,
            ModelParam::M2r2 => p.r[1] = v * nominal.r[1],
            ModelParam::M2 => p.m[1] = v * nominal.m[1],
            ModelParam::I2 => p.inertia[1] = v * nominal.inertia[1],
            ModelParam::B2 => p.b[1] = v,
            ModelParam::Cf2 => p.cf[1] = v,
        }
        p
    }
}

/// One level of a criterion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Level {
    /// The swept parameter (model inaccuracy only).
    pub param: Option<ModelParam>,
    /// The level's value in the criterion's unit (the run index for perturbations).
    pub value: f64,
}

/// A criterion's grid: levels, runs per level, pass rule.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CriterionSpec {
    /// Which criterion.
    pub criterion: Criterion,
    /// Its levels.
    pub levels: Vec<Level>,
    /// Runs per level.
    pub repetitions: usize,
    /// How runs become the score.
    pub rule: PassRule,
}

impl CriterionSpec {
    /// The grid of `criterion`, full (§4) or reduced by `quick` (fewer levels, same rules).
    pub fn new(criterion: Criterion, quick: bool) -> Self {
        let n = if quick { QUICK_LEVELS } else { LEVELS };
        let plain = |r: [f64; 2]| -> Vec<Level> {
            linspace(r[0], r[1], n)
                .into_iter()
                .map(|value| Level { param: None, value })
                .collect()
        };
        let (levels, repetitions, rule) = match criterion {
            Criterion::Model => (
                ModelParam::ALL
                    .iter()
                    .flat_map(|p| {
                        let r = p.range();
                        linspace(r[0], r[1], n).into_iter().map(|value| Level {
                            param: Some(*p),
                            value,
                        })
                    })
                    .collect(),
                1,
                PassRule::EveryRun,
            ),
            Criterion::VelocityNoise => (
                plain(VELOCITY_NOISE_RANGE),
                NOISE_REPETITIONS,
                PassRule::Majority,
            ),
            Criterion::TorqueNoise => (
                plain(TORQUE_NOISE_RANGE),
                NOISE_REPETITIONS,
                PassRule::Majority,
            ),
            Criterion::TorqueResponse => (plain(RESPONSIVENESS_RANGE), 1, PassRule::EveryRun),
            Criterion::Delay => (plain(DELAY_RANGE), 1, PassRule::EveryRun),
            Criterion::Perturbation => {
                let runs = if quick {
                    QUICK_PERTURBATION_RUNS
                } else {
                    PERTURBATION_RUNS
                };
                (
                    (0..runs)
                        .map(|i| Level {
                            param: None,
                            value: i as f64,
                        })
                        .collect(),
                    1,
                    PassRule::EveryRun,
                )
            }
        };
        CriterionSpec {
            criterion,
            levels,
            repetitions,
            rule,
        }
    }

    /// Total number of runs.
    pub fn runs(&self) -> usize {
        self.levels.len() * self.repetitions
    }

    /// Score from per-level success counts.
    pub fn score(&self, successes: &[usize]) -> f64 {
        match self.rule {
            PassRule::EveryRun => successes.iter().sum::<usize>() as f64 / self.runs() as f64,
            PassRule::Majority => {
                successes
                    .iter()
                    .filter(|s| 2 * **s > self.repetitions)
                    .count() as f64
                    / self.levels.len() as f64
            }
        }
    }

    /// Whether a level with `successes` successful runs passes.
    pub fn level_passes(&self, successes: usize) -> bool {
        match self.rule {
            PassRule::EveryRun => successes == self.repetitions,
            PassRule::Majority => 2 * successes > self.repetitions,
        }
    }
}

/// The success test on a run's final state: `q1` wrapped into `[0, 2 pi)`, `q2` into `[-pi, pi)`,
/// within [`SUCCESS_TOLERANCE`] of `(pi, 0, 0, 0)`.
pub fn is_success(x: &State) -> bool {
    let d = [wrap_2pi(x[0]) - PI, wrap_pi(x[1]), x[2], x[3]];
    d.iter()
        .zip(SUCCESS_TOLERANCE)
        .all(|(e, tol)| e.abs() < tol)
}

/// A 64-bit mix (splitmix64 finaliser) for deriving independent per-run seeds.
pub fn mix_seed(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seed of run `run` of `criterion` under the benchmark seed `seed`.
pub fn run_seed(seed: u64, criterion: Criterion, run: usize) -> u64 {
    mix_seed(mix_seed(mix_seed(seed) ^ criterion.index()) ^ run as u64)
}

/// Random perturbation of §4: per joint 3 Gaussian pulses, centres at least 1 s apart within the run.
pub fn random_perturbation<R: Rng>(rng: &mut R, t_final: f64) -> Perturbation {
    // As RealAIGym places them: all pulses of both joints in one increasing sequence, each at
    // least PULSE_MIN_SEPARATION after the previous (the first after one separation), with an
    // equal share of the spare time as random slack; then dealt to the joints at random.
    let count = 2 * PULSES_PER_JOINT;
    let slack = ((t_final - (count + 1) as f64 * PULSE_MIN_SEPARATION) / count as f64).max(0.0);
    let mut centres = Vec::with_capacity(count);
    let mut t = 0.0;
    for _ in 0..count {
        t += PULSE_MIN_SEPARATION + rng.gen::<f64>() * slack;
        centres.push(t);
    }
    centres.shuffle(rng);
    let mut p = Perturbation::default();
    for (i, centre) in centres.into_iter().enumerate() {
        let width = rng.gen_range(PULSE_WIDTH_RANGE[0]..PULSE_WIDTH_RANGE[1]);
        let magnitude = rng.gen_range(PULSE_AMPLITUDE_RANGE[0]..PULSE_AMPLITUDE_RANGE[1]);
        let sign = if rng.gen::<bool>() { 1.0 } else { -1.0 };
        p.pulses[i / PULSES_PER_JOINT].push(Pulse {
            centre,
            width,
            amplitude: sign * magnitude,
        });
    }
    p
}

/// Options of a benchmark run.
#[derive(Clone, Debug, PartialEq)]
pub struct RobustnessOptions {
    /// Benchmark seed.
    pub seed: u64,
    /// Reduced grid.
    pub quick: bool,
    /// Spread the runs over all cores.
    pub parallel: bool,
    /// Plant torque limit per joint; `None` is the rule (6 N m on the active joint, 0 on the other).
    /// Only the tests of the harness with a fully actuated controller set it.
    pub torque_limit: Option<[f64; 2]>,
}

impl Default for RobustnessOptions {
    fn default() -> Self {
        RobustnessOptions {
            seed: 0,
            quick: false,
            parallel: true,
            torque_limit: None,
        }
    }
}

/// The simulator settings of one run.
pub fn run_config(
    criterion: Criterion,
    level: &Level,
    robot: Robot,
    torque_limit: [f64; 2],
    rng: &mut ChaCha8Rng,
) -> SimConfig {
    let nominal = Params::robustness_nominal();
    let mut cfg = SimConfig::new(nominal, torque_limit);
    match criterion {
        Criterion::Model => {
            if let Some(p) = level.param {
                cfg.params = p.apply(&nominal, level.value);
            }
        }
        Criterion::VelocityNoise => cfg.velocity_noise = level.value,
        Criterion::TorqueNoise => cfg.torque_noise[robot.active_joint()] = level.value,
        Criterion::TorqueResponse => cfg.responsiveness = level.value,
        Criterion::Delay => cfg.delay = level.value,
        Criterion::Perturbation => cfg.perturbation = random_perturbation(rng, RUN_TIME),
    }
    cfg
}

/// Result of one level.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LevelResult {
    /// The level.
    #[serde(flatten)]
    pub level: Level,
    /// Runs at this level.
    pub runs: usize,
    /// Successful runs.
    pub successes: usize,
    /// Pass/fail under the criterion's rule.
    pub passed: bool,
}

/// Result of one criterion.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CriterionResult {
    /// Which criterion.
    pub criterion: Criterion,
    /// Its score in `[0, 1]`.
    pub score: f64,
    /// Per-level results.
    pub levels: Vec<LevelResult>,
}

/// Result of the benchmark for one robot.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RobustnessResult {
    /// Robot.
    pub robot: Robot,
    /// Controller settings, for titles.
    pub controller: String,
    /// Mean of the criterion scores.
    pub overall: f64,
    /// Per-criterion results.
    pub criteria: Vec<CriterionResult>,
}

#[derive(Clone, Copy)]
struct Job {
    spec: usize,
    level: usize,
    run: usize,
}

/// Total number of runs for `criteria`.
pub fn total_runs(criteria: &[Criterion], quick: bool) -> usize {
    criteria
        .iter()
        .map(|c| CriterionSpec::new(*c, quick).runs())
        .sum()
}

/// Run the benchmark of `criteria` for `spec`'s controller; `progress` is called after every run.
pub fn run_robustness(
    factory: &dyn ControllerFactory,
    spec: &ControllerSpec,
    criteria: &[Criterion],
    opts: &RobustnessOptions,
    progress: &(dyn Fn() + Sync),
) -> Result<RobustnessResult, String> {
    let robot = spec.robot;
    let probe = factory.build(spec)?;
    let controller_name = probe.settings();
    let specs: Vec<CriterionSpec> = criteria
        .iter()
        .map(|c| CriterionSpec::new(*c, opts.quick))
        .collect();
    let mut jobs = vec![];
    for (s, cs) in specs.iter().enumerate() {
        for l in 0..cs.levels.len() {
            for rep in 0..cs.repetitions {
                jobs.push(Job {
                    spec: s,
                    level: l,
                    run: l * cs.repetitions + rep,
                });
            }
        }
    }
    let limit = opts
        .torque_limit
        .unwrap_or(robot.active_only_limit(TORQUE_LIMIT));
    let n_steps = (RUN_TIME / DT).round() as usize;
    let one = |c: &mut Box<dyn crate::controller::Controller>, job: &Job| -> bool {
        let cs = &specs[job.spec];
        let seed = run_seed(opts.seed, cs.criterion, job.run);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let cfg = run_config(cs.criterion, &cs.levels[job.level], robot, limit, &mut rng);
        c.reset();
        let mut sim = Simulator::new(cfg, [0.0; 4], rng.gen());
        for _ in 0..n_steps {
            sim.step(c.as_mut());
        }
        progress();
        is_success(&sim.state())
    };
    let outcomes: Vec<bool> = if opts.parallel {
        jobs.par_iter()
            .map_init(
                || factory.build(spec),
                |c, job| c.as_mut().ok().map(|c| one(c, job)),
            )
            .collect::<Option<Vec<bool>>>()
            .ok_or_else(|| "building a controller for a worker thread failed".to_string())?
    } else {
        let mut c = probe;
        jobs.iter().map(|job| one(&mut c, job)).collect()
    };
    let mut results = vec![];
    for (s, cs) in specs.iter().enumerate() {
        let mut succ = vec![0usize; cs.levels.len()];
        for (job, ok) in jobs.iter().zip(&outcomes) {
            if job.spec == s && *ok {
                succ[job.level] += 1;
            }
        }
        results.push(CriterionResult {
            criterion: cs.criterion,
            score: cs.score(&succ),
            levels: cs
                .levels
                .iter()
                .zip(&succ)
                .map(|(level, n)| LevelResult {
                    level: *level,
                    runs: cs.repetitions,
                    successes: *n,
                    passed: cs.level_passes(*n),
                })
                .collect(),
        });
    }
    let overall = if results.is_empty() {
        0.0
    } else {
        results.iter().map(|r| r.score).sum::<f64>() / results.len() as f64
    };
    Ok(RobustnessResult {
        robot,
        controller: controller_name,
        overall,
        criteria: results,
    })
}

/// Write per-level results of several robots as CSV.
pub fn write_levels_csv<W: std::io::Write>(
    mut w: W,
    results: &[RobustnessResult],
) -> std::io::Result<()> {
    writeln!(w, "robot,criterion,parameter,value,runs,successes,passed")?;
    for r in results {
        for c in &r.criteria {
            for l in &c.levels {
                writeln!(
                    w,
                    "{},{},{},{},{},{},{}",
                    r.robot,
                    c.criterion.name(),
                    l.level.param.map_or("", |p| p.name()),
                    l.level.value,
                    l.runs,
                    l.successes,
                    l.passed
                )?;
            }
        }
    }
    Ok(())
}

/// Write per-criterion scores of several robots as CSV.
pub fn write_scores_csv<W: std::io::Write>(
    mut w: W,
    results: &[RobustnessResult],
) -> std::io::Result<()> {
    writeln!(w, "robot,criterion,score")?;
    for r in results {
        for c in &r.criteria {
            writeln!(w, "{},{},{}", r.robot, c.criterion.name(), c.score)?;
        }
        writeln!(w, "{},overall,{}", r.robot, r.overall)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{BudgetClock, ControllerKind, SolverChoice, StandardFactory};
    use crate::model::MODEL_1_0;

    fn spec(kind: ControllerKind, robot: Robot) -> ControllerSpec {
        ControllerSpec {
            kind,
            robot,
            solver: Some(SolverChoice::SqpRti),
            preset: Default::default(),
            config_toml: None,
            clock: BudgetClock::Modelled,
        }
    }

    #[test]
    fn grids_match_section_4() {
        let m = CriterionSpec::new(Criterion::Model, false);
        assert_eq!(m.levels.len(), 210);
        assert_eq!(
            (m.repetitions, m.rule, m.runs()),
            (1, PassRule::EveryRun, 210)
        );
        let ir: Vec<f64> = m.levels[..21].iter().map(|l| l.value).collect();
        assert_eq!((ir[0], ir[20]), (0.0, 1e-4));
        assert!((ir[10] - 5e-5).abs() < 1e-18);
        let per_param = |p: ModelParam| -> Vec<f64> {
            m.levels
                .iter()
                .filter(|l| l.param == Some(p))
                .map(|l| l.value)
                .collect()
        };
        for p in ModelParam::ALL {
            assert_eq!(per_param(p).len(), 21, "{p:?}");
        }
        assert_eq!(per_param(ModelParam::M1r1)[0], 0.75);
        assert_eq!(per_param(ModelParam::M2)[20], 1.25);
        assert_eq!(per_param(ModelParam::B2)[0], -0.1);
        assert_eq!(per_param(ModelParam::Cf1)[20], 0.2);
        let expect = [
            (Criterion::VelocityNoise, 0.5, 10, PassRule::Majority),
            (Criterion::TorqueNoise, 1.1, 10, PassRule::Majority),
            (Criterion::TorqueResponse, 2.0, 1, PassRule::EveryRun),
            (Criterion::Delay, 0.04, 1, PassRule::EveryRun),
        ];
        for (c, hi, reps, rule) in expect {
            let s = CriterionSpec::new(c, false);
            assert_eq!(s.levels.len(), 21, "{c:?}");
            assert_eq!(s.levels[20].value, hi);
            assert_eq!((s.repetitions, s.rule), (reps, rule));
        }
        assert_eq!(
            CriterionSpec::new(Criterion::TorqueResponse, false).levels[0].value,
            0.1
        );
        let d = CriterionSpec::new(Criterion::Delay, false);
        assert!((d.levels[1].value - 0.002).abs() < 1e-15);
        let p = CriterionSpec::new(Criterion::Perturbation, false);
        assert_eq!((p.runs(), p.rule), (50, PassRule::EveryRun));
        // --quick: fewer levels, same rules and repetitions.
        let q = CriterionSpec::new(Criterion::VelocityNoise, true);
        assert_eq!(
            (q.levels.len(), q.repetitions, q.rule),
            (5, 10, PassRule::Majority)
        );
        assert_eq!(q.levels[4].value, 0.5);
    }

    #[test]
    fn pass_rules() {
        let s = CriterionSpec::new(Criterion::VelocityNoise, true);
        // More than half of 10: 6 passes, 5 does not.
        assert!(s.level_passes(6) && !s.level_passes(5));
        assert_eq!(s.score(&[10, 6, 5, 0, 9]), 3.0 / 5.0);
        let r = CriterionSpec::new(Criterion::Delay, false);
        let mut succ = vec![1; 21];
        succ[20] = 0;
        assert_eq!(r.score(&succ), 20.0 / 21.0);
    }

    #[test]
    fn success_test_wraps_angles() {
        assert!(is_success(&[PI, 0.0, 0.0, 0.0]));
        assert!(is_success(&[-PI + 0.3, 2.0 * PI - 0.3, 0.9, -0.9]));
        assert!(is_success(&[3.0 * PI, 0.0, 0.0, 0.0]));
        assert!(!is_success(&[PI + 0.36, 0.0, 0.0, 0.0]));
        assert!(!is_success(&[PI, 0.0, 1.01, 0.0]));
        assert!(!is_success(&[0.0; 4]));
    }

    #[test]
    fn parameter_sweeps_change_one_thing() {
        let n = Params::robustness_nominal();
        assert_eq!((n.ir, n.b, n.cf), (0.0, [0.0; 2], [0.0; 2]));
        assert_eq!(n.m, MODEL_1_0.m);
        let p = ModelParam::M1r1.apply(&n, 1.2);
        assert!((p.m[0] * p.r[0] - 1.2 * n.m[0] * n.r[0]).abs() < 1e-15);
        assert_eq!(p.m, n.m);
        let p = ModelParam::M2.apply(&n, 0.8);
        assert_eq!((p.m[1], p.r[1]), (0.8 * n.m[1], n.r[1]));
        let p = ModelParam::Cf2.apply(&n, -0.2);
        assert_eq!(p.cf, [0.0, -0.2]);
    }

    #[test]
    fn perturbations_follow_the_rules() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for _ in 0..20 {
            let p = random_perturbation(&mut rng, RUN_TIME);
            let all: Vec<&Pulse> = p.pulses.iter().flatten().collect();
            for pulses in &p.pulses {
                assert_eq!(pulses.len(), 3);
            }
            for (i, a) in all.iter().enumerate() {
                assert!((0.05..0.1).contains(&a.width));
                assert!((0.5..5.0).contains(&a.amplitude.abs()));
                // RealAIGym's placement: every pulse of either joint 1 s from the others and
                // from both ends of the run.
                assert!(
                    a.centre >= 1.0 && a.centre <= RUN_TIME - 1.0,
                    "{}",
                    a.centre
                );
                for b in &all[i + 1..] {
                    assert!((a.centre - b.centre).abs() >= 1.0);
                }
            }
        }
    }

    #[test]
    fn zero_controller_scores_zero_everywhere() {
        // The full grid: 722 runs of 10 s.
        let opts = RobustnessOptions::default();
        let r = run_robustness(
            &StandardFactory,
            &spec(ControllerKind::Zero, Robot::Acrobot),
            &Criterion::ALL,
            &opts,
            &|| {},
        )
        .unwrap();
        assert_eq!(r.criteria.len(), 6);
        let runs: usize = r
            .criteria
            .iter()
            .flat_map(|c| &c.levels)
            .map(|l| l.runs)
            .sum();
        assert_eq!(runs, 210 + 210 + 210 + 21 + 21 + 50);
        for c in &r.criteria {
            assert_eq!(c.score, 0.0, "{:?}", c.criterion);
        }
        assert_eq!(r.overall, 0.0);
    }

    #[test]
    fn nominal_levels_pass_and_parallel_equals_serial() {
        // The PD stabiliser is fully actuated: the plant must accept torque on both joints here.
        let opts = RobustnessOptions {
            quick: true,
            torque_limit: Some([TORQUE_LIMIT; 2]),
            seed: 11,
            parallel: true,
        };
        let s = spec(ControllerKind::Pd, Robot::Pendubot);
        let par = run_robustness(&StandardFactory, &s, &Criterion::ALL, &opts, &|| {}).unwrap();
        let serial_opts = RobustnessOptions {
            parallel: false,
            ..opts.clone()
        };
        let ser =
            run_robustness(&StandardFactory, &s, &Criterion::ALL, &serial_opts, &|| {}).unwrap();
        assert_eq!(par, ser);
        let level_of = |c: Criterion, v: f64| {
            par.criteria
                .iter()
                .find(|r| r.criterion == c)
                .and_then(|r| r.levels.iter().find(|l| l.level.value == v))
                .map(|l| l.passed)
        };
        assert_eq!(level_of(Criterion::VelocityNoise, 0.0), Some(true));
        assert_eq!(level_of(Criterion::TorqueNoise, 0.0), Some(true));
        // k_resp = 1 is on neither grid (0.1 + i 0.095, resp. 0.1 + i 0.475): its neighbour 1.05 is.
        assert_eq!(level_of(Criterion::TorqueResponse, 1.0), None);
        assert_eq!(level_of(Criterion::TorqueResponse, 1.05), Some(true));
        assert_eq!(level_of(Criterion::Delay, 0.0), Some(true));
        let model = &par.criteria[0];
        for l in &model.levels {
            let nominal = match l.level.param.map(|p| p.range()) {
                Some(FACTOR_RANGE) => 1.0,
                _ => 0.0,
            };
            if l.level.value == nominal {
                assert!(l.passed, "{:?}", l.level);
            }
        }
        // Different seeds give different perturbation draws (the harness is not seed-blind).
        let a = random_perturbation(
            &mut ChaCha8Rng::seed_from_u64(run_seed(1, Criterion::Perturbation, 0)),
            RUN_TIME,
        );
        let b = random_perturbation(
            &mut ChaCha8Rng::seed_from_u64(run_seed(2, Criterion::Perturbation, 0)),
            RUN_TIME,
        );
        assert_ne!(a, b);
    }
}
