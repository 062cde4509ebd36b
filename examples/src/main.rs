//! `pendulum-mpc`: swing-up, competition, timing, line-protocol server and robustness benchmark for
//! RealAIGym's acrobot and pendubot.

use clap::{Args, Parser, Subcommand, ValueEnum};
use examples::bench::{Stats, TimedController, TimingReport};
use examples::competition::{self, RunResult};
use examples::controller::{
    ControllerFactory, ControllerKind, ControllerSpec, SolverChoice, StandardFactory,
};
use examples::model::{Robot, State};
use examples::mpc_glue::Preset;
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
    },
    /// The AI Olympics competition protocol: 60 s, 15 resets, score = uptime / 60.
    Compete {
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
    },
    /// Serve the controller on stdin/stdout: `t q1 q2 dq1 dq2` -> `u1 u2`; `reset`; EOF ends.
    Serve,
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
    let v: Vec<u64> = if let Some((a, b)) = s.split_once("..=") {
        (num(a)?..=num(b)?).collect()
    } else if let Some((a, b)) = s.split_once("..") {
        (num(a)?..num(b)?).collect()
    } else {
        s.split(',').map(num).collect::<Result<_, _>>()?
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

fn parse_duration(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if !(v.is_finite() && v > 0.0) {
        return Err(format!("must be a positive number of seconds, got {s}"));
    }
    Ok(v)
}

struct Ctx {
    common: Common,
    config_toml: Option<String>,
    factory: StandardFactory,
}

impl Ctx {
    fn spec(&self, robot: Robot) -> ControllerSpec {
        ControllerSpec {
            kind: self.common.controller,
            robot,
            solver: self.common.solver,
            preset: self.common.preset,
            config_toml: self.config_toml.clone(),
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

fn controller_note(kind: ControllerKind) -> &'static str {
    match kind {
        ControllerKind::Pd => " [pd: fully actuated test controller, breaks the competition rules]",
        _ => "",
    }
}

fn write_csv(path: &Path, run: &RunResult) -> Result<(), String> {
    let f = std::fs::File::create(path)
        .map_err(|e| format!("cannot create {}: {e}", path.display()))?;
    run.trajectory
        .write_csv(std::io::BufWriter::new(f))
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

fn save_run(dir: &Path, stem: &str, run: &RunResult, title: &str) -> Result<(), String> {
    write_csv(&dir.join(format!("{stem}.csv")), run)?;
    plots::plot_run(&dir.join(format!("{stem}.png")), run, title)
}

fn cmd_swingup(ctx: &Ctx, x0: Option<State>, t_final: f64) -> Result<Value, String> {
    let x0 = x0.unwrap_or([0.0; 4]);
    let dir = ctx.out_dir()?;
    let mut out = vec![];
    for robot in ctx.common.robot.robots() {
        let mut c = ctx.factory.build(&ctx.spec(robot))?;
        let run = competition::swingup(c.as_mut(), robot, x0, t_final);
        let held = run.held_up_from();
        let last = run.trajectory.x.last().copied().unwrap_or(x0);
        println!(
            "{robot}: swing-up from {x0:?} for {t_final} s with {}{}: uptime {:.3} s, {}",
            c.settings(),
            controller_note(ctx.common.controller),
            run.uptime_s,
            match held {
                Some(t) => format!("held above 0.45 m from t = {t:.3} s"),
                None => "not held up at the end".into(),
            }
        );
        if let Some(d) = dir {
            let title = format!("{robot} swing-up - controller: {}", c.settings());
            save_run(d, &format!("{robot}_swingup"), &run, &title)?;
        }
        out.push(json!({
            "robot": robot.name(), "t_final": t_final, "uptime_s": run.uptime_s,
            "held_from_s": held, "final_state": last,
            "max_passive_torque": run.max_passive_torque,
        }));
    }
    Ok(single_or_both(out))
}

fn cmd_compete(ctx: &Ctx, seeds: &[u64]) -> Result<Value, String> {
    let dir = ctx.out_dir()?;
    let mut out = vec![];
    for robot in ctx.common.robot.robots() {
        let comp = Competition::run(&ctx.factory, &ctx.spec(robot), seeds)?;
        let (settings, runs) = (&comp.settings, &comp.runs);
        let (score, uptime) = (comp.mean_score(), comp.mean_uptime());
        for (seed, r) in seeds.iter().zip(runs) {
            println!(
                "{robot} seed {seed}: score {:.4} (uptime {:.3} s, {} swing-ups)",
                r.score, r.uptime_s, r.swingups
            );
        }
        println!(
            "{robot}: mean score {score:.4} over {} seed(s), mean uptime {uptime:.3} s - {settings}{}",
            seeds.len(),
            controller_note(ctx.common.controller)
        );
        if let Some(d) = dir {
            for (seed, r) in seeds.iter().zip(runs) {
                let title = format!(
                    "{robot}, competition seed {seed}: score {:.3} ({:.1} s up, {} swing-ups) - {settings}",
                    r.score, r.uptime_s, r.swingups
                );
                save_run(d, &format!("{robot}_compete_seed{seed}"), r, &title)?;
            }
            let r = &runs[0];
            let title = format!(
                "{robot} under the competition's resets (shaded), seed {}: score {:.3} - {settings}",
                seeds[0], r.score
            );
            plots::plot_disturbed(&d.join(format!("{robot}_disturbed.png")), r, &title)?;
        }
        out.push(comp.to_json());
    }
    if let Some(d) = dir {
        println!("wrote CSV and PNG files to {}", d.display());
    }
    Ok(single_or_both(out))
}

fn stats_json(s: Option<Stats>) -> Value {
    s.map_or(
        Value::Null,
        |s| json!({"median": s.median, "p99": s.p99, "max": s.max}),
    )
}

fn fmt_stats(s: Option<Stats>) -> String {
    s.map_or("-".into(), |s| {
        format!(
            "median {:9.2}  p99 {:9.2}  max {:9.2}",
            s.median, s.p99, s.max
        )
    })
}

fn cmd_bench(ctx: &Ctx, seed: u64) -> Result<Value, String> {
    let dir = ctx.out_dir()?;
    let mut out = vec![];
    for robot in ctx.common.robot.robots() {
        let mut inner = ctx.factory.build(&ctx.spec(robot))?;
        let settings = inner.settings();
        let mut timed = TimedController::new(inner.as_mut());
        let run = competition::compete(&mut timed, robot, seed);
        let rep = TimingReport::from_samples(&timed.samples);
        println!(
            "{robot} bench (seed {seed}, {settings}): score {:.4}, {} steps, {} solves, timing from the {}",
            run.score,
            rep.steps,
            rep.solves,
            match rep.source {
                examples::bench::TimingSource::Host => "host clock",
                examples::bench::TimingSource::Controller => "controller",
            }
        );
        println!("  preparation [us]  {}", fmt_stats(rep.prep_us));
        println!("  feedback    [us]  {}", fmt_stats(rep.feedback_us));
        println!("  whole solve [us]  {}", fmt_stats(rep.solve_us));
        println!(
            "  QP iterations (median) {}   failures {}",
            rep.qp_iter_median.map_or("-".into(), |v| v.to_string()),
            rep.failures
        );
        if let Some(d) = dir {
            let p = d.join(format!("{robot}_bench_steps.csv"));
            let mut text = String::from("step,control_us,after_output_us,prepare_us,feedback_us,solve_us,qp_iterations,outcome\n");
            for (k, s) in timed.samples.iter().enumerate() {
                let r = s.reported.unwrap_or_default();
                let o = |v: Option<f64>| v.map_or(String::new(), |v| v.to_string());
                text.push_str(&format!(
                    "{k},{},{},{},{},{},{},{}\n",
                    s.control_us,
                    s.after_output_us,
                    o(r.prepare_us),
                    o(r.feedback_us),
                    o(r.solve_us),
                    r.qp_iterations.map_or(String::new(), |v| v.to_string()),
                    r.outcome
                        .map_or(String::new(), |v| format!("{v:?}").to_lowercase())
                ));
            }
            std::fs::write(&p, text).map_err(|e| format!("cannot write {}: {e}", p.display()))?;
        }
        out.push(json!({
            "robot": robot.name(), "solver": examples::mpc_glue::solver_used(robot, ctx.common.preset, ctx.common.solver).name(), "controller": settings,
            "seed": seed, "score": run.score, "timing_source": rep.source,
            "steps": rep.steps, "solves": rep.solves,
            "prep_us": stats_json(rep.prep_us), "feedback_us": stats_json(rep.feedback_us),
            "solve_us": stats_json(rep.solve_us), "qp_iter_median": rep.qp_iter_median,
            "failures": rep.failures,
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
        println!(
            "{} robustness ({}{}){}:",
            r.robot,
            r.controller,
            if quick { ", quick grid" } else { "" },
            controller_note(ctx.common.controller)
        );
        for c in &r.criteria {
            let passed = c.levels.iter().filter(|l| l.passed).count();
            println!(
                "  {:16} {:6.1} %   ({passed}/{} levels passed)",
                c.criterion.name(),
                100.0 * c.score,
                c.levels.len()
            );
        }
        println!("  {:16} {:6.1} %", "overall", 100.0 * r.overall);
    }
    if let Some(d) = dir {
        let w = |name: &str, f: &dyn Fn(&mut Vec<u8>) -> std::io::Result<()>| {
            let mut buf = vec![];
            f(&mut buf).map_err(|e| e.to_string())?;
            let p = d.join(name);
            std::fs::write(&p, buf).map_err(|e| format!("cannot write {}: {e}", p.display()))
        };
        w("robustness_levels.csv", &|b| {
            robustness::write_levels_csv(b, &results)
        })?;
        w("robustness_scores.csv", &|b| {
            robustness::write_scores_csv(b, &results)
        })?;
        let who = robots
            .iter()
            .map(|r| r.name())
            .collect::<Vec<_>>()
            .join(" vs ");
        let settings = &results[0].controller;
        let title = format!(
            "Robustness ({who}){} - {settings}",
            if quick { ", quick grid" } else { "" }
        );
        plots::plot_robustness_bars(&d.join("robustness.png"), &results, &title)?;
        for c in &criteria {
            let title = format!("{}: success over levels ({who}) - {settings}", c.title());
            plots::plot_criterion_levels(
                &d.join(format!("robustness_{}.png", c.name())),
                *c,
                &results,
                &title,
            )?;
        }
        println!("wrote CSV and PNG files to {}", d.display());
    }
    let objs: Vec<Value> = results
        .iter()
        .map(|r| report::robustness_json(r, seed, quick))
        .collect();
    Ok(single_or_both(objs))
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
            .map(|r| factory.default_config(common.controller, *r, common.preset))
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
    let ctx = Ctx {
        common,
        config_toml,
        factory,
    };
    // Build once up front so that a bad config or an unavailable controller fails before any work.
    for robot in ctx.common.robot.robots() {
        ctx.factory.build(&ctx.spec(robot))?;
    }
    let json = match command {
        Command::Swingup { x0, t_final } => cmd_swingup(&ctx, x0, t_final)?,
        Command::Compete { seed, seeds } => {
            let seeds = seeds.map_or(vec![seed], |s| s.0);
            cmd_compete(&ctx, &seeds)?
        }
        Command::Bench { seed } => cmd_bench(&ctx, seed)?,
        Command::Serve => cmd_serve(&ctx)?,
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
    }
}
