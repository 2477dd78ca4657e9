"""The racket-arm IK's arithmetic, compiled (numba): forward kinematics, the task residual and the SQP search.

:class:`~swingopt.stages.online.hit_pose.HitPoseSolver` runs at control rate inside the PyBullet loop (issue 9: IK + QP
within 1 ms at p99). Written with numpy, one Newton iteration of the 8-joint arm cost about 0.15 ms, nearly all of it
the overhead of some hundred small-array calls; a target out of reach, which is only certain after the residual stalls
(18-50 iterations), then cost 2-10 ms. Here the same algorithm runs as compiled loops over the joints (5-10 us per
iteration on this machine; a whole solve 0.06-0.12 ms when it succeeds, 0.2-0.5 ms when it stalls:
``python benchmarks/online_ik.py``). The method, its statuses and its constants are
documented in :mod:`swingopt.stages.online.hit_pose`; this module only holds the arithmetic, function by function
in the order of that docstring.

Conventions: ``n`` arm joints; a chain is given by the arrays of
:class:`~swingopt.stages.online.arm_chain.ArmChain` (``template``, ``rot_k``, ``rot_k2``: (n, 4, 4) the local
transforms' constant, sin and versine parts; ``tip``: (4, 4); ``axes``: (n, 3)); angles [rad], positions [m]; the task
residual r (5,) is ``[p(theta) - point; t_1 . n(theta); t_2 . n(theta)]`` with its Jacobian (5, n).

Compiled on first use and cached on disk (``cache=True``: a fresh clone compiles once, in 20-25 s on this machine;
every later process loads it in about 0.5 s). ``error_model="numpy"``: a division by zero gives inf, as in numpy.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["forward", "evaluate", "curvature", "newton", "orthonormal_pair"]

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}

# the constants of hit_pose.py's module docstring (named there)
NEWTON_REGION = 1e-4
_STALL_MU = 1e8
_MU_START, _MU_MIN = 1e-6, 1e-12
_RESTORED = 1e-3
_BACKTRACKS = 8
_SLOW_STEPS = 5
_MIN_CURVATURE = 0.1

# Small dense helpers as plain loops: numba compiles a loop in a fraction of the time an array expression or a
# numpy routine takes (the whole module compiles in about 20 s instead of 40 s), and at these sizes they run as fast.


@njit(**_JIT)
def _mm(a, b):  # pragma: no cover
    """a @ b for 2-D arrays."""
    out = np.zeros((a.shape[0], b.shape[1]))
    for i in range(a.shape[0]):
        for k in range(a.shape[1]):
            aik = a[i, k]
            for j in range(b.shape[1]):
                out[i, j] += aik * b[k, j]
    return out


@njit(**_JIT)
def _mv(a, v):  # pragma: no cover
    """a @ v for a 2-D a and a 1-D v."""
    out = np.zeros(a.shape[0])
    for i in range(a.shape[0]):
        acc = 0.0
        for k in range(a.shape[1]):
            acc += a[i, k] * v[k]
        out[i] = acc
    return out


@njit(**_JIT)
def _tv(a, v):  # pragma: no cover
    """a.T @ v for a 2-D a and a 1-D v."""
    out = np.zeros(a.shape[1])
    for k in range(a.shape[0]):
        vk = v[k]
        for i in range(a.shape[1]):
            out[i] += a[k, i] * vk
    return out


@njit(**_JIT)
def _dot(u, v):  # pragma: no cover
    acc = 0.0
    for i in range(u.shape[0]):
        acc += u[i] * v[i]
    return acc


@njit(**_JIT)
def _largest_magnitude(v):  # pragma: no cover
    """max |v_i| (0 for an empty v)."""
    out = 0.0
    for i in range(v.shape[0]):
        out = max(out, abs(v[i]))
    return out


@njit(**_JIT)
def _within(theta, lower, upper):  # pragma: no cover
    """True when lower <= theta <= upper everywhere (False on NaN)."""
    for i in range(theta.shape[0]):  # noqa: SIM110 - numba compiles no generator expression
        if not (lower[i] <= theta[i] <= upper[i]):
            return False
    return True


@njit(**_JIT)
def _axpy(theta, alpha, step):  # pragma: no cover
    """theta + alpha step (a new array)."""
    out = np.empty(theta.shape[0])
    for i in range(theta.shape[0]):
        out[i] = theta[i] + alpha * step[i]
    return out


@njit(**_JIT)
def _free_joints(held):  # pragma: no cover
    """The indices of the joints not held at a limit."""
    count = 0
    for i in range(held.shape[0]):
        count += held[i] == 0
    out = np.empty(count, dtype=np.int64)
    c = 0
    for i in range(held.shape[0]):
        if held[i] == 0:
            out[c] = i
            c += 1
    return out


@njit(**_JIT)
def _columns(jac, free):  # pragma: no cover
    """jac[:, free] (5, len(free))."""
    out = np.empty((jac.shape[0], free.shape[0]))
    for c in range(free.shape[0]):
        for k in range(jac.shape[0]):
            out[k, c] = jac[k, free[c]]
    return out


@njit(**_JIT)
def _gram(jf, mu):  # pragma: no cover
    """jf jf^T + mu I."""
    m = jf.shape[0]
    out = np.empty((m, m))
    for a in range(m):
        for b in range(a, m):
            acc = 0.0
            for c in range(jf.shape[1]):
                acc += jf[a, c] * jf[b, c]
            out[a, b] = out[b, a] = acc
        out[a, a] += mu
    return out


@njit(**_JIT)
def forward(template, rot_k, rot_k2, tip, axes, theta):  # pragma: no cover - compiled
    """End-frame pose and the geometric Jacobian of the chain at ``theta``.

    Returns:
        position (3,) [m], rotation (3, 3) (columns: the end frame's axes in the world), jacobian (6, n)
        ``[v (m/rad); omega (1)]`` in world axes.
    """
    n = theta.shape[0]
    rot = np.empty((3, 3))
    pos = np.empty(3)
    origins = np.empty((n, 3))
    world_axes = np.empty((n, 3))
    local = np.empty((3, 3))
    nxt = np.empty((3, 3))
    for i in range(n):
        s, v = math.sin(theta[i]), 1.0 - math.cos(theta[i])
        for a in range(3):
            for b in range(3):
                local[a, b] = template[i, a, b] + s * rot_k[i, a, b] + v * rot_k2[i, a, b]
        if i == 0:
            for a in range(3):
                pos[a] = template[0, a, 3]
                for b in range(3):
                    rot[a, b] = local[a, b]
        else:
            for a in range(3):
                pos[a] += rot[a, 0] * template[i, 0, 3] + rot[a, 1] * template[i, 1, 3] + rot[a, 2] * template[i, 2, 3]
            for a in range(3):
                for b in range(3):
                    nxt[a, b] = rot[a, 0] * local[0, b] + rot[a, 1] * local[1, b] + rot[a, 2] * local[2, b]
            for a in range(3):
                for b in range(3):
                    rot[a, b] = nxt[a, b]
        for a in range(3):
            origins[i, a] = pos[a]
            world_axes[i, a] = rot[a, 0] * axes[i, 0] + rot[a, 1] * axes[i, 1] + rot[a, 2] * axes[i, 2]
    p_end = np.empty(3)
    r_end = np.empty((3, 3))
    for a in range(3):
        p_end[a] = pos[a] + rot[a, 0] * tip[0, 3] + rot[a, 1] * tip[1, 3] + rot[a, 2] * tip[2, 3]
        for b in range(3):
            r_end[a, b] = rot[a, 0] * tip[0, b] + rot[a, 1] * tip[1, b] + rot[a, 2] * tip[2, b]
    jac = np.empty((6, n))
    for i in range(n):
        zx, zy, zz = world_axes[i, 0], world_axes[i, 1], world_axes[i, 2]
        dx, dy, dz = p_end[0] - origins[i, 0], p_end[1] - origins[i, 1], p_end[2] - origins[i, 2]
        jac[0, i] = zy * dz - zz * dy
        jac[1, i] = zz * dx - zx * dz
        jac[2, i] = zx * dy - zy * dx
        jac[3, i], jac[4, i], jac[5, i] = zx, zy, zz
    return p_end, r_end, jac


@njit(**_JIT)
def evaluate(template, rot_k, rot_k2, tip, axes, theta, point, normal, tangents, normal_axis):  # pragma: no cover
    """The task at ``theta``: residual r (5,), its Jacobian (5, n), the world joint axes (3, n), ``[-n]x`` (3, 3) of the
    face normal n, |p - point| [m], the angle between n and ``normal`` [rad], |r|_1 and max |r_i|."""
    p, rot, j6 = forward(template, rot_k, rot_k2, tip, axes, theta)
    n = theta.shape[0]
    x, y, z = rot[0, normal_axis], rot[1, normal_axis], rot[2, normal_axis]
    r = np.empty(5)
    for a in range(3):
        r[a] = p[a] - point[a]
    for k in range(2):
        r[3 + k] = tangents[k, 0] * x + tangents[k, 1] * y + tangents[k, 2] * z
    minus_skew = np.zeros((3, 3))
    minus_skew[0, 1], minus_skew[0, 2], minus_skew[1, 0] = z, -y, -z
    minus_skew[1, 2], minus_skew[2, 0], minus_skew[2, 1] = x, y, -x
    # d(t . n)/dtheta_i = t . (z_i x n) = (t @ [-n]x) z_i
    jac = np.empty((5, n))
    world_axes = np.empty((3, n))
    for k in range(2):
        c0 = tangents[k, 0] * minus_skew[0, 0] + tangents[k, 1] * minus_skew[1, 0] + tangents[k, 2] * minus_skew[2, 0]
        c1 = tangents[k, 0] * minus_skew[0, 1] + tangents[k, 1] * minus_skew[1, 1] + tangents[k, 2] * minus_skew[2, 1]
        c2 = tangents[k, 0] * minus_skew[0, 2] + tangents[k, 1] * minus_skew[1, 2] + tangents[k, 2] * minus_skew[2, 2]
        for i in range(n):
            jac[3 + k, i] = c0 * j6[3, i] + c1 * j6[4, i] + c2 * j6[5, i]
    for i in range(n):
        for a in range(3):
            jac[a, i] = j6[a, i]
            world_axes[a, i] = j6[3 + a, i]
    l1, largest = 0.0, 0.0
    for a in range(5):
        m = abs(r[a])
        l1 += m
        largest = max(largest, m)
    position_error = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
    angle = math.atan2(math.hypot(r[3], r[4]), x * normal[0] + y * normal[1] + z * normal[2])
    return r, jac, world_axes, minus_skew, position_error, angle, l1, largest


@njit(**_JIT)
def orthonormal_pair(d):  # pragma: no cover
    """Two unit vectors (2, 3) orthogonal to the unit ``d`` and to each other (as :mod:`swingopt.robots.ik`): the rows
    t_1, t_2 of the face-normal task; t_1 = d x a / |d x a| with a = x (y when d is near x), t_2 = d x t_1."""
    ax, ay, az = (1.0, 0.0, 0.0) if abs(d[0]) < 0.9 else (0.0, 1.0, 0.0)
    x, y, z = d[1] * az - d[2] * ay, d[2] * ax - d[0] * az, d[0] * ay - d[1] * ax
    m = math.sqrt(x * x + y * y + z * z)
    x, y, z = x / m, y / m, z / m
    out = np.empty((2, 3))
    out[0, 0], out[0, 1], out[0, 2] = x, y, z
    out[1, 0], out[1, 1], out[1, 2] = d[1] * z - d[2] * y, d[2] * x - d[0] * z, d[0] * y - d[1] * x
    return out


@njit(**_JIT)
def curvature(jac, world_axes, minus_skew, nu, tangents):  # pragma: no cover
    """sum_k nu_k d^2 r_k / dtheta^2, (n, n): the constraint part of the Lagrangian's Hessian.

    For a revolute chain d^2 p / dtheta_k dtheta_l = z_k x J_v,l and d^2 n / dtheta_k dtheta_l = z_k x (z_l x n) for
    k <= l (symmetric), so with w = sum_i nu_{3+i} t_i the contraction is G[k, l] = z_k . (J_v,l x nu_p + (z_l x n) x w),
    read on its upper triangle.
    """
    n = jac.shape[1]
    wx = tangents[0, 0] * nu[3] + tangents[1, 0] * nu[4]
    wy = tangents[0, 1] * nu[3] + tangents[1, 1] * nu[4]
    wz = tangents[0, 2] * nu[3] + tangents[1, 2] * nu[4]
    px, py, pz = nu[0], nu[1], nu[2]
    y = np.empty((n, 3))  # rows J_v,l x nu_p + (z_l x n) x w
    for m in range(n):
        vx, vy, vz = jac[0, m], jac[1, m], jac[2, m]
        # z_l x n = z_l @ [n]x = -(z_l @ [-n]x)
        qx = -(world_axes[0, m] * minus_skew[0, 0] + world_axes[1, m] * minus_skew[1, 0] + world_axes[2, m] * minus_skew[2, 0])
        qy = -(world_axes[0, m] * minus_skew[0, 1] + world_axes[1, m] * minus_skew[1, 1] + world_axes[2, m] * minus_skew[2, 1])
        qz = -(world_axes[0, m] * minus_skew[0, 2] + world_axes[1, m] * minus_skew[1, 2] + world_axes[2, m] * minus_skew[2, 2])
        y[m, 0] = (vy * pz - vz * py) + (qy * wz - qz * wy)
        y[m, 1] = (vz * px - vx * pz) + (qz * wx - qx * wz)
        y[m, 2] = (vx * py - vy * px) + (qx * wy - qy * wx)
    out = np.empty((n, n))
    for k in range(n):
        for m in range(k, n):
            out[k, m] = out[m, k] = world_axes[0, k] * y[m, 0] + world_axes[1, k] * y[m, 1] + world_axes[2, k] * y[m, 2]
    return out


@njit(**_JIT)
def _solve(a, b):  # pragma: no cover
    """x with a x = b by LU with partial pivoting (LAPACK gesv's method); least squares when a pivot is exactly zero."""
    n = a.shape[0]
    lu = a.copy()
    x = b.copy()
    for c in range(n):
        p = c
        for i in range(c + 1, n):
            if abs(lu[i, c]) > abs(lu[p, c]):
                p = i
        if lu[p, c] == 0.0:
            return _least_squares(a, b)
        if p != c:
            for j in range(n):
                lu[c, j], lu[p, j] = lu[p, j], lu[c, j]
            x[c], x[p] = x[p], x[c]
        for i in range(c + 1, n):
            f = lu[i, c] / lu[c, c]
            if f != 0.0:
                for j in range(c + 1, n):
                    lu[i, j] -= f * lu[c, j]
                x[i] -= f * x[c]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for j in range(i + 1, n):
            acc -= lu[i, j] * x[j]
        x[i] = acc / lu[i, i]
    return x


@njit(**_JIT)
def _least_squares(a, b):  # pragma: no cover
    """The minimum-norm least-squares x of a x = b, by SVD with numpy's default cut (singular values below
    eps max(shape) s_max are dropped), as ``np.linalg.lstsq(a, b, rcond=None)``."""
    u, sv, vt = np.linalg.svd(a)
    cut = 2.220446049250313e-16 * max(a.shape[0], a.shape[1]) * sv[0]
    c = _tv(u, b)
    for i in range(sv.shape[0]):
        c[i] = c[i] / sv[i] if sv[i] > cut else 0.0
    return _tv(vt, c)


@njit(**_JIT)
def _positive_definite(h):  # pragma: no cover
    """True when the symmetric ``h`` has a Cholesky factor (LAPACK potrf's test)."""
    n = h.shape[0]
    low = np.zeros((n, n))
    for j in range(n):
        d = h[j, j]
        for k in range(j):
            d -= low[j, k] * low[j, k]
        if not d > 0.0:
            return False
        low[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            acc = h[i, j]
            for k in range(j):
                acc -= low[i, k] * low[j, k]
            low[i, j] = acc / low[j, j]
    return True


@njit(**_JIT)
def _kkt_step(jac, world_axes, minus_skew, residual, e, held, nu, have_nu, tangents):  # pragma: no cover
    """The SQP step (n,) (zero on held joints), the new task multipliers (5,) and the gradient (n,) of the step QP's
    Lagrangian (read on the held joints: whether a held limit still pushes back).

    Solves ``[[H, J^T], [J, 0]] [x; nu+] = [-e; -r]`` on the free joints with the Lagrangian's Hessian
    ``H = I + sum nu_k d^2 r_k`` (Newton on the KKT conditions: quadratic convergence of posture and task alike; nu
    estimated from the posture gradient when the last step had none), shifted by a multiple of I where its part in the
    task's null space is not positive definite (far from a solution).
    """
    n = e.shape[0]
    free = _free_joints(held)
    nf = free.shape[0]
    jf = _columns(jac, free)
    ef = np.empty(nf)
    any_e = False
    for c in range(nf):
        ef[c] = e[free[c]]
        any_e = any_e or ef[c] != 0.0
    if not have_nu:  # first-order multiplier estimate: e_F + J_F^T nu = 0 in the least-squares sense
        nu = -_solve(_gram(jf, 0.0), _mv(jf, ef)) if any_e else np.zeros(5)
    kkt = np.zeros((nf + 5, nf + 5))
    curv_full = np.zeros((n, n))
    if _largest_magnitude(nu) != 0.0:
        curv_full = curvature(jac, world_axes, minus_skew, nu, tangents)
        frob = 0.0
        for a in range(nf):
            for b in range(nf):
                v = curv_full[free[a], free[b]]
                kkt[a, b] = v
                frob += v * v
        for a in range(nf):
            kkt[a, a] += 1.0
        # ||C||_F < 0.99 makes I + C positive definite; otherwise ask Cholesky, and failing that make the Hessian
        # reduced to the task's null space positive definite (shift by its smallest eigenvalue): SQP needs only that
        if frob >= 0.98 and nf > 5 and not _positive_definite(kkt[:nf, :nf]):
            z = np.ascontiguousarray(np.linalg.svd(jf)[2][5:].T)  # (nf, nf - 5): the null space of J_F
            smallest = np.linalg.eigvalsh(_mm(_mm(z.T.copy(), kkt[:nf, :nf].copy()), z))[0]
            if smallest < _MIN_CURVATURE:
                for a in range(nf):
                    kkt[a, a] += _MIN_CURVATURE - smallest
    else:
        for a in range(nf):
            kkt[a, a] = 1.0
    for a in range(nf):
        for k in range(5):
            kkt[a, nf + k] = jf[k, a]
            kkt[nf + k, a] = jf[k, a]
    for k in range(5):
        kkt[nf + k, nf + k] = -1e-14
    rhs = np.empty(nf + 5)
    for c in range(nf):
        rhs[c] = -ef[c]
    for k in range(5):
        rhs[nf + k] = -residual[k]
    sol = _solve(kkt, rhs)
    step = np.zeros(n)
    for c in range(nf):
        step[free[c]] = sol[c]
    nu_new = sol[nf:].copy()
    grad = _tv(jac, nu_new)  # (H x)_i + e_i + J_i^T nu+ on the held joints (x_i = 0)
    curv_step = _mv(curv_full, step)
    for i in range(n):
        grad[i] += e[i] + curv_step[i]
    return step, nu_new, grad


@njit(**_JIT)
def _wrong_limit(held, grad):  # pragma: no cover
    """The held joint whose limit multiplier has the wrong sign (most so), or -1: a joint held at its lower limit
    stays while ``grad >= 0``, one at its upper limit while ``grad <= 0``."""
    best, worst = -1, 1e-12
    for i in range(held.shape[0]):
        wrong = -grad[i] if held[i] < 0 else (grad[i] if held[i] > 0 else 0.0)
        if wrong > worst:
            best, worst = i, wrong
    return best


@njit(**_JIT)
def _least_squares_stationary(jac, residual, held, relative):  # pragma: no cover
    """True when the residual is (nearly) orthogonal to what the free joints can change: |J_F^T r| <= rel |J_F| |r|."""
    g2, frob2 = 0.0, 0.0
    for i in range(held.shape[0]):
        if held[i] == 0:
            c = 0.0
            for k in range(5):
                c += jac[k, i] * residual[k]
                frob2 += jac[k, i] * jac[k, i]
            g2 += c * c
    scale = math.sqrt(frob2) * math.sqrt(_dot(residual, residual))
    return scale > 0 and math.sqrt(g2) <= relative * scale


@njit(**_JIT)
def _ratio(theta, step, big, lower, upper, step_limit):  # pragma: no cover
    """Step length in (0, 1] within the trust region and the first limit on the way (or -1)."""
    alpha = min(1.0, step_limit / big) if big > 0 else 1.0
    block = -1
    outside = False
    for i in range(theta.shape[0]):
        new = theta[i] + alpha * step[i]
        outside = outside or new > upper[i] or new < lower[i]
    if outside:
        best = np.inf
        for i in range(theta.shape[0]):
            if step[i] > 0:
                room = (upper[i] - theta[i]) / step[i]
            elif step[i] < 0:
                room = (lower[i] - theta[i]) / step[i]
            else:
                room = np.inf
            if room < best:
                best, block = room, i
        if block < 0:
            block = 0
        alpha = min(alpha, max(0.0, best))
    return alpha, block


@njit(**_JIT)
def _move(theta, step, alpha, block, lower, upper):  # pragma: no cover
    """theta + alpha step; stopped at the limits, joint ``block`` exactly on its limit, when ``block >= 0``."""
    new = _axpy(theta, alpha, step)
    if block < 0:
        return new
    for i in range(new.shape[0]):
        new[i] = min(max(new[i], lower[i]), upper[i])
    new[block] = upper[block] if step[block] > 0 else lower[block]
    return new


_STEPPED, _POLISHED, _MET, _NO_PROGRESS = 0, 1, 2, 3
"""Outcomes of :func:`_sqp_step`: a step taken; converged at the polished point; converged at the current iterate; no
step length lowers the merit (restore the task next)."""
_GOING, _BACK_TO_SQP, _STALLED_HERE, _STALLED_AT_TRIAL = 0, 1, 2, 3
"""Outcomes of :func:`_restoration_step`: go on restoring; the task restored (SQP steps next); the residual
stationary at the current iterate or at the accepted trial."""


@njit(**_JIT)
def _iterate(chain, task, theta):  # pragma: no cover
    """The iterate at ``theta``: (theta, r, J, world axes, [-n]x, position error, normal angle, |r|_1, max |r_i|)."""
    template, rot_k, rot_k2, tip, axes = chain
    point, normal, tangents, normal_axis = task
    r, jac, wax, msk, perr, ang, l1, largest = evaluate(template, rot_k, rot_k2, tip, axes, theta, point, normal,
                                                        tangents, normal_axis)
    return theta, r, jac, wax, msk, perr, ang, l1, largest


@njit(**_JIT)
def _meets(s, position_tolerance, normal_tolerance):  # pragma: no cover
    return s[5] <= position_tolerance and s[6] <= normal_tolerance


@njit(**_JIT)
def _sqp_step(chain, task, lower, upper, limits, settings, ref, s, held, nu, have_nu, rho):  # pragma: no cover
    """One SQP step with the posture and l1-merit backtracking from the iterate ``s``; ``held`` is updated in place.

    Returns:
        (outcome, iterate, nu, have_nu, rho): the outcome (:data:`_STEPPED` ...), the new iterate (the polished one,
        the accepted trial, or ``s``), the task multipliers and whether they hold, the merit's weight.
    """
    position_tolerance, normal_tolerance, step_tolerance, step_limit = settings
    theta, r, jac, wax, msk, perr, ang, l1, largest = s
    e = _axpy(theta, -1.0, ref)
    while True:  # the step's QP over the joints not held; release limits that pull
        step, nu_new, grad = _kkt_step(jac, wax, msk, r, e, held, nu, have_nu, task[2])
        release = _wrong_limit(held, grad) if limits else -1
        if release < 0:
            break
        held[release] = 0
    big = _largest_magnitude(step)
    if big <= step_tolerance:  # posture stationary, limits hold: polish and stop
        polished = _axpy(theta, 1.0, step)
        if _within(polished, lower, upper):
            final = _iterate(chain, task, polished)
            if _meets(final, position_tolerance, normal_tolerance):  # the last Newton step, checked
                return _POLISHED, final, nu_new, True, rho
        if _meets(s, position_tolerance, normal_tolerance):
            return _MET, s, nu_new, True, rho
    rho = max(rho, 1.5 * _largest_magnitude(nu_new) + 1e-6)
    # Armijo backtracking on the l1 merit 1/2 |e|^2 + rho |r|_1 along the step (J x = -r)
    merit = 0.5 * _dot(e, e) + rho * l1
    slope = _dot(e, step) - rho * l1
    alpha_max, block = _ratio(theta, step, big, lower, upper, step_limit)
    alpha = alpha_max
    for _ in range(_BACKTRACKS):
        trial = _iterate(chain, task, _move(theta, step, alpha, block if alpha == alpha_max else -1, lower, upper))
        et = _axpy(trial[0], -1.0, ref)
        merit_trial = 0.5 * _dot(et, et) + rho * trial[7]
        if merit_trial <= merit + 1e-4 * alpha * slope or (merit_trial <= merit and trial[8] < NEWTON_REGION):
            if block >= 0 and alpha == alpha_max:  # the step stopped at a limit: hold it there
                held[block] = 1 if step[block] > 0 else -1
                return _STEPPED, trial, nu_new, False, rho
            return _STEPPED, trial, nu_new, True, rho
        alpha *= 0.5
        block = -1
    return _NO_PROGRESS, s, nu_new, False, rho


@njit(**_JIT)
def _restoration_step(chain, task, lower, upper, limits, settings, s, held, mu, lm_phi, n_phi):  # pragma: no cover
    """One Levenberg-Marquardt step on the task alone from ``s`` (damping ``mu``); ``held`` and ``lm_phi`` (||r||^2
    after each accepted step, ``n_phi`` of them) are updated in place.

    Returns:
        (outcome, iterate, mu, n_phi): the outcome (:data:`_GOING` ...), the iterate to go on from (or to return).
    """
    theta, r, jac = s[0], s[1], s[2]
    release = _wrong_limit(held, _tv(jac, r)) if limits else -1
    if release >= 0:  # the task's least-squares descent leaves this limit
        held[release] = 0
    free = _free_joints(held)
    jf = _columns(jac, free)
    step = np.zeros(theta.shape[0])
    step_f = _tv(jf, _solve(_gram(jf, mu), r))
    for c in range(free.shape[0]):
        step[free[c]] = -step_f[c]
    alpha, block = _ratio(theta, step, _largest_magnitude(step), lower, upper, settings[3])
    trial = _iterate(chain, task, _move(theta, step, alpha, block, lower, upper))
    phi_new = _dot(trial[1], trial[1])
    if phi_new < _dot(r, r) or alpha == 0.0:
        if block >= 0:
            held[block] = 1 if step[block] > 0 else -1
        lm_phi[n_phi] = phi_new
        n_phi += 1
        if trial[8] < _RESTORED:
            return _BACK_TO_SQP, trial, 0.0, n_phi  # back to SQP steps with the posture
        stalled = n_phi > _SLOW_STEPS and phi_new > 0.98 * lm_phi[n_phi - 1 - _SLOW_STEPS]
        if stalled or _least_squares_stationary(trial[2], trial[1], held, 1e-6):
            return _STALLED_AT_TRIAL, trial, mu, n_phi
        return _GOING, trial, max(mu * 0.1, _MU_MIN), n_phi
    mu *= 10.0
    return (_STALLED_HERE if mu > _STALL_MU else _GOING), s, mu, n_phi


@njit(**_JIT)
def newton(template, rot_k, rot_k2, tip, axes, ref, start, point, normal, tangents, lower, upper, limits,
           position_tolerance, normal_tolerance, step_tolerance, max_iterations, step_limit, normal_axis):  # pragma: no cover
    """The SQP iterations from ``start`` (hit_pose.py's docstring): SQP steps with the posture while ``mu == 0``,
    Levenberg-Marquardt restoration of the task otherwise.

    Returns:
        theta (n,), position error [m], normal angle [rad], converged, stalled, iterations, held (n,) int8 (-1 at the
        lower limit, +1 at the upper, 0 free), the last task Jacobian (5, n).
    """
    n = ref.shape[0]
    held = np.zeros(n, dtype=np.int8)
    if limits:  # a warm start sitting on a limit holds it until its multiplier releases it
        for i in range(n):
            if start[i] <= lower[i]:
                held[i] = -1
            elif start[i] >= upper[i]:
                held[i] = 1
    chain = (template, rot_k, rot_k2, tip, axes)
    task = (point, normal, tangents, normal_axis)
    settings = (position_tolerance, normal_tolerance, step_tolerance, step_limit)
    s = _iterate(chain, task, start.copy())
    best_l1, mu, rho, slow, it = s[7], 0.0, 0.0, 0, 0
    nu = np.zeros(5)
    have_nu = False
    lm_phi = np.empty(max_iterations + 1)
    n_phi = 0
    while it < max_iterations:
        it += 1
        if mu == 0.0:
            outcome, t, nu, have_nu, rho = _sqp_step(chain, task, lower, upper, limits, settings, ref, s, held, nu, have_nu, rho)
            if outcome == _POLISHED:  # with the Jacobian of the iterate it was polished from
                return t[0], t[5], t[6], True, False, it, held, s[2]
            if outcome == _MET:
                return s[0], s[5], s[6], True, False, it, held, s[2]
            if outcome == _NO_PROGRESS:  # no progress along the SQP step: restore the task first
                mu = _MU_START
                continue
            s = t
            if s[7] < 0.5 * best_l1:
                best_l1, slow = s[7], 0
            else:
                slow += 1
                if slow >= _SLOW_STEPS and s[8] > _RESTORED:
                    # the merit trades task for posture: the target may be out of reach; restore
                    mu, have_nu, slow, n_phi = _MU_START, False, 0, 0
        else:
            outcome, s, mu, n_phi = _restoration_step(chain, task, lower, upper, limits, settings, s, held, mu, lm_phi, n_phi)
            if outcome == _BACK_TO_SQP:
                best_l1, slow = s[7], 0
            elif outcome != _GOING:
                return s[0], s[5], s[6], False, True, it, held, s[2]
    return s[0], s[5], s[6], False, _least_squares_stationary(s[2], s[1], held, 1e-3), it, held, s[2]


UNCHANGED, BEYOND_REACH, CONVERGED, STALLED, NOT_CONVERGED, JOINT_LIMIT = 0, 1, 2, 3, 4, 5
"""Outcomes of :func:`hit_pose_search` (hit_pose.py's statuses: ``ok`` for the first and the third,
``out_of_reach`` for the second and the fourth, ``not_converged``, ``joint_limit``)."""


@njit(**_JIT)
def hit_pose_search(template, rot_k, rot_k2, tip, axes, ref, start, point, normal, lower, upper, reach,
                    position_tolerance, normal_tolerance, step_tolerance, max_iterations, step_limit,
                    normal_axis):  # pragma: no cover
    """A whole :meth:`HitPoseSolver.solve` after its argument checks, in one compiled call: ``ref`` (theta_h) itself
    when it meets the target, no iterations when the target is beyond the stretched chain (``reach`` [m] from the
    first joint), else :func:`newton` within the limits from ``start`` clipped into them, and, when that stalls with a
    limit held, :func:`newton` without limits from ``start`` (does the target need a joint beyond its limits?).

    Returns:
        (outcome, theta (n,), position error [m], normal angle [rad], iterations, held (n,) int8, Jacobian (5, n),
        whether the Jacobian is set): the outcome one of :data:`UNCHANGED` ... :data:`JOINT_LIMIT`.
    """
    n = ref.shape[0]
    tangents = orthonormal_pair(normal)
    nothing = np.zeros((5, n))
    held = np.zeros(n, dtype=np.int8)
    chain, task = (template, rot_k, rot_k2, tip, axes), (point, normal, tangents, normal_axis)
    if _within(ref, lower, upper):
        here = _iterate(chain, task, ref.copy())
        if _meets(here, position_tolerance, normal_tolerance):  # theta_h meets the target: Delta theta_h = 0
            return UNCHANGED, here[0], here[5], here[6], 0, held, nothing, False
    gap = 0.0
    for a in range(3):
        gap += (point[a] - template[0, a, 3]) ** 2
    clipped = np.minimum(np.maximum(start, lower), upper)
    if math.sqrt(gap) - reach > position_tolerance:  # farther than the stretched chain: no iterations needed
        s = _iterate(chain, task, clipped)
        return BEYOND_REACH, s[0], s[5], s[6], 0, held, nothing, False
    theta, perr, ang, converged, stalled, iterations, held, jac = newton(
        template, rot_k, rot_k2, tip, axes, ref, clipped, point, normal, tangents, lower, upper, True,
        position_tolerance, normal_tolerance, step_tolerance, max_iterations, step_limit, normal_axis)
    if converged:
        return CONVERGED, theta, perr, ang, iterations, held, jac, True
    if not stalled:
        return NOT_CONVERGED, theta, perr, ang, iterations, held, jac, True
    outcome = STALLED
    if np.any(held != 0):
        free = np.full(n, np.inf)
        unlimited = newton(template, rot_k, rot_k2, tip, axes, ref, start.copy(), point, normal, tangents, -free, free,
                           False, position_tolerance, normal_tolerance, step_tolerance, max_iterations, step_limit,
                           normal_axis)
        iterations += unlimited[5]
        if unlimited[3]:
            outcome = JOINT_LIMIT
    return outcome, theta, perr, ang, iterations, held, jac, True
