//! Explicit integrators built symbolically on the graph.

use crate::expr::{Graph, Id};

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
    let inv_n = g.constant(1.0 / substeps as f64);
    let h = if substeps == 1 { dt } else { g.mul(dt, inv_n) };
    let half = g.constant(0.5);
    let sixth = g.constant(1.0 / 6.0);
    let two = g.constant(2.0);
    let h2 = g.mul(h, half);
    let h6 = g.mul(h, sixth);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::SymbolKind;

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
