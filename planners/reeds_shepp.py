"""Exact shortest paths of unit turning radius: Reeds-Shepp (forwards and backwards) and Dubins
(forwards only), as numba functions of the goal's pose relative to the start's.

Reeds-Shepp after Reeds & Shepp 1990, in the form of OMPL's ``ReedsSheppStateSpace``. A path
is a word (row of ``RS_WORDS``) and up to five signed segment lengths: positive forward,
negative backward. Segment letters: 0 none, 1 left, 2 straight, 3 right.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

PI = math.pi
TWO_PI = 2.0 * math.pi

# ---------------------------------------------------------------------------------------------
# Reeds-Shepp paths of unit turning radius (after Reeds & Shepp 1990, in the form of OMPL's
# ReedsSheppStateSpace). A path is a word type (row of RS_WORDS) and up to five signed segment
# lengths: positive forward, negative backward. Segment letters: 0 none, 1 left, 2 straight, 3 right.
# ---------------------------------------------------------------------------------------------

RS_WORDS = np.array(
    [
        [1, 3, 1, 0, 0],
        [3, 1, 3, 0, 0],
        [1, 3, 1, 3, 0],
        [3, 1, 3, 1, 0],
        [1, 3, 2, 1, 0],
        [3, 1, 2, 3, 0],
        [1, 2, 3, 1, 0],
        [3, 2, 1, 3, 0],
        [1, 3, 2, 3, 0],
        [3, 1, 2, 1, 0],
        [3, 2, 3, 1, 0],
        [1, 2, 1, 3, 0],
        [1, 2, 3, 0, 0],
        [3, 2, 1, 0, 0],
        [1, 2, 1, 0, 0],
        [3, 2, 3, 0, 0],
        [1, 3, 2, 1, 3],
        [3, 1, 2, 3, 1],
    ],
    dtype=np.int64,
)
_ZERO = 10 * np.finfo(np.float64).eps
HALF_PI = 0.5 * math.pi


@njit(cache=True)
def _mod2pi(x):
    v = x - TWO_PI * float(int(x / TWO_PI))  # fmod, truncating towards zero
    if v < -PI:
        v += TWO_PI
    elif v > PI:
        v -= TWO_PI
    return v


@njit(cache=True)
def _tau_omega(u, v, xi, eta, phi):
    delta = _mod2pi(u - v)
    A = math.sin(u) - math.sin(delta)
    B = math.cos(u) - math.cos(delta) - 1.0
    t1 = math.atan2(eta * A - xi * B, xi * A + eta * B)
    t2 = 2.0 * (math.cos(delta) - math.cos(v) - math.cos(u)) + 3.0
    tau = _mod2pi(t1 + PI) if t2 < 0 else _mod2pi(t1)
    omega = _mod2pi(tau - u + v - phi)
    return tau, omega


@njit(cache=True)
def _LpSpLp(x, y, phi, sp, cp, limit):
    xi = x - sp
    eta = y - 1.0 + cp
    u = math.hypot(xi, eta)
    if u > limit:
        return False, 0.0, 0.0, 0.0
    t = math.atan2(eta, xi)
    if t >= -_ZERO:
        v = _mod2pi(phi - t)
        if v >= -_ZERO:
            return True, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpSpRp(x, y, phi, sp, cp, limit):
    xi = x + sp
    eta = y - 1.0 - cp
    u1 = xi * xi + eta * eta
    if u1 >= 4.0:
        u = math.sqrt(u1 - 4.0)
        if u > limit:
            return False, 0.0, 0.0, 0.0
        t1 = math.atan2(eta, xi)
        theta = math.atan2(2.0, u)
        t = _mod2pi(t1 + theta)
        v = _mod2pi(t - phi)
        return t >= -_ZERO and v >= -_ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRmL(x, y, phi, sp, cp, limit):
    xi = x - sp
    eta = y - 1.0 + cp
    u1 = math.hypot(xi, eta)
    if u1 <= 4.0 and 0.5 * u1 <= limit:  # |u| = 2 asin(u1 / 4) >= u1 / 2
        theta = math.atan2(eta, xi)
        u = -2.0 * math.asin(0.25 * u1)
        t = _mod2pi(theta + 0.5 * u + PI)
        v = _mod2pi(phi - t + u)
        return t >= -_ZERO and u <= _ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRupLumRm(x, y, phi, sp, cp, limit):
    xi = x + sp
    eta = y - 1.0 - cp
    rho = 0.25 * (2.0 + math.sqrt(xi * xi + eta * eta))
    if rho <= 1.0:
        u = math.acos(rho)
        if 2.0 * u > limit:
            return False, 0.0, 0.0, 0.0
        t, v = _tau_omega(u, -u, xi, eta, phi)
        return t >= -_ZERO and v <= _ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRumLumRp(x, y, phi, sp, cp, limit):
    xi = x + sp
    eta = y - 1.0 - cp
    rho = (20.0 - xi * xi - eta * eta) / 16.0
    if rho >= 0.0 and rho <= 1.0:
        u = -math.acos(rho)
        if u >= -HALF_PI and -2.0 * u <= limit:
            t, v = _tau_omega(u, u, xi, eta, phi)
            return t >= -_ZERO and v >= -_ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRmSmLm(x, y, phi, sp, cp, limit):
    xi = x - sp
    eta = y - 1.0 + cp
    rho = math.hypot(xi, eta)
    if rho >= 2.0:
        r = math.sqrt(rho * rho - 4.0)
        u = 2.0 - r
        if HALF_PI + abs(u) > limit:
            return False, 0.0, 0.0, 0.0
        theta = math.atan2(eta, xi)
        t = _mod2pi(theta + math.atan2(r, -2.0))
        v = _mod2pi(phi - HALF_PI - t)
        return t >= -_ZERO and u <= _ZERO and v <= _ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRmSmRm(x, y, phi, sp, cp, limit):
    xi = x + sp
    eta = y - 1.0 - cp
    rho = math.hypot(-eta, xi)
    if rho >= 2.0 and HALF_PI + rho - 2.0 <= limit:
        t = math.atan2(xi, -eta)
        u = 2.0 - rho
        v = _mod2pi(t + HALF_PI - phi)
        return t >= -_ZERO and u <= _ZERO and v <= _ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _LpRmSLmRp(x, y, phi, sp, cp, limit):
    if PI > limit:  # two quarter turns
        return False, 0.0, 0.0, 0.0
    xi = x + sp
    eta = y - 1.0 - cp
    rho = math.hypot(xi, eta)
    if rho >= 2.0:
        u = 4.0 - math.sqrt(rho * rho - 4.0)
        if u <= _ZERO and PI - u <= limit:
            t = _mod2pi(math.atan2((4.0 - u) * xi - 2.0 * eta, -2.0 * xi + (u - 4.0) * eta))
            v = _mod2pi(t - phi)
            return t >= -_ZERO and v >= -_ZERO, t, u, v
    return False, 0.0, 0.0, 0.0


@njit(cache=True)
def _rs_family(fam, x, y, phi, sp, cp, limit):
    """Formula ``fam`` at ``(x, y, phi)`` (``sp, cp``: the sine and cosine of ``phi``, shared by
    every formula of a search): ``(ok, word, s0, s1, s2, s3, s4)``. Each formula gives up as
    soon as a part of its path is longer than ``limit`` (``ok`` false; the path would be too):
    a search needs nothing longer than the second least length so far, and most of the
    candidates' arc tangents and inverse sines are never worked out."""
    if fam == 0:
        ok, t, u, v = _LpSpLp(x, y, phi, sp, cp, limit)
        return ok, 14, t, u, v, 0.0, 0.0
    if fam == 1:
        ok, t, u, v = _LpSpRp(x, y, phi, sp, cp, limit)
        return ok, 12, t, u, v, 0.0, 0.0
    if fam == 2:
        ok, t, u, v = _LpRmL(x, y, phi, sp, cp, limit)
        return ok, 0, t, u, v, 0.0, 0.0
    if fam == 3:
        ok, t, u, v = _LpRupLumRm(x, y, phi, sp, cp, limit)
        return ok, 2, t, u, -u, v, 0.0
    if fam == 4:
        ok, t, u, v = _LpRumLumRp(x, y, phi, sp, cp, limit)
        return ok, 2, t, u, u, v, 0.0
    if fam == 5:
        ok, t, u, v = _LpRmSmLm(x, y, phi, sp, cp, limit)
        return ok, 4, t, -HALF_PI, u, v, 0.0
    if fam == 6:
        ok, t, u, v = _LpRmSmRm(x, y, phi, sp, cp, limit)
        return ok, 8, t, -HALF_PI, u, v, 0.0
    if fam == 7:
        ok, t, u, v = _LpRmSLmRp(x, y, phi, sp, cp, limit)
        return ok, 16, t, -HALF_PI, u, -HALF_PI, v
    # Families 8-10 are the "backwards" forms of 2, 5 and 6, read in reverse order.
    if fam == 8:
        ok, t, u, v = _LpRmL(x, y, phi, sp, cp, limit)
        return ok, 0, v, u, t, 0.0, 0.0
    if fam == 9:
        ok, t, u, v = _LpRmSmLm(x, y, phi, sp, cp, limit)
        return ok, 6, v, u, -HALF_PI, t, 0.0
    ok, t, u, v = _LpRmSmRm(x, y, phi, sp, cp, limit)
    return ok, 10, v, u, -HALF_PI, t, 0.0


# Paths within this of the shortest tie with it (the formulas' rounding).
TIE = 1e-9


@njit(cache=True, inline="always")
def _search(x, y, phi, limit):
    """:func:`reeds_shepp_search` among the candidates no longer than ``limit`` (length ``inf``
    where there is none), and a bit per candidate within ``TIE`` of the least length found when
    it was tried (those that tie with the shortest among them). Nothing longer than the least
    length so far (with ``TIE``) can change either, so each formula is cut off there."""
    best = np.inf
    ties = 0
    index = -1
    word = -1
    b0 = b1 = b2 = b3 = b4 = 0.0
    sp, cp = math.sin(phi), math.cos(phi)
    xb = x * cp + y * sp
    yb = x * sp - y * cp
    for fam in range(11):
        bx = xb if fam >= 8 else x
        by = yb if fam >= 8 else y
        # The pose, its time-flip (-x, y, -phi), its reflection (x, -y, -phi) and both:
        # a flip negates the lengths, a reflection swaps left and right (the next word).
        for sym in range(4):
            sx = -1.0 if sym == 1 or sym == 3 else 1.0
            sy = -1.0 if sym >= 2 else 1.0
            # sin is odd and cos even: the symmetries' sines and cosines are exact
            # nothing longer than the least so far, with TIE, can change the result (a tie bit
            # is set only within it; the slack: rounding)
            ok, w, s0, s1, s2, s3, s4 = _rs_family(fam, sx * bx, sy * by, sx * sy * phi, sx * sy * sp, cp,
                                                   min(limit, best + TIE) + 1e-9)
            if not ok:
                continue
            L = abs(s0) + abs(s1) + abs(s2) + abs(s3) + abs(s4)
            if L > limit:
                continue
            if L <= best + TIE:
                ties |= 1 << (4 * fam + sym)
            if L < best:
                best = L
                index = 4 * fam + sym
                word = w + (1 if sy < 0 else 0)
                b0, b1, b2, b3, b4 = sx * s0, sx * s1, sx * s2, sx * s3, sx * s4
    return best, index, word, b0, b1, b2, b3, b4, ties


@njit(cache=True)
def reeds_shepp_search(x, y, phi):
    """Shortest unit-radius Reeds-Shepp path from the origin heading 0 to ``(x, y, phi)``:
    ``(length, index, word, s0, s1, s2, s3, s4)`` with the index of the winning candidate (see
    :func:`reeds_shepp_candidate`) and the five signed segment lengths."""
    best, index, word, b0, b1, b2, b3, b4, _ = _search(x, y, phi, np.inf)
    return best, index, word, b0, b1, b2, b3, b4


@njit(cache=True)
def reeds_shepp_ties(x, y, phi, limit):
    """:func:`reeds_shepp_best` among the paths no longer than ``limit`` (length ``inf`` where
    there is none), with the index of the winning candidate and a bit per candidate that may tie
    with it (every candidate within ``TIE`` of the shortest has its bit set, see
    :func:`reeds_shepp_candidate`; a few longer ones may too): ``(length, index, word, s0, ...,
    s4, ties)``. A caller that needs every shortest path tries those candidates only; a small
    ``limit`` spares most of the search (seeding asks only for paths within its horizon)."""
    best, index, word, b0, b1, b2, b3, b4, ties = _search(x, y, phi, limit)
    return best, index, word, b0, b1, b2, b3, b4, ties


@njit(cache=True, inline="always")
def length_limit(time, W):
    """The ``limit`` of :func:`reeds_shepp_ties` that keeps every path of at most ``time`` at
    turning rate ``W`` (with room for the formulas' rounding): a search that needs nothing longer
    spares most formulas."""
    return time * W * (1.0 + 1e-12) + 1e-9


@njit(cache=True)
def reeds_shepp_best(x, y, phi):
    """Shortest unit-radius Reeds-Shepp path from the origin heading 0 to ``(x, y, phi)``:
    ``(length, word, s0, s1, s2, s3, s4)`` with the five signed segment lengths."""
    best, _, word, b0, b1, b2, b3, b4 = reeds_shepp_search(x, y, phi)
    return best, word, b0, b1, b2, b3, b4


N_CANDIDATES = 44  # 11 formulas times 4 symmetries


@njit(cache=True)
def reeds_shepp_candidate(x, y, phi, index, limit=np.inf):
    """Candidate ``index`` (``0 <= index < N_CANDIDATES``) of :func:`reeds_shepp_best`'s search:
    ``(ok, length, word, s0, s1, s2, s3, s4)``. Several can tie for the least length (mirror
    images, for one): a caller that needs every shortest path goes through them all. ``ok`` is
    false where the candidate is longer than ``limit`` (given up on as soon as a part is, see
    :func:`_rs_family`); one within it comes out as with no limit."""
    fam = index // 4
    sym = index % 4
    sp, cp = math.sin(phi), math.cos(phi)
    if fam >= 8:
        bx = x * cp + y * sp
        by = x * sp - y * cp
    else:
        bx, by = x, y
    sx = -1.0 if sym == 1 or sym == 3 else 1.0
    sy = -1.0 if sym >= 2 else 1.0
    ok, w, s0, s1, s2, s3, s4 = _rs_family(fam, sx * bx, sy * by, sx * sy * phi, sx * sy * sp, cp, limit)
    L = abs(s0) + abs(s1) + abs(s2) + abs(s3) + abs(s4)
    return ok and L <= limit, L, w + (1 if sy < 0 else 0), sx * s0, sx * s1, sx * s2, sx * s3, sx * s4


@njit(cache=True)
def reeds_shepp_least(x, y, phi, candidates):
    """The least length over the candidates whose bits are set in ``candidates`` (bit ``m``:
    candidate ``m`` of :func:`reeds_shepp_candidate`, each computed as there), ``inf`` where none
    is feasible; the sine and cosine of ``phi`` once for all of them."""
    sp, cp = math.sin(phi), math.cos(phi)
    xb = x * cp + y * sp
    yb = x * sp - y * cp
    best = np.inf
    for index in range(N_CANDIDATES):
        if not candidates & (1 << index):
            continue
        fam = index // 4
        sym = index % 4
        bx = xb if fam >= 8 else x
        by = yb if fam >= 8 else y
        sx = -1.0 if sym == 1 or sym == 3 else 1.0
        sy = -1.0 if sym >= 2 else 1.0
        ok, _, s0, s1, s2, s3, s4 = _rs_family(fam, sx * bx, sy * by, sx * sy * phi, sx * sy * sp, cp, np.inf)
        if ok:
            best = min(best, abs(s0) + abs(s1) + abs(s2) + abs(s3) + abs(s4))
    return best


@njit(cache=True)
def reeds_shepp_path(x, y, phi):
    """:func:`reeds_shepp_best` as ``(length, word, segments)`` with the five segments an array."""
    L, word, s0, s1, s2, s3, s4 = reeds_shepp_best(x, y, phi)
    return L, word, np.array([s0, s1, s2, s3, s4])


@njit(parallel=True, cache=True)
def reeds_shepp_lengths(x, y, phi):
    """Vectorised unit-radius Reeds-Shepp lengths from the origin to relative poses."""
    n = x.shape[0]
    out = np.empty(n)
    for m in prange(n):
        out[m] = reeds_shepp_best(x[m], y[m], phi[m])[0]
    return out


# ---------------------------------------------------------------------------------------------
# Dubins paths of unit turning radius (forward only). Words LSL, RSR, LSR, RSL, RLR, LRL.
# ---------------------------------------------------------------------------------------------

DUBINS_WORDS = np.array(
    [[1, 2, 1], [3, 2, 3], [1, 2, 3], [3, 2, 1], [3, 1, 3], [1, 3, 1]], dtype=np.int64
)


@njit(cache=True)
def _m2p(x):
    v = x - TWO_PI * float(int(x / TWO_PI))
    return v + TWO_PI if v < 0 else v


@njit(cache=True)
def dubins_path(x, y, phi):
    """Shortest unit-radius Dubins path from the origin heading 0 to ``(x, y, phi)``.

    Returns ``(length, word, segments)`` with three non-negative segment lengths.
    """
    D = math.hypot(x, y)
    th = _m2p(math.atan2(y, x)) if D > 0 else 0.0
    a = _m2p(-th)
    b = _m2p(phi - th)
    d = D
    sa, sb, ca, cb = math.sin(a), math.sin(b), math.cos(a), math.cos(b)
    cab = math.cos(a - b)
    best = np.inf
    word = -1
    seg = np.zeros(3)
    for w in range(6):
        ok = True
        if w == 0:  # LSL
            tmp = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb)
            if tmp < 0:
                ok = False
            else:
                q0 = math.atan2(cb - ca, d + sa - sb)
                t, p, q = _m2p(-a + q0), math.sqrt(tmp), _m2p(b - q0)
        elif w == 1:  # RSR
            tmp = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa)
            if tmp < 0:
                ok = False
            else:
                q0 = math.atan2(ca - cb, d - sa + sb)
                t, p, q = _m2p(a - q0), math.sqrt(tmp), _m2p(-b + q0)
        elif w == 2:  # LSR
            tmp = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb)
            if tmp < 0:
                ok = False
            else:
                p = math.sqrt(tmp)
                q0 = math.atan2(-ca - cb, d + sa + sb) - math.atan2(-2.0, p)
                t, q = _m2p(-a + q0), _m2p(-b + q0)
        elif w == 3:  # RSL
            tmp = d * d - 2.0 + 2.0 * cab - 2.0 * d * (sa + sb)
            if tmp < 0:
                ok = False
            else:
                p = math.sqrt(tmp)
                q0 = math.atan2(ca + cb, d - sa - sb) - math.atan2(2.0, p)
                t, q = _m2p(a - q0), _m2p(b - q0)
        elif w == 4:  # RLR
            tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0
            if abs(tmp) > 1.0:
                ok = False
            else:
                p = _m2p(TWO_PI - math.acos(tmp))
                t = _m2p(a - math.atan2(ca - cb, d - sa + sb) + 0.5 * p)
                q = _m2p(a - b - t + p)
        else:  # LRL
            tmp = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0
            if abs(tmp) > 1.0:
                ok = False
            else:
                p = _m2p(TWO_PI - math.acos(tmp))
                t = _m2p(-a - math.atan2(ca - cb, d + sa - sb) + 0.5 * p)
                q = _m2p(b - a - t + p)
        if ok:
            L = t + p + q
            if L < best:
                best = L
                word = w
                seg[0], seg[1], seg[2] = t, p, q
    return best, word, seg


@njit(parallel=True, cache=True)
def dubins_lengths(x, y, phi):
    """Vectorised unit-radius Dubins lengths from the origin to relative poses."""
    n = x.shape[0]
    out = np.empty(n)
    for m in prange(n):
        L, _, _ = dubins_path(x[m], y[m], phi[m])
        out[m] = L
    return out


@njit(cache=True, inline="always")
def _sideways_length(offset, turn):
    """The least unit-radius length of a path whose end lies ``offset`` to the side of its
    start's heading line, the heading turning by ``turn`` (in ``[0, pi]``) in all."""
    if turn >= 1.0:
        return max(turn, offset + 0.5)
    if offset >= 1.0 - 0.5 * turn * turn:
        return offset + 1.0 - turn + 0.5 * turn * turn
    return max(turn, math.sqrt(2.0 * turn * turn + 4.0 * offset) - turn)


@njit(cache=True, inline="always")
def length_bound(x, y, phi):
    """A lower bound on the unit-radius Reeds-Shepp length (and so the Dubins length) from the
    origin to ``(x, y, phi)``.

    At arc length ``t`` of a path of length ``L`` the heading lies within ``t`` of the start's
    and within ``L - t`` of the end's (unit turning rate), so the sideways speed ``|sin heading|``
    is at most ``min(1, t, L - t + |phi|)``; its integral bounds how far to the side of the
    start's heading line the end can lie, and, run backwards, the start to the side of the
    end's. ``L`` is at least what either offset needs, the distance and the heading change."""
    turn = abs((phi + math.pi) % (2.0 * math.pi) - math.pi)
    side = abs(y)
    back = abs(math.sin(phi) * x - math.cos(phi) * y)
    return max(math.hypot(x, y), turn, _sideways_length(side, turn), _sideways_length(back, turn))


# ---------------------------------------------------------------------------------------------
# Car poses: the rear axle moves as a unicycle of turning radius 1 / W.
# ---------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def relative_pose(x, y, theta, gx, gy, gtheta, W, d):
    """The goal's rear-axle pose in the rear-axle frame of the car at ``(x, y, theta)``, in units
    of the turning radius ``1 / W`` (``d``: centre to rear axle): the argument of the formulas
    above."""
    c, s = math.cos(theta), math.sin(theta)
    ex = gx - d * math.cos(gtheta) - (x - d * c)
    ey = gy - d * math.sin(gtheta) - (y - d * s)
    return (c * ex + s * ey) * W, (-s * ex + c * ey) * W, gtheta - theta


@njit(cache=True, inline="always")
def segment_control(letter, length, W):
    """A path segment (letter 1 left, 2 straight, 3 right; signed unit-radius length) as the
    control that drives it and for how long: ``(v, omega, duration)``."""
    v = 1.0 if length > 0 else -1.0
    return v, v * (1.0 if letter == 1 else (-1.0 if letter == 3 else 0.0)), abs(length) / W


@njit(cache=True, inline="always")
def free_time_bound(x, y, c, s, theta, gx, gy, gt, W, d):
    """A lower bound on the free-space time (Reeds-Shepp or Dubins) from ``(x, y, theta)``
    (``c, s`` its cosine and sine) to ``(gx, gy, gt)``: :func:`length_bound` of the rear axles'
    relative pose (the rear axle moves at unit speed at most, the heading at ``W``, and
    sideways only as fast as the heading has turned)."""
    ex = gx - d * math.cos(gt) - (x - d * c)
    ey = gy - d * math.sin(gt) - (y - d * s)
    return length_bound((c * ex + s * ey) * W, (-s * ex + c * ey) * W, gt - theta) / W


@njit(cache=True)
def rear_axle_spread(targets, d):
    """The first pose's rear axle of ``targets`` ``(n, 3)`` and the farthest another's lies from
    it: a pose whose rear axle is more than ``t`` plus that from it is more than ``t`` from every
    target (the rear axle moves at unit speed at most), which rules out most nodes of a map at a
    few operations each."""
    rx0 = targets[0, 0] - d * math.cos(targets[0, 2])
    ry0 = targets[0, 1] - d * math.sin(targets[0, 2])
    spread = 0.0
    for q in range(targets.shape[0]):
        spread = max(spread, math.hypot(targets[q, 0] - d * math.cos(targets[q, 2]) - rx0,
                                        targets[q, 1] - d * math.sin(targets[q, 2]) - ry0))
    return rx0, ry0, spread


@njit(cache=True)
def free_time(x, y, theta, gx, gy, gtheta, dubins, W, d):
    """The free-space optimal time between two car poses: the rear axles' Reeds-Shepp (or
    Dubins) length at radius ``1 / W``, driven at unit speed."""
    px, py, phi = relative_pose(x, y, theta, gx, gy, gtheta, W, d)
    if dubins:
        return dubins_path(px, py, phi)[0] / W
    return reeds_shepp_best(px, py, phi)[0] / W


# Slack on the triangle inequality's bounds: the Reeds-Shepp formulas' rounding
TRIANGLE_SLACK = 1e-9


@njit(cache=True, inline="always")
def least_open(low, done):
    """The target with the least lower bound ``low`` among those not ``done``, and that bound
    (``-1, inf`` where none is left): the next one a best-first search over targets takes."""
    q, least = -1, np.inf
    for k in range(low.shape[0]):
        if not done[k] and low[k] < least:
            q, least = k, low[k]
    return q, least


@njit(cache=True, inline="always")
def tighten(low, done, between, q, t):
    """Raise the lower bounds ``low`` of the targets not ``done`` by the triangle inequality, from
    target ``q``'s time (or a bound on it) ``t``: ``t_k >= t - between[q, k]``."""
    for k in range(low.shape[0]):
        if not done[k]:
            low[k] = max(low[k], t - between[q, k] - TRIANGLE_SLACK)


def target_distances(targets: np.ndarray, W: float, d: float) -> np.ndarray:
    """The free-space time between every two poses of ``targets`` (symmetric: a Reeds-Shepp path
    run backwards is one), for bounds by the triangle inequality
    (:func:`planners.seeding.seed_clear_paths`, :func:`planners.semi_lagrangian.free_times`)."""
    return _pairwise_times(np.ascontiguousarray(targets, dtype=float), float(W), float(d))


@njit(parallel=True, cache=True)
def _pairwise_times(targets, W, d):
    m = targets.shape[0]
    out = np.zeros((m, m))
    # row q's pairs beyond the diagonal together with row m - 1 - q's: m - 1 pairs per task
    for q in prange((m + 1) // 2):
        _times_beyond(targets, W, d, q, out)
        if m - 1 - q != q:
            _times_beyond(targets, W, d, m - 1 - q, out)
    return out


@njit(cache=True)
def _times_beyond(targets, W, d, a, out):
    """The times from target ``a`` to those after it, both ways (a path run backwards is one)."""
    for b in range(a + 1, targets.shape[0]):
        px, py, phi = relative_pose(targets[a, 0], targets[a, 1], targets[a, 2], targets[b, 0], targets[b, 1], targets[b, 2], W, d)
        out[a, b] = out[b, a] = reeds_shepp_search(px, py, phi)[0] / W
