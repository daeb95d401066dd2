"""Four independent sums in one vector register: the kernels' long multiply-add loops in AVX
lanes, with the rounding of the scalar code they replace.

Numba's loop vectorizer does not vectorize a floating-point sum (that would reassociate it),
and its SLP vectorizer, which would pack four independent scalar sums, is off (Numba disabled
it after miscompilations). These intrinsics emit the ``<4 x double>`` multiplies and adds
directly: lane ``r`` is exactly the scalar sum ``acc_r``, in the same order, with no fused
multiply-add (an IEEE multiply, then an IEEE add, as in the scalar loop), so the results are
the same to the last bit (``tests/blocks/test_lanes.py``). :func:`lane_axpy16` keeps sixteen
such sums in four vectors, updated side by side (four independent chains of adds);
:func:`store16` writes its sixteen results out. Users: ``line_dot``, the FIR bank, the delayless
parts' regressor, and :func:`transposed_times` (the delayless parts' taps ``V c``, the RLS
step's ``P phi``). A vector
load reads four consecutive float64 values from any 8-byte aligned address; the callers keep
every load inside its array.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from .base import kernel

_V4 = ir.VectorType(ir.DoubleType(), 4)
_I32 = ir.IntType(32)
_I64 = ir.IntType(64)
_LANES = types.UniTuple(types.float64, 4)
_SPLAT = ir.Constant(ir.VectorType(_I32, 4), [0, 0, 0, 0])


def _vector(builder, lanes, first=0):
    # items first .. first + 3 of the tuple ``lanes`` as one vector
    v = ir.Constant(_V4, ir.Undefined)
    for r in range(4):
        item = builder.extract_value(lanes, first + r)
        v = builder.insert_element(v, item, ir.Constant(_I32, r))
    return v


def _lanes(context, builder, v):
    items = [builder.extract_element(v, ir.Constant(_I32, r)) for r in range(4)]
    return context.make_tuple(builder, _LANES, items)


def _contiguous(*arrays) -> bool:
    # the codegen indexes the arrays' data as flat: C-contiguous float64 only (else no typing)
    return all(
        isinstance(a, types.Array) and a.layout == "C" and a.dtype == types.float64 for a in arrays
    )


def _load4(builder, data, index):
    return builder.load(builder.bitcast(builder.gep(data, [index]), _V4.as_pointer()), align=8)


@intrinsic
def lane_dot4(typingctx, init, c, c0, x, x0, groups):
    """``acc_r = init_r + sum_{g < groups} c[c0 + 4 g + r] * x[x0 + 4 g + r]``, r = 0..3, each
    lane summed in the order of ``g`` (four interleaved partial sums of a dot product).
    ``c``, ``x``: C-contiguous float64 arrays with ``c0 + 4 groups <= len(c)`` and
    ``x0 + 4 groups <= len(x)``; ``c0``, ``x0``, ``groups``: int64. Returns the four sums."""
    if not _contiguous(c, x):
        return None
    sig = _LANES(init, c, c0, x, x0, groups)

    def codegen(context, builder, signature, args):
        ca = context.make_array(signature.args[1])(context, builder, args[1])
        xa = context.make_array(signature.args[3])(context, builder, args[3])
        acc = cgutils.alloca_once_value(builder, _vector(builder, args[0]))
        with cgutils.for_range(builder, args[5]) as loop:
            off = builder.mul(loop.index, ir.Constant(_I64, 4))
            vc = _load4(builder, ca.data, builder.add(args[2], off))
            vx = _load4(builder, xa.data, builder.add(args[4], off))
            builder.store(builder.fadd(builder.load(acc), builder.fmul(vc, vx)), acc)
        return _lanes(context, builder, builder.load(acc))

    return sig, codegen


def _axpy(vectors, init, a, a0, stride, x, x0, count):
    """The typing and codegen of :func:`lane_axpy4` (``vectors = 1``) and :func:`lane_axpy16`
    (``vectors = 4``): ``4 * vectors`` sums, in ``vectors`` vectors updated side by side."""
    if not _contiguous(a, x):
        return None
    width = 4 * vectors
    sig = types.UniTuple(types.float64, width)(init, a, a0, stride, x, x0, count)

    def codegen(context, builder, signature, args):
        aa = context.make_array(signature.args[1])(context, builder, args[1])
        xa = context.make_array(signature.args[4])(context, builder, args[4])
        accs = [
            cgutils.alloca_once_value(builder, _vector(builder, args[0], 4 * q))
            for q in range(vectors)
        ]
        with cgutils.for_range(builder, args[6]) as loop:
            row = builder.add(args[2], builder.mul(loop.index, args[3]))
            xj = builder.load(builder.gep(xa.data, [builder.add(args[5], loop.index)]))
            vx = builder.insert_element(ir.Constant(_V4, ir.Undefined), xj, ir.Constant(_I32, 0))
            vx = builder.shuffle_vector(vx, ir.Constant(_V4, ir.Undefined), _SPLAT)
            for q, acc in enumerate(accs):
                va = _load4(builder, aa.data, builder.add(row, ir.Constant(_I64, 4 * q)))
                builder.store(builder.fadd(builder.load(acc), builder.fmul(va, vx)), acc)
        items = []
        for acc in accs:
            v = builder.load(acc)
            items += [builder.extract_element(v, ir.Constant(_I32, r)) for r in range(4)]
        return context.make_tuple(builder, signature.return_type, items)

    return sig, codegen


@intrinsic
def lane_axpy4(typingctx, init, a, a0, stride, x, x0, count):
    """``acc_r = init_r + sum_{j < count} a[a0 + j stride + r] * x[x0 + j]``, r = 0..3, each
    lane summed in the order of ``j`` (four filters on one signal: ``a`` their taps side by
    side, ``x`` the signal's samples). ``a``, ``x``: C-contiguous float64 arrays with
    ``a0 + (count - 1) stride + 4 <= len(a)`` and ``x0 + count <= len(x)``; the integers
    int64. Returns the four sums."""
    return _axpy(1, init, a, a0, stride, x, x0, count)


@intrinsic
def lane_axpy16(typingctx, init, a, a0, stride, x, x0, count):
    """:func:`lane_axpy4` for sixteen sums at once, in four vectors updated side by side:
    ``acc_r = init_r + sum_{j < count} a[a0 + j stride + r] * x[x0 + j]``, r = 0..15, each
    summed in the order of ``j``. Four independent chains of vector multiply-adds instead of
    one: sixteen filters (or sixteen columns of a matrix) on one signal in about the time of
    four. ``a0 + (count - 1) stride + 16 <= len(a)``, ``x0 + count <= len(x)``; ``init`` is a
    16-tuple of float64. Returns the sixteen sums."""
    return _axpy(4, init, a, a0, stride, x, x0, count)


ZEROS16 = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
"""Sixteen zero sums: the ``init`` of a :func:`lane_axpy16` that starts from zero (written out:
a zero tuple made as ``(0.0,) * 16`` measured 4x slower in the taps kernel)."""


@kernel
def store16(out, at, v):
    """``out[at : at + 16] = v`` (a 16-tuple, :func:`lane_axpy16`'s sums), element by element: with
    a loop over the tuple's items the delayless taps kernel measured 4x slower."""
    out[at], out[at + 1], out[at + 2], out[at + 3] = v[0], v[1], v[2], v[3]
    out[at + 4], out[at + 5], out[at + 6], out[at + 7] = v[4], v[5], v[6], v[7]
    out[at + 8], out[at + 9], out[at + 10], out[at + 11] = v[8], v[9], v[10], v[11]
    out[at + 12], out[at + 13], out[at + 14], out[at + 15] = v[12], v[13], v[14], v[15]


@kernel
def transposed_times(A, x, out):
    """``out = A' x`` for an ``(m, n)`` C-contiguous ``A``: ``out_i = sum_j A[j, i] x_j`` summed in
    the order of ``j``. Sixteen, then four, columns at a time in vector lanes (the sums stay in
    registers, side by side), the columns past those together in memory."""
    m, n = A.shape
    i0 = 0
    while i0 + 16 <= n:
        store16(out, i0, lane_axpy16(ZEROS16, A, i0, n, x, 0, m))
        i0 += 16
    while i0 + 4 <= n:
        a0, a1, a2, a3 = lane_axpy4((0.0, 0.0, 0.0, 0.0), A, i0, n, x, 0, m)
        out[i0], out[i0 + 1], out[i0 + 2], out[i0 + 3] = a0, a1, a2, a3
        i0 += 4
    for i in range(i0, n):
        out[i] = 0.0
    for j in range(m):
        xj = x[j]
        for i in range(i0, n):
            out[i] += A[j, i] * xj
