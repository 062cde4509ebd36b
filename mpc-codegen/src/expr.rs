//! The symbolic scalar expression graph.
//!
//! Nodes live in an arena ([`Graph`]); every node is hash-consed, so building the same expression
//! twice returns the same [`Id`] and common subexpressions are shared by construction. Children are
//! always created before their parents, so arena order is a topological order. The constructors
//! fold constants and apply the trivial algebraic identities (`x*0`, `x*1`, `x+0`, `x-0`, `x/1`,
//! `0/x`, `-(-x)`, ...), which keeps derivative graphs small.

use std::collections::HashMap;
use std::fmt;

/// The handle of a node in a [`Graph`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Id(u32);

impl Id {
    /// The arena index of the node.
    pub fn index(self) -> usize {
        self.0 as usize
    }

    pub(crate) fn from_index(i: usize) -> Id {
        Id(u32::try_from(i).expect("expression graph exceeds u32 nodes"))
    }
}

/// What a symbol stands for: it decides the argument it is read from in emitted code.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum SymbolKind {
    /// A state `x[i]`.
    State,
    /// An input `u[i]`.
    Input,
    /// A model parameter `p[i]`.
    Param,
    /// The shooting interval length `dt`.
    TimeStep,
    /// A cost weight `w[i]`.
    Weight,
    /// A reference state `x_ref[i]`.
    Reference,
}

/// A symbol: a runtime input of a generated function.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Symbol {
    /// Which argument the symbol belongs to.
    pub kind: SymbolKind,
    /// Its index in that argument (0 for scalar arguments).
    pub index: usize,
}

/// An `f64` constant, hashed by its bits (`-0.0` is normalised to `0.0`).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Constant(u64);

impl Constant {
    /// Wraps a value.
    pub fn new(value: f64) -> Self {
        let v = if value == 0.0 { 0.0 } else { value };
        Constant(v.to_bits())
    }
    /// The value.
    pub fn value(self) -> f64 {
        f64::from_bits(self.0)
    }
}

impl fmt::Debug for Constant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.value())
    }
}

/// One node of the graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Node {
    /// A constant.
    Const(Constant),
    /// A runtime input.
    Sym(Symbol),
    /// `a + b` (operands in canonical order).
    Add(Id, Id),
    /// `a - b`.
    Sub(Id, Id),
    /// `a * b` (operands in canonical order).
    Mul(Id, Id),
    /// `a / b`.
    Div(Id, Id),
    /// `-a`.
    Neg(Id),
    /// `sin a`.
    Sin(Id),
    /// `cos a`.
    Cos(Id),
    /// `atan a`.
    Atan(Id),
    /// `tanh a`.
    Tanh(Id),
    /// `sqrt a`.
    Sqrt(Id),
    /// `a^n` for an integer `n` (never 0 or 1 after simplification).
    Powi(Id, i32),
}

impl Node {
    /// The children of the node, in order.
    pub fn children(&self) -> Vec<Id> {
        match *self {
            Node::Const(_) | Node::Sym(_) => Vec::new(),
            Node::Add(a, b) | Node::Sub(a, b) | Node::Mul(a, b) | Node::Div(a, b) => vec![a, b],
            Node::Neg(a)
            | Node::Sin(a)
            | Node::Cos(a)
            | Node::Atan(a)
            | Node::Tanh(a)
            | Node::Sqrt(a)
            | Node::Powi(a, _) => vec![a],
        }
    }
}

/// A hash-consed arena of scalar expressions.
#[derive(Clone, Debug, Default)]
pub struct Graph {
    nodes: Vec<Node>,
    index: HashMap<Node, Id>,
}

impl Graph {
    /// An empty graph.
    pub fn new() -> Self {
        Self::default()
    }

    /// The number of nodes.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True when the graph has no nodes.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// The node behind an id.
    pub fn node(&self, id: Id) -> Node {
        self.nodes[id.index()]
    }

    /// The value of a constant node, `None` otherwise.
    pub fn as_const(&self, id: Id) -> Option<f64> {
        match self.node(id) {
            Node::Const(c) => Some(c.value()),
            _ => None,
        }
    }

    fn is_const(&self, id: Id, value: f64) -> bool {
        self.as_const(id) == Some(value)
    }

    /// Interns a node without simplification (the constructors below simplify first).
    fn intern(&mut self, node: Node) -> Id {
        if let Some(&id) = self.index.get(&node) {
            return id;
        }
        let id = Id(u32::try_from(self.nodes.len()).expect("expression graph exceeds u32 nodes"));
        self.nodes.push(node);
        self.index.insert(node, id);
        id
    }

    /// A constant.
    pub fn constant(&mut self, value: f64) -> Id {
        self.intern(Node::Const(Constant::new(value)))
    }

    /// A symbol.
    pub fn symbol(&mut self, kind: SymbolKind, index: usize) -> Id {
        self.intern(Node::Sym(Symbol { kind, index }))
    }

    /// `n` consecutive symbols of one kind, indices `0..n`.
    pub fn symbols(&mut self, kind: SymbolKind, n: usize) -> Vec<Id> {
        (0..n).map(|i| self.symbol(kind, i)).collect()
    }

    fn neg_arg(&self, id: Id) -> Option<Id> {
        match self.node(id) {
            Node::Neg(a) => Some(a),
            _ => None,
        }
    }

    /// `a + b`.
    pub fn add(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(x + y);
        }
        if self.is_const(a, 0.0) {
            return b;
        }
        if self.is_const(b, 0.0) {
            return a;
        }
        if let Some(c) = self.neg_arg(b) {
            return self.sub(a, c);
        }
        if let Some(c) = self.neg_arg(a) {
            return self.sub(b, c);
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.intern(Node::Add(a, b))
    }

    /// `a - b`.
    pub fn sub(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(x - y);
        }
        if a == b {
            return self.constant(0.0);
        }
        if self.is_const(b, 0.0) {
            return a;
        }
        if self.is_const(a, 0.0) {
            return self.neg(b);
        }
        if let Some(c) = self.neg_arg(b) {
            return self.add(a, c);
        }
        if let Some(c) = self.neg_arg(a) {
            // -c - b = -(c + b)
            let s = self.add(c, b);
            return self.neg(s);
        }
        self.intern(Node::Sub(a, b))
    }

    /// `a * b`.
    pub fn mul(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(x * y);
        }
        if self.is_const(a, 0.0) || self.is_const(b, 0.0) {
            return self.constant(0.0);
        }
        if self.is_const(a, 1.0) {
            return b;
        }
        if self.is_const(b, 1.0) {
            return a;
        }
        if self.is_const(a, -1.0) {
            return self.neg(b);
        }
        if self.is_const(b, -1.0) {
            return self.neg(a);
        }
        // Pull negations out, so that they cancel or turn into subtractions.
        if let Some(c) = self.neg_arg(a) {
            let m = self.mul(c, b);
            return self.neg(m);
        }
        if let Some(c) = self.neg_arg(b) {
            let m = self.mul(a, c);
            return self.neg(m);
        }
        // A negative constant factor becomes a negation of a positive one.
        for (k, other) in [(a, b), (b, a)] {
            if let Some(v) = self.as_const(k) {
                if v < 0.0 {
                    let c = self.constant(-v);
                    let m = self.mul(c, other);
                    return self.neg(m);
                }
            }
        }
        if a == b {
            return self.intern(Node::Powi(a, 2));
        }
        let (a, b) = if a <= b { (a, b) } else { (b, a) };
        self.intern(Node::Mul(a, b))
    }

    /// `a / b`.
    pub fn div(&mut self, a: Id, b: Id) -> Id {
        if let (Some(x), Some(y)) = (self.as_const(a), self.as_const(b)) {
            return self.constant(x / y);
        }
        if self.is_const(b, 1.0) {
            return a;
        }
        if self.is_const(a, 0.0) {
            return self.constant(0.0);
        }
        if a == b {
            return self.constant(1.0);
        }
        if self.is_const(b, -1.0) {
            return self.neg(a);
        }
        if let Some(c) = self.neg_arg(a) {
            let d = self.div(c, b);
            return self.neg(d);
        }
        if let Some(c) = self.neg_arg(b) {
            let d = self.div(a, c);
            return self.neg(d);
        }
        self.intern(Node::Div(a, b))
    }

    /// `-a`.
    pub fn neg(&mut self, a: Id) -> Id {
        match self.node(a) {
            Node::Const(c) => self.constant(-c.value()),
            Node::Neg(x) => x,
            Node::Sub(x, y) => self.sub(y, x),
            _ => self.intern(Node::Neg(a)),
        }
    }

    /// `sin a`.
    pub fn sin(&mut self, a: Id) -> Id {
        match self.node(a) {
            Node::Const(c) => self.constant(c.value().sin()),
            Node::Neg(x) => {
                let s = self.sin(x);
                self.neg(s)
            }
            _ => self.intern(Node::Sin(a)),
        }
    }

    /// `cos a`.
    pub fn cos(&mut self, a: Id) -> Id {
        match self.node(a) {
            Node::Const(c) => self.constant(c.value().cos()),
            Node::Neg(x) => self.cos(x),
            _ => self.intern(Node::Cos(a)),
        }
    }

    /// `atan a`.
    pub fn atan(&mut self, a: Id) -> Id {
        match self.node(a) {
            Node::Const(c) => self.constant(c.value().atan()),
            Node::Neg(x) => {
                let s = self.atan(x);
                self.neg(s)
            }
            _ => self.intern(Node::Atan(a)),
        }
    }

    /// `tanh a`.
    pub fn tanh(&mut self, a: Id) -> Id {
        match self.node(a) {
            Node::Const(c) => self.constant(c.value().tanh()),
            Node::Neg(x) => {
                let s = self.tanh(x);
                self.neg(s)
            }
            _ => self.intern(Node::Tanh(a)),
        }
    }

    /// `sqrt a`.
    pub fn sqrt(&mut self, a: Id) -> Id {
        match self.node(a) {
            Node::Const(c) => self.constant(c.value().sqrt()),
            _ => self.intern(Node::Sqrt(a)),
        }
    }

    /// `a^n`.
    pub fn powi(&mut self, a: Id, n: i32) -> Id {
        if let Some(x) = self.as_const(a) {
            return self.constant(x.powi(n));
        }
        match n {
            0 => self.constant(1.0),
            1 => a,
            _ => match self.node(a) {
                Node::Neg(x) if n % 2 == 0 => self.powi(x, n),
                Node::Neg(x) => {
                    let p = self.powi(x, n);
                    self.neg(p)
                }
                _ => self.intern(Node::Powi(a, n)),
            },
        }
    }

    /// The sum of a list (0 when empty).
    pub fn sum(&mut self, terms: &[Id]) -> Id {
        let mut acc = self.constant(0.0);
        for &t in terms {
            acc = self.add(acc, t);
        }
        acc
    }

    /// The dot product of two lists of equal length.
    pub fn dot(&mut self, a: &[Id], b: &[Id]) -> Id {
        assert_eq!(a.len(), b.len(), "dot product of lists of different length");
        let mut acc = self.constant(0.0);
        for (&x, &y) in a.iter().zip(b) {
            let m = self.mul(x, y);
            acc = self.add(acc, m);
        }
        acc
    }

    /// Evaluates `outputs` in `f64`, reading symbols from `value`.
    pub fn eval(&self, outputs: &[Id], value: impl Fn(Symbol) -> f64) -> Vec<f64> {
        let last = outputs
            .iter()
            .map(|id| id.index())
            .max()
            .map_or(0, |m| m + 1);
        let mut v = vec![0.0; last];
        for i in 0..last {
            let r = |id: Id| v[id.index()];
            v[i] = match self.nodes[i] {
                Node::Const(c) => c.value(),
                Node::Sym(s) => value(s),
                Node::Add(a, b) => r(a) + r(b),
                Node::Sub(a, b) => r(a) - r(b),
                Node::Mul(a, b) => r(a) * r(b),
                Node::Div(a, b) => r(a) / r(b),
                Node::Neg(a) => -r(a),
                Node::Sin(a) => r(a).sin(),
                Node::Cos(a) => r(a).cos(),
                Node::Atan(a) => r(a).atan(),
                Node::Tanh(a) => r(a).tanh(),
                Node::Sqrt(a) => r(a).sqrt(),
                Node::Powi(a, n) => r(a).powi(n),
            };
        }
        outputs.iter().map(|id| v[id.index()]).collect()
    }

    /// The nodes reachable from `outputs` (including them), as a mask over the arena.
    pub fn reachable(&self, outputs: &[Id]) -> Vec<bool> {
        let mut mask = vec![false; self.nodes.len()];
        let mut stack: Vec<Id> = outputs.to_vec();
        while let Some(id) = stack.pop() {
            if mask[id.index()] {
                continue;
            }
            mask[id.index()] = true;
            stack.extend(self.node(id).children());
        }
        mask
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn syms(g: &mut Graph) -> (Id, Id) {
        (
            g.symbol(SymbolKind::State, 0),
            g.symbol(SymbolKind::State, 1),
        )
    }

    #[test]
    fn hash_consing_shares_equal_expressions() {
        let mut g = Graph::new();
        let (x, y) = syms(&mut g);
        let a = g.mul(x, y);
        let n = g.len();
        let b = g.mul(y, x);
        assert_eq!(a, b, "commutative operands are canonically ordered");
        let s1 = g.sin(a);
        let s2 = g.sin(b);
        assert_eq!(s1, s2);
        assert_eq!(g.len(), n + 1, "only one sin node was added");
        assert_ne!(g.sub(x, y), g.sub(y, x));
    }

    #[test]
    fn constants_fold() {
        let mut g = Graph::new();
        let two = g.constant(2.0);
        let three = g.constant(3.0);
        let s = g.add(two, three);
        assert_eq!(g.as_const(s), Some(5.0));
        let p = g.mul(s, three);
        assert_eq!(g.as_const(p), Some(15.0));
        let d = g.div(p, two);
        assert_eq!(g.as_const(d), Some(7.5));
        let c = g.cos(g.as_const(d).map(|_| two).unwrap());
        assert_eq!(g.as_const(c), Some(2f64.cos()));
        let q = g.powi(three, 3);
        assert_eq!(g.as_const(q), Some(27.0));
        let z = g.constant(0.0);
        let inf = g.div(two, z);
        assert_eq!(
            g.as_const(inf),
            Some(f64::INFINITY),
            "folding keeps IEEE semantics"
        );
    }

    #[test]
    fn trivial_identities_simplify() {
        let mut g = Graph::new();
        let (x, y) = syms(&mut g);
        let zero = g.constant(0.0);
        let one = g.constant(1.0);
        let m_one = g.constant(-1.0);
        assert_eq!(g.mul(x, zero), zero);
        assert_eq!(g.mul(zero, x), zero);
        assert_eq!(g.mul(x, one), x);
        assert_eq!(g.add(x, zero), x);
        assert_eq!(g.add(zero, x), x);
        assert_eq!(g.sub(x, zero), x);
        assert_eq!(g.div(x, one), x);
        assert_eq!(g.div(zero, x), zero);
        assert_eq!(g.sub(x, x), zero);
        assert_eq!(g.div(x, x), one);
        let nx = g.neg(x);
        assert_eq!(g.neg(nx), x);
        assert_eq!(g.mul(x, m_one), nx);
        let s = g.sub(x, y);
        let ns = g.neg(s);
        assert_eq!(ns, g.sub(y, x), "-(x - y) = y - x");
        let ny = g.neg(y);
        assert_eq!(g.add(x, ny), s, "x + (-y) = x - y");
        let xx = g.mul(x, x);
        assert_eq!(g.node(xx), Node::Powi(x, 2));
        assert_eq!(g.powi(x, 1), x);
        assert_eq!(g.powi(x, 0), one);
        let snx = g.sin(nx);
        let sx = g.sin(x);
        assert_eq!(g.neg(snx), sx, "sin(-x) = -sin x");
        assert_eq!(g.cos(nx), g.cos(x));
    }

    #[test]
    fn eval_matches_f64() {
        let mut g = Graph::new();
        let (x, y) = syms(&mut g);
        let a = g.atan(x);
        let b = g.tanh(y);
        let c = g.mul(a, b);
        let d = g.sqrt(c);
        let e = g.div(d, y);
        let f = g.powi(e, -3);
        let v = g.eval(&[f], |s| if s.index == 0 { 0.7 } else { 1.3 });
        let want = ((0.7f64.atan() * 1.3f64.tanh()).sqrt() / 1.3).powi(-3);
        assert_eq!(v[0], want);
    }

    #[test]
    fn reachable_marks_only_ancestors() {
        let mut g = Graph::new();
        let (x, y) = syms(&mut g);
        let a = g.sin(x);
        let b = g.cos(y);
        let mask = g.reachable(&[a]);
        assert!(mask[a.index()] && mask[x.index()]);
        assert!(!mask[b.index()] && !mask[y.index()]);
    }
}
