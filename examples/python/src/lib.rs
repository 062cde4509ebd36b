//! `pendulum_mpc._native`: the Python face of the host tool (`examples`), built with maturin.
//!
//! Everything here is a thin conversion layer: the controllers come from
//! [`StandardFactory`] (so a config is validated with the CLI's messages), the runs from
//! [`examples::competition`] and [`examples::robustness`], and the reports from
//! [`examples::report`], exactly as the command-line tool uses them.
#![deny(missing_docs)]

use clap::ValueEnum;
use examples::competition::{self, Stage};
use examples::controller::{
    BudgetClock, Controller, ControllerFactory, ControllerKind, ControllerSpec, SolverChoice,
    StandardFactory,
};
use examples::model::{Robot, State, MODEL_1_1};
use examples::mpc_glue::Preset;

use examples::report::{self, single_or_both, Competition};
use examples::robustness::{run_robustness, Criterion, RobustnessOptions};
use examples::sim::Simulator;
use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1};
use pyo3::exceptions::{PyFileNotFoundError, PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::sync::Mutex;
use std::time::Instant;

/// Parse a command-line style enum value (`"pendubot"`, `"sqp-rti"`, ...), naming `what` and the
/// accepted values in the error.
fn parse_enum<E: ValueEnum>(what: &str, s: &str) -> PyResult<E> {
    E::from_str(s, true).map_err(|_| {
        let names: Vec<String> = E::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value())
            .map(|p| format!("\"{}\"", p.get_name()))
            .collect();
        PyValueError::new_err(format!(
            "invalid {what} \"{s}\": expected one of {}",
            names.join(", ")
        ))
    })
}

/// The robots a `robot` argument selects: one, or both for `"both"`.
fn parse_robots(s: &str) -> PyResult<Vec<Robot>> {
    if s.eq_ignore_ascii_case("both") {
        Ok(Robot::ALL.to_vec())
    } else {
        parse_enum::<Robot>("robot", s).map(|r| vec![r])
    }
}

/// A Python value of a config dict as a TOML value; `key` names it in errors.
fn py_to_toml(key: &str, v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract()?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(toml::Value::Table(dict_to_table(key, d)?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items = v
            .try_iter()?
            .map(|item| py_to_toml(key, &item?))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(items));
    }
    // numpy arrays and scalars: `tolist` gives Python lists and numbers (which have no `tolist`).
    if v.hasattr("tolist")? {
        return py_to_toml(key, &v.call_method0("tolist")?);
    }
    Err(PyTypeError::new_err(format!(
        "config option `{key}`: cannot use a value of type {} (expected bool, int, float, str, list or dict)",
        v.get_type().name()?
    )))
}

fn dict_to_table(prefix: &str, d: &Bound<'_, PyDict>) -> PyResult<toml::Table> {
    let mut table = toml::Table::new();
    for (k, v) in d.iter() {
        let k: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("config keys must be strings, got {k:?}")))?;
        let name = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        table.insert(k, py_to_toml(&name, &v)?);
    }
    Ok(table)
}

/// The `config` argument as TOML text: `None`, a dict of options, or the path of a TOML file.
fn config_toml(config: Option<&Bound<'_, PyAny>>) -> PyResult<Option<String>> {
    let Some(c) = config else { return Ok(None) };
    if c.is_none() {
        return Ok(None);
    }
    if let Ok(d) = c.cast::<PyDict>() {
        let table = dict_to_table("", d)?;
        return toml::to_string(&table)
            .map(Some)
            .map_err(|e| PyValueError::new_err(format!("invalid MPC config: {e}")));
    }
    // A path: str or os.PathLike.
    let path: std::path::PathBuf = c.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "config must be None, a dict of options or the path of a TOML file, got {}",
            c.get_type().name().map_or("?".into(), |n| n.to_string())
        ))
    })?;
    std::fs::read_to_string(&path).map(Some).map_err(|e| {
        let msg = format!("cannot read config file {}: {e}", path.display());
        if e.kind() == std::io::ErrorKind::NotFound {
            PyFileNotFoundError::new_err(msg)
        } else {
            PyOSError::new_err(msg)
        }
    })
}

/// The MPC spec for `robot` from the Python arguments.
fn mpc_spec(
    robot: Robot,
    preset: &str,
    config: Option<&Bound<'_, PyAny>>,
    solver: Option<&str>,
    clock: BudgetClock,
) -> PyResult<ControllerSpec> {
    Ok(ControllerSpec {
        kind: ControllerKind::Mpc,
        robot,
        solver: solver
            .map(|s| parse_enum::<SolverChoice>("solver", s))
            .transpose()?,
        preset: parse_enum::<Preset>("preset", preset)?,
        config_toml: config_toml(config)?,
        clock,
    })
}

/// A TOML value as the matching Python object (dict, list, float, int, str, bool; a date as its
/// text). Unlike JSON, TOML keeps infinite floats (`angle_limit = inf`: no window).
fn toml_to_py(py: Python<'_>, v: &toml::Value) -> PyResult<Py<PyAny>> {
    use toml::Value;
    Ok(match v {
        Value::Boolean(b) => PyBool::new(py, *b).to_owned().into_any().unbind(),
        Value::Integer(i) => i.into_pyobject(py)?.into_any().unbind(),
        Value::Float(f) => f.into_pyobject(py)?.into_any().unbind(),
        Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        Value::Datetime(d) => d.to_string().into_pyobject(py)?.into_any().unbind(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| toml_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any().unbind()
        }
        Value::Table(t) => {
            let d = PyDict::new(py);
            for (k, x) in t {
                d.set_item(k, toml_to_py(py, x)?)?;
            }
            d.into_any().unbind()
        }
    })
}

/// A JSON value as the matching Python object (dict, list, float, int, str, bool, None).
fn json_to_py(py: Python<'_>, v: &serde_json::Value) -> PyResult<Py<PyAny>> {
    use serde_json::Value;
    Ok(match v {
        Value::Null => py.None(),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any().unbind(),
        Value::Number(n) => {
            if let Some(i) = n.as_i64() {
                i.into_pyobject(py)?.into_any().unbind()
            } else if let Some(u) = n.as_u64() {
                u.into_pyobject(py)?.into_any().unbind()
            } else {
                n.as_f64()
                    .unwrap_or(f64::NAN)
                    .into_pyobject(py)?
                    .into_any()
                    .unbind()
            }
        }
        Value::String(s) => s.into_pyobject(py)?.into_any().unbind(),
        Value::Array(a) => {
            let items = a
                .iter()
                .map(|x| json_to_py(py, x))
                .collect::<PyResult<Vec<_>>>()?;
            PyList::new(py, items)?.into_any().unbind()
        }
        Value::Object(o) => {
            let d = PyDict::new(py);
            for (k, x) in o {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any().unbind()
        }
    })
}

/// Rows of fixed length as an `(n, M)` float array.
fn rows_to_array<'py, const M: usize>(
    py: Python<'py>,
    rows: &[[f64; M]],
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let flat: Vec<f64> = rows.iter().flatten().copied().collect();
    PyArray1::from_vec(py, flat).reshape([rows.len(), M])
}

/// A measured state from Python: a length-4 float sequence or array. Any other length becomes a
/// non-finite state, which the runtime answers with its `InvalidMeasurement` status and zero torque.
fn extract_state(x: &Bound<'_, PyAny>) -> PyResult<State> {
    if let Ok(a) = x.extract::<PyReadonlyArray1<'_, f64>>() {
        if let Ok(s) = a.as_slice() {
            return Ok(s.try_into().unwrap_or([f64::NAN; 4]));
        }
    }
    let v: Vec<f64> = x.extract().map_err(|_| {
        PyTypeError::new_err(format!(
            "x must be a sequence of 4 numbers [q1, q2, dq1, dq2], got {}",
            x.get_type().name().map_or("?".into(), |n| n.to_string())
        ))
    })?;
    Ok(v.as_slice().try_into().unwrap_or([f64::NAN; 4]))
}

/// The NMPC controller of one robot (see the package docs). Not copyable; one per control loop.
#[pyclass(name = "Controller", module = "pendulum_mpc")]
struct PyController {
    // A `Mutex` only to make the class `Sync`; the methods take `&mut self` (PyO3 guarantees
    // exclusive access) and use `get_mut`, so no lock is ever taken.
    inner: Mutex<Box<dyn Controller>>,
    robot: Robot,
    preset: Preset,
    last_call_ns: u64,
}

impl PyController {
    fn ctl(&mut self) -> &mut Box<dyn Controller> {
        self.inner.get_mut().unwrap_or_else(|e| e.into_inner())
    }
    fn ctl_ref(&self) -> std::sync::MutexGuard<'_, Box<dyn Controller>> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[pymethods]
impl PyController {
    /// Build the controller of `robot` ("pendubot" or "acrobot") from `preset` ("tuned" or "seed")
    /// with `config` (None, a dict of options, or the path of a TOML file; any subset of the
    /// options of `pendulum-mpc --print-config`) laid over it. `solver` ("sqp", "sqp-rti", "ddp")
    /// overrides `solver_type` as `--solver` does. Raises ValueError naming an invalid option.
    #[new]
    #[pyo3(signature = (robot = "pendubot", preset = "tuned", config = None, solver = None))]
    fn new(
        robot: &str,
        preset: &str,
        config: Option<&Bound<'_, PyAny>>,
        solver: Option<&str>,
    ) -> PyResult<Self> {
        let robot = parse_enum::<Robot>("robot", robot)?;
        let spec = mpc_spec(robot, preset, config, solver, BudgetClock::Wall)?;
        let inner = StandardFactory
            .build(&spec)
            .map_err(PyValueError::new_err)?;
        Ok(PyController {
            inner: Mutex::new(inner),
            robot,
            preset: spec.preset,
            last_call_ns: 0,
        })
    }

    /// Torque `[u1, u2]` (N m) for the measured state `x = [q1, q2, dq1, dq2]` at time `t` (s):
    /// the feedback phase, with the GIL released. A wrong length or a non-finite value gives the
    /// runtime's `InvalidMeasurement` status and zero torque.
    fn control<'py>(
        &mut self,
        py: Python<'py>,
        x: &Bound<'py, PyAny>,
        t: f64,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let x = extract_state(x)?;
        let c = self.ctl();
        let (u, ns) = py.detach(|| {
            let start = Instant::now();
            let u = c.control(&x, t);
            (u, start.elapsed().as_nanos() as u64)
        });
        self.last_call_ns = ns;
        // As `serve` does: never hand out a non-finite torque.
        let u = if u.iter().all(|v| v.is_finite()) {
            u
        } else {
            [0.0; 2]
        };
        Ok(PyArray1::from_slice(py, &u))
    }

    /// The RTI preparation for the next `control` (GIL released). Call it once the torque has
    /// been handed out; without it `control` prepares before its feedback. No-op for SQP and DDP.
    fn prepare(&mut self, py: Python<'_>) {
        let c = self.ctl();
        py.detach(|| c.after_output());
    }

    /// Forget everything learnt from earlier calls (warm starts, held torque): a fresh start.
    fn reset(&mut self) {
        self.ctl().reset();
    }

    /// The options in force, as a dict (valid as `config` of another Controller).
    #[getter]
    fn options(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let t = self.ctl_ref().options().unwrap_or_default();
        toml_to_py(py, &toml::Value::Table(t))
    }

    /// The options in force as a TOML document (the format of `--print-config` and of a
    /// `config` file).
    #[getter]
    fn options_toml(&self) -> PyResult<String> {
        let t = self.ctl_ref().options().unwrap_or_default();
        toml::to_string(&t).map_err(|e| PyValueError::new_err(format!("options as TOML: {e}")))
    }

    /// The runtime's status of the last `control` call, e.g. "Solved(Success)", "Held",
    /// "Fallback(MaxIterations)", "InvalidMeasurement", "OutOfRange".
    #[getter]
    fn last_status(&self) -> String {
        self.ctl_ref().status().unwrap_or_default()
    }

    /// Solver statistics of the last step (control plus prepare), or None when it did not solve:
    /// a dict with `prepare_us`, `feedback_us`, `solve_us`, `qp_iterations`, `nlp_iterations`
    /// (None where not measured) and `outcome` ("solved" or "failed").
    #[getter]
    fn stats(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        match self.ctl_ref().last_timing() {
            None => Ok(py.None()),
            Some(s) => {
                let d = PyDict::new(py);
                d.set_item("prepare_us", s.prepare_us)?;
                d.set_item("feedback_us", s.feedback_us)?;
                d.set_item("solve_us", s.solve_us)?;
                d.set_item("qp_iterations", s.qp_iterations)?;
                d.set_item("nlp_iterations", s.nlp_iterations)?;
                d.set_item(
                    "outcome",
                    s.outcome.map(|o| format!("{o:?}").to_lowercase()),
                )?;
                Ok(d.into_any().unbind())
            }
        }
    }

    /// QP iterations of the last solve, or None when the last step did not solve.
    #[getter]
    fn qp_iterations(&self) -> Option<u32> {
        self.ctl_ref().last_timing().and_then(|s| s.qp_iterations)
    }

    /// Wall time (us) of the last `control` call measured inside Rust, the GIL already released:
    /// what `control` costs without the Python call around it.
    #[getter]
    fn last_call_us(&self) -> f64 {
        self.last_call_ns as f64 * 1e-3
    }

    /// The trajectory predicted by the last solve as a dict of numpy arrays: `t` (N+1,) absolute
    /// node times (s), `x` (N+1, 4) states, `u` (N, 2) joint torques; None before the first solve.
    fn prediction(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let Some(p) = self.ctl_ref().prediction() else {
            return Ok(py.None());
        };
        let d = PyDict::new(py);
        d.set_item("t", PyArray1::from_vec(py, p.t))?;
        d.set_item("x", rows_to_array(py, &p.x)?)?;
        d.set_item("u", rows_to_array(py, &p.u)?)?;
        Ok(d.into_any().unbind())
    }

    /// The robot driven, "acrobot" or "pendubot".
    #[getter]
    fn robot(&self) -> &'static str {
        self.robot.name()
    }

    /// One-line description of the settings (solver, horizon, ...), as in the CLI's reports.
    #[getter]
    fn settings(&self) -> String {
        self.ctl_ref().settings()
    }

    fn __repr__(&self) -> String {
        format!(
            "pendulum_mpc.Controller(robot=\"{}\", preset=\"{}\"): {}",
            self.robot.name(),
            format!("{:?}", self.preset).to_lowercase(),
            self.ctl_ref().settings()
        )
    }
}

/// The competition plant (model 1.1, ideal sensors and motors, RK4 at 2 ms, torques clipped to
/// 6 N m): the one `simulate` and `compete` run, steppable from Python.
#[pyclass(name = "Plant", module = "pendulum_mpc")]
struct PyPlant {
    sim: Simulator,
}

#[pymethods]
impl PyPlant {
    /// A plant at `x0` (default: hanging down at rest), time 0.
    #[new]
    #[pyo3(signature = (x0 = None))]
    fn new(x0: Option<&Bound<'_, PyAny>>) -> PyResult<Self> {
        let x0 = match x0 {
            None => [0.0; 4],
            Some(x) => finite_state("x0", x)?,
        };
        Ok(PyPlant {
            sim: Simulator::new(competition::competition_sim_config(), x0, 0),
        })
    }

    /// One 2 ms step with the torque `u = [u1, u2]` held; returns the new state.
    fn step<'py>(&mut self, py: Python<'py>, u: [f64; 2]) -> Bound<'py, PyArray1<f64>> {
        self.sim.step_with(u);
        PyArray1::from_slice(py, &self.sim.state())
    }

    /// The state `[q1, q2, dq1, dq2]`.
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        PyArray1::from_slice(py, &self.sim.state())
    }

    /// The time (s).
    #[getter]
    fn t(&self) -> f64 {
        self.sim.time()
    }

    /// Height of the end effector above the shoulder (m).
    #[getter]
    fn ee_height(&self) -> f64 {
        MODEL_1_1.ee_height(&self.sim.state())
    }
}

/// A finite length-4 state, or a ValueError naming `what`.
fn finite_state(what: &str, x: &Bound<'_, PyAny>) -> PyResult<State> {
    let s = extract_state(x)?;
    if s.iter().all(|v| v.is_finite()) {
        Ok(s)
    } else {
        Err(PyValueError::new_err(format!(
            "{what} must be 4 finite numbers [q1, q2, dq1, dq2]"
        )))
    }
}

/// Swing-up run without resets on the competition plant from `x0` for `t_final` seconds; returns a
/// dict: `t` (n,), `x`, `x_meas` (n, 4), `u_cmd`, `u_applied` (n, 2), `ee_height` (n,) as numpy
/// arrays (one row per 2 ms step, the state before it), and `uptime_s`, `score`, `held_from_s`,
/// `max_passive_torque`, `controller`.
#[pyfunction]
#[pyo3(signature = (robot, x0 = None, t_final = 10.0, preset = "tuned", config = None, solver = None))]
fn simulate(
    py: Python<'_>,
    robot: &str,
    x0: Option<&Bound<'_, PyAny>>,
    t_final: f64,
    preset: &str,
    config: Option<&Bound<'_, PyAny>>,
    solver: Option<&str>,
) -> PyResult<Py<PyAny>> {
    let robot = parse_enum::<Robot>("robot", robot)?;
    let x0 = match x0 {
        None => [0.0; 4],
        Some(x) => finite_state("x0", x)?,
    };
    if !(t_final.is_finite() && t_final > 0.0) {
        return Err(PyValueError::new_err(format!(
            "t_final must be a positive number of seconds, got {t_final}"
        )));
    }
    let spec = mpc_spec(robot, preset, config, solver, BudgetClock::Modelled)?;
    let mut c = StandardFactory
        .build(&spec)
        .map_err(PyValueError::new_err)?;
    let run = py.detach(|| competition::swingup(c.as_mut(), robot, x0, t_final));
    let tr = &run.trajectory;
    let d = PyDict::new(py);
    d.set_item("t", PyArray1::from_slice(py, &tr.t))?;
    d.set_item("x", rows_to_array(py, &tr.x)?)?;
    d.set_item("x_meas", rows_to_array(py, &tr.x_meas)?)?;
    d.set_item("u_cmd", rows_to_array(py, &tr.u_cmd)?)?;
    d.set_item("u_applied", rows_to_array(py, &tr.u_applied)?)?;
    d.set_item("ee_height", PyArray1::from_slice(py, &tr.ee_height))?;
    d.set_item("uptime_s", run.uptime_s)?;
    d.set_item("score", run.score)?;
    d.set_item("held_from_s", run.held_up_from())?;
    d.set_item("max_passive_torque", run.max_passive_torque)?;
    d.set_item("controller", c.settings())?;
    Ok(d.into_any().unbind())
}

/// The seeds argument: one int or a sequence of ints.
fn extract_seeds(seeds: &Bound<'_, PyAny>) -> PyResult<Vec<u64>> {
    if let Ok(s) = seeds.extract::<u64>() {
        return Ok(vec![s]);
    }
    let v: Vec<u64> = seeds.extract().map_err(|_| {
        PyValueError::new_err("seeds must be a non-negative int or a sequence of them")
    })?;
    if v.is_empty() {
        return Err(PyValueError::new_err(
            "seeds is empty: give at least one seed",
        ));
    }
    Ok(v)
}

/// The competition stage named `stage`: "sim" or "hardware".
fn parse_stage(stage: &str) -> PyResult<Stage> {
    match stage {
        "sim" => Ok(Stage::Sim),
        "hardware" => Ok(Stage::Hardware),
        _ => Err(PyValueError::new_err(format!(
            "invalid stage \"{stage}\": expected \"sim\" or \"hardware\""
        ))),
    }
}

/// The AI Olympics competition (60 s, 15 resets) for `robot` ("acrobot", "pendubot" or "both")
/// over `seeds` (an int or a list), in parallel with the GIL released. Returns the dict that
/// `pendulum-mpc compete --json` prints.
#[pyfunction]
#[pyo3(signature = (robot, seeds = None, preset = "tuned", config = None, solver = None, stage = "sim"))]
fn compete(
    py: Python<'_>,
    robot: &str,
    seeds: Option<&Bound<'_, PyAny>>,
    preset: &str,
    config: Option<&Bound<'_, PyAny>>,
    solver: Option<&str>,
    stage: &str,
) -> PyResult<Py<PyAny>> {
    let stage = parse_stage(stage)?;
    let seeds = seeds.map_or(Ok(vec![0]), extract_seeds)?;
    let specs = parse_robots(robot)?
        .into_iter()
        .map(|r| mpc_spec(r, preset, config, solver, BudgetClock::Modelled))
        .collect::<PyResult<Vec<_>>>()?;
    let out = py.detach(|| {
        specs
            .iter()
            .map(|spec| {
                Competition::run(&StandardFactory, spec, stage, &seeds).map(|c| c.to_json())
            })
            .collect::<Result<Vec<_>, String>>()
    });
    json_to_py(py, &single_or_both(out.map_err(PyValueError::new_err)?))
}

/// RealAIGym's robustness benchmark for `robot` ("acrobot", "pendubot" or "both"): `criteria` a
/// list of names (all six by default: model, velocity-noise, torque-noise, torque-response,
/// delay, perturbation), `quick` the reduced grid, `seed` of the draws; in parallel with the GIL
/// released. Returns the dict that `pendulum-mpc robustness --json` prints.
#[pyfunction]
#[pyo3(signature = (robot, criteria = None, quick = false, seed = 0, preset = "tuned", config = None, solver = None))]
#[allow(clippy::too_many_arguments)]
fn robustness(
    py: Python<'_>,
    robot: &str,
    criteria: Option<&Bound<'_, PyAny>>,
    quick: bool,
    seed: u64,
    preset: &str,
    config: Option<&Bound<'_, PyAny>>,
    solver: Option<&str>,
) -> PyResult<Py<PyAny>> {
    let names: Vec<String> = match criteria {
        None => vec![],
        Some(c) if c.is_none() => vec![],
        Some(c) => match c.extract::<String>() {
            Ok(s) => vec![s],
            Err(_) => c.extract().map_err(|_| {
                PyValueError::new_err("criteria must be a criterion name or a list of them")
            })?,
        },
    };
    let mut crits: Vec<Criterion> = vec![];
    for n in &names {
        let c = parse_enum::<Criterion>("criterion", n)?;
        if !crits.contains(&c) {
            crits.push(c);
        }
    }
    if crits.is_empty() {
        crits = Criterion::ALL.to_vec();
    }
    let specs = parse_robots(robot)?
        .into_iter()
        .map(|r| mpc_spec(r, preset, config, solver, BudgetClock::Modelled))
        .collect::<PyResult<Vec<_>>>()?;
    for spec in &specs {
        StandardFactory.build(spec).map_err(PyValueError::new_err)?;
    }
    let opts = RobustnessOptions {
        seed,
        quick,
        ..RobustnessOptions::default()
    };
    let out = py.detach(|| {
        specs
            .iter()
            .map(|spec| {
                run_robustness(&StandardFactory, spec, &crits, &opts, &|| {})
                    .map(|r| report::robustness_json(&r, seed, quick, BudgetClock::Modelled))
            })
            .collect::<Result<Vec<_>, String>>()
    });
    json_to_py(py, &single_or_both(out.map_err(PyValueError::new_err)?))
}

/// The native module; `pendulum_mpc/__init__.py` re-exports it.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyController>()?;
    m.add_class::<PyPlant>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(compete, m)?)?;
    m.add_function(wrap_pyfunction!(robustness, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
