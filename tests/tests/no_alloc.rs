//! No heap allocation during any solve: a counting global allocator watches this thread while
//! the controller runs closed-loop steps with every NLP solver and both QP backends, for both
//! robots, in f64 and f32, without a clock and with a real clock and a tiny time budget (the
//! timeout path); and SQP and SQP-RTI with a path constraint (the unicycle's obstacle) on both
//! QP solvers.

use generated::PendulumParams;
use mpc_runtime::nlp::{Clock, NlpStatus, NoClock, StdClock};
use mpc_runtime::{OcpModel, Real};
use pendulum_controller::{
    ControlStatus, Controller, ControllerOptions, QpBackend, QpSolverKind, SolverType,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Whether this thread's allocations are counted, and how many there were: per thread, so
    /// that tests running in parallel do not see each other's.
    static WATCHING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count_one() {
    if WATCHING.with(|w| w.get()) {
        ALLOCATIONS.with(|a| a.set(a.get() + 1));
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

const N: usize = 20;
const DT: f64 = 0.002;
/// Dense-QP capacity: one input per node plus one slack per soft velocity-bound row.
const NZ: usize = N + 2 * N;
/// Closed-loop steps of each run.
const STEPS: usize = 200;
/// A time budget no solve meets (s): it rounds up to 1 us, so every full solve times out.
const TINY_BUDGET: f64 = 1e-9;

/// Allocations made by `f` on this thread.
fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(|a| a.get());
    WATCHING.with(|w| w.set(true));
    f();
    WATCHING.with(|w| w.set(false));
    ALLOCATIONS.with(|a| a.get()) - before
}

#[test]
fn the_allocator_is_watched() {
    // The test must be able to fail: an allocation is seen.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 16]))) > 0);
}

#[test]
fn no_allocation_in_any_solve() {
    let p64 = PendulumParams::<f64>::model_1_1().to_array();
    let p32 = PendulumParams::<f32>::model_1_1().to_array();
    let clock = StdClock::default();
    for solver in [SolverType::SqpRti, SolverType::Sqp, SolverType::Ddp] {
        for qp in [
            QpSolverKind::FullCondensingActiveSet,
            QpSolverKind::PartialCondensingIpm { block_size: 5 },
        ] {
            let case = |what: &str| format!("{what} with {solver:?} and {qp:?}");
            let pendubot_step = |x: &[f64; 4], u: f64| generated::pendubot::rk4(x, &[u], &p64, DT);
            let acrobot_step = |x: &[f64; 4], u: f64| generated::acrobot::rk4(x, &[u], &p64, DT);
            let pendubot_step32 =
                |x: &[f32; 4], u: f32| generated::pendubot::rk4(x, &[u], &p32, DT as f32);
            let acrobot_step32 =
                |x: &[f32; 4], u: f32| generated::acrobot::rk4(x, &[u], &p32, DT as f32);
            let runs = [
                run(
                    solver,
                    qp,
                    generated::pendubot::Model { p: p64 },
                    0,
                    pendubot_step,
                    None::<&NoClock>,
                ),
                run(
                    solver,
                    qp,
                    generated::acrobot::Model { p: p64 },
                    1,
                    acrobot_step,
                    None::<&NoClock>,
                ),
                run(
                    solver,
                    qp,
                    generated::pendubot::Model { p: p32 },
                    0,
                    pendubot_step32,
                    None::<&NoClock>,
                ),
                run(
                    solver,
                    qp,
                    generated::acrobot::Model { p: p32 },
                    1,
                    acrobot_step32,
                    None::<&NoClock>,
                ),
            ];
            let names = ["pendubot f64", "acrobot f64", "pendubot f32", "acrobot f32"];
            for (name, r) in names.iter().zip(runs) {
                assert_eq!(r.allocations, 0, "{} allocated", case(name));
            }
            let timed = [
                run(
                    solver,
                    qp,
                    generated::pendubot::Model { p: p64 },
                    0,
                    pendubot_step,
                    Some(&clock),
                ),
                run(
                    solver,
                    qp,
                    generated::acrobot::Model { p: p32 },
                    1,
                    acrobot_step32,
                    Some(&clock),
                ),
            ];
            for (name, r) in ["pendubot f64", "acrobot f32"].iter().zip(timed) {
                let name = case(&format!("{name}, real clock"));
                assert_eq!(r.allocations, 0, "{name} allocated");
                // Every full SQP and DDP solve times out. (SQP-RTI checks the budget only in
                // its warm start after a jump, whose status the feedback's replaces.)
                if solver != SolverType::SqpRti {
                    assert!(r.timeouts > 0, "{name}: the timeout path was not taken");
                }
            }
        }
    }
}

/// What a closed-loop run saw.
struct Run {
    allocations: usize,
    /// Calls whose solve ran out of time.
    timeouts: usize,
}

/// A closed-loop run of `model` on `plant` (torque on `active` joint) under the allocation
/// counter: the controller without a clock, or with `clock` and [`TINY_BUDGET`].
fn run<T: Real, M: OcpModel<T, 4, 1>, C: Clock>(
    solver: SolverType,
    qp: QpSolverKind,
    model: M,
    active: usize,
    plant: impl Fn(&[T; 4], T) -> [T; 4],
    clock: Option<&C>,
) -> Run {
    let mut o = if active == 0 {
        ControllerOptions::<T, 1, N>::tuned_pendubot()
    } else {
        ControllerOptions::<T, 1, N>::tuned_acrobot()
    };
    o.solver_type = solver;
    o.qp_solver = qp;
    o.nlp_max_iter = 10;
    if clock.is_some() {
        o.max_solve_time = T::lit(TINY_BUDGET);
    }
    let mut c =
        Box::new(Controller::<_, _, QpBackend<T, 1, N, NZ>, 1, N>::with_options(o, model).unwrap());
    let mut timeouts = 0;
    let mut control = |c: &mut Controller<_, _, _, 1, N>, x: &[T; 4], t: f64| {
        let u = match clock {
            Some(clock) => c.control(x, T::lit(t), clock),
            None => c.control(x, T::lit(t), &NoClock),
        };
        if let ControlStatus::Solved(NlpStatus::Timeout)
        | ControlStatus::Fallback(NlpStatus::Timeout)
        | ControlStatus::Failed(NlpStatus::Timeout) = c.last_status()
        {
            timeouts += 1;
        }
        u
    };
    let mut x = [T::ZERO; 4];
    let allocations = allocations_in(|| {
        for k in 0..STEPS {
            let u = control(&mut c, &x, k as f64 * DT);
            match clock {
                Some(clock) => c.prepare(clock),
                None => c.prepare(&NoClock),
            }
            x = plant(&x, u[active]);
        }
        // A jump in time and state (a reset) and a bad measurement.
        let jump = [2.0, -1.0, 8.0, 3.0].map(T::lit);
        control(&mut c, &jump, 10.0);
        control(
            &mut c,
            &[T::lit(f64::NAN), T::ZERO, T::ZERO, T::ZERO],
            10.002,
        );
        c.reset();
        control(&mut c, &[T::lit(0.1), T::ZERO, T::ZERO, T::ZERO], 0.0);
    });
    Run {
        allocations,
        timeouts,
    }
}

/// The estimator, the disturbance states and the delay compensation on (`docs/estimator.md`),
/// with every NLP solver, in f64 and f32: no allocation either.
#[test]
fn no_allocation_with_the_estimator_on() {
    for solver in [SolverType::SqpRti, SolverType::Sqp, SolverType::Ddp] {
        let a = estimated_run::<f64>(solver);
        assert_eq!(a, 0, "f64 with {solver:?} allocated");
        let a = estimated_run::<f32>(solver);
        assert_eq!(a, 0, "f32 with {solver:?} allocated");
    }
}

/// Allocations of a closed-loop pendubot run with the estimator on, with a jump, a bad
/// measurement and a reset.
fn estimated_run<T: Real>(solver: SolverType) -> usize {
    use pendulum_controller::estimator::Disturbed;
    use pendulum_controller::Estimator;
    /// The compensated delay, s.
    const DELAY: f64 = 0.01;
    let p = PendulumParams::<T>::model_1_1().to_array();
    let mut o = ControllerOptions::<T, 1, N>::tuned_pendubot();
    o.solver_type = solver;
    o.nlp_max_iter = 10;
    o.estimator = Estimator::Ekf;
    o.disturbance_estimation = true;
    o.delay_compensation = T::lit(DELAY);
    let model = Disturbed::new(generated::two_input::Model { p }, o.actuation);
    let mut c =
        Box::new(Controller::<_, _, QpBackend<T, 1, N, NZ>, 1, N>::with_options(o, model).unwrap());
    let mut x = [T::ZERO; 4];
    allocations_in(|| {
        for k in 0..STEPS {
            let tau = c.control(&x, T::lit(k as f64 * DT), &NoClock);
            c.prepare(&NoClock);
            x = generated::two_input::rk4(&x, &tau, &p, T::lit(DT));
        }
        c.control(&[2.0, -1.0, 8.0, 3.0].map(T::lit), T::lit(10.0), &NoClock);
        c.control(
            &[T::lit(f64::NAN), T::ZERO, T::ZERO, T::ZERO],
            T::lit(10.002),
            &NoClock,
        );
        c.reset();
        c.control(&[T::lit(0.1), T::ZERO, T::ZERO, T::ZERO], T::ZERO, &NoClock);
    })
}

/// The unicycle as compiled in this crate: a model with a path constraint (the test uses part
/// of it).
#[allow(dead_code)]
mod unicycle {
    mpc_runtime::include_model!("unicycle");
}

/// Shooting intervals of the unicycle's problem.
const UN: usize = examples::own_model::unicycle::INTERVALS;
/// SQP-RTI steps of the path-constrained runs.
const PATH_STEPS: usize = 40;

/// A full SQP solve, then [`PATH_STEPS`] SQP-RTI steps on the unicycle with its obstacle as a
/// soft path constraint; returns the allocations and how many steps were usable.
fn path_constrained_run<S>(
    solver: &mut mpc_runtime::nlp::sqp::SqpSolver<f64, S, 3, 2, UN, { unicycle::NH }>,
) -> (usize, usize)
where
    S: mpc_runtime::OcpQpSolver<f64, 3, 2, UN, { unicycle::NH }>,
{
    use examples::own_model::unicycle::{parking, CONTROL_DT, PARAMS, START};
    use mpc_runtime::nlp::NlpSolver;
    let model = unicycle::Model::new(PARAMS);
    let def = parking::<UN>();
    let mut usable = 0;
    let n = allocations_in(|| {
        let mut x = START;
        usable += usize::from(solver.solve(&model, &def, &x, 0.0, &NoClock).is_usable());
        for _ in 0..PATH_STEPS {
            x = model.discrete(&x, &solver.iterate().u[0], CONTROL_DT);
            if solver.prepare(&model, &def, CONTROL_DT, &NoClock) == NlpStatus::Success {
                usable += usize::from(solver.feedback(&model, &def, &x, &NoClock).is_usable());
            }
        }
    });
    (n, usable)
}

#[test]
fn no_allocation_with_path_constraints() {
    use mpc_runtime::nlp::sqp::{SqpSettings, SqpSolver};
    use mpc_runtime::qp::{dense_variables, CondensingActiveSet, RiccatiIpm};
    use mpc_runtime::QpSettings;
    const NZ: usize = dense_variables(UN, 2, 0, unicycle::NH);
    let settings = SqpSettings {
        nlp_max_iter: 30,
        ..SqpSettings::default()
    };
    // Built before the watch (and boxed: the solvers are large).
    let qp = CondensingActiveSet::<f64, 3, 2, UN, NZ, { unicycle::NH }>::default();
    let mut active_set = Box::new(SqpSolver::new(settings, qp));
    let qp = RiccatiIpm::<f64, 3, 2, UN, { unicycle::NH }>::new(QpSettings::default(), 5);
    let mut ipm = Box::new(SqpSolver::new(settings, qp));
    for (name, (n, usable)) in [
        ("active set", path_constrained_run(&mut active_set)),
        ("interior point", path_constrained_run(&mut ipm)),
    ] {
        assert_eq!(n, 0, "{name}: {n} allocations");
        assert_eq!(usable, PATH_STEPS + 1, "{name}: unusable steps");
    }
}
