//! End-to-end checks of the `pendulum-mpc` binary: exit codes, error messages, `--json`, `serve`.

use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_pendulum-mpc"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Standard output under `--json` is the JSON document alone (the report goes to standard error).
fn stdout_json(o: &Output) -> serde_json::Value {
    let out = stdout(o);
    serde_json::from_str(&out)
        .unwrap_or_else(|e| panic!("standard output is not one JSON document ({e}): {out}"))
}

#[test]
fn help_on_every_subcommand() {
    for sub in [
        "swingup",
        "compete",
        "bench",
        "serve",
        "robustness",
        "bound",
    ] {
        let o = run(&[sub, "--help"]);
        assert!(o.status.success(), "{sub}");
        assert!(stdout(&o).contains("--robot"), "{sub}: {}", stdout(&o));
    }
    assert!(stdout(&run(&["--help"])).contains("robustness"));
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let cases: [(&[&str], &str); 10] = [
        (&["swingup", "--x0", "1,2,3"], "4 comma-separated"),
        (&["swingup", "--t-final", "-1"], "positive"),
        (&["swingup", "--t-final", "1e300"], "at most 3600 s"),
        (
            &["compete", "--seeds", "0..=18446744073709551615"],
            "more than 10000 seeds",
        ),
        (
            &["compete", "--seeds", "0..10000000000"],
            "more than 10000 seeds",
        ),
        (
            &["compete", "--seeds", "0..1000000"],
            "more than 10000 seeds",
        ),
        (&["compete", "--seeds", "5..2"], "empty seed range"),
        (&["compete", "--robot", "cartpole"], "cartpole"),
        (
            &["compete", "--config", "/nonexistent/x.toml"],
            "cannot read config file",
        ),
        (&["compete", "--preset", "fastest"], "fastest"),
    ];
    for (args, msg) in cases {
        let o = run(args);
        assert!(!o.status.success(), "{args:?}");
        assert!(stderr(&o).contains(msg), "{args:?}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{args:?}");
    }
    let dir = std::env::temp_dir().join(format!("pmpc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mpc_cfg = dir.join("bad_mpc.toml");
    std::fs::write(&mpc_cfg, "prediction_horizon = -0.5\n").unwrap();
    let o = run(&[
        "compete",
        "--robot",
        "pendubot",
        "--config",
        mpc_cfg.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("prediction_horizon"), "{}", stderr(&o));
    let cfg = dir.join("bad.toml");
    std::fs::write(
        &cfg,
        "kp = [1.0, 2.0]\nkd = [0.1, 0.2]\ntorque_limit = -5.0\n",
    )
    .unwrap();
    let o = run(&[
        "compete",
        "--controller",
        "pd",
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("torque_limit"), "{}", stderr(&o));
    let o = run(&["serve"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--robot"));
}

/// A fresh, empty folder for one test's files.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("pmpc-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `args` with the MPC config `toml` for the pendubot (a 10 ms swing-up).
fn with_mpc_config(name: &str, toml: &str) -> Output {
    let cfg = scratch(name).join("mpc.toml");
    std::fs::write(&cfg, toml).unwrap();
    run(&[
        "swingup",
        "--robot",
        "pendubot",
        "--t-final",
        "0.01",
        "--config",
        cfg.to_str().unwrap(),
    ])
}

#[test]
fn configs_that_break_the_rules_are_rejected_naming_the_option() {
    let cases: [(&str, &[&str]); 7] = [
        ("actuation = \"elbow\"\n", &["actuation", "pendubot"]),
        ("torque_limit = 100.0\n", &["torque_limit", "motor"]),
        (
            "friction_compensation = true\nfriction_compensation_on_inactive_joint = 1e300\n",
            &["friction_compensation_on_inactive_joint", "0.5"],
        ),
        ("max_solve_time = 0.0\n", &["max_solve_time", "(0, 10]"]),
        ("mpc_cycle_dt = 1e300\n", &["mpc_cycle_dt", "[0, 1]"]),
        (
            "prediction_horizon = 1e-300\n",
            &["prediction_horizon", "1e-300"],
        ),
        (
            "q = [1e300, 1.0, 1.0, 1.0]\n",
            &["`q`", "= 1e300", "[0, 1e12]"],
        ),
    ];
    for (i, (toml, words)) in cases.iter().enumerate() {
        let o = with_mpc_config(&format!("rules{i}"), toml);
        assert!(!o.status.success(), "{toml}");
        let err = stderr(&o);
        for w in words.iter() {
            assert!(err.contains(w), "{toml}: {err}");
        }
        assert!(!err.contains("panicked"), "{toml}: {err}");
    }
}

#[test]
fn friction_compensation_warns_and_a_tiny_budget_is_a_budget() {
    let o = with_mpc_config("friction", "friction_compensation = true\n");
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("warning: pendubot: friction compensation is on"),
        "{err}"
    );
    let o = with_mpc_config("budget", "max_solve_time = 1e-9\n");
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!stderr(&o).contains("warning"), "{}", stderr(&o));
}

/// Runs `cmd` to the end, failing the test if it takes longer than `limit`.
fn output_within(mut cmd: Command, limit: Duration) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            child.kill().unwrap();
            panic!("{cmd:?} took longer than {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn a_diverged_swingup_is_reported_and_plotted_without_hanging() {
    let dir = scratch("diverged");
    let mut cmd = bin();
    cmd.args([
        "swingup",
        "--robot",
        "pendubot",
        "--x0=-1e308,1e308,-1e308,1e308",
        "--t-final",
        "0.1",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    let o = output_within(cmd, Duration::from_secs(120));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("DIVERGED"), "{}", stderr(&o));
    let j = stdout_json(&o);
    assert_eq!(j["diverged"], true);
    assert!(j["held_from_s"].is_null(), "{j}");
    assert!(dir.join("pendubot_swingup.png").exists());
}

#[test]
fn output_that_cannot_be_written_fails_without_partial_files() {
    let dir = scratch("unwritable");
    let file = dir.join("regular");
    std::fs::write(&file, "").unwrap();
    let o = run(&[
        "swingup",
        "--controller",
        "zero",
        "--robot",
        "acrobot",
        "--t-final",
        "0.1",
        "--out",
        file.join("sub").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("cannot create output folder"),
        "{}",
        stderr(&o)
    );
    // A plot that fails (a font file that is not a font) leaves no partial PNG behind.
    let out = dir.join("out");
    let o = bin()
        .env("PENDULUM_MPC_FONT", &file)
        .args([
            "swingup",
            "--controller",
            "zero",
            "--robot",
            "acrobot",
            "--t-final",
            "0.1",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("not a valid TrueType font"),
        "{}",
        stderr(&o)
    );
    let names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, ["acrobot_swingup.csv"]);
    let csv = std::fs::read_to_string(out.join("acrobot_swingup.csv")).unwrap();
    assert_eq!(csv.lines().count(), 51);
}

#[test]
fn print_config_round_trips() {
    let o = run(&["--controller", "pd", "--print-config"]);
    assert!(o.status.success());
    let dir = std::env::temp_dir().join(format!("pmpc-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("pd.toml");
    std::fs::write(&cfg, &o.stdout).unwrap();
    let o = run(&[
        "swingup",
        "--controller",
        "pd",
        "--robot",
        "pendubot",
        "--t-final",
        "0.5",
        "--config",
        cfg.to_str().unwrap(),
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(stdout_json(&o)["robot"], "pendubot");
}

#[test]
fn compete_json_over_seeds() {
    let dir = std::env::temp_dir().join(format!("pmpc-compete-{}", std::process::id()));
    let o = run(&[
        "compete",
        "--robot",
        "pendubot",
        "--controller",
        "pd",
        "--seeds",
        "0..2",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = stdout_json(&o);
    assert_eq!(j["robot"], "pendubot");
    assert_eq!(j["seeds"], serde_json::json!([0, 1]));
    let scores: Vec<f64> = j["scores"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(scores.len(), 2);
    let mean = j["score"].as_f64().unwrap();
    assert!((mean - (scores[0] + scores[1]) / 2.0).abs() < 1e-12);
    assert!((j["uptime_s"].as_f64().unwrap() - 60.0 * mean).abs() < 1e-9);
    for f in [
        "pendubot_compete_seed0.png",
        "pendubot_compete_seed1.png",
        "pendubot_disturbed.png",
    ] {
        let len = std::fs::metadata(dir.join(f)).map(|m| m.len()).unwrap_or(0);
        assert!(len > 10_000, "{f}: {len} bytes");
    }
    let csv = std::fs::read_to_string(dir.join("pendubot_compete_seed1.csv")).unwrap();
    assert_eq!(csv.lines().count(), 30001);
    assert!(csv.starts_with("time,pos_meas1,pos_meas2,vel_meas1,vel_meas2,tau_con1,tau_con2\n"));
}

#[test]
fn bench_json_has_the_timing_fields() {
    let o = run(&[
        "bench",
        "--robot",
        "acrobot",
        "--controller",
        "zero",
        "--solver",
        "sqp-rti",
        "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = stdout_json(&o);
    assert_eq!(j["robot"], "acrobot");
    assert_eq!(j["solver"], "sqp-rti");
    for k in ["prep_us", "feedback_us", "solve_us"] {
        for s in ["median", "p99", "max"] {
            assert!(j[k][s].as_f64().is_some(), "{k}.{s}: {j}");
        }
    }
    assert_eq!(j["failures"], 0);
    assert!(j.get("qp_iter_median").is_some());
}

#[test]
fn serve_answers_line_for_line() {
    let mut child = serve_child();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"0 3.141592653589793 0 0 0\nhello\nreset\n0.002 3.141592653589793 0 0 0\n1 2\n")
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<String> = stdout(&o).lines().map(String::from).collect();
    assert_eq!(lines.len(), 4, "{lines:?}");
    assert_eq!(lines[1], "0 0");
    assert_eq!(lines[3], "0 0");
    // Upright at rest: the stabiliser answers (almost) nothing, as numbers.
    for l in [&lines[0], &lines[2]] {
        let u: Vec<f64> = l.split(' ').map(|v| v.parse().unwrap()).collect();
        assert_eq!(u.len(), 2);
        assert!(u.iter().all(|v| v.abs() < 1e-9), "{l}");
    }
    let err = stderr(&o);
    assert!(err.contains("line 2") && err.contains("line 5"), "{err}");
}

/// A `serve` session of the pendubot's pd controller.
fn serve_child() -> std::process::Child {
    bin()
        .args(["serve", "--robot", "pendubot", "--controller", "pd"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn serve_answers_binary_bytes_with_0_0_and_goes_on() {
    let mut child = serve_child();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"0 3.14 0 0 0\n\xff\xfe\x00\x01\x80\n0.002 3.14 0 0 0\n")
        .unwrap();
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<String> = stdout(&o).lines().map(String::from).collect();
    assert_eq!(lines.len(), 3, "{lines:?}");
    assert_eq!(lines[1], "0 0");
    assert_ne!(lines[2], "0 0");
    assert!(
        stderr(&o).contains("line 2: not UTF-8 text"),
        "{}",
        stderr(&o)
    );
}

/// Peak resident memory of a running process, kB (Linux).
fn peak_memory_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let line = status.lines().find(|l| l.starts_with("VmHWM:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

#[test]
fn serve_skips_a_line_of_many_megabytes_in_flat_memory() {
    const LINE_MB: usize = 64;
    let mut child = serve_child();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || {
        let chunk = vec![b'1'; 1 << 20];
        for _ in 0..LINE_MB {
            stdin.write_all(&chunk).unwrap();
        }
        stdin.write_all(b"\n0 3.14 0 0 0\n").unwrap();
        stdin
    });
    let mut answers = BufReader::new(child.stdout.take().unwrap());
    let mut lines = vec![];
    for _ in 0..2 {
        let mut l = String::new();
        answers.read_line(&mut l).unwrap();
        lines.push(l);
    }
    // Still running: its peak memory is far below the line's size.
    let peak_mb = peak_memory_kb(child.id()) / 1024;
    drop(writer.join().unwrap());
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(lines[0], "0 0\n");
    assert_ne!(lines[1], "0 0\n");
    assert!(peak_mb < LINE_MB as u64 / 2, "peak {peak_mb} MB");
    let err = stderr(&o);
    assert!(err.contains("line 1: longer than 4096 bytes"), "{err}");
    assert!(err.len() < 1000, "{} bytes on stderr", err.len());
}

#[test]
fn robustness_json_and_files() {
    let dir = std::env::temp_dir().join(format!("pmpc-rob-{}", std::process::id()));
    let o = run(&[
        "robustness",
        "--robot",
        "acrobot",
        "--controller",
        "zero",
        "--quick",
        "--criteria",
        "delay,torque-response",
        "--json",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = stdout_json(&o);
    assert_eq!(j["robot"], "acrobot");
    assert_eq!(j["overall"], 0.0);
    let c = &j["criteria"];
    assert_eq!(c["delay"]["passed"].as_array().unwrap().len(), 5);
    assert_eq!(c["torque-response"]["score"], 0.0);
    assert!(c.get("model").is_none());
    for f in [
        "robustness.png",
        "robustness_delay.png",
        "robustness_torque-response.png",
        "robustness_levels.csv",
        "robustness_scores.csv",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    // No progress bar when stdout is not a terminal.
    assert!(!stderr(&o).contains("ETA"));
}

/// Spins `threads` threads until the returned flag is set: load on the machine's cores.
fn load(
    threads: usize,
) -> (
    std::sync::Arc<std::sync::atomic::AtomicBool>,
    Vec<std::thread::JoinHandle<u64>>,
) {
    use std::sync::atomic::{AtomicBool, Ordering};
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let handles = (0..threads)
        .map(|_| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let mut n = 0u64;
                while !stop.load(Ordering::Relaxed) {
                    n = n.wrapping_mul(6364136223846793005).wrapping_add(1);
                }
                n
            })
        })
        .collect();
    (stop, handles)
}

#[test]
fn competition_scores_do_not_depend_on_the_machines_load() {
    // The tuned acrobot solves with full SQP within a 10 ms budget: on the wall clock its
    // scores moved with the load (seed 2: 0.723 or 0.746); on the modelled clock they cannot.
    let args = ["compete", "--seeds", "0..4", "--json"];
    let quiet = run(&args);
    assert!(quiet.status.success(), "{}", stderr(&quiet));
    let (stop, handles) = load(4);
    let loaded = run(&args);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    for h in handles {
        h.join().unwrap();
    }
    assert!(loaded.status.success(), "{}", stderr(&loaded));
    let (a, b) = (stdout_json(&quiet), stdout_json(&loaded));
    assert_eq!(a["results"][0]["budget_clock"], "modelled");
    assert_eq!(
        a, b,
        "the same binary and seeds gave different results under load"
    );
}

#[test]
fn hardware_stage_json_reports_limits_and_safety() {
    let o = run(&[
        "compete", "--stage", "hardware", "--preset", "hardware", "--robot", "pendubot", "--seeds",
        "0..2", "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = stdout_json(&o);
    assert_eq!(j["stage"], "hardware");
    assert_eq!(j["limit_violations"].as_array().unwrap().len(), 2);
    assert_eq!(j["safety_stops"], serde_json::json!([null, null]));
    assert_eq!(j["max_passive_torque"], 0.0);
    assert!(j["score"].as_f64().unwrap() > 0.5, "{j}");
    assert!(j["controller"].as_str().unwrap().contains("budget 1.5 ms"));
}

#[test]
fn the_bound_is_above_the_controller_and_below_the_fully_actuated_robot() {
    let o = run(&[
        "bound", "--stage", "hardware", "--preset", "hardware", "--robot", "pendubot", "--seed",
        "0", "--json",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let j = stdout_json(&o);
    let score = |k: &str| j[k].as_f64().unwrap();
    // The search starts from the controller's own swing-ups, so it is never behind them; the
    // underactuated robot does not reach the fully actuated PD's stage score.
    assert!(score("controller_score") <= score("score"), "{j}");
    assert!(score("score") < score("pd_score"), "{j}");
    let held = run(&["bound", "--hold", "5"]);
    assert!(!held.status.success());
    assert!(
        stderr(&held).contains("between 0 and 2 s"),
        "{}",
        stderr(&held)
    );
    let swingups = j["bounds"][0]["swingups"].as_array().unwrap();
    assert_eq!(swingups.len(), 11, "the start and 10 resets: {j}");
    for s in swingups {
        let (found, ours) = (s["to_line"].as_f64(), s["controller_to_line"].as_f64());
        if let (Some(f), Some(c)) = (found, ours) {
            assert!(f <= c, "{s}");
        }
    }
}
