//! Symbolic differentiation on the expression graph.
//!
//! Both modes build their results as new nodes of the same graph, so derivatives share
//! subexpressions with the function (e.g. `d sin a / d a = cos a` reuses the argument `a`, and the
//! emitter pairs that `cos a` with the `sin a` of the function into one `sin_cos`). Each node's local
//! partial derivatives are built once and hash-consed, so they are shared by all seeds.
//!
//! [`DiffMode::Forward`] pushes one tangent per input through the graph; its cost grows with the
//! number of inputs. [`DiffMode::Reverse`] pulls one adjoint per output back; its cost grows with the
//! number of outputs. Zero tangents/adjoints are skipped, so structural sparsity is exploited in both.
//! Which one is cheaper is measured rather than guessed: [`jacobian`] with [`DiffMode::Auto`] builds
//! both and keeps the one with fewer new operation nodes (see `crate::pendulum` for the figures on
//! the RK4 sensitivities).

use crate::expr::{Graph, Id, Node};

/// How a Jacobian is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DiffMode {
    /// Forward mode: one tangent sweep per input.
    Forward,
    /// Reverse mode: one adjoint sweep per output.
    Reverse,
    /// Build both and keep the one that adds fewer operation nodes to the graph.
    #[default]
    Auto,
}

/// The local partial derivatives `d node / d child` of a node, one per child.
fn partials(g: &mut Graph, id: Id) -> Vec<(Id, Id)> {
    match g.node(id) {
        Node::Const(_) | Node::Sym(_) => Vec::new(),
        Node::Add(a, b) => {
            let one = g.constant(1.0);
            vec![(a, one), (b, one)]
        }
        Node::Sub(a, b) => {
            let one = g.constant(1.0);
            let m_one = g.constant(-1.0);
            vec![(a, one), (b, m_one)]
        }
        Node::Mul(a, b) => vec![(a, b), (b, a)],
        Node::Div(a, b) => {
            // d(a/b)/da = 1/b, d(a/b)/db = -(a/b)/b.
            let one = g.constant(1.0);
            let inv = g.div(one, b);
            let q = g.mul(id, inv);
            let nq = g.neg(q);
            vec![(a, inv), (b, nq)]
        }
        Node::Neg(a) => vec![(a, g.constant(-1.0))],
        Node::Sin(a) => vec![(a, g.cos(a))],
        Node::Cos(a) => {
            let s = g.sin(a);
            vec![(a, g.neg(s))]
        }
        Node::Atan(a) => {
            let one = g.constant(1.0);
            let a2 = g.powi(a, 2);
            let den = g.add(one, a2);
            vec![(a, g.div(one, den))]
        }
        Node::Tanh(a) => {
            let one = g.constant(1.0);
            let t2 = g.powi(id, 2);
            vec![(a, g.sub(one, t2))]
        }
        Node::Sqrt(a) => {
            let half = g.constant(0.5);
            vec![(a, g.div(half, id))]
        }
        Node::Powi(a, n) => {
            let k = g.constant(f64::from(n));
            let p = g.powi(a, n - 1);
            vec![(a, g.mul(k, p))]
        }
    }
}

/// Multiplies a derivative by a local partial, treating `None` as zero.
fn scaled(g: &mut Graph, d: Option<Id>, partial: Id) -> Option<Id> {
    d.map(|d| g.mul(d, partial))
}

fn accumulate(g: &mut Graph, acc: Option<Id>, term: Option<Id>) -> Option<Id> {
    match (acc, term) {
        (Some(a), Some(t)) => Some(g.add(a, t)),
        (a, None) => a,
        (None, t) => t,
    }
}

/// Forward mode: `J[i][j] = d outputs[i] / d wrt[j]`, one tangent sweep per `wrt[j]`.
pub fn jacobian_forward(g: &mut Graph, outputs: &[Id], wrt: &[Id]) -> Vec<Vec<Id>> {
    let n0 = g.len();
    let mask = g.reachable(outputs);
    let mut part: Vec<Option<Vec<(Id, Id)>>> = vec![None; n0];
    let zero = g.constant(0.0);
    let mut jac = vec![vec![zero; wrt.len()]; outputs.len()];
    for (j, &seed) in wrt.iter().enumerate() {
        let mut tan: Vec<Option<Id>> = vec![None; n0];
        if seed.index() < n0 {
            tan[seed.index()] = Some(g.constant(1.0));
        }
        for i in 0..n0 {
            if !mask[i] || i == seed.index() {
                continue;
            }
            let id = Id::from_index(i);
            let children = g.node(id).children();
            if children.iter().all(|c| tan[c.index()].is_none()) {
                continue;
            }
            if part[i].is_none() {
                part[i] = Some(partials(g, id));
            }
            let ps = part[i].clone().unwrap_or_default();
            let mut acc = None;
            for (child, p) in ps {
                let term = scaled(g, tan[child.index()], p);
                acc = accumulate(g, acc, term);
            }
            tan[i] = acc;
        }
        for (row, &out) in jac.iter_mut().zip(outputs) {
            row[j] = tan[out.index()].unwrap_or(zero);
        }
    }
    jac
}

/// Reverse mode: `J[i][j] = d outputs[i] / d wrt[j]`, one adjoint sweep per `outputs[i]`.
pub fn jacobian_reverse(g: &mut Graph, outputs: &[Id], wrt: &[Id]) -> Vec<Vec<Id>> {
    let n0 = g.len();
    let zero = g.constant(0.0);
    let mut part: Vec<Option<Vec<(Id, Id)>>> = vec![None; n0];
    let mut jac = Vec::with_capacity(outputs.len());
    for &out in outputs {
        let mask = g.reachable(&[out]);
        let mut adj: Vec<Option<Id>> = vec![None; n0];
        adj[out.index()] = Some(g.constant(1.0));
        for i in (0..=out.index()).rev() {
            if !mask[i] {
                continue;
            }
            let Some(a) = adj[i] else { continue };
            let id = Id::from_index(i);
            if g.node(id).children().is_empty() {
                continue;
            }
            if part[i].is_none() {
                part[i] = Some(partials(g, id));
            }
            let ps = part[i].clone().unwrap_or_default();
            for (child, p) in ps {
                let term = g.mul(a, p);
                adj[child.index()] = accumulate(g, adj[child.index()], Some(term));
            }
        }
        jac.push(
            wrt.iter()
                .map(|w| adj.get(w.index()).copied().flatten().unwrap_or(zero))
                .collect(),
        );
    }
    jac
}

/// The number of operation nodes (everything but constants and symbols) reachable from `outputs`.
pub fn op_nodes(g: &Graph, outputs: &[Id]) -> usize {
    let mask = g.reachable(outputs);
    mask.iter()
        .enumerate()
        .filter(|&(i, &m)| m && !matches!(g.node(Id::from_index(i)), Node::Const(_) | Node::Sym(_)))
        .count()
}

/// `J[i][j] = d outputs[i] / d wrt[j]` in the given mode. `wrt` must be symbols (or any nodes:
/// the derivative is then taken with respect to that node, holding its own inputs fixed).
///
/// With [`DiffMode::Auto`] both modes are built on copies and the one whose Jacobian, together
/// with `keep` (the other outputs emitted alongside), needs fewer operation nodes is kept.
pub fn jacobian(
    g: &mut Graph,
    outputs: &[Id],
    wrt: &[Id],
    mode: DiffMode,
    keep: &[Id],
) -> Vec<Vec<Id>> {
    match mode {
        DiffMode::Forward => jacobian_forward(g, outputs, wrt),
        DiffMode::Reverse => jacobian_reverse(g, outputs, wrt),
        DiffMode::Auto => {
            let mut gf = g.clone();
            let jf = jacobian_forward(&mut gf, outputs, wrt);
            let mut gr = g.clone();
            let jr = jacobian_reverse(&mut gr, outputs, wrt);
            let count = |gg: &Graph, j: &[Vec<Id>]| {
                let mut all: Vec<Id> = j.iter().flatten().copied().collect();
                all.extend_from_slice(keep);
                op_nodes(gg, &all)
            };
            if count(&gf, &jf) <= count(&gr, &jr) {
                *g = gf;
                jf
            } else {
                *g = gr;
                jr
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::SymbolKind;

    /// Builds `f(x, y) = [sin(x*y) + atan(x)/y, sqrt(x) * tanh(y)^3 - cos(x)]` and checks both
    /// modes against central finite differences of the graph itself.
    #[test]
    fn derivative_rules_match_finite_differences() {
        for mode in [DiffMode::Forward, DiffMode::Reverse, DiffMode::Auto] {
            let mut g = Graph::new();
            let x = g.symbol(SymbolKind::State, 0);
            let y = g.symbol(SymbolKind::State, 1);
            let xy = g.mul(x, y);
            let s = g.sin(xy);
            let a = g.atan(x);
            let q = g.div(a, y);
            let f0 = g.add(s, q);
            let r = g.sqrt(x);
            let t = g.tanh(y);
            let t3 = g.powi(t, 3);
            let m = g.mul(r, t3);
            let c = g.cos(x);
            let nd = g.neg(c);
            let f1 = g.add(m, nd);
            let outs = [f0, f1];
            let jac = jacobian(&mut g, &outs, &[x, y], mode, &[]);
            let at = [0.8, -1.7];
            let val = |gg: &Graph, ids: &[Id], v: [f64; 2]| gg.eval(ids, |s| v[s.index]);
            let h = 1e-6;
            for (i, row) in jac.iter().enumerate() {
                let got = val(&g, row, at);
                for j in 0..2 {
                    let mut p = at;
                    let mut m = at;
                    p[j] += h;
                    m[j] -= h;
                    let fd = (val(&g, &outs, p)[i] - val(&g, &outs, m)[i]) / (2.0 * h);
                    assert!(
                        (got[j] - fd).abs() <= 1e-7 * (1.0 + fd.abs()),
                        "{mode:?} d f{i}/d x{j}: {} vs fd {fd}",
                        got[j]
                    );
                }
            }
        }
    }

    #[test]
    fn structural_zeros_stay_constant() {
        let mut g = Graph::new();
        let x = g.symbol(SymbolKind::State, 0);
        let y = g.symbol(SymbolKind::State, 1);
        let f = g.sin(x);
        for mode in [DiffMode::Forward, DiffMode::Reverse] {
            let j = jacobian(&mut g, &[f], &[x, y], mode, &[]);
            assert_eq!(
                g.as_const(j[0][1]),
                Some(0.0),
                "{mode:?}: d sin x / d y is exactly 0"
            );
            assert_eq!(
                j[0][0],
                g.cos(x),
                "{mode:?}: d sin x / d x is the node cos x"
            );
        }
    }

    #[test]
    fn product_rule_and_quotient_rule_are_exact_nodes() {
        let mut g = Graph::new();
        let x = g.symbol(SymbolKind::State, 0);
        let y = g.symbol(SymbolKind::State, 1);
        let p = g.mul(x, y);
        let j = jacobian_forward(&mut g, &[p], &[x, y]);
        assert_eq!(j[0], vec![y, x]);
        let one = g.constant(1.0);
        let q = g.div(one, y);
        let j = jacobian_reverse(&mut g, &[q], &[y]);
        let v = g.eval(&[j[0][0]], |_| 2.0);
        assert_eq!(v[0], -0.25);
    }
}
