//! Gauss-Newton cost terms built symbolically.

use crate::diff::{jacobian, DiffMode};
use crate::expr::{Graph, Id};

/// The Gauss-Newton quadratic model of `1/2 r^T diag(w) r` with respect to `x`.
#[derive(Clone, Debug)]
pub struct GaussNewton {
    /// `1/2 r^T W r`.
    pub value: Id,
    /// `J^T W r`.
    pub grad: Vec<Id>,
    /// `J^T W J` (symmetric; both triangles hold the same nodes).
    pub hess: Vec<Vec<Id>>,
}

/// Builds the Gauss-Newton terms of residuals `r` (weights `w`, one per residual) over `x`.
pub fn gauss_newton(g: &mut Graph, r: &[Id], w: &[Id], x: &[Id], mode: DiffMode) -> GaussNewton {
    assert_eq!(r.len(), w.len(), "one weight per residual");
    let j = jacobian(g, r, x, mode, &[]);
    let wr: Vec<Id> = r.iter().zip(w).map(|(&ri, &wi)| g.mul(wi, ri)).collect();
    let rwr = g.dot(r, &wr);
    let half = g.constant(0.5);
    let value = g.mul(half, rwr);
    let n = x.len();
    let col = |j: &[Vec<Id>], k: usize| -> Vec<Id> { j.iter().map(|row| row[k]).collect() };
    let grad: Vec<Id> = (0..n).map(|k| g.dot(&col(&j, k), &wr)).collect();
    let wj: Vec<Vec<Id>> = j
        .iter()
        .zip(w)
        .map(|(row, &wi)| row.iter().map(|&e| g.mul(wi, e)).collect())
        .collect();
    let zero = g.constant(0.0);
    let mut hess = vec![vec![zero; n]; n];
    let cols: Vec<Vec<Id>> = (0..n).map(|k| col(&j, k)).collect();
    let wcols: Vec<Vec<Id>> = (0..n).map(|k| col(&wj, k)).collect();
    for (a, ca) in cols.iter().enumerate() {
        for (b, cb) in wcols.iter().enumerate().skip(a) {
            let h = g.dot(ca, cb);
            hess[a][b] = h;
            hess[b][a] = h;
        }
    }
    GaussNewton { value, grad, hess }
}
