//! The estimator and the delay compensation of the controller (`docs/estimator.md`), closed
//! loop on the generated models: the EKF's velocity error against the raw measurement's, the
//! disturbance estimate, the delay compensation's exactness, bad covariances, f32 against f64.

use generated::PendulumParams;
use mpc_runtime::nlp::NoClock;
use mpc_runtime::OcpModel;
use pendulum_controller::estimator::{cholesky, Disturbed, Ekf, EkfSettings};
use pendulum_controller::{wrap_pi, ControllerOptions, Estimator, OptionError, NX};
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;

mod common;
use common::{build, Mpc, N};
/// Plant and control step, s (the simulator's, `docs/protocols.md` §1).
const DT: f64 = 0.002;

/// The tuned acrobot without its online identification, which needs a prediction model with
/// runtime parameters: these tests are about the filter and the delay, and predict with the
/// folded and the disturbed modules (`parameter_estimation_needs_runtime_parameters` below).
fn filter_acrobot() -> ControllerOptions<f64, 1, N> {
    let mut o = ControllerOptions::tuned_acrobot();
    o.parameter_estimation = false;
    o
}

fn params() -> [f64; generated::NP] {
    PendulumParams::<f64>::model_1_1().to_array()
}

/// One plant step of model 1.1 with torques `tau` on both joints.
fn plant_step(x: &[f64; NX], tau: &[f64; 2]) -> [f64; NX] {
    generated::two_input::rk4(x, tau, &params(), DT)
}

/// A standard normal draw (Box-Muller).
fn normal(rng: &mut impl Rng) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>();
    let u2: f64 = rng.gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// Velocity-noise sigma of the EKF test, rad/s.
const VELOCITY_SIGMA: f64 = 0.2;
/// The EKF's velocity error must be at most this fraction of the raw measurement's.
const RMS_RATIO: f64 = 1.0 / 3.0;

/// Closed loop, swing-up from hanging down for 4 s with noisy velocities: the velocities the
/// solver gets from the EKF are at most a third as wrong (root mean square) as the measured
/// ones, for both robots; and the run swings up.
#[test]
fn the_ekf_cuts_the_velocity_noise_to_a_third() {
    for (name, options, active) in [
        (
            "pendubot",
            ControllerOptions::<f64, 1, N>::tuned_pendubot(),
            0,
        ),
        ("acrobot", filter_acrobot(), 1),
    ] {
        let mut o = options;
        o.estimator = Estimator::Ekf;
        // The filter alone: the tuned pendubot's delay compensation hands the solver a state
        // ahead of the measured one by design.
        o.delay_compensation = 0.0;
        let p = params();
        let mut c: Box<Mpc<f64, Disturbed<f64, generated::two_input::Model<f64>>>> = build(
            o.clone(),
            Disturbed::new(generated::two_input::Model { p }, o.actuation),
        );
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let (mut raw, mut filtered, mut count) = (0.0, 0.0, 0usize);
        let mut x = [0.0; NX];
        const STEPS: usize = 2000;
        /// The filter's first 0.1 s are not counted (it starts at the raw measurement).
        const SETTLE: usize = 50;
        for k in 0..STEPS {
            let mut z = x;
            for v in &mut z[2..] {
                *v += VELOCITY_SIGMA * normal(&mut rng);
            }
            let tau = c.control(&z, k as f64 * DT, &NoClock);
            if k >= SETTLE {
                let est = c.solver_state();
                for i in 2..NX {
                    raw += (z[i] - x[i]).powi(2);
                    filtered += (est[i] - x[i]).powi(2);
                }
                count += 2;
            }
            x = plant_step(&x, &tau);
            assert_eq!(tau[1 - active], 0.0);
        }
        let (raw, filtered) = (
            (raw / count as f64).sqrt(),
            (filtered / count as f64).sqrt(),
        );
        eprintln!("{name}: velocity RMS error raw {raw:.4}, EKF {filtered:.4} rad/s");
        assert!(
            filtered <= RMS_RATIO * raw,
            "{name}: EKF {filtered} against raw {raw} rad/s"
        );
        // Upright at any whole turn: the tuned pendubot's embedding cost (`wrap_angle`) may
        // swing up either way.
        let up = wrap_pi(x[0] - std::f64::consts::PI).abs() < 0.3 && wrap_pi(x[1]).abs() < 0.3;
        assert!(up, "{name}: not upright after the run: {x:?}");
    }
}

/// Coulomb friction on the elbow in the model-error test, N m: half the robustness sweep's
/// largest (`docs/protocols.md` §4), absent from the prediction model.
const ELBOW_FRICTION: f64 = 0.1;
/// The EKF's velocity error under that model error must be at most this, rad/s: half the
/// velocity noise of [`VELOCITY_SIGMA`] that the filter is there to remove.
const MODEL_ERROR_RMS: f64 = 0.5 * VELOCITY_SIGMA;

/// Closed loop, swing-up from hanging down for 4 s with exact measurements, on a plant with
/// Coulomb friction on the elbow that the prediction model lacks: the velocities the tuned
/// presets' EKF gives the solver stay within [`MODEL_ERROR_RMS`] (root mean square) of the
/// true ones. A filter that trusts its model too much lags behind such a plant (with the
/// default noise model, 0.15 rad/s for both robots; `docs/estimator.md` §4).
#[test]
fn the_ekf_follows_a_plant_its_model_gets_wrong() {
    let mut plant = PendulumParams::<f64>::model_1_1();
    plant.cf2 = ELBOW_FRICTION;
    let plant = plant.to_array();
    for (name, o) in [
        ("pendubot", ControllerOptions::<f64, 1, N>::tuned_pendubot()),
        ("acrobot", filter_acrobot()),
    ] {
        assert_eq!(o.estimator, Estimator::Ekf, "{name}");
        // The filter alone (see `the_ekf_cuts_the_velocity_noise_to_a_third`).
        let mut o = o;
        o.delay_compensation = 0.0;
        let model = Disturbed::new(generated::two_input::Model { p: params() }, o.actuation);
        let mut c = build(o, model);
        let mut x = [0.0; NX];
        let (mut sum, mut count) = (0.0, 0usize);
        const STEPS: usize = 2000;
        /// The filter's first 0.1 s are not counted.
        const SETTLE: usize = 50;
        for k in 0..STEPS {
            let tau = c.control(&x, k as f64 * DT, &NoClock);
            if k >= SETTLE {
                let est = c.solver_state();
                for i in 2..NX {
                    sum += (est[i] - x[i]).powi(2);
                    count += 1;
                }
            }
            x = generated::two_input::rk4(&x, &tau, &plant, DT);
        }
        let rms = (sum / count as f64).sqrt();
        eprintln!("{name}: velocity RMS error {rms:.4} rad/s with the elbow's friction unmodelled");
        assert!(rms <= MODEL_ERROR_RMS, "{name}: {rms} rad/s");
    }
}

/// The constant disturbance torque of the test, N m.
const DISTURBANCE: f64 = 0.3;
/// Allowed error of its estimate, as a fraction.
const DISTURBANCE_TOLERANCE: f64 = 0.1;
/// Time the estimate has, s.
const DISTURBANCE_TIME: f64 = 1.0;

/// Closed loop, balancing from near upright: 0.3 N m on either joint (the active or the
/// passive one) is estimated within 10 % after 1 s, the other joint's estimate stays within
/// the same margin of zero, and the passive joint gets exactly 0 N m throughout.
#[test]
fn a_constant_torque_on_either_joint_is_estimated_within_a_second() {
    for (name, options, active) in [
        (
            "pendubot",
            ControllerOptions::<f64, 1, N>::tuned_pendubot(),
            0,
        ),
        ("acrobot", filter_acrobot(), 1),
    ] {
        for joint in 0..2 {
            let mut o = options.clone();
            o.estimator = Estimator::Ekf;
            o.disturbance_estimation = true;
            // The default noise model, which disturbance estimation is documented with: the
            // tuned presets' velocity process noise (a hundred times more) leaves a constant
            // torque hard to tell from it (`docs/estimator.md` §4).
            let defaults = ControllerOptions::<f64, 1, N>::defaults(o.actuation);
            o.process_noise = defaults.process_noise;
            o.measurement_noise = defaults.measurement_noise;
            // The filter alone (see `the_ekf_cuts_the_velocity_noise_to_a_third`).
            o.delay_compensation = 0.0;
            let p = params();
            let mut c = build(
                o.clone(),
                Disturbed::new(generated::two_input::Model { p }, o.actuation),
            );
            let mut x = [std::f64::consts::PI - 0.05, 0.05, 0.0, 0.0];
            let steps = (DISTURBANCE_TIME / DT).round() as usize;
            for k in 0..steps {
                let mut tau = c.control(&x, k as f64 * DT, &NoClock);
                assert_eq!(tau[1 - active], 0.0, "{name}: torque on the passive joint");
                tau[joint] += DISTURBANCE;
                x = plant_step(&x, &tau);
            }
            let d = c.estimator().disturbance();
            eprintln!(
                "{name}, {DISTURBANCE} N m on joint {}: estimate {d:?}",
                joint + 1
            );
            let margin = DISTURBANCE_TOLERANCE * DISTURBANCE;
            assert!(
                (d[joint] - DISTURBANCE).abs() <= margin && d[1 - joint].abs() <= margin,
                "{name}, joint {}: estimate {d:?}",
                joint + 1
            );
            // The prediction model adds the estimate.
            assert_eq!(c.model().disturbance, d);
        }
    }
}

/// The delay of the exactness test: ten plant steps, s.
const DELAY_STEPS: usize = 10;
/// How exactly the compensated state must match the true one.
const DELAY_TOLERANCE: f64 = 1e-9;

/// The largest entry of `state - truth`, the angles compared modulo `2 pi` (the controller's
/// angles are on a branch of its own: `wrap_measurement`).
fn state_error(state: &[f64; NX], truth: &[f64; NX]) -> f64 {
    (0..NX)
        .map(|i| {
            let e = state[i] - truth[i];
            if i < 2 {
                ((e + PI).rem_euclid(2.0 * PI) - PI).abs()
            } else {
                e.abs()
            }
        })
        .fold(0.0, f64::max)
}

/// Model = plant and a pure delay of the whole state: after the delay window has filled, the
/// state the solver gets equals the true current state to 1e-9, through a swing-up; without
/// the compensation it is off by far more.
#[test]
fn delay_compensation_is_exact_with_the_plant_as_model() {
    for (name, options) in [
        ("pendubot", ControllerOptions::<f64, 1, N>::tuned_pendubot()),
        ("acrobot", filter_acrobot()),
    ] {
        let p = params();
        let model = generated::two_input::Model { p };
        let mut o = options;
        o.delay_compensation = DELAY_STEPS as f64 * DT;
        // The delay is known here; an estimate would be added to it.
        o.delay_estimation = 0.0;
        let mut c = build(o.clone(), Disturbed::new(model, o.actuation));
        let mut history = vec![[0.0; NX]; DELAY_STEPS + 1];
        let mut x = [0.0; NX];
        let (mut worst, mut worst_raw) = (0.0f64, 0.0f64);
        for k in 0..1500 {
            let z = history[history.len() - 1 - DELAY_STEPS];
            let tau = c.control(&z, k as f64 * DT, &NoClock);
            if k > DELAY_STEPS {
                worst = worst.max(state_error(c.solver_state(), &x));
                worst_raw = worst_raw.max(state_error(&z, &x));
            }
            x = model.discrete(&x, &tau, DT);
            history.push(x);
        }
        eprintln!("{name}: largest error {worst:e} compensated, {worst_raw:e} raw");
        assert!(worst <= DELAY_TOLERANCE, "{name}: {worst}");
        assert!(
            worst_raw > 1e3 * DELAY_TOLERANCE,
            "{name}: the delay did nothing"
        );
    }
}

/// Longest delay the estimation test's controller considers, s (the robustness benchmark's
/// longest, `docs/protocols.md` §4).
const LONGEST_DELAY: f64 = 0.04;
/// Time the delay estimate may take to settle in the estimation test, s.
const DELAY_SETTLING: f64 = 1.0;

/// Model = plant, a pure delay of the whole state of 0, 6, 10, 14 and 20 steps and no
/// compensation configured: `delay_estimation` finds the delay within a second of the
/// swing-up (exactly the candidate, never another one after that), the state the solver gets
/// is then the true current state to 1e-9, and without a delay the estimate is zero at every
/// call.
#[test]
fn delay_estimation_finds_a_pure_delay_with_the_plant_as_model() {
    for (name, options) in [
        ("pendubot", ControllerOptions::<f64, 1, N>::tuned_pendubot()),
        ("acrobot", filter_acrobot()),
    ] {
        for steps in [0, 6, 10, 14, 20] {
            let p = params();
            let model = generated::two_input::Model { p };
            let mut o = options.clone();
            o.delay_compensation = 0.0;
            o.delay_estimation = LONGEST_DELAY;
            let mut c = build(o.clone(), Disturbed::new(model, o.actuation));
            let mut history = vec![[0.0; NX]; steps + 1];
            let mut x = [0.0; NX];
            let truth = steps as f64 * DT;
            let mut worst = 0.0f64;
            for k in 0..1500 {
                let t = k as f64 * DT;
                let z = history[history.len() - 1 - steps];
                let tau = c.control(&z, t, &NoClock);
                if steps == 0 {
                    assert_eq!(c.delay(), 0.0, "{name}: a delay found where there is none");
                }
                if t >= DELAY_SETTLING {
                    assert!(
                        (c.delay() - truth).abs() < 1e-12,
                        "{name}, {steps} steps: estimate {} s at {t} s",
                        c.delay()
                    );
                    worst = worst.max(state_error(c.solver_state(), &x));
                }
                x = model.discrete(&x, &tau, DT);
                history.push(x);
            }
            assert!(worst <= DELAY_TOLERANCE, "{name}, {steps} steps: {worst}");
        }
    }
}

#[test]
fn bad_covariances_are_rejected_naming_the_option() {
    type Breaker = fn(&mut ControllerOptions<f64, 1, N>);
    let cases: [(&str, Breaker); 8] = [
        ("process_noise", |o| o.process_noise[2][2] = -1.0),
        ("process_noise", |o| o.process_noise[0][1] = 0.5),
        ("measurement_noise", |o| o.measurement_noise[3][3] = 0.0),
        ("measurement_noise", |o| {
            o.measurement_noise[2][3] = 1.0;
            o.measurement_noise[3][2] = 1.0;
        }),
        ("disturbance_noise", |o| {
            o.disturbance_noise[1][1] = f64::NAN
        }),
        ("delay_compensation", |o| o.delay_compensation = 0.5),
        ("delay_estimation", |o| o.delay_estimation = -0.01),
        ("delay_compensation + delay_estimation", |o| {
            o.delay_compensation = 0.06;
            o.delay_estimation = 0.06;
        }),
    ];
    for (name, break_it) in cases {
        let mut o = ControllerOptions::<f64, 1, N>::tuned_pendubot();
        o.estimator = Estimator::Ekf;
        o.validate().unwrap();
        break_it(&mut o);
        match o.validate() {
            Err(e @ OptionError::OutOfRange { option, .. }) => {
                assert_eq!(option, name);
                let text = e.to_string();
                assert!(text.contains(name), "{text}");
            }
            other => panic!("{name}: {other:?}"),
        }
    }
    // Disturbance estimation needs the filter, and a model that takes joint torques.
    let mut o = ControllerOptions::<f64, 1, N>::tuned_pendubot();
    o.estimator = Estimator::None;
    o.disturbance_estimation = true;
    assert_eq!(
        o.validate(),
        Err(OptionError::Invalid("disturbance_estimation"))
    );
    o.estimator = Estimator::Ekf;
    let plain = generated::pendubot::Model { p: params() };
    assert_eq!(
        Mpc::with_options(o, plain).err(),
        Some(OptionError::Invalid("disturbance_estimation"))
    );
}

/// Relative agreement of the f32 and f64 estimates (state and disturbance), against the size
/// of the state: f32 resolves about 1e-7, the filter's 1 500 updates lose a few digits.
const F32_TOLERANCE: f64 = 1e-3;

/// An f64 closed loop (the controller `c` on `plant`, from hanging down, with noisy velocities)
/// whose measurements and inputs are fed to an f64 filter on `m64` and an f32 filter on `m32`;
/// `check` sees both after every step. Returns the largest difference of their estimates
/// (state relative to its size, disturbance absolute) and the f64 filter.
#[allow(clippy::too_many_arguments)]
fn f32_beside_f64<C, M64, M32>(
    c: &mut Mpc<f64, C>,
    (m64, s64): (&M64, &EkfSettings<f64>),
    (m32, s32): (&M32, &EkfSettings<f32>),
    steps: usize,
    seed: u64,
    plant: impl Fn(&[f64; NX], &[f64; 2]) -> [f64; NX],
    mut check: impl FnMut(usize, &Ekf<f32>),
) -> (f64, Ekf<f64>)
where
    C: OcpModel<f64, NX, 1>,
    M64: OcpModel<f64, NX, 1>,
    M32: OcpModel<f32, NX, 1>,
{
    let (mut e64, mut e32) = (Ekf::<f64>::new(), Ekf::<f32>::new());
    let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
    let mut x = [0.0; NX];
    let mut worst = 0.0f64;
    for k in 0..steps {
        let mut z = x;
        for v in &mut z[2..] {
            *v += VELOCITY_SIGMA * normal(&mut rng);
        }
        let z32 = z.map(|v| v as f32);
        if k == 0 {
            e64.restart(&z, s64);
            e32.restart(&z32, s32);
        } else {
            assert!(e64.update(&z, s64) && e32.update(&z32, s32), "step {k}");
        }
        let tau = c.control(&z, k as f64 * DT, &NoClock);
        let u = [tau[0]];
        assert!(e64.predict(m64, &u, DT, s64));
        assert!(e32.predict(m32, &[u[0] as f32], DT as f32, s32));
        check(k, &e32);
        let (a, b) = (e64.state(), e32.state());
        let scale = 1.0 + a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for i in 0..NX {
            worst = worst.max((a[i] - b[i] as f64).abs() / scale);
        }
        for (d, d32) in e64.disturbance().iter().zip(e32.disturbance()) {
            worst = worst.max((d - d32 as f64).abs());
        }
        x = plant(&x, &tau);
    }
    eprintln!("largest f32 - f64 difference {worst:e}");
    (worst, e64)
}

/// The same measurements and inputs (an f64 swing-up with noisy velocities and 0.3 N m on the
/// passive joint) fed to an f32 and an f64 filter with disturbance states: the estimates agree.
#[test]
fn f32_and_f64_estimates_agree() {
    let p = params();
    let p32 = PendulumParams::<f32>::model_1_1().to_array();
    let o64 = {
        let mut o = ControllerOptions::<f64, 1, N>::tuned_pendubot();
        o.estimator = Estimator::Ekf;
        o.disturbance_estimation = true;
        o
    };
    let o32 = {
        let mut o = ControllerOptions::<f32, 1, N>::tuned_pendubot();
        o.estimator = Estimator::Ekf;
        o.disturbance_estimation = true;
        o
    };
    let (s64, s32) = (o64.ekf_settings(), o32.ekf_settings());
    let m64 = Disturbed::<f64, _>::new(generated::two_input::Model { p }, o64.actuation);
    let m32 = Disturbed::<f32, _>::new(generated::two_input::Model { p: p32 }, o32.actuation);
    let mut c = build(o64.clone(), m64);
    let plant = |x: &[f64; NX], tau: &[f64; 2]| plant_step(x, &[tau[0], tau[1] + DISTURBANCE]);
    let (worst, e64) = f32_beside_f64(
        &mut c,
        (&m64, &s64),
        (&m32, &s32),
        1500,
        3,
        plant,
        |_, _| {},
    );
    assert!(worst <= F32_TOLERANCE, "{worst}");
    assert!(
        e64.disturbance()[1].abs() > 0.1,
        "the disturbance was not seen"
    );
}

/// The firmware's f32 filter over a long closed loop on the robot's model (its friction, the
/// hardware preset's noise model, 5 s of a swing-up and balance against a model 1.0 plant with
/// noisy velocities): the f32 covariance stays symmetric positive definite at every step, and
/// the f32 estimate agrees with the f64 one fed the same measurements and inputs. (The
/// firmware's hardware pendubot runs without the filter for another reason: `docs/estimator.md`
/// §4.)
#[test]
fn the_f32_filter_stays_positive_definite_on_the_robots_model() {
    let p = PendulumParams::<f64>::model_1_0().to_array();
    let p32 = PendulumParams::<f32>::model_1_0().to_array();
    let o64 = ControllerOptions::<f64, 1, N>::hardware_pendubot();
    let o32 = ControllerOptions::<f32, 1, N>::hardware_pendubot();
    let (s64, s32) = (o64.ekf_settings(), o32.ekf_settings());
    let m64 = generated::pendubot_robot::Model { p };
    let m32 = generated::pendubot_robot::Model { p: p32 };
    let mut c = build(o64, m64);
    let plant = |x: &[f64; NX], tau: &[f64; 2]| generated::two_input::rk4(x, tau, &p, DT);
    let positive_definite = |k: usize, e32: &Ekf<f32>| {
        let p32 = e32.covariance();
        let mut block = [[0.0f32; NX]; NX];
        for i in 0..NX {
            for j in 0..NX {
                assert_eq!(p32[i][j], p32[j][i], "step {k}: asymmetric");
                block[i][j] = p32[i][j];
            }
        }
        assert!(cholesky(&block).is_some(), "step {k}: {block:?}");
    };
    let (worst, _) = f32_beside_f64(
        &mut c,
        (&m64, &s64),
        (&m32, &s32),
        2500,
        5,
        plant,
        positive_definite,
    );
    assert!(worst <= F32_TOLERANCE, "{worst}");
}

/// `parameter_estimation` needs a prediction model that takes new parameters at run time: the
/// module with model 1.1's friction and motor inertia folded (`acrobot_sim`) is refused with
/// the option's name, the runtime one (`acrobot`) is taken and starts at its own parameters.
#[test]
fn parameter_estimation_needs_runtime_parameters() {
    let mut o = ControllerOptions::<f64, 1, N>::tuned_acrobot();
    o.parameter_estimation = true;
    let folded = Mpc::with_options(o.clone(), generated::acrobot_sim::Model::new(params()));
    assert_eq!(
        folded.err(),
        Some(OptionError::Invalid("parameter_estimation"))
    );
    let c = build(o, generated::acrobot::Model::new(params()));
    assert_eq!(c.model().p, params());
}
