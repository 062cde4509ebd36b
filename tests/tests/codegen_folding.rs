//! Build-time parameter folding (`OcpModule::fold_param`): the `*_sim` modules, with model
//! 1.1's zero friction and motor inertia folded, compute what the runtime-parameter modules compute
//! with model 1.1, ignore the folded entries of `p`, and do less work; so do the
//! `*_sim_identified` modules, with only the Coulomb friction folded, for any values of the
//! parameters the online identification changes.

use generated::{
    acrobot, acrobot_sim, acrobot_sim_identified, pendubot, pendubot_sim, pendubot_sim_identified,
    PendulumParams,
};
use mpc_codegen::CodegenError;

#[allow(dead_code)]
#[path = "../../generated/models/pendulum.rs"]
mod pendulum;
use pendulum::{Actuation, Pendulum};

/// Agreement of folded and runtime parameters (rounding only: folding may reorder sums).
const TOL: f64 = 1e-12;
/// Shooting interval of the controller (s).
const DT: f64 = 0.025;

/// States over a swing-up's range and the same input for both robots.
const STATES: [[f64; 4]; 4] = [
    [0.3, -0.7, 1.1, -2.0],
    [3.0, 0.2, -6.0, 7.5],
    [-2.5, 3.1, 0.0, 0.0],
    [0.0, 0.0, 12.0, -15.0],
];
const U: [f64; 1] = [1.7];

fn close_all(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= TOL * w.abs().max(1.0),
            "{what}[{i}]: folded {g:.17}, runtime {w:.17}"
        );
    }
}

/// The folded entries are those model 1.1 has zero (and nothing else).
#[test]
fn folded_entries_are_model_1_1_zeros() {
    let p = PendulumParams::<f64>::model_1_1().to_array();
    for folded in [acrobot_sim::FOLDED_PARAMS, pendubot_sim::FOLDED_PARAMS] {
        let idx: Vec<usize> = folded.iter().map(|&(i, _)| i).collect();
        assert_eq!(idx, [8, 9, 10, 11, 12], "b1, b2, cf1, cf2, Ir");
        for &(i, v) in folded {
            assert_eq!(p[i], v, "p[{i}]");
        }
    }
    assert!(acrobot::FOLDED_PARAMS.is_empty() && pendubot::FOLDED_PARAMS.is_empty());
    for folded in [
        acrobot_sim_identified::FOLDED_PARAMS,
        pendubot_sim_identified::FOLDED_PARAMS,
    ] {
        assert_eq!(folded, [(10, 0.0), (11, 0.0)], "cf1, cf2");
    }
}

/// Model 1.1 with what the online identification changes moved off its nominal values
/// (inertial parameters, motor inertia, damping), as `pendulum/src/identification.rs` maps them.
fn identified_model_1_1() -> [f64; generated::NP] {
    let mut p = PendulumParams::<f64>::model_1_1();
    p.i1 *= 0.9;
    p.i2 *= 1.1;
    p.r1 *= 0.95;
    p.r2 *= 1.2;
    p.ir = 2e-4;
    p.b1 = 0.05;
    p.b2 = -0.02;
    p.to_array()
}

macro_rules! agree {
    ($full:ident, $sim:ident, $p:expr) => {{
        let p = $p;
        // Model 1.0's friction and motor inertia: the folded module must ignore them.
        let mut q = p;
        let p10 = PendulumParams::<f64>::model_1_0().to_array();
        for &(i, _) in $sim::FOLDED_PARAMS {
            q[i] = p10[i];
        }
        let name = stringify!($sim);
        for x in &STATES {
            let a = $sim::rk4_sensitivity(x, &U, &q, DT);
            let b = $full::rk4_sensitivity(x, &U, &p, DT);
            close_all(&a.x_next, &b.x_next, &format!("{name} x_next"));
            close_all(a.a.as_flattened(), b.a.as_flattened(), &format!("{name} A"));
            close_all(a.b.as_flattened(), b.b.as_flattened(), &format!("{name} B"));
            close_all(
                &$sim::rk4(x, &U, &q, DT),
                &$full::rk4(x, &U, &p, DT),
                &format!("{name} rk4"),
            );
            close_all(
                &$sim::dynamics(x, &U, &q),
                &$full::dynamics(x, &U, &p),
                &format!("{name} f"),
            );
            let (xr, w) = ([core::f64::consts::PI, 0.0, 0.0, 0.0], [1.0, 2.0, 3.0, 4.0]);
            let (c, d) = (
                $sim::state_cost_energy(x, &xr, &w, &q),
                $full::state_cost_energy(x, &xr, &w, &p),
            );
            close_all(&c.grad, &d.grad, &format!("{name} energy cost gradient"));
            close_all(
                c.hess.as_flattened(),
                d.hess.as_flattened(),
                &format!("{name} energy cost Hessian"),
            );
            // With model 1.0's friction the runtime module differs: folding is real.
            let e = $full::rk4(x, &U, &q, DT);
            assert!(
                (0..4).any(|i| (e[i] - b.x_next[i]).abs() > 1e3 * TOL),
                "{name}: friction changes the runtime module's step at {x:?}"
            );
        }
        // Folding removes the friction's atan calls and some arithmetic.
        let ops = |c: &[(&str, generated::OpCount)]| {
            c.iter()
                .find(|(f, _)| *f == "rk4_sensitivity")
                .map(|(_, o)| (o.trig, o.total()))
                .unwrap()
        };
        let (trig_sim, total_sim) = ops(&$sim::OP_COUNTS);
        let (trig_full, total_full) = ops(&$full::OP_COUNTS);
        assert!(
            trig_sim < trig_full && total_sim < total_full,
            "{name}: {trig_sim}/{total_sim} calls/ops against {trig_full}/{total_full}"
        );
    }};
}

#[test]
fn folded_modules_agree_with_runtime_parameters() {
    let model_1_1 = PendulumParams::<f64>::model_1_1().to_array();
    agree!(acrobot, acrobot_sim, model_1_1);
    agree!(pendubot, pendubot_sim, model_1_1);
    agree!(acrobot, acrobot_sim_identified, model_1_1);
    agree!(pendubot, pendubot_sim_identified, model_1_1);
    agree!(acrobot, acrobot_sim_identified, identified_model_1_1());
    agree!(pendubot, pendubot_sim_identified, identified_model_1_1());
}

/// Folding only the Coulomb friction drops terms that are exactly zero (`0 * atan(..)`) and
/// reorders nothing else: the identified modules' steps are those of the runtime-parameter
/// modules to the bit. Their sensitivities chain the stage Jacobians (`generated/build.rs`),
/// the runtime-parameter modules' are reverse mode through the interval: the same derivatives,
/// rounded differently.
#[test]
fn identified_modules_match_the_runtime_modules_exactly() {
    let p = identified_model_1_1();
    macro_rules! exact {
        ($full:ident, $folded:ident) => {
            for x in &STATES {
                let a = $folded::rk4_sensitivity(x, &U, &p, DT);
                let b = $full::rk4_sensitivity(x, &U, &p, DT);
                let name = stringify!($folded);
                assert_eq!(a.x_next, b.x_next, "{name} x_next");
                close_all(a.a.as_flattened(), b.a.as_flattened(), &format!("{name} A"));
                close_all(a.b.as_flattened(), b.b.as_flattened(), &format!("{name} B"));
                assert_eq!($folded::rk4(x, &U, &p, DT), $full::rk4(x, &U, &p, DT));
                assert_eq!($folded::dynamics(x, &U, &p), $full::dynamics(x, &U, &p));
            }
        };
    }
    exact!(acrobot, acrobot_sim_identified);
    exact!(pendubot, pendubot_sim_identified);
}

/// The sim modules' linearisation of a node in one call (`OcpModule::fuse_state_costs`: the
/// embedding and energy terms with the interval) gives what the two calls give, to the bit, in
/// f64 and f32; the linear term, which shares nothing with the interval, has no such call.
#[test]
fn fused_state_costs_are_the_two_calls_to_the_bit() {
    use generated::cost_term::{EMBEDDING, ENERGY, LINEAR};
    use mpc_runtime::OcpModel;
    macro_rules! fused {
        ($m:ident, $t:ty) => {{
            let model = $m::Model::<$t>::new(PendulumParams::<$t>::model_1_1().to_array());
            const { assert!(<$m::Model<$t> as OcpModel<$t, 4, 1>>::FUSED_STATE_COSTS) };
            let (xr, w) = (
                [3.1, 0.0, 0.0, 0.0].map(|v: f64| v as $t),
                [1.0, 2.0, 3.0, 4.0].map(|v: f64| v as $t),
            );
            let (u, dt) = (U.map(|v| v as $t), DT as $t);
            for x in &STATES {
                let x = x.map(|v| v as $t);
                for term in [EMBEDDING, ENERGY] {
                    let (s, q) = model
                        .sensitivity_and_state_cost(term, &x, &u, dt, &xr, &w)
                        .expect("fused");
                    let (s2, q2) = (
                        model.discrete_sensitivity(&x, &u, dt),
                        model.state_cost(term, &x, &xr, &w),
                    );
                    let name = stringify!($m);
                    assert_eq!((s.x_next, s.a, s.b), (s2.x_next, s2.a, s2.b), "{name}");
                    assert_eq!(
                        (q.value, q.grad, q.hess),
                        (q2.value, q2.grad, q2.hess),
                        "{name}"
                    );
                }
                assert!(model
                    .sensitivity_and_state_cost(LINEAR, &x, &u, dt, &xr, &w)
                    .is_none());
            }
        }};
    }
    fused!(acrobot_sim, f64);
    fused!(pendubot_sim, f64);
    fused!(acrobot_sim_identified, f64);
    fused!(pendubot_sim_identified, f64);
    fused!(acrobot_sim, f32);
    fused!(pendubot_sim, f32);
    // The runtime-parameter modules do not fuse.
    const { assert!(!<acrobot::Model<f64> as OcpModel<f64, 4, 1>>::FUSED_STATE_COSTS) };
}

#[test]
fn non_finite_folded_value_is_refused() {
    for v in [f64::NAN, f64::INFINITY] {
        let r = Pendulum::new(Actuation::Acrobot)
            .module("m")
            .fold_param("cf1", v)
            .emit();
        match r {
            Err(CodegenError::Config(m)) => assert!(m.contains("cf1"), "{m}"),
            other => panic!("expected a config error, got {:?}", other.map(|e| e.name)),
        }
    }
}

/// Folding a parameter twice keeps the last value; a negative value is emitted as such.
#[test]
fn fold_param_replaces_and_lists_values() {
    let src = Pendulum::new(Actuation::Pendubot)
        .module("m")
        .fold_param("g", 1.0)
        .fold_param("g", -9.5)
        .emit()
        .expect("emission succeeds")
        .source;
    let line = src
        .lines()
        .skip_while(|l| !l.contains("FOLDED_PARAMS"))
        .take(3)
        .collect::<String>();
    assert!(line.contains("(14, -9.5)"), "{line}");
    assert!(!line.contains("1.0"), "{line}");
}

/// A name that is not one of the model's parameters is refused, naming it.
#[test]
fn folding_an_unknown_parameter_is_refused() {
    let r = Pendulum::new(Actuation::Acrobot)
        .module("m")
        .fold_param("mass", 1.0)
        .emit();
    match r {
        Err(CodegenError::Config(m)) => assert!(m.contains("`mass`"), "{m}"),
        other => panic!("expected a config error, got {:?}", other.map(|e| e.name)),
    }
}
