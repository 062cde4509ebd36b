//! End-to-end checks of the `pendulum-mpc` binary: exit codes, error messages, `--json`, `serve`.

use std::io::Write;
use std::process::{Command, Output, Stdio};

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

fn last_json(o: &Output) -> serde_json::Value {
    let out = stdout(o);
    let line = out.lines().last().expect("some output");
    serde_json::from_str(line).unwrap_or_else(|e| panic!("last line is not JSON ({e}): {line}"))
}

#[test]
fn help_on_every_subcommand() {
    for sub in ["swingup", "compete", "bench", "serve", "robustness"] {
        let o = run(&[sub, "--help"]);
        assert!(o.status.success(), "{sub}");
        assert!(stdout(&o).contains("--robot"), "{sub}: {}", stdout(&o));
    }
    assert!(stdout(&run(&["--help"])).contains("robustness"));
}

#[test]
fn bad_input_is_a_clear_error_not_a_panic() {
    let cases: [(&[&str], &str); 6] = [
        (&["swingup", "--x0", "1,2,3"], "4 comma-separated"),
        (&["swingup", "--t-final", "-1"], "positive"),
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
    assert_eq!(last_json(&o)["robot"], "pendubot");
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
    let j = last_json(&o);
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
    let j = last_json(&o);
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
    let mut child = bin()
        .args(["serve", "--robot", "pendubot", "--controller", "pd"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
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
    let j = last_json(&o);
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
