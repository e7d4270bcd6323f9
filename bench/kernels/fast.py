"""Fast, exact leading subspaces for ERA and MSTD: one structured Gram matrix, Chebyshev-filtered
subspace iteration with a convergence test, and the plain SVD as the fallback.

Why it is fast
--------------
Only the ``order`` leading singular directions are needed, and they are separated from the noise by
a wide gap. Both methods are written in terms of one Gram matrix of the *smaller* side of the Hankel
matrix (one batched GEMM for the sizes of the study; from the Hankel structure in O(N * m) instead of
O(r * c * m) beyond m = 400, see :func:`hankel_gram`):

* column side (``c + 1 <= r``): ``G = H^T H``, ``(c+1) x (c+1)``. ERA needs the leading eigenvectors
  ``Q`` of ``H1^T H1 = G[:c, :c]`` and ``H1^T H2 = G[:c, 1:]``; MSTD the leading eigenvectors of ``G``.
* row side (``r < c + 1``): ``K = Hr Hr^T``, ``(r+1) x (r+1)``, of the Hankel matrix ``Hr`` with
  ``r + 1`` rows and ``c`` columns. ERA needs the leading eigenvectors ``P`` of ``H1 H1^T = K[:r, :r]``
  and ``H2 H1^T = K[1:, :r]``; MSTD those (``U``) of ``H H^T = H1 H1^T + h_l h_l^T``, and its ``B``
  from ``S2 = H^T U S^-1`` through ``K[1:, :r]`` and ``h_l`` again, without forming ``S2``.

Poles from any orthonormal basis ``X`` of the leading subspace: ERA's ``A`` is similar to
``(X^T G1 X)^-1 X^T M X`` (``G1``, ``M`` the blocks above), and MSTD's ``B`` changes by a similarity
under a change of basis of ``S2``, so the poles are those of the plain full-SVD computation.

Each leading subspace comes from Chebyshev-filtered subspace iteration (degree ``DEGREE`` per step,
bounded by the Ritz values of the last Rayleigh–Ritz step); a cold start takes two filter steps
before its first test, a warm start (MSTD's, from ERA's block) one. Signals go in blocks of
``BLOCK``, and the large arrays of a block are reused by the next.

What is guaranteed
------------------
Each matrix iterates until the Ritz residuals of its ``order`` leading pairs satisfy
``max_j ||G x_j - theta_j x_j|| <= tol * (theta_n - theta_{n+1})`` (``tol = 1e-13``), which bounds
the sine of the angle to the exact subspace by about ``tol`` (Davis–Kahan, with the Ritz gap as the
gap estimate). A matrix that has not met the test after ``max_steps`` filter steps is recomputed by
the plain full SVD. Every matrix is iterated on its own (its work never depends on the other
matrices in the batch), so results do not depend on batch or chunk size. The test suite checks every
estimate against the plain full-SVD path to 1e-9 on the full Fig. 1 grid and at 0 dB.
"""

from __future__ import annotations

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from .hankel import check_columns
from .mstd import shift_from_products, shift_matrix
from .subspace import PoleEstimate, eigvals_or_nan, scale_free

TOL = 1e-13
MAX_STEPS = 60
DEGREE = 4  # per filter step: keeps the filtered block well conditioned (spread ~1e3)
EXTRA = 2
KRYLOV = 3  # Krylov vectors added to a warm start for the one-column-larger problem
BLOCK = 32  # signals per block: numpy's per-call cost on small stacks against the cache; with
#            the arrays reused across blocks, measured best of 8, 16, 24, 32, 48, 64, 128
_STRUCTURED_FROM = 400  # Gram size above which the O(N m) structured sums win over GEMM


def hankel_gram(y: np.ndarray, length: int, size: int, out: np.ndarray | None = None,
                work: np.ndarray | None = None) -> np.ndarray:
    """``M[b, i, j] = sum_{t < length} y[b, i + t] y[b, j + t]`` for ``i, j < size``.

    The Gram matrix ``Hs Hs^T`` of the ``size x length`` Hankel matrix ``Hs[i, t] = y[i + t]``.
    Small sizes copy the Hankel matrices out of a sliding-window view (a strided copy, not a
    gather) and take one batched BLAS product, ``Hs Hs^T`` with ``Hs^T`` C-contiguous (numpy
    passes it to GEMM as a transposed operand); large ones use the Hankel structure, running
    sums of lagged products, O(N * size) instead of O(length * size^2) per signal.

    Parameters
    ----------
    y : ndarray, shape (B, N)
    length, size : int
        ``length + size - 1 <= N``.
    out : ndarray, shape (B, size, size), optional
        Where to write the result.
    work : ndarray, shape (B, length, size), optional
        Room for the Hankel copies of the small-size path (so that a caller running many
        blocks allocates it once).

    Returns
    -------
    ndarray, shape (B, size, size)
        Symmetric up to rounding (each entry is one BLAS dot product).
    """
    b, n = y.shape
    if length + size - 1 > n:
        raise ValueError(f"length={length} and size={size} need {length + size - 1} > {n} samples")
    if out is None:
        out = np.empty((b, size, size))
    if size <= _STRUCTURED_FROM:
        hs_t = np.empty((b, length, size)) if work is None else work  # [t, i]
        np.copyto(hs_t, sliding_window_view(y, size, axis=1)[:, :length])
        return np.matmul(np.swapaxes(hs_t, 1, 2), hs_t, out=out)
    diag = np.arange(size)
    out[:] = 0.0
    for k in range(b):
        # lag-d running sums: M[i, i + d] = S_d[i + length] - S_d[i]
        row = y[k]
        padded = np.concatenate([row, np.zeros(size)])
        lagged = sliding_window_view(padded, size)[:n]  # [t, d] = y[t + d]
        sums = np.zeros((n + 1, size))
        np.cumsum(row[:, None] * lagged, axis=0, out=sums[1:])
        diffs = sums[length:length + size] - sums[:size]  # [i, d]
        # write diffs[i, d] to out[k, i, i + d] through a skewed view of the row-major buffer
        flat = out[k].reshape(-1)
        skew = np.lib.stride_tricks.as_strided(
            flat, shape=(size, size), strides=((size + 1) * flat.itemsize, flat.itemsize))
        mask = diag[:, None] + diag[None, :] < size
        skew[mask] = diffs[mask]
        out[k] += out[k].T.copy()
        out[k].flat[::size + 1] *= 0.5
    return out


def _start_block(m: int, p: int) -> np.ndarray:
    """A fixed, deterministic, well-spread m x p block (no random numbers)."""
    i = np.arange(1, m + 1)[:, None]
    j = np.arange(1, p + 1)[None, :]
    return np.sin(1.0 + i * j * 0.7548776662466927)


def _tmul(a, b):
    """``a^T b`` for stacks of tall matrices, through a contiguous transpose (BLAS path)."""
    return np.ascontiguousarray(np.swapaxes(a, -1, -2)) @ b


def _rayleigh_ritz(g, x):
    q = np.ascontiguousarray(np.linalg.qr(x)[0])
    gq = g @ q
    t = _tmul(q, gq)
    w, v = np.linalg.eigh(0.5 * (t + np.swapaxes(t, -1, -2)))
    # contiguous copies: numpy's batched matmul is only fast on BLAS-friendly layouts
    w, v = np.ascontiguousarray(w[:, ::-1]), np.ascontiguousarray(v[:, :, ::-1])
    return w, q @ v, gq @ v


def _chebyshev(g, x, degree, upper):
    """Chebyshev filter of ``degree`` damping [0, upper] (per matrix), in place where possible.

    With ``G' = (2 / upper) G - I`` mapping [0, upper] to [-1, 1]: ``y1 = G' x``,
    ``y_{k+1} = 2 G' y_k - y_{k-1}``; eigen-directions above ``upper`` grow like
    ``T_k(2 lambda / upper - 1)``, those below stay bounded.
    """
    two_over = (2.0 / upper)[:, None, None]
    y_prev = x
    y = g @ x
    y *= two_over
    y -= x
    for _ in range(degree - 1):
        z = g @ y
        z *= 2.0 * two_over
        z -= y
        z -= y
        z -= y_prev
        y_prev, y = y, z
    return y


def top_eigh(g: np.ndarray, n: int, start: np.ndarray | None = None, *, tol: float = TOL,
             max_steps: int = MAX_STEPS, degree: int = DEGREE,
             extra: int = EXTRA,
             overwrite: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Leading ``n`` eigenpairs of each symmetric positive semi-definite matrix in a stack.

    Parameters
    ----------
    g : ndarray, shape (B, m, m)
    n : int
        Eigenpairs wanted; the iteration carries ``n + extra`` vectors (at most ``m``).
    start : ndarray, shape (B, m, k), optional
        Starting block; default ``g`` times a fixed block. A wider block (k > n + extra) is
        reduced by one Rayleigh–Ritz step to its ``n + extra`` leading Ritz vectors.
    overwrite : bool
        Let the iteration reuse ``g`` (C-contiguous) to hold the matrices still iterating, so
        that no stack of matrices is copied; ``g``'s content is lost.

    Returns
    -------
    w : ndarray, shape (B, p)
        Ritz values, descending; the first ``n`` are the eigenvalues sought.
    x : ndarray, shape (B, m, p)
        Orthonormal Ritz vectors; the first ``n`` are the eigenvectors sought (the rest make a
        good start for a nearby problem).
    converged : ndarray of bool, shape (B,)
        False where the convergence test was not met (the caller falls back).
    """
    bsz, m, _ = g.shape
    p = min(n + extra, m)
    if start is None:
        x = g @ _start_block(m, p)
    elif start.shape[-1] < p:
        x = np.concatenate([start, g @ _start_block(m, p - start.shape[-1])], axis=-1)
    else:
        x = start
    lost = ~np.isfinite(x).all(axis=(1, 2))
    if lost.any():  # a warm start built from a zero direction (rank-deficient data): start cold
        x = x.copy()
        x[lost] = g[lost] @ _start_block(m, x.shape[-1])
    w_out, x_out = np.empty((bsz, p)), np.empty((bsz, m, p))
    ok = np.zeros(bsz, dtype=bool)
    active = np.arange(bsz)
    ga = g
    w, x, gx = _rayleigh_ritz(ga, x)
    if w.shape[1] > p:
        w, x, gx = (np.ascontiguousarray(w[:, :p]), np.ascontiguousarray(x[:, :, :p]),
                    np.ascontiguousarray(gx[:, :, :p]))
    for step in range(max_steps + 1):
        d = x * w[:, None, :]  # all p columns: contiguous arrays make einsum 1.5x faster
        np.subtract(gx, d, out=d)
        res = np.sqrt(np.einsum("bij,bij->bj", d, d)[:, :n].max(axis=1))  # largest Ritz residual
        gap = w[:, n - 1] - w[:, n] if p > n else w[:, n - 1]
        converged = (gap > 0) & (res <= tol * gap)
        upper = w[:, n] if p > n else 0.5 * w[:, n - 1]
        # a spectrum with no positive bound to filter below (numerically rank-deficient data),
        # or a non-finite one, cannot be iterated: the caller's exact fallback takes it
        done = converged | ~(np.isfinite(res) & (upper > 0))
        if step == max_steps:
            done[:] = True
        idx = active[done]
        w_out[idx], x_out[idx] = w[done], x[done]
        ok[idx] = converged[done]
        if done.all():
            break
        keep = ~done
        if not keep.all():
            active, w, x, upper = active[keep], w[keep], x[keep], upper[keep]
            ga = _compact(ga, keep) if overwrite else ga[keep]
        y = _chebyshev(ga, x, degree, upper)
        if step == 0 and start is None:
            # on the Fig. 1 grid a cold start never meets the test after one filter step, so
            # filter twice (re-orthonormalised between, same bound) before the next
            # Rayleigh-Ritz step and its test, saving one of them (at very high SNR one step
            # may suffice and the second is spent for nothing; the same test still decides)
            y = _chebyshev(ga, np.linalg.qr(y)[0], degree, upper)
        w, x, gx = _rayleigh_ritz(ga, y)
    return w_out, x_out, ok


def _compact(g, keep):
    """``g[keep]`` in place: the kept matrices moved to the front of ``g``, a view of them."""
    for dst, src in enumerate(np.flatnonzero(keep)):
        if dst != src:
            g[dst] = g[src]
    return g[:int(keep.sum())]


class _Scratch:
    """Arrays reused by the blocks of one call.

    The large per-block arrays (Gram matrices, Hankel copies: up to 2.6 MiB each for a block of
    32 signals) would otherwise be fresh allocations each block, which glibc serves from newly
    mapped, cache-cold pages: that cost about 10 % of the run.
    """

    def __init__(self):
        self._arrays: dict[str, np.ndarray] = {}

    def get(self, name: str, shape: tuple[int, ...]) -> np.ndarray:
        size = int(np.prod(shape))
        flat = self._arrays.get(name)
        if flat is None or flat.size < size:
            flat = self._arrays[name] = np.empty(size)
        return flat[:size].reshape(shape)


def _krylov(a, v, count):
    """``[v, a v, ..., a^(count-1) v]`` for stacks, each column scaled to unit norm."""
    cols = [v / np.linalg.norm(v, axis=1, keepdims=True)]
    for _ in range(count - 1):
        w = (a @ cols[-1][:, :, None])[:, :, 0]
        cols.append(w / np.linalg.norm(w, axis=1, keepdims=True))
    return np.stack(cols, axis=2)


def _updated_start(block, kry):
    """A start for the leading eigenvectors of ``K1 + h h^T`` from those of ``K1``.

    The new eigenvectors are ``(lambda - K1)^-1 h`` (secular equation); outside the converged
    block ``K1`` is small beside ``lambda``, so a few Krylov vectors ``K1^j h``
    (``kry = _krylov(K1, h, KRYLOV)``) capture them up to a factor (noise / signal eigenvalue)
    per vector.
    """
    return np.concatenate([block, kry], axis=2)


def _bordered_start(block, kry):
    """A start for the leading eigenvectors of ``G`` from those of its leading block ``G1``.

    ``G = [[G1, g], [g^T, gamma]]``: the new eigenvectors are ``[x; xi]`` with
    ``x = -xi (G1 - lambda)^-1 g``, spanned by the old block, the Krylov vectors
    ``kry = _krylov(G1, g, KRYLOV)`` and the last coordinate.
    """
    bsz, m1, _ = block.shape
    top = np.concatenate([block, kry], axis=2)
    last = np.zeros((bsz, 1, top.shape[2] + 1))
    last[:, 0, -1] = 1.0
    return np.concatenate([np.concatenate([top, np.zeros((bsz, m1, 1))], axis=2), last], axis=1)


def _row_side_shift(k, hl, u, w):
    """MSTD's ``B`` (:func:`bench.kernels.shift_matrix`) from the row-side Gram matrix ``K``.

    ``S2 = H^T U S^-1`` (``U``, ``S^2 = w``: the leading eigenpairs of ``H H^T``), so ``S2``
    without its last / first row is ``H1^T U S^-1`` / ``H2^T U S^-1`` and
    ``G2^T G1 = S^-1 U^T (H2 H1^T) U S^-1`` with ``H2 H1^T = K[1:, :r]``; its last row is
    ``g_l = h_l^T U S^-1``. No product with ``H`` itself is needed.
    """
    rows = u.shape[1]
    s_inv = 1.0 / np.sqrt(w)
    g21 = _tmul(u, k[:, 1:, :rows] @ u) * s_inv[:, :, None] * s_inv[:, None, :]
    gl = np.einsum("bi,bij->bj", hl, u) * s_inv
    return shift_from_products(g21, gl)


def _fallback(y, columns, order, bad, era_poles, mstd_poles, sv_era, sv_mstd):
    """Recompute unconverged rows by the plain full SVD."""
    from .era import era as era_plain
    from .mstd import mstd as mstd_plain

    if bad.any():
        if era_poles is not None:
            e = era_plain(y[bad], columns, order)
            era_poles[bad], sv_era[bad] = e.poles, e.singular_values[:, :order]
        if mstd_poles is not None:
            m = mstd_plain(y[bad], columns, order)
            mstd_poles[bad], sv_mstd[bad] = m.poles, m.singular_values[:, :order]


@scale_free()
def era_mstd(y: np.ndarray, columns: int, order: int,
             methods: tuple[str, ...] = ("era", "mstd")) -> dict[str, PoleEstimate]:
    """ERA and/or MSTD poles of every signal, sharing one structured Gram matrix.

    Same conventions and poles as :func:`bench.kernels.era` and :func:`bench.kernels.mstd`
    (to the convergence tolerance); ``singular_values`` holds only the ``order`` leading ones.
    Signals are processed in blocks of ``BLOCK`` so that the working set stays in cache.

    Parameters
    ----------
    y : ndarray, shape (..., N)
    columns : int
        Column count ``c`` of ERA's ``H1``.
    order : int
    methods : tuple of {"era", "mstd"}

    Returns
    -------
    dict
        Method name -> :class:`PoleEstimate` with leading batch shape of ``y``.
    """
    y = np.asarray(y, dtype=float)
    lead, n_samp = y.shape[:-1], y.shape[-1]
    check_columns(n_samp, columns, order)
    y2 = y.reshape(-1, n_samp)
    scratch = _Scratch()
    blocks = [_era_mstd_block(y2[s:s + BLOCK], columns, order, methods, scratch)
              for s in range(0, max(len(y2), 1), BLOCK)]
    return {m: PoleEstimate(np.concatenate([b[m].poles for b in blocks]).reshape(*lead, order),
                            np.concatenate([b[m].singular_values for b in blocks])
                            .reshape(*lead, order))
            for m in blocks[0]}


def _era_mstd_block(y2: np.ndarray, columns: int, order: int, methods: tuple[str, ...],
                    scratch: _Scratch) -> dict[str, PoleEstimate]:
    """One block of :func:`era_mstd` (shape (B, N) in, flat outputs)."""
    n_samp = y2.shape[-1]
    bsz, rows = y2.shape[0], n_samp - columns
    want_era, want_mstd = "era" in methods, "mstd" in methods
    era_poles = np.empty((bsz, order), complex) if want_era else None
    mstd_poles = np.empty((bsz, order), complex) if want_mstd else None
    sv_era = np.empty((bsz, order)) if want_era else None
    sv_mstd = np.empty((bsz, order)) if want_mstd else None
    bad = np.zeros(bsz, dtype=bool)
    n = order

    if columns + 1 <= rows:  # column side: G = H^T H
        m = columns + 1
        g = hankel_gram(y2, rows, m, scratch.get("gram", (bsz, m, m)),
                        scratch.get("hankel", (bsz, rows, m)))
        start = None
        if want_era:
            g1 = scratch.get("lead", (bsz, columns, columns))
            np.copyto(g1, g[:, :columns, :columns])
            # before g1 is overwritten: the Krylov part of MSTD's start
            kry = _krylov(g1, np.ascontiguousarray(g[:, :columns, columns]), KRYLOV) \
                if want_mstd else None
            wb, qb, ok = top_eigh(g1, n, overwrite=True)
            w, q = wb[:, :n], qb[:, :, :n]
            bad |= ~ok
            a = _tmul(q, g[:, :columns, 1:] @ q) / w[:, :, None]
            era_poles[:] = eigvals_or_nan(a)
            sv_era[:] = np.sqrt(np.maximum(w, 0.0))
            if want_mstd:
                start = _bordered_start(qb, kry)
        if want_mstd:
            wb, vb, ok = top_eigh(g, n, start, overwrite=True)
            w, v = wb[:, :n], vb[:, :, :n]
            bad |= ~ok
            mstd_poles[:] = eigvals_or_nan(shift_matrix(v))
            sv_mstd[:] = np.sqrt(np.maximum(w, 0.0))
    else:  # row side: K = Hr Hr^T with r + 1 rows and c columns
        k = hankel_gram(y2, columns, rows + 1, scratch.get("gram", (bsz, rows + 1, rows + 1)),
                        scratch.get("hankel", (bsz, columns, rows + 1)))
        k1 = scratch.get("lead", (bsz, rows, rows))  # batched matmul is slow on views
        np.copyto(k1, k[:, :rows, :rows])
        start = kh = kry = None
        if want_mstd:
            hl = y2[:, columns:columns + rows]  # last column of H: y[i + c]
            kh = scratch.get("bordered", (bsz, rows, rows))
            np.multiply(hl[:, :, None], hl[:, None, :], out=kh)
            kh += k1
            kry = _krylov(k1, hl, KRYLOV) if want_era else None  # before k1 is overwritten
        if want_era:
            wb, pb, ok = top_eigh(k1, n, overwrite=True)
            w, p = wb[:, :n], pb[:, :, :n]
            bad |= ~ok
            a = _tmul(p, k[:, 1:, :rows] @ p) / w[:, None, :]
            era_poles[:] = eigvals_or_nan(a)
            sv_era[:] = np.sqrt(np.maximum(w, 0.0))
            if want_mstd:
                start = _updated_start(pb, kry)
        if want_mstd:
            wb, ub, ok = top_eigh(kh, n, start, overwrite=True)
            w, u = wb[:, :n], ub[:, :, :n]
            bad |= ~ok
            mstd_poles[:] = eigvals_or_nan(_row_side_shift(k, hl, u, w))
            sv_mstd[:] = np.sqrt(np.maximum(w, 0.0))
    _fallback(y2, columns, order, bad, era_poles, mstd_poles, sv_era, sv_mstd)
    out = {}
    if want_era:
        out["era"] = PoleEstimate(era_poles, sv_era)
    if want_mstd:
        out["mstd"] = PoleEstimate(mstd_poles, sv_mstd)
    return out


__all__ = ["era_mstd", "hankel_gram", "top_eigh"]
