//! `pendulum-mpc`: swing-up, competition, timing, line-protocol server and robustness benchmark for
//! RealAIGym's acrobot and pendubot.

use clap::{Args, Parser, Subcommand, ValueEnum};
use examples::bench::{Stats, TimedController, TimingReport};
use examples::bound;
use examples::competition::{self, RunResult, Stage};
use examples::controller::{
    BudgetClock, ControllerFactory, ControllerKind, ControllerSpec, SolverChoice, StandardFactory,
};
use examples::model::{Robot, State};
use examples::mpc_glue::{EstimatorChoice, Preset};
use examples::output;
use examples::plots;
use examples::report::{self, single_or_both, Competition};
use examples::robustness::{self, Criterion, RobustnessOptions, RobustnessResult};
use examples::serve;
use serde_json::{json, Value};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The controller used when `--controller` is not given.
const DEFAULT_CONTROLLER: ControllerKind = ControllerKind::Mpc;
/// Output folder of the main job (no subcommand).
const DEFAULT_OUT: &str = "out";
/// Default length of a swing-up run (s).
const DEFAULT_SWINGUP_T: f64 = 10.0;
/// Longest swing-up run (s): an hour, 1.8 M simulator steps, whose trajectory is kept whole.
const MAX_T_FINAL: f64 = 3600.0;
/// Most seeds of one `--seeds` list: each is a 60 s competition run.
const MAX_SEEDS: usize = 10_000;

#[derive(Parser, Debug)]
#[command(
    name = "pendulum-mpc",
    version,
    about = "NMPC for RealAIGym's double pendulum: swing-up, AI Olympics competition, timing, \
             line-protocol server, robustness benchmark",
    long_about = "NMPC for RealAIGym's double pendulum (acrobot / pendubot).\n\n\
                  Without a subcommand it runs the main job: `compete` for both robots with the \
                  default seed, printing the scores and writing the plots to out/."
)]
struct Cli {
    #[command(flatten)]
    common: Common,
    #[command(subcommand)]
    command: Option<Command>,
}

/// Which robot(s).
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum RobotSel {
    /// Only the elbow is actuated.
    Acrobot,
    /// Only the shoulder is actuated.
    Pendubot,
    /// Both robots, one after the other.
    Both,
}

impl RobotSel {
    fn robots(self) -> Vec<Robot> {
        match self {
            RobotSel::Acrobot => vec![Robot::Acrobot],
            RobotSel::Pendubot => vec![Robot::Pendubot],
            RobotSel::Both => Robot::ALL.to_vec(),
        }
    }
}

#[derive(Args, Debug)]
struct Common {
    /// Robot to control.
    #[arg(long, global = true, value_enum, default_value_t = RobotSel::Both)]
    robot: RobotSel,
    /// Controller: the MPC, or a test controller (pd is fully actuated and breaks the rules).
    #[arg(long, global = true, value_enum, default_value_t = DEFAULT_CONTROLLER)]
    controller: ControllerKind,
    /// NLP solver of the MPC controller [default: the preset's: SQP for the acrobot, SQP-RTI
    /// for the pendubot with the tuned preset; SQP-RTI with the seed's].
    #[arg(long, global = true, value_enum)]
    solver: Option<SolverChoice>,
    /// MPC option set the `--config` file is laid over: our tuning, or the seed's submission.
    #[arg(long, global = true, value_enum, default_value_t = Preset::Tuned)]
    preset: Preset,
    /// TOML file with the controller options (see --print-config).
    #[arg(long, global = true, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print the controller's default options as a TOML file and exit.
    #[arg(long, global = true)]
    print_config: bool,
    /// Write the trajectory CSV and PNG figures into this folder.
    #[arg(long, global = true, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Print a single JSON object as the last line of stdout.
    #[arg(long, global = true)]
    json: bool,
    /// How the MPC counts its time budget (`max_solve_time`): modelled work, deterministic
    /// whatever the machine's load, or the wall clock [default: modelled for swingup, compete
    /// and robustness; wall for bench and serve].
    #[arg(long, global = true, value_enum)]
    clock: Option<BudgetClock>,
    /// State estimator of the MPC controller, over the preset and --config (the options
    /// `estimator` and `disturbance_estimation`) [default: the preset's].
    #[arg(long, global = true, value_enum)]
    estimator: Option<EstimatorChoice>,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// One run from hanging down (or --x0) without resets.
    Swingup {
        /// Initial state `q1,q2,dq1,dq2` [rad, rad/s].
        #[arg(long, value_parser = parse_x0, allow_hyphen_values = true, value_name = "Q1,Q2,DQ1,DQ2")]
        x0: Option<State>,
        /// Length of the run (s).
        #[arg(long, default_value_t = DEFAULT_SWINGUP_T, value_parser = parse_duration, allow_hyphen_values = true)]
        t_final: f64,
        /// Whose plant and limits: the simulation stage's (model 1.1) or the real system's
        /// (model 1.0, limit checks that start a reset, safety limits that end the run).
        #[arg(long, value_enum, default_value_t = Stage::Sim)]
        stage: Stage,
    },
    /// The AI Olympics competition protocol: 60 s, 15 resets (sim) or 10 resets and limit checks
    /// (hardware), score = uptime / 60.
    Compete {
        /// The competition stage: simulation (model 1.1, 15 resets of 0.2 s) or real system
        /// (model 1.0, 10 resets of 1 s, limit checks, safety stops).
        #[arg(long, value_enum, default_value_t = Stage::Sim)]
        stage: Stage,
        /// Seed of the reset schedule.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Several seeds for a mean, as `A..B` (B excluded), `A..=B` or `A,B,C`; overrides --seed.
        #[arg(long, value_parser = parse_seeds)]
        seeds: Option<SeedList>,
    },
    /// A closed-loop competition run reporting the solve-time distribution.
    Bench {
        /// Seed of the reset schedule.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The competition stage the run follows.
        #[arg(long, value_enum, default_value_t = Stage::Sim)]
        stage: Stage,
        /// After the run, time this many calls on fuzzed measurements (any finite state, huge
        /// values, jumps in time).
        #[arg(long, default_value_t = 0)]
        fuzz: usize,
    },
    /// Serve the controller on stdin/stdout: `t q1 q2 dq1 dq2` -> `u1 u2`; `reset`; EOF ends.
    Serve,
    /// The score no controller of the robot beats on a stage: from each reset's end, the
    /// fastest swing-up to the line an offline optimiser finds (exact plant, limits kept, no
    /// need to stay up), against the fully actuated PD's (`docs/protocols.md` §6).
    Bound {
        /// The competition stage.
        #[arg(long, value_enum, default_value_t = Stage::Hardware)]
        stage: Stage,
        /// Seed of the reset schedule.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Several seeds for a mean, as `A..B` (B excluded), `A..=B` or `A,B,C`; overrides --seed.
        #[arg(long, value_parser = parse_seeds)]
        seeds: Option<SeedList>,
        /// A swing-up counts once the tip stays above the line this long (s); 0: once it
        /// touches the line (the bound proper).
        #[arg(long, default_value_t = 0.0, value_parser = parse_hold)]
        hold: f64,
    },
    /// RealAIGym's robustness benchmark (six criteria), in parallel.
    Robustness {
        /// Criteria to run (comma-separated); all six by default.
        #[arg(long, value_enum, value_delimiter = ',')]
        criteria: Vec<Criterion>,
        /// Seed of the noise and perturbation draws.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Reduced grid (5 levels per criterion, 10 perturbation runs), same rules.
        #[arg(long)]
        quick: bool,
        /// Let the plant accept 6 N m on both joints (breaks the rules: for testing the harness
        /// with the fully actuated pd controller).
        #[arg(long, hide = true)]
        fully_actuated_plant: bool,
    },
}

/// A list of seeds parsed from `--seeds`.
#[derive(Clone, Debug, PartialEq)]
struct SeedList(Vec<u64>);

fn parse_seeds(s: &str) -> Result<SeedList, String> {
    let num = |t: &str| -> Result<u64, String> {
        t.trim()
            .parse::<u64>()
            .map_err(|_| format!("`{t}` is not a non-negative integer seed"))
    };
    let too_many = || format!("`{s}` has more than {MAX_SEEDS} seeds");
    // Ranges are counted before they are collected.
    let range = |a: u64, b_excluded: Option<u64>| -> Result<Vec<u64>, String> {
        match b_excluded {
            Some(b) if b.saturating_sub(a) > MAX_SEEDS as u64 => Err(too_many()),
            Some(b) => Ok((a..b).collect()),
            // `a..=u64::MAX`: no exclusive end, so more than MAX_SEEDS unless a is near the end.
            None if u64::MAX - a >= MAX_SEEDS as u64 => Err(too_many()),
            None => Ok((a..=u64::MAX).collect()),
        }
    };
    let v: Vec<u64> = if let Some((a, b)) = s.split_once("..=") {
        let (a, b) = (num(a)?, num(b)?);
        range(a, b.checked_add(1))?
    } else if let Some((a, b)) = s.split_once("..") {
        range(num(a)?, Some(num(b)?))?
    } else {
        let v = s.split(',').map(num).collect::<Result<Vec<_>, _>>()?;
        if v.len() > MAX_SEEDS {
            return Err(too_many());
        }
        v
    };
    if v.is_empty() {
        return Err(format!("`{s}` is an empty seed range"));
    }
    Ok(SeedList(v))
}

fn parse_x0(s: &str) -> Result<State, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{t}` is not a number"))
        })
        .collect::<Result<_, _>>()?;
    if v.len() != 4 {
        return Err(format!(
            "expected 4 comma-separated numbers q1,q2,dq1,dq2, got {}",
            v.len()
        ));
    }
    if v.iter().any(|x| !x.is_finite()) {
        return Err("every component must be finite".into());
    }
    Ok([v[0], v[1], v[2], v[3]])
}

fn parse_hold(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if !(0.0..=bound::MAX_HOLD).contains(&v) {
        return Err(format!(
            "must be between 0 and {} s, got {s}",
            bound::MAX_HOLD
        ));
    }
    Ok(v)
}

fn parse_duration(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("must be a positive number of seconds, got {s}"));
    }
    if v > MAX_T_FINAL {
        return Err(format!("must be at most {MAX_T_FINAL} s, got {s}"));
    }
    Ok(v)
}

struct Ctx {
    common: Common,
    config_toml: Option<String>,
    factory: StandardFactory,
    clock: BudgetClock,
}

impl Ctx {
    fn spec(&self, robot: Robot) -> ControllerSpec {
        ControllerSpec {
            kind: self.common.controller,
            robot,
            solver: self.common.solver,
            preset: self.common.preset,
            config_toml: self.config_toml.clone(),
            clock: self.clock,
        }
    }
    fn out_dir(&self) -> Result<Option<&Path>, String> {
        match &self.common.out {
            None => Ok(None),
            Some(d) => {
                std::fs::create_dir_all(d)
                    .map_err(|e| format!("cannot create output folder {}: {e}", d.display()))?;
                Ok(Some(d.as_path()))
            }
        }
    }
}

/// Prints a line of the human-readable report: to standard output, or to standard error under
/// `--json`, so that standard output then holds the JSON document alone.
macro_rules! report {
    ($ctx:expr, $($arg:tt)*) => {
        if $ctx.common.json {
            eprintln!($($arg)*)
        } else {
            println!($($arg)*)
        }
    };
}

fn controller_note(kind: ControllerKind) -> &'static str {
    match kind {
        ControllerKind::Pd => " [pd: fully actuated test controller, breaks the competition rules]",
        _ => "",
    }
}

fn save_run(dir: &Path, stem: &str, run: &RunResult, title: &str) -> Result<(), String> {
    output::write_text(&dir.join(format!("{stem}.csv")), |w| {
        run.trajectory.write_csv(w)
    })?;
    output::write_file(&dir.join(format!("{stem}.png")), |p| {
        plots::plot_run(p, run, title)
    })
}

fn cmd_swingup(ctx: &Ctx, x0: Option<State>, t_final: f64, stage: Stage) -> Result<Value, String> {
    let x0 = x0.unwrap_or([0.0; 4]);
    let dir = ctx.out_dir()?;
    let mut out = vec![];
    for robot in ctx.common.robot.robots() {
        let mut c = ctx.factory.build(&ctx.spec(robot))?;
        let run = competition::swingup_stage(c.as_mut(), robot, stage, x0, t_final);
        let held = run.held_up_from();
        let last = run.trajectory.x.last().copied().unwrap_or(x0);
        report!(
            ctx,
            "{robot}: swing-up from {x0:?} for {t_final} s on the {} stage's plant with {}{}: uptime {:.3} s, {}{}",
            stage.name(),
            c.settings(),
            controller_note(ctx.common.controller),
            run.uptime_s,
            match held {
                Some(t) => format!("held above 0.45 m from t = {t:.3} s"),
                None if run.diverged() => "DIVERGED (non-finite state), not held up".into(),
                None => "not held up at the end".into(),
            },
            limits_note(&run)
        );
        if let Some(d) = dir {
            let title = format!("{robot} swing-up - controller: {}", c.settings());
            save_run(d, &format!("{robot}_swingup"), &run, &title)?;
        }
        out.push(json!({
            "robot": robot.name(), "stage": stage, "budget_clock": ctx.clock,
            "t_final": t_final, "uptime_s": run.uptime_s,
            "held_from_s": held, "diverged": run.diverged(), "final_state": last,
            "max_passive_torque": run.max_passive_torque,
            "violation_resets": run.violation_resets, "safety_stop": run.safety_stop,
        }));
    }
    Ok(single_or_both(out))
}

/// What the real-system stage's referee saw, for the one-line reports.
fn limits_note(run: &RunResult) -> String {
    if run.stage == Stage::Sim {
        return String::new();
    }
    let mut s = format!(
        ", {} limit-violation reset(s), max |q| {:.2} rad, max |dq| {:.1} rad/s while controlled",
        run.violation_resets, run.max_controlled[0], run.max_controlled[1]
    );
    if let Some(stop) = run.safety_stop {
        s.push_str(&format!(", SAFETY STOP at t = {:.3} s", stop.t));
    }
    s
}

fn cmd_compete(ctx: &Ctx, seeds: &[u64], stage: Stage) -> Result<Value, String> {
    let dir = ctx.out_dir()?;
    let mut out = vec![];
    for robot in ctx.common.robot.robots() {
        let spec = ctx.spec(robot);
        let settings = ctx.factory.build(&spec)?.settings();
        // Each run's files are written as it ends.
        let save = |seed: u64, r: &RunResult| match dir {
            None => Ok(()),
            Some(d) => {
                let title = format!(
                    "{robot}, {} stage, seed {seed}: score {:.3} ({:.1} s up, {} swing-ups) - {settings}",
                    stage.name(),
                    r.score,
                    r.uptime_s,
                    r.swingups
                );
                save_run(d, &format!("{robot}_compete_seed{seed}"), r, &title)
            }
        };
        let comp = Competition::run_with(&ctx.factory, &spec, stage, seeds, &save)?;
        let runs = &comp.runs;
        let (score, uptime) = (comp.mean_score(), comp.mean_uptime());
        for (seed, r) in seeds.iter().zip(runs) {
            report!(
                ctx,
                "{robot} seed {seed}: score {:.4} (uptime {:.3} s, {} swing-ups{}){}",
                r.score,
                r.uptime_s,
                r.swingups,
                limits_note(r),
                if r.diverged() {
                    ", DIVERGED (non-finite state)"
                } else {
                    ""
                }
            );
        }
        report!(
            ctx,
            "{robot}: mean score {score:.4} over {} seed(s) on the {} stage, mean uptime {uptime:.3} s - {settings}{}",
            seeds.len(),
            stage.name(),
            controller_note(ctx.common.controller)
        );
        if let Some(d) = dir {
            let r = &runs[0];
            let title = format!(
                "{robot} under the {} stage's resets (shaded), seed {}: score {:.3} - {settings}",
                stage.name(),
                seeds[0],
                r.score
            );
            output::write_file(&d.join(format!("{robot}_disturbed.png")), |p| {
                plots::plot_disturbed(p, r, &title)
            })?;
        }
        out.push(comp.to_json());
    }
    if let Some(d) = dir {
        report!(ctx, "wrote CSV and PNG files to {}", d.display());
    }
    Ok(single_or_both(out))
}

fn stats_json(s: Option<Stats>) -> Value {
    s.map_or(
        Value::Null,
        |s| json!({"median": s.median, "p99": s.p99, "p999": s.p999, "max": s.max}),
    )
}

fn fmt_stats(s: Option<Stats>) -> String {
    s.map_or("-".into(), |s| {
        format!(
            "median {:9.2}  p99 {:9.2}  p99.9 {:9.2}  max {:9.2}",
            s.median, s.p99, s.p999, s.max
        )
    })
}

fn cmd_bench(ctx: &Ctx, seed: u64, stage: Stage, fuzz: usize) -> Result<Value, String> {
    let dir = ctx.out_dir()?;
    let mut out = vec![];
    for robot in ctx.common.robot.robots() {
        let mut inner = ctx.factory.build(&ctx.spec(robot))?;
        let settings = inner.settings();
        let budget_us = inner
            .options()
            .and_then(|o| o.get("max_solve_time").and_then(toml::Value::as_float))
            .map(|s| s * 1e6);
        let mut timed = TimedController::new(inner.as_mut());
        let run = competition::compete_stage(&mut timed, robot, stage, seed);
        let rep = TimingReport::from_samples(&timed.samples, budget_us);
        report!(
            ctx,
            "{robot} bench ({} stage, seed {seed}, {settings}): score {:.4}, {} steps, {} solves, timing from the {}",
            stage.name(),
            run.score,
            rep.steps,
            rep.solves,
            match rep.source {
                examples::bench::TimingSource::Host => "host clock",
                examples::bench::TimingSource::Controller => "controller",
            }
        );
        report!(ctx, "  preparation [us]  {}", fmt_stats(rep.prep_us));
        report!(ctx, "  feedback    [us]  {}", fmt_stats(rep.feedback_us));
        report!(ctx, "  whole solve [us]  {}", fmt_stats(rep.solve_us));
        report!(ctx, "  control call [us] {}", fmt_stats(rep.call_us));
        report!(
            ctx,
            "  budget {} us ({} clock): {} call(s) over it on the wall clock, {} by the controller's own clock",
            budget_us.map_or("-".into(), |b| format!("{b:.0}")),
            ctx.clock.name(),
            rep.over_budget_wall,
            rep.over_budget_own
        );
        report!(
            ctx,
            "  QP iterations (median) {}   failures {}",
            rep.qp_iter_median.map_or("-".into(), |v| v.to_string()),
            rep.failures
        );
        let run_samples = timed.samples.len();
        let (fuzz_us, fuzz_non_finite) = examples::bench::fuzz_calls(&mut timed, fuzz, seed);
        let fuzz_stats = Stats::of(&fuzz_us);
        let fuzz_over = fuzz_us
            .iter()
            .filter(|t| budget_us.is_some_and(|b| **t > b))
            .count();
        if fuzz > 0 {
            report!(
                ctx,
                "  fuzzed calls [us] {} ({fuzz} calls, {fuzz_over} over the budget on the wall clock, {fuzz_non_finite} non-finite torques)",
                fmt_stats(fuzz_stats)
            );
        }
        if let Some(d) = dir {
            let p = d.join(format!("{robot}_bench_steps.csv"));
            let mut text = String::from("step,control_us,after_output_us,prepare_us,feedback_us,solve_us,qp_iterations,nlp_iterations,budget_used_us,outcome\n");
            for (k, s) in timed.samples[..run_samples].iter().enumerate() {
                let r = s.reported.unwrap_or_default();
                let o = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
                text.push_str(&format!(
                    "{k},{},{},{},{},{},{},{},{},{}\n",
                    s.control_us,
                    s.after_output_us,
                    o(r.prepare_us),
                    o(r.feedback_us),
                    o(r.solve_us),
                    r.qp_iterations.map_or(String::new(), |v| v.to_string()),
                    r.nlp_iterations.map_or(String::new(), |v| v.to_string()),
                    o(r.budget_used_us),
                    r.outcome
                        .map_or(String::new(), |v| format!("{v:?}").to_lowercase())
                ));
            }
            output::write_text(&p, |w| w.write_all(text.as_bytes()))?;
        }
        out.push(json!({
            "robot": robot.name(), "solver": examples::mpc_glue::solver_used(robot, ctx.common.preset, ctx.common.solver).name(), "controller": settings,
            "seed": seed, "stage": stage, "score": run.score, "timing_source": rep.source,
            "steps": rep.steps, "solves": rep.solves,
            "prep_us": stats_json(rep.prep_us), "feedback_us": stats_json(rep.feedback_us),
            "solve_us": stats_json(rep.solve_us), "call_us": stats_json(rep.call_us),
            "qp_iter_median": rep.qp_iter_median, "failures": rep.failures,
            "budget_us": budget_us, "budget_clock": ctx.clock,
            "over_budget_wall": rep.over_budget_wall, "over_budget_own": rep.over_budget_own,
            "fuzz_calls": fuzz, "fuzz_us": stats_json(fuzz_stats), "fuzz_over_budget_wall": fuzz_over,
            "fuzz_non_finite_torques": fuzz_non_finite,
        }));
    }
    Ok(single_or_both(out))
}

fn cmd_serve(ctx: &Ctx) -> Result<Value, String> {
    let robot = match ctx.common.robot {
        RobotSel::Acrobot => Robot::Acrobot,
        RobotSel::Pendubot => Robot::Pendubot,
        RobotSel::Both => {
            return Err("serve drives one robot: pass --robot acrobot or --robot pendubot".into())
        }
    };
    let mut c = ctx.factory.build(&ctx.spec(robot))?;
    let stdin = std::io::stdin();
    let stats = serve::serve(
        c.as_mut(),
        stdin.lock(),
        std::io::stdout().lock(),
        std::io::stderr(),
    )
    .map_err(|e| format!("serve: I/O error: {e}"))?;
    eprintln!(
        "serve: {} answered, {} malformed, {} resets",
        stats.answered, stats.malformed, stats.resets
    );
    Ok(Value::Null)
}

fn cmd_robustness(
    ctx: &Ctx,
    criteria: &[Criterion],
    seed: u64,
    quick: bool,
    fully_actuated_plant: bool,
) -> Result<Value, String> {
    let criteria: Vec<Criterion> = if criteria.is_empty() {
        Criterion::ALL.to_vec()
    } else {
        let mut v: Vec<Criterion> = vec![];
        for c in criteria {
            if !v.contains(c) {
                v.push(*c);
            }
        }
        v
    };
    let dir = ctx.out_dir()?;
    let robots = ctx.common.robot.robots();
    let show_bar = std::io::stdout().is_terminal() && !ctx.common.json;
    let total = robustness::total_runs(&criteria, quick) * robots.len();
    let bar = if show_bar {
        let b = indicatif::ProgressBar::new(total as u64);
        if let Ok(style) =
            indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} runs, ETA {eta}")
        {
            b.set_style(style.progress_chars("=> "));
        }
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let opts = RobustnessOptions {
        seed,
        quick,
        torque_limit: fully_actuated_plant.then_some([examples::model::TORQUE_LIMIT; 2]),
        ..RobustnessOptions::default()
    };
    let mut results: Vec<RobustnessResult> = vec![];
    for robot in &robots {
        bar.set_message(robot.name());
        let r =
            robustness::run_robustness(&ctx.factory, &ctx.spec(*robot), &criteria, &opts, &|| {
                bar.inc(1)
            })?;
        results.push(r);
    }
    bar.finish_and_clear();
    for r in &results {
        report!(
            ctx,
            "{} robustness ({}{}){}:",
            r.robot,
            r.controller,
            if quick { ", quick grid" } else { "" },
            controller_note(ctx.common.controller)
        );
        for c in &r.criteria {
            let passed = c.levels.iter().filter(|l| l.passed).count();
            report!(
                ctx,
                "  {:16} {:6.1} %   ({passed}/{} levels passed)",
                c.criterion.name(),
                100.0 * c.score,
                c.levels.len()
            );
        }
        report!(ctx, "  {:16} {:6.1} %", "overall", 100.0 * r.overall);
    }
    if let Some(d) = dir {
        output::write_text(&d.join("robustness_levels.csv"), |w| {
            robustness::write_levels_csv(w, &results)
        })?;
        output::write_text(&d.join("robustness_scores.csv"), |w| {
            robustness::write_scores_csv(w, &results)
        })?;
        let who = robots
            .iter()
            .map(|r| r.name())
            .collect::<Vec<_>>()
            .join(" vs ");
        // The figures name each robot's settings under the title.
        let title = format!(
            "Robustness ({who}){}",
            if quick { ", quick grid" } else { "" }
        );
        output::write_file(&d.join("robustness.png"), |p| {
            plots::plot_robustness_bars(p, &results, &title)
        })?;
        for c in &criteria {
            let title = format!("{}: success over levels ({who})", c.title());
            output::write_file(&d.join(format!("robustness_{}.png", c.name())), |p| {
                plots::plot_criterion_levels(p, *c, &results, &title)
            })?;
        }
        report!(ctx, "wrote CSV and PNG files to {}", d.display());
    }
    let objs: Vec<Value> = results
        .iter()
        .map(|r| report::robustness_json(r, seed, quick, ctx.clock))
        .collect();
    Ok(single_or_both(objs))
}

fn cmd_bound(ctx: &Ctx, seeds: &[u64], stage: Stage, hold: f64) -> Result<Value, String> {
    let mut out = vec![];
    for robot in ctx.common.robot.robots() {
        let spec = ctx.spec(robot);
        let settings = ctx.factory.build(&spec)?.settings();
        let make = || ctx.factory.build(&spec);
        let bounds = seeds
            .iter()
            .map(|&seed| bound::seed_bound(robot, stage, seed, hold, &make))
            .collect::<Result<Vec<_>, _>>()?;
        for b in &bounds {
            let times = |f: fn(&bound::SwingUp) -> Option<f64>| {
                b.swingups
                    .iter()
                    .map(|s| f(s).map_or("-".into(), |t| format!("{t:.2}")))
                    .collect::<Vec<_>>()
                    .join(" ")
            };
            report!(
                ctx,
                "{robot} seed {}: bound {:.4} (uptime {:.3} s), the controller's swing-ups {:.4}, the fully actuated PD {:.4}; to the line, s: {} (controller: {}; PD: {})",
                b.seed,
                b.score,
                b.uptime_s,
                b.controller_score,
                b.pd_score,
                times(|s| s.to_line),
                times(|s| s.controller_to_line),
                times(|s| s.pd_to_line)
            );
        }
        let n = bounds.len() as f64;
        let mean = bounds.iter().map(|b| b.score).sum::<f64>() / n;
        let pd = bounds.iter().map(|b| b.pd_score).sum::<f64>() / n;
        let ours = bounds.iter().map(|b| b.controller_score).sum::<f64>() / n;
        report!(
            ctx,
            "{robot}: mean bound {mean:.4} over {} seed(s) on the {} stage{} (the controller's swing-ups {ours:.4}, the fully actuated PD {pd:.4}) - {settings}",
            seeds.len(),
            stage.name(),
            if hold > 0.0 { format!(", swing-ups held {hold} s") } else { String::new() }
        );
        out.push(json!({
            "robot": robot,
            "stage": stage,
            "seeds": seeds,
            "hold": hold,
            "score": mean,
            "controller_score": ours,
            "pd_score": pd,
            "controller": settings,
            "bounds": bounds,
        }));
    }
    Ok(single_or_both(out))
}

fn run(cli: Cli) -> Result<(), String> {
    let mut common = cli.common;
    let command = match cli.command {
        Some(c) => c,
        None => {
            if common.out.is_none() {
                common.out = Some(PathBuf::from(DEFAULT_OUT));
            }
            Command::Compete {
                stage: Stage::Sim,
                seed: 0,
                seeds: None,
            }
        }
    };
    let factory = StandardFactory;
    if common.print_config {
        let texts: Vec<String> = common
            .robot
            .robots()
            .iter()
            .map(|r| factory.default_config(common.controller, *r, common.preset, common.solver))
            .collect::<Result<_, _>>()?;
        if texts.windows(2).any(|w| w[0] != w[1]) {
            return Err(
                "the defaults differ per robot: pass --robot acrobot or --robot pendubot with --print-config"
                    .into(),
            );
        }
        print!("{}", texts[0]);
        return Ok(());
    }
    let config_toml = match &common.config {
        None => None,
        Some(p) => Some(
            std::fs::read_to_string(p)
                .map_err(|e| format!("cannot read config file {}: {e}", p.display()))?,
        ),
    };
    let config_toml = match common.estimator {
        None => config_toml,
        Some(_) if common.controller != ControllerKind::Mpc => {
            return Err("--estimator applies to the MPC controller only".into())
        }
        Some(choice) => Some(choice.apply(config_toml.as_deref())?),
    };
    let clock = common.clock.unwrap_or(match command {
        Command::Bench { .. } | Command::Serve => BudgetClock::Wall,
        _ => BudgetClock::Modelled,
    });
    let ctx = Ctx {
        common,
        config_toml,
        factory,
        clock,
    };
    // Build once up front so that a bad config or an unavailable controller fails before any work.
    for robot in ctx.common.robot.robots() {
        if let Some(warning) = ctx.factory.build(&ctx.spec(robot))?.rule_warning() {
            eprintln!("warning: {robot}: {warning}");
        }
    }
    let json = match command {
        Command::Swingup { x0, t_final, stage } => cmd_swingup(&ctx, x0, t_final, stage)?,
        Command::Compete { stage, seed, seeds } => {
            let seeds = seeds.map_or(vec![seed], |s| s.0);
            cmd_compete(&ctx, &seeds, stage)?
        }
        Command::Bench { seed, stage, fuzz } => cmd_bench(&ctx, seed, stage, fuzz)?,
        Command::Serve => cmd_serve(&ctx)?,
        Command::Bound {
            stage,
            seed,
            seeds,
            hold,
        } => {
            let seeds = seeds.map_or(vec![seed], |s| s.0);
            cmd_bound(&ctx, &seeds, stage, hold)?
        }
        Command::Robustness {
            criteria,
            seed,
            quick,
            fully_actuated_plant,
        } => cmd_robustness(&ctx, &criteria, seed, quick, fully_actuated_plant)?,
    };
    if ctx.common.json && !json.is_null() {
        println!("{json}");
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_definition_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn argument_parsers() {
        assert_eq!(parse_seeds("0..3").unwrap().0, vec![0, 1, 2]);
        assert_eq!(parse_seeds("2..=3").unwrap().0, vec![2, 3]);
        assert_eq!(parse_seeds("5,1").unwrap().0, vec![5, 1]);
        assert!(parse_seeds("3..3").is_err());
        assert!(parse_seeds("a..3").unwrap_err().contains("`a`"));
        assert_eq!(parse_x0("-1, 0,0.5,2").unwrap(), [-1.0, 0.0, 0.5, 2.0]);
        assert!(parse_x0("1,2,3").is_err());
        assert!(parse_x0("1,2,3,inf").is_err());
        assert!(parse_duration("0").is_err());
        assert_eq!(parse_duration("2.5").unwrap(), 2.5);
        assert_eq!(parse_duration("3600").unwrap(), MAX_T_FINAL);
        assert!(parse_duration("3600.1")
            .unwrap_err()
            .contains("at most 3600 s"));
        assert!(parse_duration("1e300").unwrap_err().contains("at most"));
    }

    #[test]
    fn seed_lists_are_bounded_before_they_are_collected() {
        for s in [
            "0..=18446744073709551615",
            "0..10000000000",
            "0..10001",
            "0..=10000",
            "18446744073709541614..=18446744073709551615",
        ] {
            let e = parse_seeds(s).unwrap_err();
            assert!(e.contains("more than 10000 seeds"), "{s}: {e}");
        }
        assert_eq!(parse_seeds("0..10000").unwrap().0.len(), MAX_SEEDS);
        assert_eq!(parse_seeds("5..=5").unwrap().0, vec![5]);
        let last = "18446744073709551615..=18446744073709551615";
        assert_eq!(parse_seeds(last).unwrap().0, vec![u64::MAX]);
        let near_end = "18446744073709551606..=18446744073709551615";
        assert_eq!(parse_seeds(near_end).unwrap().0.len(), 10);
        let list = vec!["1"; MAX_SEEDS + 1].join(",");
        assert!(parse_seeds(&list).unwrap_err().contains("more than"));
        assert!(parse_seeds("9..=3").is_err());
    }
}
