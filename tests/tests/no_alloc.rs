//! No heap allocation during any solve: a counting global allocator watches this thread while
//! the controller runs closed-loop steps with every NLP solver and both QP backends.

use generated::PendulumParams;
use mpc_runtime::controller::{Controller, ControllerOptions, QpBackend, QpSolverKind, SolverType};
use mpc_runtime::nlp::NoClock;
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
    let p = PendulumParams::<f64>::model_1_1().to_array();
    for solver in [SolverType::SqpRti, SolverType::Sqp, SolverType::Ddp] {
        for qp in [
            QpSolverKind::FullCondensingActiveSet,
            QpSolverKind::PartialCondensingIpm { block_size: 5 },
        ] {
            let mut o = ControllerOptions::<f64, 1, N>::tuned_pendubot();
            o.solver_type = solver;
            o.qp_solver = qp;
            o.nlp_max_iter = 10;
            let model = generated::pendubot::Model { p };
            let mut c = Box::new(
                Controller::<_, _, QpBackend<f64, 1, N, 60>, 1, N>::with_options(o, model).unwrap(),
            );
            let mut x = [0.0, 0.0, 0.0, 0.0];
            let count = allocations_in(|| {
                for k in 0..200 {
                    let u = c.control(&x, k as f64 * DT, &NoClock);
                    c.prepare();
                    // A crude plant: the model's own interval step.
                    x = generated::pendubot::rk4(&x, &[u[0]], &p, DT);
                }
                // A jump in time and state (a reset) and a bad measurement.
                c.control(&[2.0, -1.0, 8.0, 3.0], 10.0, &NoClock);
                c.control(&[f64::NAN, 0.0, 0.0, 0.0], 10.002, &NoClock);
                c.reset();
                c.control(&[0.1, 0.0, 0.0, 0.0], 0.0, &NoClock);
            });
            assert_eq!(count, 0, "{solver:?} with {qp:?} allocated");
        }
    }
}
