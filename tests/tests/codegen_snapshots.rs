//! Snapshots of the emitted source (the exact text `generated` compiles), and the generator's
//! sensitivity to its model and options.
//!
//! Accept intended changes with `INSTA_UPDATE=always cargo test -p tests --test codegen_snapshots`
//! and commit `tests/tests/snapshots/`; with `CI=true` a stale or missing snapshot fails.

#[allow(dead_code)]
#[path = "../../generated/models/pendulum.rs"]
mod pendulum;

use mpc_codegen::emit::HEADER;
use mpc_codegen::{Builder, CodegenError, DiffMode, OcpModule, SensitivityForm};
use pendulum::{
    model_1_1_folded, model_1_1_unidentified_folded, Actuation, AngleSum, Pendulum, FRICTION_SLOPE,
};

fn emit(m: OcpModule) -> String {
    m.emit().expect("emission succeeds").source
}

#[test]
fn snapshot_acrobot() {
    insta::assert_snapshot!("acrobot", generated::source::ACROBOT);
}

#[test]
fn snapshot_pendubot() {
    insta::assert_snapshot!("pendubot", generated::source::PENDUBOT);
}

#[test]
fn snapshot_acrobot_sim() {
    insta::assert_snapshot!("acrobot_sim", generated::source::ACROBOT_SIM);
}

#[test]
fn snapshot_pendubot_sim() {
    insta::assert_snapshot!("pendubot_sim", generated::source::PENDUBOT_SIM);
}

#[test]
fn snapshot_acrobot_sim_identified() {
    insta::assert_snapshot!(
        "acrobot_sim_identified",
        generated::source::ACROBOT_SIM_IDENTIFIED
    );
}

#[test]
fn snapshot_pendubot_sim_identified() {
    insta::assert_snapshot!(
        "pendubot_sim_identified",
        generated::source::PENDUBOT_SIM_IDENTIFIED
    );
}

#[test]
fn snapshot_two_input() {
    insta::assert_snapshot!("two_input", generated::source::TWO_INPUT);
}

/// The compiled modules are exactly what the public API emits with the controller options.
#[test]
fn compiled_source_is_the_api_output() {
    let sub = generated::acrobot::RK4_SUBSTEPS;
    for (name, a, src) in [
        ("acrobot", Actuation::Acrobot, generated::source::ACROBOT),
        ("pendubot", Actuation::Pendubot, generated::source::PENDUBOT),
        (
            "two_input",
            Actuation::TwoInput,
            generated::source::TWO_INPUT,
        ),
    ] {
        assert_eq!(
            emit(Pendulum::new(a).module(name).rk4_substeps(sub)),
            src,
            "{name}"
        );
        assert!(
            src.starts_with(HEADER),
            "{name} starts with the do-not-edit header"
        );
    }
    // The `*_sim` modules fold model 1.1's zero friction and motor inertia; they and the
    // `*_sim_identified` modules chain the stage Jacobians and fuse the state cost terms with
    // the interval (`generated/build.rs`).
    let sim = |m: OcpModule| {
        m.rk4_substeps(sub)
            .sensitivity(SensitivityForm::ChainedStages)
            .fuse_state_costs(true)
    };
    for (name, a, src) in [
        (
            "acrobot_sim",
            Actuation::Acrobot,
            generated::source::ACROBOT_SIM,
        ),
        (
            "pendubot_sim",
            Actuation::Pendubot,
            generated::source::PENDUBOT_SIM,
        ),
    ] {
        let m = model_1_1_folded(sim(Pendulum::new(a).module(name)));
        assert_eq!(emit(m), src, "{name}");
    }
    // The `*_sim_identified` modules fold only its zero Coulomb friction.
    for (name, a, src) in [
        (
            "acrobot_sim_identified",
            Actuation::Acrobot,
            generated::source::ACROBOT_SIM_IDENTIFIED,
        ),
        (
            "pendubot_sim_identified",
            Actuation::Pendubot,
            generated::source::PENDUBOT_SIM_IDENTIFIED,
        ),
    ] {
        let m = model_1_1_unidentified_folded(sim(Pendulum::new(a).module(name)));
        assert_eq!(emit(m), src, "{name}");
    }
}

/// Every option and the model itself reach the emitted text (the snapshots are not shells).
#[test]
fn model_and_option_changes_change_the_source() {
    let model = || Pendulum::new(Actuation::Acrobot);
    let base = || model().module("acrobot");
    let reference = emit(base());
    let variants = [
        ("rk4_substeps(2)", emit(base().rk4_substeps(2))),
        (
            "friction_slope",
            emit(
                Pendulum {
                    friction_slope: FRICTION_SLOPE * 2.0,
                    ..model()
                }
                .module("acrobot"),
            ),
        ),
        (
            "angle_sum(Direct)",
            emit(
                Pendulum {
                    angle_sum: AngleSum::Direct,
                    ..model()
                }
                .module("acrobot"),
            ),
        ),
        (
            "diff_mode(Forward)",
            emit(base().diff_mode(DiffMode::Forward)),
        ),
        (
            "actuation",
            emit(Pendulum::new(Actuation::Pendubot).module("acrobot")),
        ),
        ("fold_param", emit(base().fold_param("cf1", 0.0))),
    ];
    for (what, src) in &variants {
        assert_ne!(src, &reference, "{what} must change the emitted source");
    }
    // The substeps show in the constant and in the op counts of the integrator.
    assert!(reference.contains("pub const RK4_SUBSTEPS: usize = 1;"));
    assert!(variants[0].1.contains("pub const RK4_SUBSTEPS: usize = 2;"));
    assert!(variants[1]
        .1
        .contains(&format!("T::lit({:?})", FRICTION_SLOPE * 2.0)));
    // Emission is deterministic.
    assert_eq!(emit(base()), reference);
}

#[test]
fn non_finite_constants_are_rejected_with_a_clear_error() {
    for bad in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN] {
        let err = Pendulum {
            friction_slope: bad,
            ..Pendulum::new(Actuation::Acrobot)
        }
        .module("acrobot")
        .emit()
        .expect_err("a non-finite constant must not be emitted");
        match &err {
            CodegenError::NonFiniteConstant { function, value } => {
                assert_eq!(function, "dynamics", "the first function using it is named");
                // A negative infinite factor is emitted as the negation of +inf.
                assert!(
                    !value.is_finite() && value.is_nan() == bad.is_nan(),
                    "{value}"
                );
            }
            other => panic!("wrong error: {other:?}"),
        }
        let msg = err.to_string();
        assert!(
            msg.contains("non-finite constant") && msg.contains("`dynamics`"),
            "{msg}"
        );
    }
}

#[test]
fn invalid_options_are_rejected() {
    let acrobot = || Pendulum::new(Actuation::Acrobot);
    let m = acrobot().module("acrobot").rk4_substeps(0);
    assert!(matches!(m.emit(), Err(CodegenError::Config(_))));
    let m = acrobot().module("not an ident");
    assert!(matches!(m.emit(), Err(CodegenError::Config(_))));
    let dir = std::env::temp_dir().join(format!("mpc-codegen-dup-{}", std::process::id()));
    let dup = Builder::new()
        .module(acrobot().module("a"))
        .module(Pendulum::new(Actuation::Pendubot).module("a"))
        .out_dir(&dir)
        .compile();
    assert!(matches!(dup, Err(CodegenError::Config(_))));
}

#[test]
fn builder_writes_the_modules() {
    let dir = std::env::temp_dir().join(format!("mpc-codegen-builder-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = Builder::new()
        .module(Pendulum::new(Actuation::Pendubot).module("pendubot"))
        .out_dir(&dir)
        .compile()
        .unwrap();
    assert_eq!(out.len(), 1);
    let text = std::fs::read_to_string(dir.join("pendubot.rs")).unwrap();
    assert_eq!(text, generated::source::PENDUBOT);
    assert!(
        !dir.join("op_count.rs").exists(),
        "nothing to include at the crate root: `OpCount` is mpc_runtime's"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The body of `pub fn name` in `src` (from the signature to the closing brace).
fn body<'a>(src: &'a str, name: &str) -> &'a str {
    let start = src
        .find(&format!("pub fn {name}<"))
        .expect("function is emitted");
    let len = src[start..].find("\n}\n").expect("function ends");
    &src[start..start + len]
}

/// The emitted op-count constants agree with the operators and calls in the emitted text, and
/// every sine/cosine pair is one `sin_cos` call.
#[test]
fn op_counts_match_the_emitted_text() {
    let modules = [
        (
            generated::source::ACROBOT,
            &generated::acrobot::OP_COUNTS[..],
        ),
        (
            generated::source::PENDUBOT,
            &generated::pendubot::OP_COUNTS[..],
        ),
        (
            generated::source::TWO_INPUT,
            &generated::two_input::OP_COUNTS[..],
        ),
    ];
    for (src, counts) in modules {
        assert_eq!(counts.len(), 10);
        for (name, ops) in counts {
            let b = body(src, name);
            let n = |pat: &str| b.matches(pat).count();
            assert_eq!(n(" + ") + n(" - "), ops.adds, "{name} adds");
            assert_eq!(n(" * "), ops.muls, "{name} muls");
            assert_eq!(n(" / "), ops.divs, "{name} divs");
            let calls = [".sin_cos()", ".sin()", ".cos()", ".atan()", ".tanh()"];
            assert_eq!(
                calls.iter().map(|c| n(c)).sum::<usize>(),
                ops.trig,
                "{name} trig"
            );
            assert_eq!(n(".sqrt()"), ops.sqrt, "{name} sqrt");
            assert_eq!(n(".powi("), ops.powi, "{name} powi");
        }
        // One RK4 interval: per stage one sin_cos of q1 and one of q2 (q1 + q2 by angle addition)
        // and two friction atans; its sensitivities reuse the same calls.
        for f in ["rk4", "rk4_sensitivity"] {
            let b = body(src, f);
            assert_eq!(b.matches(".sin_cos()").count(), 8, "{f}");
            assert_eq!(
                b.matches(".sin()").count() + b.matches(".cos()").count(),
                0,
                "{f}"
            );
            assert_eq!(b.matches(".atan()").count(), 8, "{f}");
        }
    }
}

#[test]
fn builder_emits_user_defined_function_modules() {
    use mpc_codegen::emit::{Arg, Function, Output};
    use mpc_codegen::expr::{Graph, SymbolKind};
    use mpc_codegen::FunctionModule;
    let mut g = Graph::new();
    let x = g.symbols(SymbolKind::State, 2);
    let dt = g.symbol(SymbolKind::TimeStep, 0);
    let (s, c) = (g.sin(x[0]), g.cos(x[0]));
    let sc = g.mul(s, c);
    let y = g.mul(sc, dt);
    let j = mpc_codegen::diff::jacobian(&mut g, &[y], &x, DiffMode::Auto, &[y]);
    let f = Function {
        name: "pair".into(),
        doc: "`(sin x0 cos x0 dt, its gradient)`.".into(),
        args: vec![
            Arg::array("x", SymbolKind::State, 2),
            Arg::scalar("dt", SymbolKind::TimeStep),
        ],
        output: Output::Tuple(vec![Output::Scalar(y), Output::vector(&j[0])]),
    };
    let dir = std::env::temp_dir().join(format!("mpc-codegen-custom-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let out = Builder::new()
        .module(FunctionModule::new("custom").function(g, f))
        .out_dir(&dir)
        .compile()
        .unwrap();
    let text = std::fs::read_to_string(dir.join("custom.rs")).unwrap();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(text, out[0].source);
    assert!(text.starts_with(HEADER));
    assert!(
        text.contains("pub fn pair<T: Real>(x: &[T; 2], dt: T) -> (T, [T; 2])"),
        "{text}"
    );
    assert_eq!(text.matches(".sin_cos()").count(), 1, "{text}");
    assert!(
        text.contains("T::ZERO"),
        "d/dx1 is a structural zero: {text}"
    );
    assert!(text.contains("pub const PAIR_OPS: mpc_runtime::OpCount"));
    assert_eq!(out[0].functions[0].ops.trig, 1);
}
