"""The rigid fit: the least-squares rotation and translation taking model points onto measured ones.

One problem, ``min sum_i |R m_i + t - y_i|^2`` over rotations R (det +1) and translations t, for
k >= 3 corresponding points, solved two ways that are tested against each other
(``tests/systems/test_rigid_fit.py``):

- :func:`rigid_fit_batch`, the **reference**: the SVD of the cross-covariance (Kabsch), for N
  point sets at once (numpy, vectorised). :func:`rigid_fit` is one set of it, with the RMS
  residual. Used off the per-frame path: shoe registration (``systems/shoe.py``), the session
  shoe calibration (``systems/shoe_calibration.py``), the PP2 stand-in
  (``systems/mocap/stand_ins.py``).
- :func:`systems.clearance_fit.horn_fit`, the **fast path**: Horn's quaternion method solved
  by Newton on the key matrix's characteristic polynomial (QCP), compiled with numba, for the
  clearance estimator's per-frame fit. It lives in ``systems/clearance_fit.py`` because numba's
  on-disk cache is keyed on the kernel's own file. :func:`horn_pose` forms R and t from it.

With ``a_i = m_i - mean(m)`` and ``b_i = y_i - mean(y)``: ``H = sum a_i b_i^T = U S V^T``,
``R = V diag(1, 1, d) U^T`` with ``d = sign(det(V U^T))`` (a proper rotation, never a mirror),
``t = mean(y) - R mean(m)``.
"""

from __future__ import annotations

import math

import numpy as np

from systems.clearance_fit import horn_fit

Vec3 = tuple[float, float, float]


def rigid_fit_batch(model: np.ndarray, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares rigid transforms (Kabsch / SVD) mapping ``model`` (K, 3) onto ``measured``.

    ``measured`` (N, K, 3), all finite, rows corresponding to the model's. Returns rotations
    (N, 3, 3) and translations (N, 3) with ``measured[n] ~ model @ R[n].T + t[n]``.
    """
    mc = model.mean(axis=0)
    sc = measured.mean(axis=1)
    h = np.einsum("ki,nkj->nij", model - mc, measured - sc[:, None, :])
    u, _, vt = np.linalg.svd(h)
    d = np.sign(np.linalg.det(np.einsum("nij,njk->nik", u, vt)))
    fix = np.ones((len(h), 3))
    fix[:, 2] = d
    r = np.einsum("nji,nj,nkj->nik", vt, fix, u)
    t = sc - np.einsum("nij,j->ni", r, mc)
    return r, t


def rigid_fit(model: np.ndarray, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """One rigid fit of :func:`rigid_fit_batch`: ``(R, t, rms)`` for (k, 3) ``model`` and
    ``measured`` (k >= 3 rows that correspond), the RMS residual in the input's units."""
    model = np.asarray(model, dtype=float)
    measured = np.asarray(measured, dtype=float)
    r, t = rigid_fit_batch(model, measured[None])
    err = model @ r[0].T + t[0] - measured
    rms = math.sqrt(float(np.einsum("ij,ij->", err, err)) / len(model))
    return r[0], t[0], rms


def horn_pose(pm: list[Vec3], py: list[Vec3]) -> tuple[tuple[float, ...], Vec3, float] | None:
    """The fast path's pose: least-squares rigid pose taking model points ``pm`` onto measured
    ``py`` (k >= 3) by :func:`systems.clearance_fit.horn_fit`.

    Returns (R row-major 9-tuple, t, summed squared residual), or None when the best rotation
    is not unique (degenerate point sets). ``p_measured ~ R p_model + t``.
    """
    inv = 1.0 / len(pm)
    mx = sum(p[0] for p in pm) * inv
    my = sum(p[1] for p in pm) * inv
    mz = sum(p[2] for p in pm) * inv
    centred = np.array([(p[0] - mx, p[1] - my, p[2] - mz) for p in pm])
    a_sq = float(np.sum(centred * centred))
    ok, q0, q1, q2, q3, qq, sum_sq, yx, yy, yz = horn_fit(
        centred, a_sq, len(pm), np.array(py, dtype=float)
    )
    if not ok:
        return None
    s = 1.0 / math.sqrt(qq)
    q0, q1, q2, q3 = q0 * s, q1 * s, q2 * s, q3 * s
    r = (
        q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3,
        2.0 * (q1 * q2 - q0 * q3),
        2.0 * (q1 * q3 + q0 * q2),
        2.0 * (q1 * q2 + q0 * q3),
        q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3,
        2.0 * (q2 * q3 - q0 * q1),
        2.0 * (q1 * q3 - q0 * q2),
        2.0 * (q2 * q3 + q0 * q1),
        q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
    )
    t = (
        yx - (r[0] * mx + r[1] * my + r[2] * mz),
        yy - (r[3] * mx + r[4] * my + r[5] * mz),
        yz - (r[6] * mx + r[7] * my + r[8] * mz),
    )
    return r, t, sum_sq
