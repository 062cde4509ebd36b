//! Explicit integrators built symbolically on the graph.

use crate::expr::{Graph, Id};

/// The constants of an RK4 substep: its length `h = dt / substeps`, `h / 2`, `h / 6` and the
/// weight 2 of the middle stages.
struct Steps {
    h: Id,
    h2: Id,
    h6: Id,
    two: Id,
}

impl Steps {
    fn new(g: &mut Graph, dt: Id, substeps: usize) -> Self {
        let inv_n = g.constant(1.0 / substeps as f64);
        let h = if substeps == 1 { dt } else { g.mul(dt, inv_n) };
        let half = g.constant(0.5);
        let sixth = g.constant(1.0 / 6.0);
        let two = g.constant(2.0);
        let h2 = g.mul(h, half);
        let h6 = g.mul(h, sixth);
        Steps { h, h2, h6, two }
    }
}

/// Classical explicit RK4 over one interval of length `dt`, split into `substeps` equal steps, with
/// the input held constant. `f(g, x)` builds the continuous dynamics at state `x`.
///
/// Each substep is `x + h/6 (k1 + 2 k2 + 2 k3 + k4)` with `h = dt / substeps`.
pub fn rk4(
    g: &mut Graph,
    x: &[Id],
    dt: Id,
    substeps: usize,
    f: &mut dyn FnMut(&mut Graph, &[Id]) -> Vec<Id>,
) -> Vec<Id> {
    let Steps { h, h2, h6, two } = Steps::new(g, dt, substeps);
    let mut x: Vec<Id> = x.to_vec();
    for _ in 0..substeps {
        let stage = |g: &mut Graph, k: &[Id], s: Id| -> Vec<Id> {
            x.iter()
                .zip(k)
                .map(|(&xi, &ki)| {
                    let d = g.mul(s, ki);
                    g.add(xi, d)
                })
                .collect()
        };
        let k1 = f(g, &x);
        let x2 = stage(g, &k1, h2);
        let k2 = f(g, &x2);
        let x3 = stage(g, &k2, h2);
        let k3 = f(g, &x3);
        let x4 = stage(g, &k3, h);
        let k4 = f(g, &x4);
        let mut next = Vec::with_capacity(x.len());
        for i in 0..x.len() {
            let mid = g.add(k2[i], k3[i]);
            let mid2 = g.mul(two, mid);
            let ends = g.add(k1[i], k4[i]);
            let sum = g.add(ends, mid2);
            let d = g.mul(h6, sum);
            next.push(g.add(x[i], d));
        }
        x = next;
    }
    x
}

/// The continuous dynamics at a state with its partial derivatives there: `(k, d k / d (x, u))`,
/// one row per state.
pub type StageJacobian = (Vec<Id>, Vec<Vec<Id>>);

/// [`rk4`] with its sensitivities by preaccumulation: `stage(g, x)` builds the continuous
/// dynamics `k` at state `x` together with its partial derivatives `d k / d (x, u)` at that
/// state (one row per state, the `u` columns last; built at symbolic states and rebuilt at `x`,
/// not differentiated on the stage nodes, which depend on `u` themselves), and the stage Jacobians are chained through the RK4 stages as small dense
/// products, `d k_i = J_i (d x_i / d (x, u)) + (0, J_i,u)`. The next state is built exactly as
/// [`rk4`] builds it (the same nodes); the sensitivity is `S = d x_next / d (x, u)`, one row
/// per state, `nu` input columns after the state columns.
///
/// Reverse mode through the whole interval repeats the adjoints of each stage's dynamics for
/// every output; here each stage's dynamics is differentiated once, and the graph's constant
/// folding drops the products with its structural zeros and ones (the rows `d q / d t = dq`, the
/// zero input columns of the first stage).
pub fn rk4_sensitivity(
    g: &mut Graph,
    x: &[Id],
    nu: usize,
    dt: Id,
    substeps: usize,
    stage: &mut dyn FnMut(&mut Graph, &[Id]) -> StageJacobian,
) -> (Vec<Id>, Vec<Vec<Id>>) {
    let nx = x.len();
    let Steps { h, h2, h6, two } = Steps::new(g, dt, substeps);
    let (zero, one) = (g.constant(0.0), g.constant(1.0));
    // `s[i][j] = d x_i / d z_j`, `z = (x, u)`: the identity and zero input columns at the start.
    let mut s: Vec<Vec<Id>> = (0..nx)
        .map(|i| {
            (0..nx + nu)
                .map(|j| if i == j { one } else { zero })
                .collect()
        })
        .collect();
    let mut x: Vec<Id> = x.to_vec();
    // `x + c k` and its sensitivity `s + c dk`, built as `rk4` builds the state.
    let advance = |g: &mut Graph, x: &[Id], s: &[Vec<Id>], k: &[Id], dk: &[Vec<Id>], c: Id| {
        let xs = x
            .iter()
            .zip(k)
            .map(|(&xi, &ki)| {
                let d = g.mul(c, ki);
                g.add(xi, d)
            })
            .collect::<Vec<Id>>();
        let ss = s
            .iter()
            .zip(dk)
            .map(|(si, dki)| {
                si.iter()
                    .zip(dki)
                    .map(|(&a, &b)| {
                        let d = g.mul(c, b);
                        g.add(a, d)
                    })
                    .collect()
            })
            .collect::<Vec<Vec<Id>>>();
        (xs, ss)
    };
    // `k` at the stage state `xs` with its sensitivity `J (s, 0) + (0, J_u)`.
    let mut eval = |g: &mut Graph, xs: &[Id], ss: &[Vec<Id>]| -> StageJacobian {
        let (k, jac) = stage(g, xs);
        let dk = jac
            .iter()
            .map(|row| {
                (0..nx + nu)
                    .map(|j| {
                        let col: Vec<Id> = ss.iter().map(|r| r[j]).collect();
                        let chained = g.dot(&row[..nx], &col);
                        if j < nx {
                            chained
                        } else {
                            g.add(chained, row[j])
                        }
                    })
                    .collect()
            })
            .collect();
        (k, dk)
    };
    for _ in 0..substeps {
        let (k1, d1) = eval(g, &x, &s);
        let (x2, s2) = advance(g, &x, &s, &k1, &d1, h2);
        let (k2, d2) = eval(g, &x2, &s2);
        let (x3, s3) = advance(g, &x, &s, &k2, &d2, h2);
        let (k3, d3) = eval(g, &x3, &s3);
        let (x4, s4) = advance(g, &x, &s, &k3, &d3, h);
        let (k4, d4) = eval(g, &x4, &s4);
        // `x + h/6 ((k1 + k4) + 2 (k2 + k3))`, as `rk4`, and the same combination of the
        // sensitivities.
        let combine = |g: &mut Graph, x: Id, k: [Id; 4]| {
            let mid = g.add(k[1], k[2]);
            let mid2 = g.mul(two, mid);
            let ends = g.add(k[0], k[3]);
            let sum = g.add(ends, mid2);
            let d = g.mul(h6, sum);
            g.add(x, d)
        };
        let next: Vec<Id> = (0..nx)
            .map(|i| combine(g, x[i], [k1[i], k2[i], k3[i], k4[i]]))
            .collect();
        s = (0..nx)
            .map(|i| {
                (0..nx + nu)
                    .map(|j| combine(g, s[i][j], [d1[i][j], d2[i][j], d3[i][j], d4[i][j]]))
                    .collect()
            })
            .collect();
        x = next;
    }
    (x, s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diff::{jacobian, DiffMode};
    use crate::expr::SymbolKind;

    /// `x' = (x1, u - sin x0 - x0 x1)` with its Jacobian in `(x, u)`, written out (the stage
    /// function must give the partial derivatives at its state: reverse mode on the stage
    /// nodes would also follow the input through the earlier stages).
    fn damped(g: &mut Graph, x: &[Id], u: Id) -> StageJacobian {
        let s = g.sin(x[0]);
        let p = g.mul(x[0], x[1]);
        let sp = g.add(s, p);
        let d = g.sub(u, sp);
        let (zero, one) = (g.constant(0.0), g.constant(1.0));
        let c = g.cos(x[0]);
        let cx = g.add(c, x[1]);
        let j10 = g.neg(cx);
        let j11 = g.neg(x[0]);
        (
            vec![x[1], d],
            vec![vec![zero, one, zero], vec![j10, j11, one]],
        )
    }

    /// The chained stage Jacobians give the next state of `rk4` (the same nodes) and the
    /// derivatives of reverse mode through the interval, to rounding, with 1 and 3 substeps.
    #[test]
    fn chained_sensitivity_matches_reverse_mode() {
        for n in [1usize, 3] {
            let mut g = Graph::new();
            let x = g.symbols(SymbolKind::State, 2);
            let u = g.symbol(SymbolKind::Input, 0);
            let dt = g.symbol(SymbolKind::TimeStep, 0);
            let xn = rk4(&mut g, &x, dt, n, &mut |g, x| damped(g, x, u).0);
            let whole = jacobian(&mut g, &xn, &[x[0], x[1], u], DiffMode::Reverse, &[]);
            let (cx, chained) = rk4_sensitivity(&mut g, &x, 1, dt, n, &mut |g, x| damped(g, x, u));
            assert_eq!(cx, xn, "n={n}: the next state is rk4's");
            let at = |s: crate::expr::Symbol| match (s.kind, s.index) {
                (SymbolKind::State, 0) => 0.7,
                (SymbolKind::State, _) => -1.9,
                (SymbolKind::Input, _) => 0.4,
                _ => 0.3,
            };
            for (rw, rc) in whole.iter().zip(&chained) {
                let (w, c) = (g.eval(rw, at), g.eval(rc, at));
                for (a, b) in w.iter().zip(&c) {
                    assert!(
                        (a - b).abs() <= 1e-14 * a.abs().max(1.0),
                        "n={n}: {a} vs {b}"
                    );
                }
            }
        }
    }

    /// On `x' = x` one RK4 step gives the degree-4 Taylor polynomial of `exp(h)`.
    #[test]
    fn rk4_on_linear_ode_is_taylor_polynomial() {
        for n in [1usize, 3] {
            let mut g = Graph::new();
            let x = g.symbol(SymbolKind::State, 0);
            let dt = g.symbol(SymbolKind::TimeStep, 0);
            let out = rk4(&mut g, &[x], dt, n, &mut |_, x| x.to_vec());
            let (x0, t) = (1.3, 0.3);
            let v = g.eval(&out, |s| if s.kind == SymbolKind::State { x0 } else { t })[0];
            let h = t / n as f64;
            let step = 1.0 + h + h * h / 2.0 + h.powi(3) / 6.0 + h.powi(4) / 24.0;
            let want = x0 * step.powi(n as i32);
            assert!((v - want).abs() < 1e-14, "n={n}: {v} vs {want}");
        }
    }
}
