"""The state-space realization of a record: its poles at every order, from one decomposition.

ERA and MSTD identify a record (``N`` samples of ``p`` channels, one input) from the Gram matrix
of its block Hankel matrix (:func:`bench.kernels.channel_gram`). The leading ``n`` eigenvectors
of one eigendecomposition give every order ``<= n`` (the leading subspace of order ``k`` is
spanned by the first ``k`` of them), which is how a stabilisation diagram of all orders costs one
decomposition (:class:`StateSpaceModel`); the state matrix of an order is the kernels'
(:func:`bench.kernels.era_state_matrix`, :func:`bench.kernels.shift_matrix`). A batch of records
of one order (the bootstrap's) goes through the kernels' subspace iteration
(:func:`batch_poles`). The other estimators (one channel) are the kernels' own.

References
----------
J.-N. Juang and R. S. Pappa, "An eigensystem realization algorithm for modal parameter
identification and model reduction", *J. Guidance, Control, and Dynamics* 8(5), 620-627, 1985.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING

import numpy as np

from ..kernels.fast import era_state_matrix
from ..kernels.gram import channel_gram
from ..kernels.mstd import shift_matrix
from ..methods import BUILTIN_MIMO

if TYPE_CHECKING:
    from .engine import Settings


#: Gram matrices above this size are decomposed in a helper thread, so that a Ctrl-C reaches the
#: main thread at once rather than when LAPACK returns (numpy releases the GIL there).
_THREAD_FROM = 256


def in_thread(fn, *args):
    """``fn(*args)`` in a daemon thread, waited for in short steps.

    A signal handler (Ctrl-C) only runs in the main thread between bytecodes; while LAPACK works
    in the helper thread the main thread keeps waking up, so an interrupt is raised within 0.1 s
    and the helper is abandoned (a daemon: it never keeps the process alive).
    """
    box: dict = {}

    def run():
        try:
            box["out"] = fn(*args)
        except BaseException as exc:  # handed to the caller below
            box["err"] = exc

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    while worker.is_alive():
        worker.join(0.1)
    if "err" in box:
        raise box["err"]
    return box["out"]


def eigh_descending(g: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues (descending) and eigenvectors of a symmetric matrix or a stack of them."""
    fn = np.linalg.eigh
    w, v = in_thread(fn, g) if g.shape[-1] >= _THREAD_FROM else fn(g)
    return w[..., ::-1], v[..., ::-1]


#: A Gram eigenvalue below ``FLOOR * m * eps * lambda_1`` is rounding, not signal: the Gram of a
#: record has entry errors of a few ``eps * sum y^2`` (a direct sum or the FFT), so its
#: eigenvalues are known to about ``m`` times that. The singular-value floor is the square root.
FLOOR = 16.0


class StateSpaceModel:
    """One eigendecomposition of a record's Gram matrix: poles and shapes at every order.

    Parameters
    ----------
    gram : ndarray, shape (c + 1, c + 1)
        :func:`channel_gram_fft` of the record.
    head : ndarray, shape (c + 1, p)
        The record's first ``c + 1`` samples (the first block row of ``H``), for the shapes.
    method : {"era", "mstd"}

    Attributes
    ----------
    singular_values : ndarray
        Of ``H1`` (ERA) or ``H`` (MSTD), descending, from the Gram's eigenvalues (so values below
        about ``1e-7`` of the largest are rounding).
    rank : int
        How many singular values lie above the rounding floor (:data:`FLOOR`): the largest order
        the data support at all.
    """

    def __init__(self, gram: np.ndarray, head: np.ndarray, method: str):
        m = gram.shape[0]
        c = m - 1
        self.method = method
        if method == "era":
            w, v = eigh_descending(gram[:c, :c])
            self._shift = gram[:c, 1:]
            self._head = head[:c]
        else:
            w, v = eigh_descending(gram)
            self._head = head[:m]
        self.eigenvalues, self.vectors = w, v
        self.singular_values = np.sqrt(np.maximum(w, 0.0))
        top = w[0] if len(w) else 0.0
        floor = FLOOR * len(w) * np.finfo(float).eps * top
        self.rank = int(np.count_nonzero(w > floor)) if top > 0 else 0

    def state_matrix(self, order: int) -> np.ndarray:
        """The identified state matrix of ``order`` (at most :attr:`rank`), up to similarity."""
        n = min(order, self.rank)
        v = self.vectors[:, :n]
        if self.method == "era":
            return era_state_matrix(v, self.eigenvalues[:n], self._shift)
        return shift_matrix(v)

    def poles(self, order: int, shapes: bool = False):
        """Discrete poles of ``order`` (fewer when the rank is lower) and, with ``shapes``, mode shapes.

        The mode shapes are the realisation's: ``C psi_k`` per pole (columns), ``C`` the first
        block row of the observability matrix and ``psi_k`` the eigenvectors of the state matrix.

        Returns
        -------
        z : ndarray, complex, shape (k,)
        phi : ndarray, complex, shape (p, k), only with ``shapes``
        """
        a = self.state_matrix(order)
        n = a.shape[0]
        if n == 0:
            z = np.empty(0, complex)
            return (z, np.empty((self._head.shape[1], 0), complex)) if shapes else z
        if not np.isfinite(a).all():
            z = np.full(n, np.nan + 0j)
            return (z, np.full((self._head.shape[1], n), np.nan + 0j)) if shapes else z
        if not shapes:
            return np.linalg.eigvals(a).astype(complex)
        z, psi = np.linalg.eig(a)
        # ERA: C psi = Y0^T Q S^-1/2 S^1/2 psi' for the eigenvectors psi' of diag(1/w) Q^T M Q;
        # MSTD: B = T A T^-1 and the first block row of H V is C T^-1 (module docstring)
        return z.astype(complex), self._head.T @ self.vectors[:, :n] @ psi


#: Convergence tolerance of the bootstrap's leading subspaces (the sine of the angle to the
#: exact one, by Davis–Kahan): far below any spread a bootstrap measures, and reachable where
#: the kernels' 1e-13 is not (the Gram's rounding, about eps * lambda_1, exceeds 1e-13 times the
#: gap when the modes' singular values span more than a few hundred).
BOOTSTRAP_TOL = 1e-8
#: Filter steps before a bootstrap matrix falls back to LAPACK: a gap as wide as a signal
#: subspace's converges in under 5; an order that ends inside the noise floor (no gap) never
#: does, and there LAPACK is quicker than 60 steps.
BOOTSTRAP_STEPS = 8


def batch_poles(y: np.ndarray, columns: int, order: int, method: str,
                 tol: float = BOOTSTRAP_TOL) -> np.ndarray:
    """Discrete poles of ``order`` for a batch of records, shape (B, order), NaN where none.

    ``y`` has shape (B, N, p). ERA and MSTD: each record's Gram matrix (:func:`channel_gram`), its
    ``order`` leading eigenvectors by the fast subspace iteration
    :func:`bench.kernels.top_eigh` to ``tol`` (a matrix that fails its convergence test is
    decomposed in full by LAPACK), then the state matrix as in :class:`StateSpaceModel`. The
    other estimators (one channel only) go through :func:`bench.kernels.estimate_poles`.
    """
    return batch_poles_at(y, columns, (order,), method, tol)[order]


def batch_poles_at(y: np.ndarray, columns: int, orders, method: str,
                   tol: float = BOOTSTRAP_TOL) -> dict[int, np.ndarray]:
    """:func:`batch_poles` at several orders from one decomposition per record.

    The leading subspaces are nested (:class:`StateSpaceModel`), so ERA and MSTD take the
    leading eigenvectors of the largest order once and each order's state matrix from the first
    ``n`` of them. Returns ``{n: poles (B, n)}``.
    """
    from ..kernels import estimate_poles, top_eigh
    from ..kernels.contract import eigvals_or_nan

    orders = sorted({int(n) for n in orders})
    if method not in JOINT_METHODS:  # a full SVD per record: in the helper thread
        return {n: in_thread(lambda n=n: estimate_poles(y[..., 0], columns, n, (method,))
                             [method].poles) for n in orders}
    top = orders[-1]
    m = columns + 1
    size = columns if method == "era" else m
    g = channel_gram(y, columns)
    mats = np.ascontiguousarray(g[:, :size, :size])
    w, v, ok = top_eigh(mats, top, tol=tol, max_steps=BOOTSTRAP_STEPS)
    w, v = w[:, :top], v[:, :, :top]
    for k in np.flatnonzero(~ok):  # the exact fallback, as in bench.kernels.era_mstd
        wk, vk = eigh_descending(mats[k])
        w[k], v[k] = wk[:top], vk[:, :top]
    out = {}
    for n in orders:
        if method == "era":
            with np.errstate(divide="ignore", invalid="ignore"):
                a = era_state_matrix(v[:, :, :n], w[:, :n], g[:, :columns, 1:])
        else:
            a = shift_matrix(v[:, :, :n])
        out[n] = eigvals_or_nan(a)
    return out


def gram_block(m: int) -> int:
    """Records per block of :func:`batch_poles`: about 128 MiB of Gram matrices."""
    return int(max(1, min(16, 2**27 // (8 * m * m))))


#: Estimators with the joint multi-channel (block-Hankel) form.
JOINT_METHODS = BUILTIN_MIMO  # block-Hankel forms: shared poles over channels


def poles_by_method(y: np.ndarray, settings: Settings):
    """A function giving every order's poles, the singular values and the rank.

    The function is ``(order, shapes) -> z`` or ``(z, phi)`` (with the realisation shapes); the
    rank is that above the rounding floor (None: not computed).
    """
    method, c = settings.method, settings.columns
    if method in JOINT_METHODS:
        real = StateSpaceModel(channel_gram(y[None], c)[0], y[:c + 1], method)
        return (lambda n, shapes=False: real.poles(n, shapes)), real.singular_values, real.rank
    from ..kernels import ESTIMATORS

    cache = {}

    def at(n, shapes=False):
        if n not in cache:
            cache[n] = in_thread(ESTIMATORS[method], y[:, 0], c, n)
        z = cache[n].poles.astype(complex)
        return (z, np.ones((1, len(z)), complex)) if shapes else z

    top = max(settings.orders) if settings.orders else settings.order
    at(top)
    return at, cache[top].singular_values, None
