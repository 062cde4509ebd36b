//! ns per call of the generated functions, and their operation counts.
//!
//! `cargo bench -p generated`. Each figure is the median over `BATCHES` batches of `CALLS` calls
//! cycling through `STATES` pseudo-random states (inputs behind `black_box`), with the fastest
//! batch in parentheses (the least disturbed by other load on the machine).

use std::hint::black_box;
use std::time::Instant;

use generated::{
    acrobot, acrobot_sim, acrobot_sim_identified, pendubot, pendubot_sim, OpCount, PendulumParams,
};
use mpc_runtime::Real;

/// Batches per figure (the median is reported).
const BATCHES: usize = 21;
/// Calls per batch.
const CALLS: usize = 20_000;
/// Distinct states cycled through.
const STATES: usize = 64;
/// Rounds of the interleaved model 1.1 comparison (runtime against folded parameters).
const ROUNDS_1_1: usize = 3;
/// Shooting interval of the controller (s).
const DT: f64 = 0.025;

/// Deterministic states and inputs spread over a swing-up's range.
fn samples<T: Real>() -> Vec<([T; 4], T)> {
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    (0..STATES)
        .map(|_| {
            let x = [3.2 * next(), 3.2 * next(), 8.0 * next(), 8.0 * next()].map(T::lit);
            (x, T::lit(6.0 * next()))
        })
        .collect()
}

/// (median, min) ns per call over the batches.
fn median_ns(mut f: impl FnMut(usize)) -> (f64, f64) {
    let mut t: Vec<f64> = (0..BATCHES)
        .map(|_| {
            let start = Instant::now();
            for i in 0..CALLS {
                f(i);
            }
            start.elapsed().as_nanos() as f64 / CALLS as f64
        })
        .collect();
    t.sort_by(f64::total_cmp);
    (t[BATCHES / 2], t[0])
}

fn cell((median, min): (f64, f64)) -> String {
    format!("{median:.1} ({min:.1})")
}

macro_rules! bench_robot {
    ($m:ident, $t:ty) => {
        bench_robot!($m, $t, model_1_0)
    };
    ($m:ident, $t:ty, $params:ident) => {{
        let p = PendulumParams::<$t>::$params().to_array();
        let xs = samples::<$t>();
        let dt = <$t>::lit(DT);
        let f = median_ns(|i| {
            let (x, u) = &xs[i % STATES];
            black_box($m::dynamics(black_box(x), black_box(&[*u]), black_box(&p)));
        });
        let r = median_ns(|i| {
            let (x, u) = &xs[i % STATES];
            black_box($m::rk4(
                black_box(x),
                black_box(&[*u]),
                black_box(&p),
                black_box(dt),
            ));
        });
        let s = median_ns(|i| {
            let (x, u) = &xs[i % STATES];
            black_box($m::rk4_sensitivity(
                black_box(x),
                black_box(&[*u]),
                black_box(&p),
                black_box(dt),
            ));
        });
        println!(
            "{:<12} {:<4} {:<9} {:>16} {:>16} {:>18}",
            stringify!($m),
            stringify!($t),
            stringify!($params),
            cell(f),
            cell(r),
            cell(s)
        );
    }};
}

fn print_ops(name: &str, counts: &[(&str, OpCount)]) {
    println!("\noperation counts, {name} (RK4 substeps: see RK4_SUBSTEPS)");
    let w = counts.iter().map(|(f, _)| f.len()).max().unwrap_or(0);
    println!(
        "{:<w$} {:>6} {:>6} {:>5} {:>5} {:>5} {:>5} {:>5} {:>6}",
        "function", "adds", "muls", "divs", "negs", "trig", "sqrt", "powi", "total"
    );
    for (f, o) in counts {
        println!(
            "{:<w$} {:>6} {:>6} {:>5} {:>5} {:>5} {:>5} {:>5} {:>6}",
            f,
            o.adds,
            o.muls,
            o.divs,
            o.negs,
            o.trig,
            o.sqrt,
            o.powi,
            o.total()
        );
    }
}

fn main() {
    println!(
        "ns per call, median (min) of {BATCHES} batches x {CALLS} calls, parameters as listed, dt = {DT} s, \
         RK4 substeps {} / {}",
        acrobot::RK4_SUBSTEPS,
        pendubot::RK4_SUBSTEPS
    );
    println!(
        "{:<12} {:<4} {:<9} {:>16} {:>16} {:>18}",
        "module", "type", "params", "f", "rk4", "rk4_sensitivity"
    );
    bench_robot!(acrobot, f64);
    bench_robot!(acrobot, f32);
    bench_robot!(pendubot, f64);
    bench_robot!(pendubot, f32);
    // Model 1.1 (the simulation stage's prediction model): runtime parameters against the
    // modules with its zero parameters folded, interleaved in the same run.
    for _ in 0..ROUNDS_1_1 {
        bench_robot!(acrobot, f64, model_1_1);
        bench_robot!(acrobot_sim, f64, model_1_1);
        bench_robot!(acrobot_sim_identified, f64, model_1_1);
        bench_robot!(pendubot, f64, model_1_1);
        bench_robot!(pendubot_sim, f64, model_1_1);
    }
    bench_robot!(acrobot_sim, f32, model_1_1);
    bench_robot!(pendubot_sim, f32, model_1_1);
    print_ops("acrobot", &acrobot::OP_COUNTS);
    print_ops("acrobot_sim (model 1.1 folded)", &acrobot_sim::OP_COUNTS);
    print_ops(
        "acrobot_sim_identified (model 1.1's Coulomb friction folded)",
        &acrobot_sim_identified::OP_COUNTS,
    );
    print_ops("pendubot", &pendubot::OP_COUNTS);
    print_ops("pendubot_sim (model 1.1 folded)", &pendubot_sim::OP_COUNTS);
}
