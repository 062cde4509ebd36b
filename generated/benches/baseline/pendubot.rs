// The emitted code before issue 11 (main at 06cd504, the pendulum hard-wired in mpc-codegen),
// kept verbatim so that `cargo bench -p generated` times it side by side with today's.
use mpc_runtime::{OcpModel, Real, Sensitivity, StateCost, StateQuadratic};
/// Number of states `(q1, q2, dq1, dq2)`.
pub const NX: usize = 4;
/// Number of inputs (pendubot: only the shoulder is driven, `B u = (u, 0)`).
pub const NU: usize = 1;
/// Number of parameters `p = [m1, m2, l1, l2, r1, r2, I1, I2, b1, b2, cf1, cf2, Ir, gr, g]`.
pub const NP: usize = 15;
/// RK4 substeps per shooting interval in [`rk4`] and [`rk4_sensitivity`].
pub const RK4_SUBSTEPS: usize = 1;
/// Operation counts of [`dynamics`].
pub const DYNAMICS_OPS: crate::OpCount = crate::OpCount {
    adds: 22,
    muls: 40,
    divs: 1,
    negs: 1,
    trig: 4,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`dynamics_jacobian`].
pub const DYNAMICS_JACOBIAN_OPS: crate::OpCount = crate::OpCount {
    adds: 47,
    muls: 95,
    divs: 3,
    negs: 4,
    trig: 4,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`mass_matrix`].
pub const MASS_MATRIX_OPS: crate::OpCount = crate::OpCount {
    adds: 8,
    muls: 9,
    divs: 0,
    negs: 0,
    trig: 1,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`rk4`].
pub const RK4_OPS: crate::OpCount = crate::OpCount {
    adds: 107,
    muls: 152,
    divs: 4,
    negs: 0,
    trig: 16,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`rk4_sensitivity`].
pub const RK4_SENSITIVITY_OPS: crate::OpCount = crate::OpCount {
    adds: 487,
    muls: 844,
    divs: 12,
    negs: 0,
    trig: 16,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`energy`].
pub const ENERGY_OPS: crate::OpCount = crate::OpCount {
    adds: 14,
    muls: 26,
    divs: 0,
    negs: 0,
    trig: 2,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`end_effector`].
pub const END_EFFECTOR_OPS: crate::OpCount = crate::OpCount {
    adds: 4,
    muls: 8,
    divs: 0,
    negs: 1,
    trig: 2,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`state_cost_linear`].
pub const STATE_COST_LINEAR_OPS: crate::OpCount = crate::OpCount {
    adds: 7,
    muls: 9,
    divs: 0,
    negs: 0,
    trig: 0,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`state_cost_embedding`].
pub const STATE_COST_EMBEDDING_OPS: crate::OpCount = crate::OpCount {
    adds: 15,
    muls: 25,
    divs: 0,
    negs: 0,
    trig: 4,
    sqrt: 0,
    powi: 0,
};
/// Operation counts of [`state_cost_energy`].
pub const STATE_COST_ENERGY_OPS: crate::OpCount = crate::OpCount {
    adds: 34,
    muls: 84,
    divs: 0,
    negs: 0,
    trig: 4,
    sqrt: 0,
    powi: 0,
};
/// The operation counts of every emitted function, by name.
pub const OP_COUNTS: [(&str, crate::OpCount); 10] = [
    ("dynamics", DYNAMICS_OPS),
    ("dynamics_jacobian", DYNAMICS_JACOBIAN_OPS),
    ("mass_matrix", MASS_MATRIX_OPS),
    ("rk4", RK4_OPS),
    ("rk4_sensitivity", RK4_SENSITIVITY_OPS),
    ("energy", ENERGY_OPS),
    ("end_effector", END_EFFECTOR_OPS),
    ("state_cost_linear", STATE_COST_LINEAR_OPS),
    ("state_cost_embedding", STATE_COST_EMBEDDING_OPS),
    ("state_cost_energy", STATE_COST_ENERGY_OPS),
];
/// The continuous dynamics `x_dot = f(x, u, p)`.
#[inline]
#[must_use]
pub fn dynamics<T: Real>(x: &[T; 4], u: &[T; 1], p: &[T; 15]) -> [T; 4] {
    let (t0, t1) = x[1].sin_cos();
    let t2 = p[1] * (p[2] * p[5]);
    let t3 = t1 * t2;
    let t4 = p[12] * (p[13] * p[13]);
    let t5 = p[12] + (t4 + (t3 * T::lit(2.0) + (p[1] * (p[2] * p[2]) + (p[6] + p[7]))));
    let t6 = p[7] + t3 - p[12] * p[13];
    let t7 = p[7] + t4;
    let (t8, t9) = x[0].sin_cos();
    let t10 = t2 * t0;
    let t11 = p[5] * (t1 * t8 + t0 * t9);
    let t12 = p[1] * p[14];
    let t13 = u[0] + t10 * (T::lit(2.0) * (x[2] * x[3]) + x[3] * x[3])
        - (t8 * (p[14] * (p[0] * p[4])) + (p[2] * t8 + t11) * t12)
        - (x[2] * p[8] + p[10] * (x[2] * T::lit(100.0)).atan());
    let t14 = x[3] * p[9] + p[11] * (x[3] * T::lit(100.0)).atan()
        + (t10 * (x[2] * x[2]) + t11 * t12);
    let t15 = T::ONE / (t5 * t7 - t6 * t6);
    [x[2], x[3], t15 * (t7 * t13 + t6 * t14), -(t15 * (t5 * t14 + t6 * t13))]
}
/// The linearisation of the continuous dynamics: `(d f / d x, d f / d u)`.
#[inline]
#[must_use]
pub fn dynamics_jacobian<T: Real>(
    x: &[T; 4],
    u: &[T; 1],
    p: &[T; 15],
) -> ([[T; 4]; 4], [[T; 1]; 4]) {
    let (t0, t1) = x[1].sin_cos();
    let t2 = p[1] * (p[2] * p[5]);
    let t3 = t1 * t2;
    let t4 = p[12] * (p[13] * p[13]);
    let t5 = p[12] + (t4 + (t3 * T::lit(2.0) + (p[1] * (p[2] * p[2]) + (p[6] + p[7]))));
    let t6 = p[7] + t3 - p[12] * p[13];
    let t7 = p[7] + t4;
    let (t8, t9) = x[0].sin_cos();
    let t10 = t2 * t0;
    let t11 = T::lit(2.0) * (x[2] * x[3]) + x[3] * x[3];
    let t12 = x[2] * x[2];
    let t13 = p[14] * (p[0] * p[4]);
    let t14 = p[5] * (t1 * t8 + t0 * t9);
    let t15 = p[1] * p[14];
    let t16 = x[2] * T::lit(100.0);
    let t17 = x[3] * T::lit(100.0);
    let t18 = u[0] + t10 * t11 - (t8 * t13 + (p[2] * t8 + t14) * t15)
        - (x[2] * p[8] + p[10] * t16.atan());
    let t19 = x[3] * p[9] + p[11] * t17.atan() + (t10 * t12 + t14 * t15);
    let t20 = T::ONE / (t5 * t7 - t6 * t6);
    let t21 = p[5] * (t1 * t9 - t8 * t0);
    let t22 = t9 * t13 + t15 * (p[2] * t9 + t21);
    let t23 = t15 * t21;
    let t24 = T::lit(2.0) * t10;
    let t25 = t3 * t11 - t23;
    let t26 = t23 + t3 * t12;
    let t27 = (t10 * (T::lit(2.0) * t6) - t7 * t24) * (t20 * t20);
    let t28 = x[3] * T::lit(2.0);
    let t29 = x[2] * T::lit(2.0);
    let t30 = t10 * t29;
    let t31 = t10 * t28
        - (p[8] + p[10] * (T::lit(100.0) * (T::ONE / (T::ONE + t16 * t16))));
    let t32 = t10 * (t28 + t29);
    let t33 = p[9] + p[11] * (T::lit(100.0) * (T::ONE / (T::ONE + t17 * t17)));
    (
        [
            [T::ZERO, T::ZERO, T::ONE, T::ZERO],
            [T::ZERO, T::ZERO, T::ZERO, T::ONE],
            [
                t20 * (t6 * t23 - t7 * t22),
                t20 * (t7 * t25 + (t6 * t26 - t10 * t19)) - (t7 * t18 + t6 * t19) * t27,
                t20 * (t7 * t31 + t6 * t30),
                t20 * (t7 * t32 + t6 * t33),
            ],
            [
                -(t20 * (t5 * t23 - t6 * t22)),
                (t5 * t19 + t6 * t18) * t27
                    - t20 * (t5 * t26 - t19 * t24 + (t6 * t25 - t10 * t18)),
                -(t20 * (t5 * t30 + t6 * t31)),
                -(t20 * (t5 * t33 + t6 * t32)),
            ],
        ],
        [[T::ZERO], [T::ZERO], [t7 * t20], [-(t6 * t20)]],
    )
}
/// The mass matrix `M(q)` (symmetric).
#[inline]
#[must_use]
pub fn mass_matrix<T: Real>(x: &[T; 4], p: &[T; 15]) -> [[T; 2]; 2] {
    let t0 = x[1].cos() * (p[1] * (p[2] * p[5]));
    let t1 = p[12] * (p[13] * p[13]);
    let t2 = p[7] + t0 - p[12] * p[13];
    [
        [p[12] + (t1 + (t0 * T::lit(2.0) + (p[1] * (p[2] * p[2]) + (p[6] + p[7])))), t2],
        [t2, p[7] + t1],
    ]
}
/// One shooting interval of length `dt`: 1 explicit RK4 step(s) with `u` held.
#[inline]
#[must_use]
pub fn rk4<T: Real>(x: &[T; 4], u: &[T; 1], p: &[T; 15], dt: T) -> [T; 4] {
    let t0 = dt * T::lit(0.5);
    let t1 = dt * T::lit(0.16666666666666666);
    let (t2, t3) = x[1].sin_cos();
    let t4 = p[1] * (p[2] * p[5]);
    let t5 = t3 * t4;
    let t6 = p[12] * (p[13] * p[13]);
    let t7 = p[1] * (p[2] * p[2]) + (p[6] + p[7]);
    let t8 = p[12] + (t6 + (T::lit(2.0) * t5 + t7));
    let t9 = p[12] * p[13];
    let t10 = p[7] + t5 - t9;
    let t11 = p[7] + t6;
    let (t12, t13) = x[0].sin_cos();
    let t14 = t4 * t2;
    let t15 = p[14] * (p[0] * p[4]);
    let t16 = p[5] * (t3 * t12 + t2 * t13);
    let t17 = p[1] * p[14];
    let t18 = u[0] + t14 * (T::lit(2.0) * (x[2] * x[3]) + x[3] * x[3])
        - (t12 * t15 + (p[2] * t12 + t16) * t17)
        - (x[2] * p[8] + p[10] * (x[2] * T::lit(100.0)).atan());
    let t19 = x[3] * p[9] + p[11] * (x[3] * T::lit(100.0)).atan()
        + (t14 * (x[2] * x[2]) + t16 * t17);
    let t20 = T::ONE / (t8 * t11 - t10 * t10);
    let t21 = t20 * (t11 * t18 + t10 * t19);
    let t22 = t20 * (t8 * t19 + t10 * t18);
    let t23 = x[0] + x[2] * t0;
    let t24 = x[1] + x[3] * t0;
    let t25 = x[2] + t0 * t21;
    let t26 = x[3] - t0 * t22;
    let (t27, t28) = t24.sin_cos();
    let t29 = t4 * t28;
    let t30 = p[12] + (t6 + (t7 + T::lit(2.0) * t29));
    let t31 = p[7] + t29 - t9;
    let (t32, t33) = t23.sin_cos();
    let t34 = t4 * t27;
    let t35 = p[5] * (t28 * t32 + t27 * t33);
    let t36 = u[0] + t34 * (T::lit(2.0) * (t25 * t26) + t26 * t26)
        - (t15 * t32 + t17 * (p[2] * t32 + t35))
        - (p[8] * t25 + p[10] * (T::lit(100.0) * t25).atan());
    let t37 = p[9] * t26 + p[11] * (T::lit(100.0) * t26).atan()
        + (t34 * (t25 * t25) + t17 * t35);
    let t38 = T::ONE / (t11 * t30 - t31 * t31);
    let t39 = t38 * (t11 * t36 + t31 * t37);
    let t40 = t38 * (t30 * t37 + t31 * t36);
    let t41 = x[0] + t0 * t25;
    let t42 = x[1] + t0 * t26;
    let t43 = x[2] + t0 * t39;
    let t44 = x[3] - t0 * t40;
    let (t45, t46) = t42.sin_cos();
    let t47 = t4 * t46;
    let t48 = p[12] + (t6 + (t7 + T::lit(2.0) * t47));
    let t49 = p[7] + t47 - t9;
    let (t50, t51) = t41.sin_cos();
    let t52 = t4 * t45;
    let t53 = p[5] * (t46 * t50 + t45 * t51);
    let t54 = u[0] + t52 * (T::lit(2.0) * (t43 * t44) + t44 * t44)
        - (t15 * t50 + t17 * (p[2] * t50 + t53))
        - (p[8] * t43 + p[10] * (T::lit(100.0) * t43).atan());
    let t55 = p[9] * t44 + p[11] * (T::lit(100.0) * t44).atan()
        + (t52 * (t43 * t43) + t17 * t53);
    let t56 = T::ONE / (t11 * t48 - t49 * t49);
    let t57 = t56 * (t11 * t54 + t49 * t55);
    let t58 = t56 * (t48 * t55 + t49 * t54);
    let t59 = x[0] + dt * t43;
    let t60 = x[1] + dt * t44;
    let t61 = x[2] + dt * t57;
    let t62 = x[3] - dt * t58;
    let (t63, t64) = t60.sin_cos();
    let t65 = t4 * t64;
    let t66 = p[12] + (t6 + (t7 + T::lit(2.0) * t65));
    let t67 = p[7] + t65 - t9;
    let (t68, t69) = t59.sin_cos();
    let t70 = t4 * t63;
    let t71 = p[5] * (t64 * t68 + t63 * t69);
    let t72 = u[0] + t70 * (T::lit(2.0) * (t61 * t62) + t62 * t62)
        - (t15 * t68 + t17 * (p[2] * t68 + t71))
        - (p[8] * t61 + p[10] * (T::lit(100.0) * t61).atan());
    let t73 = p[9] * t62 + p[11] * (T::lit(100.0) * t62).atan()
        + (t70 * (t61 * t61) + t17 * t71);
    let t74 = T::ONE / (t11 * t66 - t67 * t67);
    [
        x[0] + t1 * (T::lit(2.0) * (t25 + t43) + (x[2] + t61)),
        x[1] + t1 * (T::lit(2.0) * (t26 + t44) + (x[3] + t62)),
        x[2] + t1 * (T::lit(2.0) * (t39 + t57) + (t21 + t74 * (t11 * t72 + t67 * t73))),
        x[3] - t1 * (T::lit(2.0) * (t40 + t58) + (t22 + t74 * (t66 * t73 + t67 * t72))),
    ]
}
/// [`rk4`] with its sensitivities `A = d x_next / d x` and `B = d x_next / d u`.
#[inline]
#[must_use]
pub fn rk4_sensitivity<T: Real>(
    x: &[T; 4],
    u: &[T; 1],
    p: &[T; 15],
    dt: T,
) -> Sensitivity<T, NX, NU> {
    let t0 = dt * T::lit(0.5);
    let t1 = dt * T::lit(0.16666666666666666);
    let (t2, t3) = x[1].sin_cos();
    let t4 = p[1] * (p[2] * p[5]);
    let t5 = t3 * t4;
    let t6 = p[12] * (p[13] * p[13]);
    let t7 = p[1] * (p[2] * p[2]) + (p[6] + p[7]);
    let t8 = p[12] + (t6 + (T::lit(2.0) * t5 + t7));
    let t9 = p[12] * p[13];
    let t10 = p[7] + t5 - t9;
    let t11 = p[7] + t6;
    let (t12, t13) = x[0].sin_cos();
    let t14 = t4 * t2;
    let t15 = T::lit(2.0) * (x[2] * x[3]) + x[3] * x[3];
    let t16 = x[2] * x[2];
    let t17 = p[14] * (p[0] * p[4]);
    let t18 = p[5] * (t3 * t12 + t2 * t13);
    let t19 = p[1] * p[14];
    let t20 = x[2] * T::lit(100.0);
    let t21 = x[3] * T::lit(100.0);
    let t22 = u[0] + t14 * t15 - (t12 * t17 + (p[2] * t12 + t18) * t19)
        - (x[2] * p[8] + p[10] * t20.atan());
    let t23 = x[3] * p[9] + p[11] * t21.atan() + (t14 * t16 + t18 * t19);
    let t24 = T::ONE / (t8 * t11 - t10 * t10);
    let t25 = t11 * t22 + t10 * t23;
    let t26 = t24 * t25;
    let t27 = t8 * t23 + t10 * t22;
    let t28 = t24 * t27;
    let t29 = x[0] + x[2] * t0;
    let t30 = x[1] + x[3] * t0;
    let t31 = x[2] + t0 * t26;
    let t32 = x[3] - t0 * t28;
    let (t33, t34) = t30.sin_cos();
    let t35 = t4 * t34;
    let t36 = p[12] + (t6 + (t7 + T::lit(2.0) * t35));
    let t37 = p[7] + t35 - t9;
    let (t38, t39) = t29.sin_cos();
    let t40 = t4 * t33;
    let t41 = T::lit(2.0) * (t31 * t32) + t32 * t32;
    let t42 = t31 * t31;
    let t43 = p[5] * (t34 * t38 + t33 * t39);
    let t44 = T::lit(100.0) * t31;
    let t45 = T::lit(100.0) * t32;
    let t46 = u[0] + t40 * t41 - (t17 * t38 + t19 * (p[2] * t38 + t43))
        - (p[8] * t31 + p[10] * t44.atan());
    let t47 = p[9] * t32 + p[11] * t45.atan() + (t40 * t42 + t19 * t43);
    let t48 = T::ONE / (t11 * t36 - t37 * t37);
    let t49 = t11 * t46 + t37 * t47;
    let t50 = t48 * t49;
    let t51 = t36 * t47 + t37 * t46;
    let t52 = t48 * t51;
    let t53 = x[0] + t0 * t31;
    let t54 = x[1] + t0 * t32;
    let t55 = x[2] + t0 * t50;
    let t56 = x[3] - t0 * t52;
    let (t57, t58) = t54.sin_cos();
    let t59 = t4 * t58;
    let t60 = p[12] + (t6 + (t7 + T::lit(2.0) * t59));
    let t61 = p[7] + t59 - t9;
    let (t62, t63) = t53.sin_cos();
    let t64 = t4 * t57;
    let t65 = T::lit(2.0) * (t55 * t56) + t56 * t56;
    let t66 = t55 * t55;
    let t67 = p[5] * (t58 * t62 + t57 * t63);
    let t68 = T::lit(100.0) * t55;
    let t69 = T::lit(100.0) * t56;
    let t70 = u[0] + t64 * t65 - (t17 * t62 + t19 * (p[2] * t62 + t67))
        - (p[8] * t55 + p[10] * t68.atan());
    let t71 = p[9] * t56 + p[11] * t69.atan() + (t64 * t66 + t19 * t67);
    let t72 = T::ONE / (t11 * t60 - t61 * t61);
    let t73 = t11 * t70 + t61 * t71;
    let t74 = t72 * t73;
    let t75 = t60 * t71 + t61 * t70;
    let t76 = t72 * t75;
    let t77 = x[0] + dt * t55;
    let t78 = x[1] + dt * t56;
    let t79 = x[2] + dt * t74;
    let t80 = x[3] - dt * t76;
    let (t81, t82) = t78.sin_cos();
    let t83 = t4 * t82;
    let t84 = p[12] + (t6 + (t7 + T::lit(2.0) * t83));
    let t85 = p[7] + t83 - t9;
    let (t86, t87) = t77.sin_cos();
    let t88 = t4 * t81;
    let t89 = T::lit(2.0) * (t79 * t80) + t80 * t80;
    let t90 = t79 * t79;
    let t91 = p[5] * (t82 * t86 + t81 * t87);
    let t92 = T::lit(100.0) * t79;
    let t93 = T::lit(100.0) * t80;
    let t94 = u[0] + t88 * t89 - (t17 * t86 + t19 * (p[2] * t86 + t91))
        - (p[8] * t79 + p[10] * t92.atan());
    let t95 = p[9] * t80 + p[11] * t93.atan() + (t88 * t90 + t19 * t91);
    let t96 = T::ONE / (t11 * t84 - t85 * t85);
    let t97 = t11 * t94 + t85 * t95;
    let t98 = t84 * t95 + t85 * t94;
    let t99 = T::lit(2.0) * t1;
    let t100 = t1 + t1;
    let t101 = dt * t1;
    let t102 = t72 * t101;
    let t103 = t71 * t102;
    let t104 = t61 * t102;
    let t105 = t11 * t102;
    let t106 = t72 * t72;
    let t107 = t73 * t101 * t106;
    let t108 = T::lit(2.0) * t61;
    let t109 = T::ONE / (T::ONE + t69 * t69);
    let t110 = T::ONE / (T::ONE + t68 * t68);
    let t111 = t19 * t104;
    let t112 = t19 * t105;
    let t113 = p[5] * (t111 - t112);
    let t114 = t64 * t104;
    let t115 = T::lit(2.0) * t55;
    let t116 = t64 * t105;
    let t117 = T::lit(2.0) * t56;
    let t118 = T::lit(2.0) * t116;
    let t119 = t99 - T::lit(100.0) * (p[10] * t105 * t110) - p[8] * t105 + t114 * t115
        + t56 * t118;
    let t120 = T::lit(100.0) * (p[11] * t104 * t109) + p[9] * t104 + t116 * t117
        + t55 * t118;
    let t121 = t63 * (t58 * t113 - (p[2] * t112 + t17 * t105)) - t62 * (t57 * t113);
    let t122 = t58 * (t4 * (t66 * t104 + t65 * t105) + t63 * t113)
        - t57 * (t62 * t113 + t4 * (t103 + t107 * t108 - T::lit(2.0) * (t11 * t107)));
    let t123 = t0 * t120;
    let t124 = t0 * t119;
    let t125 = t48 * t123;
    let t126 = t37 * t125;
    let t127 = t48 * t124;
    let t128 = t37 * t127 - t36 * t125;
    let t129 = t11 * t127;
    let t130 = t129 - t126;
    let t131 = t48 * t48;
    let t132 = (t49 * t124 - t51 * t123) * t131;
    let t133 = T::lit(2.0) * t37;
    let t134 = t126 - t129;
    let t135 = T::ONE / (T::ONE + t45 * t45);
    let t136 = T::ONE / (T::ONE + t44 * t44);
    let t137 = t19 * t134;
    let t138 = p[5] * (t19 * t128 + t137);
    let t139 = T::lit(2.0) * t31;
    let t140 = t40 * t130;
    let t141 = T::lit(2.0) * t32;
    let t142 = T::lit(2.0) * t140;
    let t143 = t99 + t0 * t121 + T::lit(100.0) * (p[10] * t134 * t136) + p[8] * t134
        + t40 * t128 * t139 + t32 * t142;
    let t144 = t0 * t122 + T::lit(100.0) * (p[11] * t128 * t135) + p[9] * t128
        + t140 * t141 + t31 * t142;
    let t145 = t39 * (p[2] * t137 + t17 * t134 + t34 * t138) - t38 * (t33 * t138);
    let t146 = t34 * (t4 * (t42 * t128 + t41 * t130) + t39 * t138)
        - t33
            * (t38 * t138
                + t4
                    * (t47 * t127 - t46 * t125 + t132 * t133
                        - T::lit(2.0) * (t47 * t125 + t11 * t132)));
    let t147 = t0 * t144;
    let t148 = t0 * t143;
    let t149 = t24 * t147;
    let t150 = t10 * t149;
    let t151 = t24 * t148;
    let t152 = t10 * t151 - t8 * t149;
    let t153 = t11 * t151;
    let t154 = t153 - t150;
    let t155 = t24 * t24;
    let t156 = (t25 * t148 - t27 * t147) * t155;
    let t157 = T::lit(2.0) * t10;
    let t158 = t150 - t153;
    let t159 = T::ONE / (T::ONE + t21 * t21);
    let t160 = T::ONE / (T::ONE + t20 * t20);
    let t161 = t19 * t158;
    let t162 = p[5] * (t19 * t152 + t161);
    let t163 = x[2] * T::lit(2.0);
    let t164 = t14 * t154;
    let t165 = x[3] * T::lit(2.0);
    let t166 = T::lit(2.0) * t164;
    let t167 = t60 * t102;
    let t168 = t106 * (t75 * t101);
    let t169 = p[5] * (t111 - t19 * t167);
    let t170 = t99 - T::lit(100.0) * (t109 * (p[11] * t167)) - p[9] * t167 - t114 * t117;
    let t171 = T::lit(2.0) * t114;
    let t172 = T::lit(100.0) * (t110 * (p[10] * t104)) + p[8] * t104
        - t115 * (t64 * t167) - t56 * t171;
    let t173 = t55 * t171;
    let t174 = t63 * (p[2] * t111 + t17 * t104 + t58 * t169) - t62 * (t57 * t169);
    let t175 = t58 * (t63 * t169 - t4 * (t66 * t167 + t65 * t104))
        - t57
            * (t62 * t169
                + t4 * (T::lit(2.0) * (t11 * t168 - t103) - (t70 * t102 + t108 * t168)));
    let t176 = t0 * (t173 - t170);
    let t177 = t0 * t172;
    let t178 = t48 * t176;
    let t179 = t48 * t177;
    let t180 = t36 * t178 + t37 * t179;
    let t181 = t37 * t178 + t11 * t179;
    let t182 = t131 * (t51 * t176 + t49 * t177);
    let t183 = t19 * t181;
    let t184 = p[5] * (t19 * t180 - t183);
    let t185 = t40 * t181;
    let t186 = T::lit(2.0) * t185;
    let t187 = t0 * t174 - T::lit(100.0) * (t136 * (p[10] * t181)) - p[8] * t181
        + t139 * (t40 * t180) + t32 * t186;
    let t188 = t99 + t0 * t175 + T::lit(100.0) * (t135 * (p[11] * t180)) + p[9] * t180
        + t141 * t185 + t31 * t186;
    let t189 = t39 * (t34 * t184 - (p[2] * t183 + t17 * t181)) - t38 * (t33 * t184);
    let t190 = t34 * (t4 * (t42 * t180 + t41 * t181) + t39 * t184)
        - t33
            * (t38 * t184
                + t4
                    * (t46 * t178 + t47 * t179 + t133 * t182
                        + T::lit(2.0) * (t47 * t178 - t11 * t182)));
    let t191 = t0 * t188;
    let t192 = t0 * t187;
    let t193 = t24 * t191;
    let t194 = t10 * t193;
    let t195 = t24 * t192;
    let t196 = t10 * t195 - t8 * t193;
    let t197 = t11 * t195;
    let t198 = t197 - t194;
    let t199 = t155 * (t25 * t192 - t27 * t191);
    let t200 = t194 - t197;
    let t201 = t19 * t200;
    let t202 = p[5] * (t19 * t196 + t201);
    let t203 = t14 * t198;
    let t204 = T::lit(2.0) * t203;
    let t205 = t1 * t96;
    let t206 = t95 * t205;
    let t207 = t85 * t205;
    let t208 = t11 * t205;
    let t209 = t96 * t96;
    let t210 = t1 * t97 * t209;
    let t211 = T::lit(2.0) * t85;
    let t212 = T::ONE / (T::ONE + t93 * t93);
    let t213 = T::ONE / (T::ONE + t92 * t92);
    let t214 = t19 * t207;
    let t215 = t19 * t208;
    let t216 = p[5] * (t214 - t215);
    let t217 = t88 * t207;
    let t218 = T::lit(2.0) * t79;
    let t219 = t88 * t208;
    let t220 = T::lit(2.0) * t80;
    let t221 = T::lit(2.0) * t219;
    let t222 = t217 * t218 - (T::lit(100.0) * (p[10] * t208 * t213) + p[8] * t208)
        + t80 * t221;
    let t223 = T::lit(100.0) * (p[11] * t207 * t212) + p[9] * t207 + t219 * t220
        + t79 * t221;
    let t224 = t87 * (t82 * t216 - (p[2] * t215 + t17 * t208)) - t86 * (t81 * t216);
    let t225 = t82 * (t4 * (t90 * t207 + t89 * t208) + t87 * t216)
        - t81 * (t86 * t216 + t4 * (t206 + t210 * t211 - T::lit(2.0) * (t11 * t210)));
    let t226 = dt * t223;
    let t227 = t99 + dt * t222;
    let t228 = t72 * t226;
    let t229 = t61 * t228;
    let t230 = t72 * t227;
    let t231 = t61 * t230 - t60 * t228;
    let t232 = t11 * t230;
    let t233 = t232 - t229;
    let t234 = t106 * (t73 * t227 - t75 * t226);
    let t235 = t229 - t232;
    let t236 = t19 * t235;
    let t237 = p[5] * (t19 * t231 + t236);
    let t238 = t64 * t233;
    let t239 = T::lit(2.0) * t238;
    let t240 = dt * t224 + T::lit(100.0) * (t110 * (p[10] * t235)) + p[8] * t235
        + t115 * (t64 * t231) + t56 * t239;
    let t241 = dt * t225 + T::lit(100.0) * (t109 * (p[11] * t231)) + p[9] * t231
        + t117 * t238 + t55 * t239;
    let t242 = t63 * (p[2] * t236 + t17 * t235 + t58 * t237) - t62 * (t57 * t237);
    let t243 = t58 * (t4 * (t66 * t231 + t65 * t233) + t63 * t237)
        - t57
            * (t62 * t237
                + t4
                    * (t71 * t230 - t70 * t228 + t108 * t234
                        - T::lit(2.0) * (t71 * t228 + t11 * t234)));
    let t244 = t0 * t241;
    let t245 = t99 + t0 * t240;
    let t246 = t48 * t244;
    let t247 = t37 * t246;
    let t248 = t48 * t245;
    let t249 = t37 * t248 - t36 * t246;
    let t250 = t11 * t248;
    let t251 = t250 - t247;
    let t252 = t131 * (t49 * t245 - t51 * t244);
    let t253 = t247 - t250;
    let t254 = t19 * t253;
    let t255 = p[5] * (t19 * t249 + t254);
    let t256 = t40 * t251;
    let t257 = T::lit(2.0) * t256;
    let t258 = t0 * t242 + T::lit(100.0) * (t136 * (p[10] * t253)) + p[8] * t253
        + t139 * (t40 * t249) + t32 * t257;
    let t259 = t0 * t243 + T::lit(100.0) * (t135 * (p[11] * t249)) + p[9] * t249
        + t141 * t256 + t31 * t257;
    let t260 = t39 * (p[2] * t254 + t17 * t253 + t34 * t255) - t38 * (t33 * t255);
    let t261 = t34 * (t4 * (t42 * t249 + t41 * t251) + t39 * t255)
        - t33
            * (t38 * t255
                + t4
                    * (t47 * t248 - t46 * t246 + t133 * t252
                        - T::lit(2.0) * (t47 * t246 + t11 * t252)));
    let t262 = t0 * t259;
    let t263 = t1 + t0 * t258;
    let t264 = t24 * t262;
    let t265 = t10 * t264;
    let t266 = t24 * t263;
    let t267 = t10 * t266 - t8 * t264;
    let t268 = t11 * t266;
    let t269 = t268 - t265;
    let t270 = t155 * (t25 * t263 - t27 * t262);
    let t271 = t265 - t268;
    let t272 = t19 * t271;
    let t273 = p[5] * (t19 * t267 + t272);
    let t274 = t14 * t269;
    let t275 = T::lit(2.0) * t274;
    let t276 = t84 * t205;
    let t277 = t209 * (t1 * t98);
    let t278 = p[5] * (t214 - t19 * t276);
    let t279 = T::lit(2.0) * t217;
    let t280 = T::lit(100.0) * (t213 * (p[10] * t207)) + p[8] * t207
        - t218 * (t88 * t276) - t80 * t279;
    let t281 = T::lit(100.0) * (t212 * (p[11] * t276)) + p[9] * t276 + t217 * t220
        + t79 * t279;
    let t282 = t87 * (p[2] * t214 + t17 * t207 + t82 * t278) - t86 * (t81 * t278);
    let t283 = t82 * (t87 * t278 - t4 * (t90 * t276 + t89 * t207))
        - t81
            * (t86 * t278
                + t4 * (T::lit(2.0) * (t11 * t277 - t206) - (t94 * t205 + t211 * t277)));
    let t284 = dt * t281 - t99;
    let t285 = dt * t280;
    let t286 = t72 * t284;
    let t287 = t72 * t285;
    let t288 = t60 * t286 + t61 * t287;
    let t289 = t61 * t286 + t11 * t287;
    let t290 = t106 * (t75 * t284 + t73 * t285);
    let t291 = t19 * t289;
    let t292 = p[5] * (t19 * t288 - t291);
    let t293 = t64 * t289;
    let t294 = T::lit(2.0) * t293;
    let t295 = dt * t282 - T::lit(100.0) * (t110 * (p[10] * t289)) - p[8] * t289
        + t115 * (t64 * t288) + t56 * t294;
    let t296 = dt * t283 + T::lit(100.0) * (t109 * (p[11] * t288)) + p[9] * t288
        + t117 * t293 + t55 * t294;
    let t297 = t63 * (t58 * t292 - (p[2] * t291 + t17 * t289)) - t62 * (t57 * t292);
    let t298 = t58 * (t4 * (t66 * t288 + t65 * t289) + t63 * t292)
        - t57
            * (t62 * t292
                + t4
                    * (t70 * t286 + t71 * t287 + t108 * t290
                        + T::lit(2.0) * (t71 * t286 - t11 * t290)));
    let t299 = t99 + t0 * t296;
    let t300 = t0 * t295;
    let t301 = t48 * t299;
    let t302 = t37 * t301;
    let t303 = t48 * t300;
    let t304 = t37 * t303 - t36 * t301;
    let t305 = t11 * t303;
    let t306 = t305 - t302;
    let t307 = t131 * (t49 * t300 - t51 * t299);
    let t308 = t302 - t305;
    let t309 = t19 * t308;
    let t310 = p[5] * (t19 * t304 + t309);
    let t311 = t40 * t306;
    let t312 = T::lit(2.0) * t311;
    let t313 = t0 * t297 + T::lit(100.0) * (t136 * (p[10] * t308)) + p[8] * t308
        + t139 * (t40 * t304) + t32 * t312;
    let t314 = t0 * t298 + T::lit(100.0) * (t135 * (p[11] * t304)) + p[9] * t304
        + t141 * t311 + t31 * t312;
    let t315 = t39 * (p[2] * t309 + t17 * t308 + t34 * t310) - t38 * (t33 * t310);
    let t316 = t34 * (t4 * (t42 * t304 + t41 * t306) + t39 * t310)
        - t33
            * (t38 * t310
                + t4
                    * (t47 * t303 - t46 * t301 + t133 * t307
                        - T::lit(2.0) * (t47 * t301 + t11 * t307)));
    let t317 = t1 + t0 * t314;
    let t318 = t0 * t313;
    let t319 = t24 * t317;
    let t320 = t10 * t319;
    let t321 = t24 * t318;
    let t322 = t10 * t321 - t8 * t319;
    let t323 = t11 * t321;
    let t324 = t323 - t320;
    let t325 = t155 * (t25 * t318 - t27 * t317);
    let t326 = t320 - t323;
    let t327 = t19 * t326;
    let t328 = p[5] * (t19 * t322 + t327);
    let t329 = t14 * t324;
    let t330 = T::lit(2.0) * t329;
    Sensitivity {
        x_next: [
            x[0] + t1 * (T::lit(2.0) * (t31 + t55) + (x[2] + t79)),
            x[1] + t1 * (T::lit(2.0) * (t32 + t56) + (x[3] + t80)),
            x[2] + t1 * (T::lit(2.0) * (t50 + t74) + (t26 + t96 * t97)),
            x[3] - t1 * (T::lit(2.0) * (t52 + t76) + (t28 + t96 * t98)),
        ],
        a: [
            [
                T::ONE + t121 + t145 - t12 * (t2 * t162)
                    + t13 * (p[2] * t161 + t17 * t158 + t3 * t162),
                t122 + t146 + t3 * (t4 * (t16 * t152 + t15 * t154) + t13 * t162)
                    - t2
                        * (t12 * t162
                            + t4
                                * (t23 * t151 - t22 * t149 + t156 * t157
                                    - T::lit(2.0) * (t23 * t149 + t11 * t156))),
                t100 + t119 + t143 + t0 * t145 + T::lit(100.0) * (p[10] * t158 * t160)
                    + p[8] * t158 + t14 * t152 * t163 + x[3] * t166,
                t120 + t144 + t0 * t146 + T::lit(100.0) * (p[11] * t152 * t159)
                    + p[9] * t152 + t164 * t165 + x[2] * t166,
            ],
            [
                t174 + t189 - t12 * (t2 * t202)
                    + t13 * (p[2] * t201 + t17 * t200 + t3 * t202),
                T::ONE + t175 + t190 + t3 * (t4 * (t16 * t196 + t15 * t198) + t13 * t202)
                    - t2
                        * (t12 * t202
                            + t4
                                * (t23 * t195 - t22 * t193 + t157 * t199
                                    - T::lit(2.0) * (t23 * t193 + t11 * t199))),
                t172 + t187 + t0 * t189 + T::lit(100.0) * (t160 * (p[10] * t200))
                    + p[8] * t200 + t163 * (t14 * t196) + x[3] * t204,
                t100 + (t170 - t173) + t188 + t0 * t190
                    + T::lit(100.0) * (t159 * (p[11] * t196)) + p[9] * t196 + t165 * t203
                    + x[2] * t204,
            ],
            [
                t224 + t242 + t260 - t12 * (t2 * t273)
                    + t13 * (p[2] * t272 + t17 * t271 + t3 * t273),
                t225 + t243 + t261 + t3 * (t4 * (t16 * t267 + t15 * t269) + t13 * t273)
                    - t2
                        * (t12 * t273
                            + t4
                                * (t23 * t266 - t22 * t264 + t157 * t270
                                    - T::lit(2.0) * (t23 * t264 + t11 * t270))),
                T::ONE + t222 + t240 + t258 + t0 * t260
                    + T::lit(100.0) * (t160 * (p[10] * t271)) + p[8] * t271
                    + t163 * (t14 * t267) + x[3] * t275,
                t223 + t241 + t259 + t0 * t261 + T::lit(100.0) * (t159 * (p[11] * t267))
                    + p[9] * t267 + t165 * t274 + x[2] * t275,
            ],
            [
                t282 + t297 + t315 - t12 * (t2 * t328)
                    + t13 * (p[2] * t327 + t17 * t326 + t3 * t328),
                t283 + t298 + t316 + t3 * (t4 * (t16 * t322 + t15 * t324) + t13 * t328)
                    - t2
                        * (t12 * t328
                            + t4
                                * (t23 * t321 - t22 * t319 + t157 * t325
                                    - T::lit(2.0) * (t23 * t319 + t11 * t325))),
                t280 + t295 + t313 + t0 * t315 + T::lit(100.0) * (t160 * (p[10] * t326))
                    + p[8] * t326 + t163 * (t14 * t322) + x[3] * t330,
                T::ONE - t281 + t296 + t314 + t0 * t316
                    + T::lit(100.0) * (t159 * (p[11] * t322)) + p[9] * t322 + t165 * t329
                    + x[2] * t330,
            ],
        ],
        b: [
            [t105 + t130 + t154],
            [t181 - t104 + t198],
            [t208 + t233 + t251 + t269],
            [t289 - t207 + t306 + t324],
        ],
    }
}
/// The total energy `1/2 dq^T M dq + E_pot`.
#[inline]
#[must_use]
pub fn energy<T: Real>(x: &[T; 4], p: &[T; 15]) -> T {
    let (t0, t1) = x[1].sin_cos();
    let t2 = t1 * (p[1] * (p[2] * p[5]));
    let t3 = p[12] * (p[13] * p[13]);
    let (t4, t5) = x[0].sin_cos();
    ((p[7] + t3) * (x[3] * x[3])
        + ((p[12] + (t3 + (t2 * T::lit(2.0) + (p[1] * (p[2] * p[2]) + (p[6] + p[7])))))
            * (x[2] * x[2])
            + T::lit(2.0) * ((p[7] + t2 - p[12] * p[13]) * (x[2] * x[3])))) * T::lit(0.5)
        - (t5 * (p[14] * (p[0] * p[4]))
            + (p[2] * t5 + p[5] * (t1 * t5 - t4 * t0)) * (p[1] * p[14]))
}
/// The end-effector position `(x, y)`; `y` is its height above the shoulder.
#[inline]
#[must_use]
pub fn end_effector<T: Real>(x: &[T; 4], p: &[T; 15]) -> [T; 2] {
    let (t0, t1) = x[0].sin_cos();
    let (t2, t3) = x[1].sin_cos();
    [p[2] * t0 + p[3] * (t0 * t3 + t1 * t2), -(p[2] * t1 + p[3] * (t1 * t3 - t0 * t2))]
}
/// Gauss-Newton model of `1/2 r^T W r`, `r = x - x_ref`, `W = diag(w)`.
#[inline]
#[must_use]
pub fn state_cost_linear<T: Real>(
    x: &[T; 4],
    x_ref: &[T; 4],
    w: &[T; 4],
    _p: &[T; 15],
) -> StateQuadratic<T, NX> {
    let t0 = x[0] - x_ref[0];
    let t1 = x[1] - x_ref[1];
    let t2 = x[2] - x_ref[2];
    let t3 = x[3] - x_ref[3];
    let t4 = w[0] * t0;
    let t5 = w[1] * t1;
    let t6 = w[2] * t2;
    let t7 = w[3] * t3;
    StateQuadratic {
        value: (t0 * t4 + t1 * t5 + t2 * t6 + t3 * t7) * T::lit(0.5),
        grad: [t4, t5, t6, t7],
        hess: [
            [w[0], T::ZERO, T::ZERO, T::ZERO],
            [T::ZERO, w[1], T::ZERO, T::ZERO],
            [T::ZERO, T::ZERO, w[2], T::ZERO],
            [T::ZERO, T::ZERO, T::ZERO, w[3]],
        ],
    }
}
/// Gauss-Newton model of `1/2 r^T W r` on the angle embedding
/// `r = (sin q1 - sin q1r, cos q1 - cos q1r, sin q2 - sin q2r, cos q2 - cos q2r,
/// dq1 - dq1r, dq2 - dq2r)`, `W = diag(w0, w0, w1, w1, w2, w3)`.
#[inline]
#[must_use]
pub fn state_cost_embedding<T: Real>(
    x: &[T; 4],
    x_ref: &[T; 4],
    w: &[T; 4],
    _p: &[T; 15],
) -> StateQuadratic<T, NX> {
    let (t0, t1) = x[0].sin_cos();
    let (t2, t3) = x_ref[0].sin_cos();
    let t4 = t0 - t2;
    let t5 = t1 - t3;
    let (t6, t7) = x[1].sin_cos();
    let (t8, t9) = x_ref[1].sin_cos();
    let t10 = t6 - t8;
    let t11 = t7 - t9;
    let t12 = x[2] - x_ref[2];
    let t13 = x[3] - x_ref[3];
    let t14 = w[0] * t4;
    let t15 = w[0] * t5;
    let t16 = w[1] * t10;
    let t17 = w[1] * t11;
    let t18 = w[2] * t12;
    let t19 = w[3] * t13;
    StateQuadratic {
        value: (t4 * t14 + t5 * t15 + t10 * t16 + t11 * t17 + t12 * t18 + t13 * t19)
            * T::lit(0.5),
        grad: [t1 * t14 - t0 * t15, t7 * t16 - t6 * t17, t18, t19],
        hess: [
            [t1 * (w[0] * t1) + t0 * (w[0] * t0), T::ZERO, T::ZERO, T::ZERO],
            [T::ZERO, t7 * (w[1] * t7) + t6 * (w[1] * t6), T::ZERO, T::ZERO],
            [T::ZERO, T::ZERO, w[2], T::ZERO],
            [T::ZERO, T::ZERO, T::ZERO, w[3]],
        ],
    }
}
/// Gauss-Newton model of `1/2 w0 (E(x) - E(x_ref))^2` (total energy `E`).
#[inline]
#[must_use]
pub fn state_cost_energy<T: Real>(
    x: &[T; 4],
    x_ref: &[T; 4],
    w: &[T; 4],
    p: &[T; 15],
) -> StateQuadratic<T, NX> {
    let (t0, t1) = x[1].sin_cos();
    let t2 = p[1] * (p[2] * p[5]);
    let t3 = t1 * t2;
    let t4 = p[12] * (p[13] * p[13]);
    let t5 = p[1] * (p[2] * p[2]) + (p[6] + p[7]);
    let t6 = p[12] + (t4 + (t3 * T::lit(2.0) + t5));
    let t7 = p[12] * p[13];
    let t8 = p[7] + t3 - t7;
    let t9 = p[7] + t4;
    let t10 = x[2] * x[2];
    let t11 = x[2] * x[3];
    let (t12, t13) = x[0].sin_cos();
    let t14 = p[14] * (p[0] * p[4]);
    let t15 = p[1] * p[14];
    let (t16, t17) = x_ref[1].sin_cos();
    let t18 = t2 * t17;
    let (t19, t20) = x_ref[0].sin_cos();
    let t21 = (t9 * (x[3] * x[3]) + (t6 * t10 + T::lit(2.0) * (t8 * t11))) * T::lit(0.5)
        - (t13 * t14 + (p[2] * t13 + p[5] * (t1 * t13 - t12 * t0)) * t15)
        - (T::lit(0.5)
            * (t9 * (x_ref[3] * x_ref[3])
                + ((p[12] + (t4 + (t5 + T::lit(2.0) * t18))) * (x_ref[2] * x_ref[2])
                    + T::lit(2.0) * ((p[7] + t18 - t7) * (x_ref[2] * x_ref[3]))))
            - (t14 * t20 + t15 * (p[2] * t20 + p[5] * (t17 * t20 - t19 * t16))));
    let t22 = p[5] * t15;
    let t23 = t13 * (t0 * t22) + t12 * (t14 + p[2] * t15 + t1 * t22);
    let t24 = x[2] * t8 + t9 * T::lit(0.5) * (x[3] * T::lit(2.0));
    let t25 = x[3] * t8 + t6 * T::lit(0.5) * (x[2] * T::lit(2.0));
    let t26 = t1 * (t12 * t22)
        - t0 * (t2 * (t11 + T::lit(2.0) * (t10 * T::lit(0.5))) - t13 * t22);
    let t27 = w[0] * t21;
    let t28 = w[0] * t26;
    let t29 = w[0] * t25;
    let t30 = w[0] * t24;
    let t31 = t23 * t28;
    let t32 = t23 * t29;
    let t33 = t23 * t30;
    let t34 = t26 * t29;
    let t35 = t26 * t30;
    let t36 = t25 * t30;
    StateQuadratic {
        value: T::lit(0.5) * (t21 * t27),
        grad: [t23 * t27, t26 * t27, t25 * t27, t24 * t27],
        hess: [
            [t23 * (w[0] * t23), t31, t32, t33],
            [t31, t26 * t28, t34, t35],
            [t32, t34, t25 * t29, t36],
            [t33, t35, t36, t24 * t30],
        ],
    }
}
/// This robot with its parameter vector, as an [`OcpModel`].
#[derive(Clone, Copy, Debug)]
pub struct Model<T> {
    /// The parameters `p` (see [`NP`]).
    pub p: [T; NP],
}
impl<T: Real> Model<T> {
    /// A model with parameters `p`.
    pub const fn new(p: [T; NP]) -> Self {
        Model { p }
    }
}
impl<T: Real> OcpModel<T, NX, NU> for Model<T> {
    fn continuous(&self, x: &[T; NX], u: &[T; NU]) -> [T; NX] {
        dynamics(x, u, &self.p)
    }
    fn discrete(&self, x: &[T; NX], u: &[T; NU], dt: T) -> [T; NX] {
        rk4(x, u, &self.p, dt)
    }
    fn discrete_sensitivity(
        &self,
        x: &[T; NX],
        u: &[T; NU],
        dt: T,
    ) -> Sensitivity<T, NX, NU> {
        rk4_sensitivity(x, u, &self.p, dt)
    }
    fn state_cost(
        &self,
        kind: StateCost,
        x: &[T; NX],
        x_ref: &[T; NX],
        w: &[T; NX],
    ) -> StateQuadratic<T, NX> {
        match kind {
            StateCost::Linear => state_cost_linear(x, x_ref, w, &self.p),
            StateCost::Embedding => state_cost_embedding(x, x_ref, w, &self.p),
            StateCost::Energy => state_cost_energy(x, x_ref, w, &self.p),
        }
    }
}
