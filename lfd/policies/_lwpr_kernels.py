"""Numba kernels of :class:`lfd.policies.LWPR` (one output dimension each).

The receptive fields (RFs) of one output are kept as a structure of arrays so
that a whole pass over the training rows runs inside one compiled function:

* ``mats[k, F, :, :]`` -- per-RF ``n_in x n_in`` matrices, field ``F`` one of
  ``_D, _M, _ALPHA, _B, _HM, _U, _P, _SXY, _SSX`` (metric ``D``, its upper
  Cholesky factor ``M`` with ``D = M^T M``, learning rates ``alpha``,
  ``b = log(alpha)``, meta memory ``h``; for PLS direction ``j`` the rows
  ``U[j]``, ``P[j]``, ``SXresYres[j]``, ``SSXres[j]``);
* ``vecs[k, F, :]`` -- per-RF vectors of length ``n_in`` (centre, mean/var of
  x, and the per-direction statistics ``beta, SSs2, SSYres, H, r, sum_w,
  sum_e_cv2, n_data, lambda, s``);
* ``scal[k, F]`` -- per-RF scalars (``beta0, sum_e2, SSp, w, trustworthy,
  nReg``).

The update rules follow the LWPR C library 1.2.x (``lwpr_aux.c``) as written
up in ``shared/reference/lwpr_library_notes.md`` Sec. 2; comments name the
library routine each block corresponds to. Everything works on normalised
data (``xn = x / norm_in``, ``yn = y / norm_out``); the caller scales.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# --- field indices ------------------------------------------------------------
_D, _M, _ALPHA, _B, _HM, _U, _P, _SXY, _SSX = range(9)
N_MATS = 9
(_C, _MEANX, _VARX, _BETA, _SSS2, _SSY, _H, _R, _SUMW, _SUMECV2, _NDATA, _LAM, _S) = range(13)
N_VECS = 13
_BETA0, _SUME2, _SSP, _W, _TRUST, _NREG = range(6)
N_SCAL = 6

# --- parameter vector layout ---------------------------------------------------
(
    P_DIAG,
    P_META,
    P_META_RATE,
    P_PENALTY,
    P_WGEN,
    P_WPRUNE,
    P_INIT_LAMBDA,
    P_TAU_LAMBDA,
    P_FINAL_LAMBDA,
    P_INIT_S2,
    P_ADD_THRESHOLD,
    P_KERNEL,
    P_UPDATE_D,
) = range(13)
N_PARAMS = 13

GAUSSIAN, BISQUARE = 0, 1

# hard-coded constants of the C library
W_UPDATE = 0.001  # RFs with w <= this are not updated


def empty_state(n_in: int, capacity: int):
    """Zero-filled RF storage for ``capacity`` receptive fields."""
    mats = np.zeros((capacity, N_MATS, n_in, n_in))
    vecs = np.zeros((capacity, N_VECS, n_in))
    scal = np.zeros((capacity, N_SCAL))
    return mats, vecs, scal


def grow_state(mats, vecs, scal, capacity: int):
    """Copy the state into larger zero-filled storage."""
    n = mats.shape[0]
    m2, v2, s2 = empty_state(mats.shape[2], capacity)
    m2[:n] = mats
    v2[:n] = vecs
    s2[:n] = scal
    return m2, v2, s2


@njit(cache=True, error_model="numpy")
def _kernel(q, kernel):
    """Return ``w, dw/dq, d2w/dq2`` for the squared distance ``q``."""
    if kernel == GAUSSIAN:
        w = np.exp(-0.5 * q)
        return w, -0.5 * w, 0.25 * w
    t = 1.0 - 0.25 * q  # BiSquare
    if t < 0.0:
        return 0.0, 0.0, 0.0
    return t * t, -0.5 * t, 0.125


@njit(cache=True, error_model="numpy")
def _activation(mats, vecs, k, x, dx):
    """``q = (x-c)^T D (x-c)``; also fills ``dx = x - c``."""
    n_in = x.shape[0]
    for i in range(n_in):
        dx[i] = x[i] - vecs[k, _C, i]
    q = 0.0
    for i in range(n_in):
        acc = 0.0
        for j in range(n_in):
            acc += mats[k, _D, i, j] * dx[j]
        q += dx[i] * acc
    return q


@njit(cache=True, error_model="numpy")
def _copy_rf(mats, vecs, scal, dst, src):
    """Copy RF ``src`` into slot ``dst`` (explicit loops compile faster than slices)."""
    n_in = mats.shape[2]
    for f in range(mats.shape[1]):
        for i in range(n_in):
            for j in range(n_in):
                mats[dst, f, i, j] = mats[src, f, i, j]
    for f in range(vecs.shape[1]):
        for i in range(n_in):
            vecs[dst, f, i] = vecs[src, f, i]
    for f in range(scal.shape[1]):
        scal[dst, f] = scal[src, f]


@njit(cache=True, error_model="numpy")
def _zero_rf(mats, vecs, scal, k):
    """Zero slot ``k``."""
    n_in = mats.shape[2]
    for f in range(mats.shape[1]):
        for i in range(n_in):
            for j in range(n_in):
                mats[k, f, i, j] = 0.0
    for f in range(vecs.shape[1]):
        for i in range(n_in):
            vecs[k, f, i] = 0.0
    for f in range(scal.shape[1]):
        scal[k, f] = 0.0


@njit(cache=True, error_model="numpy")
def _init_rf(mats, vecs, scal, k, use_tmpl, tmpl, x, y, params, init_D, init_M, init_alpha):
    """Set up RF ``k`` at centre ``x`` (``lwpr_aux_init_rf``).

    Without ``use_tmpl`` it is created from scratch (init_D, init_M,
    init_alpha and ``beta0 = y``); otherwise D, M, alpha, beta0 and nReg are
    copied from RF ``tmpl``. Every other statistic starts at zero, including ``mean_x``.
    """
    n_in = x.shape[0]
    _zero_rf(mats, vecs, scal, k)
    if not use_tmpl:
        n_reg = 2 if n_in > 1 else 1
        for i in range(n_in):
            for j in range(n_in):
                mats[k, _D, i, j] = init_D[i, j]
                mats[k, _M, i, j] = init_M[i, j]
                mats[k, _ALPHA, i, j] = init_alpha[i, j]
        scal[k, _BETA0] = y
    else:
        n_reg = int(scal[tmpl, _NREG])
        for i in range(n_in):
            for j in range(n_in):
                mats[k, _D, i, j] = mats[tmpl, _D, i, j]
                mats[k, _M, i, j] = mats[tmpl, _M, i, j]
                mats[k, _ALPHA, i, j] = mats[tmpl, _ALPHA, i, j]
        scal[k, _BETA0] = scal[tmpl, _BETA0]
    scal[k, _NREG] = n_reg
    for i in range(n_in):
        vecs[k, _C, i] = x[i]
    for j in range(n_reg):
        vecs[k, _SSS2, j] = params[P_INIT_S2]
        mats[k, _U, j, j] = 1.0
        mats[k, _P, j, j] = 1.0
        vecs[k, _SUMW, j] = 1e-10
        vecs[k, _NDATA, j] = 1e-10
        vecs[k, _LAM, j] = params[P_INIT_LAMBDA]
    for i in range(n_in):
        for j in range(i, n_in):  # upper triangle, b = log(alpha + 1e-10)
            mats[k, _B, i, j] = np.log(mats[k, _ALPHA, i, j] + 1e-10)


@njit(cache=True, error_model="numpy")
def _update_means(mats, vecs, scal, k, x, y, w, xmz):
    """Weighted means of x and y with forgetting (``lwpr_aux_update_means``)."""
    n_in = x.shape[0]
    swl = vecs[k, _SUMW, 0] * vecs[k, _LAM, 0]
    inv = 1.0 / (swl + w)
    for i in range(n_in):
        mx = (swl * vecs[k, _MEANX, i] + w * x[i]) * inv
        vecs[k, _MEANX, i] = mx
        d = x[i] - mx
        xmz[i] = d
        vecs[k, _VARX, i] = (swl * vecs[k, _VARX, i] + w * d * d) * inv
    scal[k, _BETA0] = (swl * scal[k, _BETA0] + w * y) * inv
    return y - scal[k, _BETA0]


@njit(cache=True, error_model="numpy")
def _project(mats, k, n_reg, x, s, xu):
    """PLS projections ``s_j = U_j^T xres_j``, ``xres_{j+1} = xres_j - P_j s_j``."""
    n_in = x.shape[0]
    for i in range(n_in):
        xu[i] = x[i]
    for j in range(n_reg):
        sj = 0.0
        for i in range(n_in):
            sj += mats[k, _U, j, i] * xu[i]
        s[j] = sj
        if j < n_reg - 1:
            for i in range(n_in):
                xu[i] -= mats[k, _P, j, i] * sj


@njit(cache=True, error_model="numpy")
def _update_regression(mats, vecs, scal, k, x, y, w, xres, yres, e_cv, ytarget, s_tmp, xu):
    """Incremental PLS step (``lwpr_aux_update_regression``).

    ``x`` and ``y`` are the mean-centred ``xmz`` and ``ymz``. Returns
    ``(yp, e_cv_R, e)``.
    """
    n_in = x.shape[0]
    n_reg = int(scal[k, _NREG])
    # projections with the old U and P, keeping every residual
    for i in range(n_in):
        xres[0, i] = x[i]
    for j in range(n_reg):
        sj = 0.0
        for i in range(n_in):
            sj += mats[k, _U, j, i] * xres[j, i]
        vecs[k, _S, j] = sj
        if j < n_reg - 1:
            for i in range(n_in):
                xres[j + 1, i] = xres[j, i] - mats[k, _P, j, i] * sj
    acc = 0.0
    for j in range(n_reg):
        acc += vecs[k, _BETA, j] * vecs[k, _S, j]
        yres[j] = acc
    for j in range(n_reg):
        vecs[k, _SUMW, j] = vecs[k, _SUMW, j] * vecs[k, _LAM, j] + w
        e_cv[j] = y - yres[j]
    ytarget[0] = y
    for j in range(n_reg - 1):
        ytarget[j + 1] = e_cv[j]
    ws2_sss2 = 0.0
    for j in range(n_reg):
        lam = vecs[k, _LAM, j]
        lam_slow = 0.9 + 0.1 * lam
        wyt = w * ytarget[j]
        unorm = 0.0
        for i in range(n_in):
            v = mats[k, _SXY, j, i] * lam_slow + wyt * xres[j, i]
            mats[k, _SXY, j, i] = v
            unorm += v * v
        if unorm > 1e-24:  # numerical safety measure of the library
            inv = 1.0 / np.sqrt(unorm)
            for i in range(n_in):
                mats[k, _U, j, i] = inv * mats[k, _SXY, j, i]
        sj = vecs[k, _S, j]
        wsj = w * sj
        vecs[k, _SSS2, j] = lam * vecs[k, _SSS2, j] + sj * wsj
        vecs[k, _SSY, j] = lam * vecs[k, _SSY, j] + ytarget[j] * wsj
        inv_s2 = 1.0 / vecs[k, _SSS2, j]
        for i in range(n_in):
            v = lam * mats[k, _SSX, j, i] + wsj * xres[j, i]
            mats[k, _SSX, j, i] = v
            mats[k, _P, j, i] = v * inv_s2
        vecs[k, _BETA, j] = vecs[k, _SSY, j] * inv_s2
        ws2_sss2 += wsj * wsj * inv_s2
    scal[k, _SSP] = vecs[k, _LAM, n_reg - 1] * scal[k, _SSP] + ws2_sss2
    # projections with the new U and P
    _project(mats, k, n_reg, x, s_tmp, xu)
    for j in range(n_reg):
        vecs[k, _S, j] = s_tmp[j]
    ypred = 0.0
    if vecs[k, _NDATA, n_reg - 1] > 2.0 * n_in:
        for j in range(n_reg):
            ypred += vecs[k, _BETA, j] * vecs[k, _S, j]
        e_cv_r = e_cv[n_reg - 1]
    else:
        # last direction not trusted yet; for n_reg == 1 the library reads
        # e_cv[-1] here (out of bounds, unused): we pass y instead.
        for j in range(n_reg - 1):
            ypred += vecs[k, _BETA, j] * vecs[k, _S, j]
        e_cv_r = e_cv[n_reg - 2] if n_reg > 1 else y
    e = y - ypred
    if vecs[k, _NDATA, 0] * (1.0 - vecs[k, _LAM, 0]) > 0.1:
        scal[k, _SUME2] = scal[k, _SUME2] * vecs[k, _LAM, n_reg - 1] + w * e * e
        for j in range(n_reg):
            vecs[k, _SUMECV2, j] = vecs[k, _SUMECV2, j] * vecs[k, _LAM, j] + w * e_cv[j] * e_cv[j]
    if vecs[k, _NDATA, 0] > 2.0 * n_in:
        scal[k, _TRUST] = 1.0
    return ypred + scal[k, _BETA0], e_cv_r, e


@njit(cache=True, error_model="numpy")
def _update_distance_metric(
    mats, vecs, scal, k, w, dwdq, ddwdqdq, e_cv, e, x, params, dx, dwdM, dJdM, ddwdMdM, ddJ2dMdM, ps, pse, ok
):
    """Leave-one-out gradient step on M (``lwpr_aux_update_distance_metric``).

    Cost: weighted leave-one-out error plus ``(penalty/N) sum D^2``. With
    ``meta`` the per-element learning rates follow incremental
    delta-bar-delta (Sutton 1992) with the library's safety clamps.
    """
    n_in = x.shape[0]
    n_reg = int(scal[k, _NREG])
    diag_only = params[P_DIAG] != 0.0
    meta = params[P_META] != 0.0
    lam0 = vecs[k, _LAM, 0]
    for j in range(n_reg):
        ok[j] = vecs[k, _NDATA, j] * (1.0 - lam0) > 0.1
    if not ok[0]:
        return 0.0
    e2 = e * e
    e_cv2 = e_cv * e_cv
    h = 0.0
    for j in range(n_reg):
        if ok[j]:
            h += vecs[k, _S, j] * vecs[k, _S, j] / vecs[k, _SSS2, j]
    h *= w
    W = vecs[k, _SUMW, 0]
    if n_reg == 1:
        E = vecs[k, _SUMECV2, 0]
    elif vecs[k, _NDATA, n_reg - 1] > 2 * n_in:
        E = vecs[k, _SUMECV2, n_reg - 1]
    else:
        E = vecs[k, _SUMECV2, n_reg - 2]
    tm = scal[k, _SUME2] / (E + 1e-10)
    tm = tm * tm
    tm = tm * tm
    if tm > 1.0:
        tm = 1.0
    dJ1dw = -E / W + e_cv2
    for j in range(n_reg):
        if ok[j]:
            ps[j] = vecs[k, _S, j] / vecs[k, _SSS2, j]
            pse[j] = e * ps[j]
            dJ1dw -= 2.0 * pse[j] * vecs[k, _H, j] + 2.0 * ps[j] * ps[j] * vecs[k, _R, j]
        else:
            ps[j] = 0.0
            pse[j] = 0.0
    dJ1dw /= W
    wW = w / W
    for i in range(n_in):
        dx[i] = x[i] - vecs[k, _C, i]

    # derivatives of w and of the penalty w.r.t. the upper-triangular M
    # (``lwpr_aux_dist_derivatives``); the penalty enters as 2*penalty/N
    pen2 = 2.0 * params[P_PENALTY] / n_in
    if diag_only:
        for n in range(n_in):
            aux = 2.0 * mats[k, _M, n, n]
            dqdM = dx[n] * dx[n] * aux
            dwdM[n, n] = dqdM * dwdq
            dJdM[n, n] = pen2 * mats[k, _D, n, n] * aux
            if meta:
                ddwdMdM[n, n] = ddwdqdq * dqdM * dqdM + 2.0 * dwdq * dx[n] * dx[n]
                ddJ2dMdM[n, n] = pen2 * (2.0 * mats[k, _D, n, n] + aux * aux)
    else:
        for n in range(n_in):
            for m in range(n, n_in):
                mdx = 0.0
                md = 0.0
                mm = 0.0
                for i in range(n, n_in):
                    mni = mats[k, _M, n, i]
                    mdx += dx[i] * mni
                    md += mats[k, _D, i, m] * mni
                    mm += mni * mni
                mm += mats[k, _M, n, m] * mats[k, _M, n, m]  # the i == m term counts twice
                dqdM = 2.0 * dx[m] * mdx
                dwdM[n, m] = dqdM * dwdq
                dJdM[n, m] = 2.0 * pen2 * md
                if meta:
                    ddwdMdM[n, m] = ddwdqdq * dqdM * dqdM + 2.0 * dwdq * dx[m] * dx[m]
                    ddJ2dMdM[n, m] = 2.0 * pen2 * (mats[k, _D, m, m] + mm)

    max_m = 0.0
    for n in range(n_in):
        for m in range(n, n_in):
            if diag_only and m != n:
                continue
            v = abs(mats[k, _M, n, m])
            if v > max_m:
                max_m = v
    # total gradient dJ/dM = (w/W) dJ2/dM + dJ1/dw dw/dM
    for n in range(n_in):
        for m in range(n, n_in):
            if diag_only and m != n:
                continue
            dJdM[n, m] = wW * dJdM[n, m] + dwdM[n, m] * dJ1dw

    if meta:
        spse = 0.0
        for j in range(n_reg):
            spse += vecs[k, _S, j] * pse[j]
        ddJ1dwdw = 2.0 * (e2 * h / w - e_cv2 / W) + E / (W * W)
        for j in range(n_reg):
            ddJ1dwdw += 4.0 * (pse[j] / W + ps[j] * spse) * vecs[k, _H, j]
        ddJ1dwdw /= W
        mr = params[P_META_RATE]
        for n in range(n_in):
            for m in range(n, n_in):
                if diag_only and m != n:
                    continue
                g = dJdM[n, m]
                dd = wW * ddJ2dMdM[n, m] + ddwdMdM[n, m] * dJ1dw + dwdM[n, m] * dwdM[n, m] * ddJ1dwdw
                step = mr * tm * g * mats[k, _HM, n, m]
                if step > 0.1:
                    step = 0.1
                elif step < -0.1:
                    step = -0.1
                b = mats[k, _B, n, m] - step
                if b > 10.0:
                    b = 10.0
                elif b < -10.0:
                    b = -10.0
                mats[k, _B, n, m] = b
                a = np.exp(b)
                mats[k, _ALPHA, n, m] = a
                f = 1.0 - a * dd * tm
                if f < 0.0:
                    f = 0.0
                mats[k, _HM, n, m] = mats[k, _HM, n, m] * f - a * tm * g

    # gradient step; a too large (signed) step halves alpha instead
    for n in range(n_in):
        for m in range(n, n_in):
            if diag_only and m != n:
                continue
            dm = mats[k, _ALPHA, n, m] * tm * dJdM[n, m]
            if dm > 0.1 * max_m:
                mats[k, _ALPHA, n, m] *= 0.5
            else:
                mats[k, _M, n, m] -= dm
    if diag_only:
        for n in range(n_in):
            mats[k, _D, n, n] = mats[k, _M, n, n] * mats[k, _M, n, n]
    else:
        for i in range(n_in):
            for j in range(i, n_in):
                acc = 0.0
                for r in range(i + 1):  # D = M^T M, M upper triangular
                    acc += mats[k, _M, r, i] * mats[k, _M, r, j]
                mats[k, _D, i, j] = acc
                mats[k, _D, j, i] = acc

    for j in range(n_reg):
        if ok[j]:
            sj = vecs[k, _S, j]
            lam = vecs[k, _LAM, j]
            vecs[k, _H, j] = lam * vecs[k, _H, j] + (w / (1.0 - h)) * sj * e_cv * tm
            vecs[k, _R, j] = lam * vecs[k, _R, j] + (w * w * e_cv2 / (1.0 - h)) * sj * sj * tm
    return tm


@njit(cache=True, error_model="numpy")
def _check_add_projection(mats, vecs, scal, k, n_in, params):
    """Add a PLS direction when it pays off (``lwpr_aux_check_add_projection``)."""
    n_reg = int(scal[k, _NREG])
    if n_reg >= n_in:
        return
    mse_r = vecs[k, _SUMECV2, n_reg - 1] / vecs[k, _SUMW, n_reg - 1] + 1e-10
    mse_r1 = vecs[k, _SUMECV2, n_reg - 2] / vecs[k, _SUMW, n_reg - 2] + 1e-10
    nd = vecs[k, _NDATA, n_reg - 1]
    if (
        mse_r < params[P_ADD_THRESHOLD] * mse_r1
        and nd > 0.99 * vecs[k, _NDATA, 0]
        and nd * (1.0 - vecs[k, _LAM, n_reg - 1]) > 0.5
    ):
        j = n_reg
        vecs[k, _SSS2, j] = params[P_INIT_S2]
        mats[k, _U, j, j] = 1.0
        mats[k, _P, j, j] = 1.0
        vecs[k, _SUMW, j] = 1e-10
        vecs[k, _LAM, j] = params[P_INIT_LAMBDA]
        scal[k, _NREG] = n_reg + 1
        scal[k, _SSP] = 0.0


@njit(cache=True, error_model="numpy")
def train(mats, vecs, scal, n_rf, X, Y, start, params, init_D, init_M, init_alpha, yp_out, wmax_out, n_pruned):
    """Apply ``lwpr_update`` to rows ``start..`` of (X, Y) in order.

    Parameters are the RF storage (modified in place), ``n_rf`` (1-element
    int array, modified), normalised rows ``X (n, n_in)`` and ``Y (n,)``.
    Writes the update-time prediction (library ``yp``, normalised) and the
    largest activation per row. Returns the index of the first row not
    processed: when the storage is full the caller must grow it and call
    again from there.
    """
    n, n_in = X.shape
    cap = mats.shape[0]
    kern = int(params[P_KERNEL])
    update_D = params[P_UPDATE_D] != 0.0
    tau = params[P_TAU_LAMBDA]
    lam_f = params[P_FINAL_LAMBDA] * (1.0 - tau)
    xmz = np.zeros(n_in)
    dx = np.zeros(n_in)
    xres = np.zeros((n_in, n_in))
    yres = np.zeros(n_in)
    e_cv = np.zeros(n_in)
    ytarget = np.zeros(n_in)
    s_tmp = np.zeros(n_in)
    xu = np.zeros(n_in)
    dwdM = np.zeros((n_in, n_in))
    dJdM = np.zeros((n_in, n_in))
    ddwdMdM = np.zeros((n_in, n_in))
    ddJ2dMdM = np.zeros((n_in, n_in))
    ps = np.zeros(n_in)
    pse = np.zeros(n_in)
    ok = np.zeros(n_in, dtype=np.bool_)
    none = n_in - n_in - 1
    for t in range(start, n):
        if n_rf[0] >= cap:
            return t
        x = X[t]
        y = Y[t]
        w_max = 0.0
        w_sec = 0.0
        ind_max = none  # (not the literal -1: keeps one numba specialisation)
        ind_sec = none
        yp = 0.0
        sum_w = 0.0
        # ``lwpr_aux_update_one_T``: every RF in storage order
        for k in range(n_rf[0]):
            q = _activation(mats, vecs, k, x, dx)
            w, dwdq, ddwdqdq = _kernel(q, kern)
            if w > w_sec:
                if w > w_max:
                    ind_sec = ind_max
                    w_sec = w_max
                    ind_max = k
                    w_max = w
                else:
                    ind_sec = k
                    w_sec = w
            if w > W_UPDATE:
                scal[k, _W] = w
                ymz = _update_means(mats, vecs, scal, k, x, y, w, xmz)
                yp_k, e_cv_r, e = _update_regression(
                    mats, vecs, scal, k, xmz, ymz, w, xres, yres, e_cv, ytarget, s_tmp, xu
                )
                if scal[k, _TRUST] != 0.0:
                    yp += w * yp_k
                    sum_w += w
                if update_D:
                    _update_distance_metric(
                        mats,
                        vecs,
                        scal,
                        k,
                        w,
                        dwdq,
                        ddwdqdq,
                        e_cv_r,
                        e,
                        x,
                        params,
                        dx,
                        dwdM,
                        dJdM,
                        ddwdMdM,
                        ddJ2dMdM,
                        ps,
                        pse,
                        ok,
                    )
                _check_add_projection(mats, vecs, scal, k, n_in, params)
                # forgetting
                for j in range(int(scal[k, _NREG])):
                    vecs[k, _NDATA, j] = vecs[k, _NDATA, j] * vecs[k, _LAM, j] + 1.0
                    vecs[k, _LAM, j] = tau * vecs[k, _LAM, j] + lam_f
            else:
                scal[k, _W] = 0.0
        yp_out[t] = yp / sum_w if sum_w > 0.0 else 0.0
        wmax_out[t] = w_max
        # ``lwpr_aux_update_one_add_prune``
        if w_max <= params[P_WGEN]:
            k = n_rf[0]
            use_tmpl = w_max > 0.1 * params[P_WGEN] and scal[ind_max, _TRUST] != 0.0
            _init_rf(mats, vecs, scal, k, use_tmpl, ind_max, x, y, params, init_D, init_M, init_alpha)
            n_rf[0] = k + 1
        elif w_sec > params[P_WPRUNE]:
            tr_max = 0.0
            tr_sec = 0.0
            for i in range(n_in):
                tr_max += mats[ind_max, _D, i, i]
                tr_sec += mats[ind_sec, _D, i, i]
            # as the C library: remove the one with the smaller trace(D)
            prune = ind_max if tr_max < tr_sec else ind_sec
            last = n_rf[0] - 1
            if prune < last:
                _copy_rf(mats, vecs, scal, prune, last)
            n_rf[0] = last
            n_pruned[0] += 1
    return n


@njit(cache=True, error_model="numpy")
def predict(mats, vecs, scal, n_rf, X, cutoff, kern, want_conf, y_out, conf_out, wmax_out):
    """``lwpr_predict`` / ``lwpr_predict_conf`` for every row of normalised X.

    The prediction of a trustworthy RF with ``w > cutoff`` is
    ``beta0 + sum_j beta_j s_j`` with s from ``x - mean_x``; the last PLS
    direction is left out while ``n_data[R] <= 2N``. Rows that no RF covers
    get ``y = 0`` and ``conf = 1e20`` as in the library.
    """
    n, n_in = X.shape
    dx = np.zeros(n_in)
    s = np.zeros(n_in)
    xu = np.zeros(n_in)
    for t in range(n):
        x = X[t]
        yw = 0.0
        sum_w = 0.0
        sum_wyy = 0.0
        sum_conf = 0.0
        w_max = 0.0
        for k in range(n_rf):
            q = _activation(mats, vecs, k, x, dx)
            w, _, _ = _kernel(q, kern)
            if w > w_max:
                w_max = w
            if w > cutoff and scal[k, _TRUST] != 0.0:
                n_reg = int(scal[k, _NREG])
                if vecs[k, _NDATA, n_reg - 1] <= 2 * n_in:
                    n_reg -= 1
                for i in range(n_in):
                    dx[i] = x[i] - vecs[k, _MEANX, i]
                yk = scal[k, _BETA0]
                if n_reg > 0:
                    _project(mats, k, n_reg, dx, s, xu)
                sig = 0.0
                for j in range(n_reg):
                    yk += s[j] * vecs[k, _BETA, j]
                    sig += s[j] * s[j] / vecs[k, _SSS2, j]
                if want_conf:
                    # n_reg >= 1 here: a trustworthy RF has n_data[0] > 2N
                    r = n_reg - 1
                    sig = vecs[k, _SUMECV2, r] / (vecs[k, _SUMW, r] - scal[k, _SSP]) * (1.0 + w * sig)
                    sum_wyy += w * yk * yk
                    sum_conf += w * sig
                yw += w * yk
                sum_w += w
        wmax_out[t] = w_max
        if sum_w > 0.0:
            yp = yw / sum_w
            y_out[t] = yp
            if want_conf:
                conf_out[t] = np.sqrt(abs(sum_conf + sum_wyy - yw * yp)) / sum_w
        else:
            y_out[t] = 0.0
            if want_conf:
                conf_out[t] = 1e20
