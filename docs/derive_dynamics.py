"""Symbolic derivation of the WallMo arm's dynamics (docs/dynamics.md), checked against the closed forms.

Run with ``python docs/derive_dynamics.py`` (needs sympy). It

1. multiplies the modified-DH transforms of Table 1 and eq. (1) and checks eq. (3);
2. forms the Lagrangian of the three bodies and derives M, V and g of eq. (5);
3. checks them against the closed forms written in docs/dynamics.md and fmu_src/model.c;
4. checks V against the Christoffel symbols of M.

It exits non-zero if any check fails, so the documentation cannot drift from the derivation.
"""

import sys

import sympy as sp


def dh(alpha, a, theta, d):
    """Craig's modified DH transform RotX(alpha) TransX(a) RotZ(theta) TransZ(d)."""
    ca, sa, ct, st = sp.cos(alpha), sp.sin(alpha), sp.cos(theta), sp.sin(theta)
    return sp.Matrix(
        [[ct, -st, 0, a], [st * ca, ct * ca, -sa, -sa * d], [st * sa, ct * sa, ca, ca * d], [0, 0, 0, 1]]
    )


def main() -> int:
    t = sp.symbols("t")
    a2, dx, dy, m1, m2, m3t, i1, i2, i3, g = sp.symbols(
        "a2 delta_x delta_y m1 m2 m3t I1_33 I2_22 I3_33 g", positive=True
    )
    # Real, not positive: an offset may put a centre of mass at or behind its joint.
    lc1, lc2, lc3 = sp.symbols("lc1 lc2 lc3", real=True)
    qf = [sp.Function(f"q{i}")(t) for i in (1, 2, 3)]
    q = sp.symbols("q1:4")
    qd = sp.symbols("qd1:4")
    qdd = sp.symbols("qdd1:4")
    to_sym = {}
    for i in range(3):
        to_sym[qf[i].diff(t, 2)] = qdd[i]
    for i in range(3):
        to_sym[qf[i].diff(t)] = qd[i]
    for i in range(3):
        to_sym[qf[i]] = q[i]

    ok = True

    def check(name, expr):
        nonlocal ok
        zero = sp.simplify(sp.expand(expr)) == 0
        print(f"{'ok  ' if zero else 'FAIL'} {name}")
        ok &= zero

    # 1. Kinematics, eq. (1)-(3).
    t0e = dh(0, 0, q[0] - sp.pi / 2, 0) * dh(-sp.pi / 2, 0, 0, q[1]) * dh(sp.pi / 2, a2, q[2], 0)
    t0e = t0e * sp.Matrix([[1, 0, 0, dx], [0, 1, 0, dy], [0, 0, 1, 0], [0, 0, 0, 1]])
    s1, c1 = sp.sin(q[0]), sp.cos(q[0])
    s13, c13 = sp.sin(q[0] + q[2]), sp.cos(q[0] + q[2])
    eq3 = sp.Matrix(
        [
            [s13, c13, a2 * s1 + dy * c13 + dx * s13 + c1 * q[1]],
            [-c13, s13, -a2 * c1 - dx * c13 + dy * s13 + s1 * q[1]],
        ]
    )
    for r in range(2):
        for c in range(2):
            check(f"eq. (3) rotation [{r},{c}]", t0e[r, c] - eq3[r, c])
        check(f"eq. (3) translation [{r}]", t0e[r, 3] - eq3[r, 2])

    # 2. Lagrangian of the three bodies (docs/dynamics.md, "Bodies").
    c1f, s1f = sp.cos(qf[0]), sp.sin(qf[0])
    c13f, s13f = sp.cos(qf[0] + qf[2]), sp.sin(qf[0] + qf[2])
    p1 = sp.Matrix([lc1 * c1f, lc1 * s1f])
    p2 = sp.Matrix([(qf[1] + lc2) * c1f, (qf[1] + lc2) * s1f])
    p3 = sp.Matrix([a2 * s1f + qf[1] * c1f + lc3 * c13f, -a2 * c1f + qf[1] * s1f + lc3 * s13f])
    w1, w3 = qf[0].diff(t), (qf[0] + qf[2]).diff(t)
    kinetic = sum(m * (p.diff(t).T * p.diff(t))[0] / 2 for m, p in ((m1, p1), (m2, p2), (m3t, p3)))
    kinetic += (i1 + i2) * w1**2 / 2 + i3 * w3**2 / 2
    potential = g * (m1 * p1[1] + m2 * p2[1] + m3t * p3[1])
    lag = kinetic - potential
    tau = [sp.expand((lag.diff(qf[i].diff(t)).diff(t) - lag.diff(qf[i])).subs(to_sym)) for i in range(3)]
    mass = sp.Matrix(3, 3, lambda i, j: tau[i].coeff(qdd[j]))
    rest = [tau[i] - sum(mass[i, j] * qdd[j] for j in range(3)) for i in range(3)]
    grav = [r.subs({v: 0 for v in qd}) for r in rest]
    cor = [rest[i] - grav[i] for i in range(3)]

    # 3. The closed forms of docs/dynamics.md.
    s3, c3 = sp.sin(q[2]), sp.cos(q[2])
    k = m3t * lc3
    b = (m2 + m3t) * q[1] + m2 * lc2
    u = q[1] * c3 - a2 * s3
    w = q[1] * s3 + a2 * c3
    big_a = i1 + i2 + i3 + m1 * lc1**2 + m2 * lc2**2 + m3t * (a2**2 + lc3**2)
    m_doc = sp.Matrix(
        [
            [
                big_a + (m2 + m3t) * q[1] ** 2 + 2 * m2 * lc2 * q[1] + 2 * k * u,
                m3t * a2 - k * s3,
                i3 + m3t * lc3**2 + k * u,
            ],
            [m3t * a2 - k * s3, m2 + m3t, -k * s3],
            [i3 + m3t * lc3**2 + k * u, -k * s3, i3 + m3t * lc3**2],
        ]
    )
    v_doc = [
        2 * qd[0] * qd[1] * (b + k * c3) - k * w * (2 * qd[0] * qd[2] + qd[2] ** 2),
        -qd[0] ** 2 * b - k * c3 * (qd[0] + qd[2]) ** 2,
        k * qd[0] * (w * qd[0] + 2 * qd[1] * c3),
    ]
    g_doc = [g * ((b + m1 * lc1) * c1 + m3t * a2 * s1 + k * c13), g * (m2 + m3t) * s1, g * k * c13]
    for i in range(3):
        for j in range(3):
            check(f"M[{i + 1}{j + 1}]", mass[i, j] - m_doc[i, j])
        check(f"V[{i + 1}]", cor[i] - v_doc[i])
        check(f"g[{i + 1}]", grav[i] - g_doc[i])

    # 4. V from the Christoffel symbols of M.
    for i in range(3):
        christoffel = sum(
            (m_doc[i, j].diff(q[kk]) - m_doc[j, kk].diff(q[i]) / 2) * qd[j] * qd[kk]
            for j in range(3)
            for kk in range(3)
        )
        check(f"V[{i + 1}] from Christoffel symbols", christoffel - v_doc[i])
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
