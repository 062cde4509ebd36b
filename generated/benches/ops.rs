//! ns per call of the generated functions, and their operation counts.
//!
//! `cargo bench -p generated`. Each figure is the median over `BATCHES` batches of `CALLS` calls
//! cycling through `STATES` pseudo-random states (inputs behind `black_box`), with the fastest
//! batch in parentheses (the least disturbed by other load on the machine).
//!
//! `baseline_*` is the code emitted before the pendulum was defined through the public `Ocp`
//! API (`benches/baseline/`, verbatim), timed in the same run, alternating with today's, so
//! that the two can be compared on a loaded machine; the ratio column is today / baseline.

use std::hint::black_box;
use std::time::Instant;

use generated::{acrobot, pendubot, OpCount, PendulumParams};
use mpc_runtime::Real;

/// The acrobot module as emitted before issue 11.
#[allow(dead_code, clippy::all)]
mod baseline_acrobot {
    include!("baseline/acrobot.rs");
}

/// The pendubot module as emitted before issue 11.
#[allow(dead_code, clippy::all)]
mod baseline_pendubot {
    include!("baseline/pendubot.rs");
}

/// Batches per figure (the median is reported).
const BATCHES: usize = 21;
/// Calls per batch.
const CALLS: usize = 20_000;
/// Distinct states cycled through.
const STATES: usize = 64;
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

/// (median, min) ns per call over the batches of `f` and of `g`, their batches alternating so
/// that both see the same load.
fn paired_ns(mut f: impl FnMut(usize), mut g: impl FnMut(usize)) -> [(f64, f64); 2] {
    let batch = |h: &mut dyn FnMut(usize)| {
        let start = Instant::now();
        for i in 0..CALLS {
            h(i);
        }
        start.elapsed().as_nanos() as f64 / CALLS as f64
    };
    let (mut tf, mut tg) = (Vec::new(), Vec::new());
    for _ in 0..BATCHES {
        tf.push(batch(&mut f));
        tg.push(batch(&mut g));
    }
    [tf, tg].map(|mut t| {
        t.sort_by(f64::total_cmp);
        (t[BATCHES / 2], t[0])
    })
}

fn cell((median, min): (f64, f64)) -> String {
    format!("{median:.1} ({min:.1})")
}

/// Times `dynamics`, `rk4` and `rk4_sensitivity` of module `$m` against `$base`, prints both
/// rows and returns the ratios of the medians, `$m / $base`.
macro_rules! bench_pair {
    ($m:ident, $base:ident, $t:ty) => {{
        let p = PendulumParams::<$t>::model_1_0().to_array();
        let xs = samples::<$t>();
        let dt = <$t>::lit(DT);
        let f = paired_ns(
            |i| {
                let (x, u) = &xs[i % STATES];
                black_box($m::dynamics(black_box(x), black_box(&[*u]), black_box(&p)));
            },
            |i| {
                let (x, u) = &xs[i % STATES];
                black_box($base::dynamics(
                    black_box(x),
                    black_box(&[*u]),
                    black_box(&p),
                ));
            },
        );
        let r = paired_ns(
            |i| {
                let (x, u) = &xs[i % STATES];
                black_box($m::rk4(
                    black_box(x),
                    black_box(&[*u]),
                    black_box(&p),
                    black_box(dt),
                ));
            },
            |i| {
                let (x, u) = &xs[i % STATES];
                black_box($base::rk4(
                    black_box(x),
                    black_box(&[*u]),
                    black_box(&p),
                    black_box(dt),
                ));
            },
        );
        let s = paired_ns(
            |i| {
                let (x, u) = &xs[i % STATES];
                black_box($m::rk4_sensitivity(
                    black_box(x),
                    black_box(&[*u]),
                    black_box(&p),
                    black_box(dt),
                ));
            },
            |i| {
                let (x, u) = &xs[i % STATES];
                black_box($base::rk4_sensitivity(
                    black_box(x),
                    black_box(&[*u]),
                    black_box(&p),
                    black_box(dt),
                ));
            },
        );
        for (k, name) in [stringify!($m), stringify!($base)].into_iter().enumerate() {
            println!(
                "{:<17} {:<4} {:>16} {:>16} {:>18}",
                name,
                stringify!($t),
                cell(f[k]),
                cell(r[k]),
                cell(s[k])
            );
        }
        [f, r, s].map(|[now, base]| now.0 / base.0)
    }};
}

fn print_ops(name: &str, counts: &[(&str, OpCount)]) {
    println!("\noperation counts, {name} (RK4 substeps: see RK4_SUBSTEPS)");
    println!(
        "{:<22} {:>6} {:>6} {:>5} {:>5} {:>5} {:>5} {:>5} {:>6}",
        "function", "adds", "muls", "divs", "negs", "trig", "sqrt", "powi", "total"
    );
    for (f, o) in counts {
        println!(
            "{:<22} {:>6} {:>6} {:>5} {:>5} {:>5} {:>5} {:>5} {:>6}",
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
        "ns per call, median (min) of {BATCHES} batches x {CALLS} calls, model 1.0, dt = {DT} s, \
         RK4 substeps {} / {}",
        acrobot::RK4_SUBSTEPS,
        pendubot::RK4_SUBSTEPS
    );
    println!(
        "{:<17} {:<4} {:>16} {:>16} {:>18}",
        "robot", "type", "f", "rk4", "rk4_sensitivity"
    );
    let pairs = [
        ("acrobot f64", bench_pair!(acrobot, baseline_acrobot, f64)),
        ("acrobot f32", bench_pair!(acrobot, baseline_acrobot, f32)),
        (
            "pendubot f64",
            bench_pair!(pendubot, baseline_pendubot, f64),
        ),
        (
            "pendubot f32",
            bench_pair!(pendubot, baseline_pendubot, f32),
        ),
    ];
    println!("\nratio of medians, today / baseline");
    for (name, [f, r, s]) in pairs {
        println!("{name:<22} {f:>16.3} {r:>16.3} {s:>18.3}");
    }
    print_ops("acrobot", &acrobot::OP_COUNTS);
    print_ops("pendubot", &pendubot::OP_COUNTS);
}
