//! The model-agnostic `Ocp` API of `mpc-codegen`: the double pendulum defined through it
//! (`generated/models/pendulum.rs`), and the errors a bad definition gets.

#[allow(dead_code)]
#[path = "../../generated/models/pendulum.rs"]
mod pendulum;

use mpc_codegen::{CodegenError, DiffMode, Ex, Ocp, OcpModule, SensitivityForm};
use pendulum::{Actuation, AngleSum, Pendulum, FRICTION_SLOPE};

fn sens_total(m: OcpModule, mode: DiffMode) -> usize {
    let e = m.diff_mode(mode).emit().unwrap();
    e.functions
        .iter()
        .find(|f| f.name == "rk4_sensitivity")
        .unwrap()
        .ops
        .total()
}

/// Reverse mode wins on the RK4 sensitivities of every variant, and `Auto` keeps the smaller.
#[test]
fn diff_mode_op_counts() {
    for a in [Actuation::Acrobot, Actuation::Pendubot, Actuation::TwoInput] {
        let m = || Pendulum::new(a).module("m");
        let (f, r, auto) = (
            sens_total(m(), DiffMode::Forward),
            sens_total(m(), DiffMode::Reverse),
            sens_total(m(), DiffMode::Auto),
        );
        println!("{a:?}: forward {f}, reverse {r}");
        assert!(r < f, "{a:?}: reverse {r} vs forward {f}");
        assert_eq!(auto, f.min(r), "Auto keeps the smaller one");
    }
}

/// Chaining the stage Jacobians (`SensitivityForm::ChainedStages`) takes fewer operations than
/// reverse mode through the interval, with and without model 1.1's folding, and the same
/// trigonometric calls.
#[test]
fn chained_stage_sensitivities_are_smaller() {
    for a in [Actuation::Acrobot, Actuation::Pendubot, Actuation::TwoInput] {
        for folded in [false, true] {
            let m = || {
                let m = Pendulum::new(a).module("m");
                if folded {
                    pendulum::model_1_1_folded(m)
                } else {
                    m
                }
            };
            let chained = sens_total(
                m().sensitivity(SensitivityForm::ChainedStages),
                DiffMode::Auto,
            );
            let reverse = sens_total(m(), DiffMode::Reverse);
            println!("{a:?}, folded {folded}: chained {chained}, reverse {reverse}");
            assert!(
                chained < reverse,
                "{a:?}: chained {chained} vs reverse {reverse}"
            );
        }
    }
}

/// The symbolic dynamics agree with the formula of `docs/model.md` written out by hand, for both
/// ways of computing `sin(q1 + q2)`.
#[test]
fn dynamics_graph_matches_direct_formula() {
    // Model 1.0-like parameters with friction and motor inertia all non-zero.
    let p = [
        0.52, 0.63, 0.2, 0.3, 0.2, 0.26, 0.032, 0.051, 0.001, 0.002, 0.16, 0.12, 6.3e-5, 6.0, 9.81,
    ];
    let (x, u): ([f64; 4], [f64; 2]) = ([0.3, -0.7, 1.1, -2.0], [0.5, -1.2]);
    let [m1, m2, l1, _l2, r1, r2, i1, i2, b1, b2, cf1, cf2, ir, gr, gg] = p;
    let (s1, s2, c2, s12) = (x[0].sin(), x[1].sin(), x[1].cos(), (x[0] + x[1]).sin());
    let m11 = i1 + i2 + m2 * l1 * l1 + 2.0 * m2 * l1 * r2 * c2 + gr * gr * ir + ir;
    let m12 = i2 + m2 * l1 * r2 * c2 - gr * ir;
    let m22 = i2 + gr * gr * ir;
    let h = m2 * l1 * r2 * s2;
    let c = [-2.0 * h * x[3] * x[2] - h * x[3] * x[3], h * x[2] * x[2]];
    let gv = [
        -m1 * gg * r1 * s1 - m2 * gg * (l1 * s1 + r2 * s12),
        -m2 * gg * r2 * s12,
    ];
    let fr = [
        b1 * x[2] + cf1 * (FRICTION_SLOPE * x[2]).atan(),
        b2 * x[3] + cf2 * (FRICTION_SLOPE * x[3]).atan(),
    ];
    let rhs = [u[0] - c[0] + gv[0] - fr[0], u[1] - c[1] + gv[1] - fr[1]];
    let det = m11 * m22 - m12 * m12;
    let qdd = [
        (m22 * rhs[0] - m12 * rhs[1]) / det,
        (m11 * rhs[1] - m12 * rhs[0]) / det,
    ];
    for angle_sum in [AngleSum::Expand, AngleSum::Direct] {
        let m = Pendulum {
            angle_sum,
            ..Pendulum::new(Actuation::TwoInput)
        }
        .module("m");
        let v = m.dynamics_at(&x, &u, &p);
        assert_eq!(&v[..2], &x[2..]);
        for i in 0..2 {
            let d = (v[2 + i] - qdd[i]).abs();
            assert!(
                d < 1e-12 * qdd[i].abs(),
                "{angle_sum:?}: {} vs {}",
                v[2 + i],
                qdd[i]
            );
        }
    }
}

fn config_error(m: OcpModule) -> String {
    match m.emit() {
        Err(CodegenError::Config(msg)) => msg,
        other => panic!("expected a definition error, got {other:?}"),
    }
}

/// The definition error of a model with one state `a` and one input `u` (`a' = u`) whose cost
/// terms `add` defines.
fn cost_error(add: impl for<'a> Fn(&'a Ocp, Ex<'a>, Ex<'a>)) -> String {
    let ocp = Ocp::new("m");
    let [a] = ocp.states(["a"]);
    let [u] = ocp.inputs(["u"]);
    ocp.dynamics([u]);
    add(&ocp, a, u);
    config_error(ocp.build())
}

/// A bad definition is an error naming what is wrong, never bad code.
#[test]
fn bad_definitions_are_rejected_with_a_clear_error() {
    let ocp = Ocp::new("m");
    let [a, _b] = ocp.states(["a", "b"]);
    let [u] = ocp.inputs(["u"]);
    ocp.dynamics([a + u]);
    assert!(config_error(ocp.build()).contains("2 states but 1 dynamics expressions"));

    let ocp = Ocp::new("m");
    ocp.states(["a"]);
    ocp.inputs(["u"]);
    assert!(config_error(ocp.build()).contains("the dynamics are not defined"));

    let ocp = Ocp::new("m");
    let [a, b] = ocp.states(["a", "a"]);
    let [u] = ocp.inputs(["u"]);
    ocp.dynamics([b, u * a]);
    assert!(config_error(ocp.build()).contains("two symbols are named `a`"));

    let ocp = Ocp::new("m");
    let [a] = ocp.states(["a"]);
    let [u] = ocp.inputs(["u"]);
    ocp.dynamics([u]);
    ocp.output("rk4", "Clashes.", a);
    assert!(config_error(ocp.build()).contains("two functions are named `rk4`"));

    let reads_input = cost_error(|ocp, a, u| {
        ocp.state_cost("energy", "Reads u.", &[(a * u, ocp.weights()[0])]);
    });
    assert!(reads_input.contains("cost term `energy` reads an input"));
    let twice = cost_error(|ocp, a, _| {
        let w = ocp.weights();
        ocp.state_cost("barrier", "Once.", &[(a, w[0])]);
        ocp.state_cost("barrier", "Twice.", &[(a * a, w[0])]);
    });
    assert!(twice.contains("cost term `barrier` is defined twice"));
    let bad_name = cost_error(|ocp, a, _| {
        ocp.state_cost("not a name", "Bad.", &[(a, ocp.weights()[0])]);
    });
    assert!(bad_name.contains("`not a name` is not a Rust identifier"));
    let same_selector = cost_error(|ocp, a, u| {
        let w = ocp.weights();
        ocp.state_cost("effort", "A state term.", &[(a, w[0])]);
        ocp.stage_cost("effort", "A stage term.", &[(u, w[0])]);
    });
    assert!(same_selector.contains("two cost terms are selected by `cost_term::EFFORT`"));

    let ocp = Ocp::new("m");
    let [a] = ocp.states(["a"]);
    let [u] = ocp.inputs(["u"]);
    ocp.dynamics([u + a / 0.0]);
    assert!(matches!(
        ocp.build().emit(),
        Err(CodegenError::NonFiniteConstant { .. })
    ));
}

#[test]
#[should_panic(expected = "expressions of two different problems (`one` and `two`) combined")]
fn expressions_of_two_problems_do_not_mix() {
    let (one, two) = (Ocp::new("one"), Ocp::new("two"));
    let [a] = one.states(["a"]);
    let [b] = two.states(["b"]);
    let _ = a + b;
}

/// The state cost terms are numbered `linear` first (the model's own if it defines one), then
/// in definition order; each has a selector, and an index the model does not have evaluates to
/// NaN (the solvers refuse it up front: `tests/own_models.rs`).
#[test]
fn cost_terms_are_numbered_linear_first() {
    let ocp = Ocp::new("m");
    let [a] = ocp.states(["a"]);
    let [u] = ocp.inputs(["u"]);
    ocp.dynamics([a.sin() * u]);
    let src = ocp.build().emit().unwrap().source;
    assert!(
        src.contains("0 => state_cost_linear(x, x_ref, w, &self.p)"),
        "{src}"
    );
    assert!(src.contains("_ => undefined_cost()"), "{src}");
    assert!(
        src.contains("pub const COST_TERM_NAMES: [&str; 1] = [\"linear\"];"),
        "{src}"
    );
    assert!(
        src.contains("pub const LINEAR: CostTerm = CostTerm::new(0);"),
        "{src}"
    );

    let ocp = Ocp::new("m");
    let [a] = ocp.states(["a"]);
    let [u] = ocp.inputs(["u"]);
    ocp.dynamics([a.sin() * u]);
    let w = ocp.weights();
    ocp.state_cost("barrier", "A barrier.", &[(a * a, w[0])]);
    ocp.state_cost(
        "linear",
        "Its own linear term.",
        &[(a - ocp.reference()[0], w[0])],
    );
    ocp.stage_cost("effort", "A stage term.", &[(a * u, w[0])]);
    let src = ocp.build().emit().unwrap().source;
    assert!(
        src.contains(
            "pub const COST_TERM_NAMES: [&str; 3] = [\"linear\", \"barrier\", \"effort\"];"
        ),
        "{src}"
    );
    // The stage term in (x, u) follows the state terms.
    assert!(
        src.contains("pub const EFFORT: CostTerm = CostTerm::new(2);"),
        "{src}"
    );
    assert!(
        src.contains("2 => Some(effort(x, u, x_ref, w, &self.p))"),
        "{src}"
    );
    assert!(
        src.contains("fn stage_terms(&self) -> usize {\n        1\n"),
        "{src}"
    );
    assert!(
        src.contains("fn cost_terms(&self) -> usize {\n        2\n"),
        "{src}"
    );
    assert!(
        src.contains("pub const BARRIER: CostTerm = CostTerm::new(1);"),
        "{src}"
    );
    assert!(
        src.contains("1 => state_cost_barrier(x, x_ref, w, &self.p)"),
        "{src}"
    );
    assert!(src.contains("/// Its own linear term."), "{src}");
}
