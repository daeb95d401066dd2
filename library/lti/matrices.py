"""Checks and state-space matrix algebra shared by the discrete and continuous models.

Argument checks (``fs``, shapes, block structure), the frequency response of ``(A, B, C, D)`` by
LU solves, and the two interconnection formulas (series and parallel) that both
:mod:`~freqsep.library.lti.composition` (discrete) and
:class:`~freqsep.library.lti.continuous.ContinuousStateSpace` use.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import scipy.linalg

from .errors import LTIError

Matrices = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def _check_fs(fs: Any, name: str = "fs") -> float:
    try:
        value = float(fs)
    except (TypeError, ValueError):
        raise LTIError(f"{name} must be a positive sample rate in Hz, got {fs!r}") from None
    if not np.isfinite(value) or value <= 0.0:
        raise LTIError(f"{name} must be a positive sample rate in Hz, got {fs!r}")
    return value


def _same_fs(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b))


def _omega(f_hz: Any, fs: float) -> np.ndarray:
    return 2.0 * np.pi * np.asarray(f_hz, dtype=np.float64) / fs


def _as_matrices(A: Any, B: Any, C: Any, D: Any, who: str) -> Matrices:
    A = np.atleast_2d(np.asarray(A, dtype=np.float64))
    n = A.shape[0] if A.size else 0
    if A.size == 0:
        A = np.zeros((0, 0))
    B = np.asarray(B, dtype=np.float64)
    C = np.asarray(C, dtype=np.float64)
    D = np.atleast_2d(np.asarray(D, dtype=np.float64))
    if B.ndim == 1:
        B = B.reshape(n, -1) if n else B.reshape(0, max(D.shape[1], 1))
    if C.ndim == 1:
        C = C.reshape(-1, n) if n else C.reshape(max(D.shape[0], 1), 0)
    if A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n:
        raise LTIError(
            f"{who}: inconsistent shapes A {A.shape}, B {B.shape}, C {C.shape}; "
            "need A (n, n), B (n, m), C (p, n), D (p, m)"
        )
    if D.shape != (C.shape[0], B.shape[1]):
        raise LTIError(
            f"{who}: D must have shape (p, m) = {(C.shape[0], B.shape[1])}, got {D.shape}"
        )
    for name, M in (("A", A), ("B", B), ("C", C), ("D", D)):
        if not np.all(np.isfinite(M)):
            raise LTIError(f"{who}: {name} must be finite")
    return A.copy(), B.copy(), C.copy(), D.copy()


def _check_blocks(block_sizes: Sequence[int] | None, A: np.ndarray) -> tuple[int, ...] | None:
    if block_sizes is None:
        return None
    sizes = tuple(int(s) for s in block_sizes)
    if sum(sizes) != A.shape[0] or any(s <= 0 for s in sizes):
        raise LTIError(f"block_sizes {sizes} must be positive and sum to the state dimension")
    starts = np.concatenate([[0], np.cumsum(sizes)])
    mask = np.zeros(A.shape, dtype=bool)
    for s0, s1 in zip(starts[:-1], starts[1:], strict=True):
        mask[s0:s1, s0:s1] = True
    if np.any(A[~mask] != 0.0):
        raise LTIError("block_sizes given but A is not block diagonal with those blocks")
    return sizes


def _block_starts(block_sizes: Sequence[int] | None, n: int) -> np.ndarray:
    """``starts`` of the simulation kernel: block ``b`` is ``starts[b]:starts[b+1]``.

    A dense (or single-block) ``A`` is one block ``[0, n]``.
    """
    if block_sizes is not None and len(block_sizes) > 1:
        return np.concatenate([[0], np.cumsum(block_sizes)]).astype(np.int64)
    return np.array([0, n], dtype=np.int64)


def _freqresp_ss(A, B, C, D, z: np.ndarray, chunk: int = 256) -> np.ndarray:
    """``C (zI - A)^-1 B + D`` for every ``z`` by LU solves in the model's own coordinates.

    A dense LU per frequency keeps the sparsity-respecting rounding of the realisation; an
    orthogonal Hessenberg reduction was measured 1e5 times less accurate on the lifted benchmark
    plant (state scales 1e-5..1e5).
    """
    n = A.shape[0]
    z = np.ascontiguousarray(z, dtype=np.complex128).ravel()
    out = np.empty((z.size, C.shape[0], B.shape[1]), dtype=np.complex128)
    eye = np.eye(n)
    Bc = B.astype(np.complex128)
    for s0 in range(0, z.size, chunk):
        zz = z[s0 : s0 + chunk]
        M = zz[:, None, None] * eye[None, :, :] - A[None, :, :]
        X = np.linalg.solve(M, np.broadcast_to(Bc, (zz.size,) + B.shape))
        out[s0 : s0 + chunk] = C[None, :, :] @ X + D[None, :, :]
    return out


def _series_abcd(first: Matrices, second: Matrices) -> Matrices:
    """``second(first(u))``: states ``[x_first, x_second]``, block lower-triangular ``A``.

    The one series formula; discrete (:func:`~freqsep.library.lti.series`) and continuous
    (:meth:`~freqsep.library.lti.ContinuousStateSpace.then`) models both use it.
    """
    A1, B1, C1, D1 = first
    A2, B2, C2, D2 = second
    n1, n2 = A1.shape[0], A2.shape[0]
    A = np.block([[A1, np.zeros((n1, n2))], [B2 @ C1, A2]]) if n1 + n2 else np.zeros((0, 0))
    B = np.vstack([B1, B2 @ D1])
    C = np.hstack([D2 @ C1, C2])
    return A, B, C, D2 @ D1


def _parallel_abcd(
    parts: Sequence[Matrices], block_sizes: Sequence[tuple[int, ...] | None]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, tuple[int, ...] | None]:
    """``sum_i G_i(u)``: block-diagonal ``A``; returns ``(A, B, C, D, block_sizes)``.

    ``block_sizes`` of the result is the concatenation of the parts' when every part with states
    declares its blocks, else ``None``. The one parallel formula (discrete
    :func:`~freqsep.library.lti.parallel` and continuous
    :meth:`~freqsep.library.lti.ContinuousStateSpace.plus`).
    """
    n = sum(p[0].shape[0] for p in parts)
    A = scipy.linalg.block_diag(*[p[0] for p in parts]) if n else np.zeros((0, 0))
    B = np.vstack([p[1] for p in parts])
    C = np.hstack([p[2] for p in parts])
    D = sum(p[3] for p in parts)
    sizes = None
    if all(s is not None or p[0].shape[0] == 0 for p, s in zip(parts, block_sizes, strict=True)):
        sizes = tuple(b for s in block_sizes for b in (s or ())) or None
    return A, B, C, D, sizes
