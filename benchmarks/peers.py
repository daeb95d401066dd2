"""Peer tools on the core loop (a): white noise -> Sum("+-") -> 2nd-order IIR (b0 = 0) -> Gain.

The loop is ``e[k] = x[k] - 0.5 y[k]``, ``y = H e`` with ``H(z) = (0.5 z^-1 + 0.2 z^-2) /
(1 - 1.2 z^-1 + 0.5 z^-2)`` (``core.SOS_B0_ZERO``), so its closed form is

    y = lfilter(b, a + 0.5 b, x),   b = [0, 0.5, 0.2],  a = [1, -1.2, 0.5].

Each peer tool that is installed (``pip install -e '.[peers]'``: bdsim, PathSim; python-control
is a hard dependency) runs the same loop from its own blocks on the same input ``x``. Its output is
compared with the closed form, and its timing semantics are classified by which of a few
candidate models it matches to round-off (exact, one extra sample of delay inside the loop, first
input sample ignored, output delayed by one sample). Times are microseconds per step (median of
``repeats`` runs of the whole peer function: diagram construction plus simulation), and a
multiple of freqsep's compiled graph on the same loop.
"""

from __future__ import annotations

import importlib.util
import statistics
import time
from collections.abc import Callable

import numpy as np
from scipy import signal

from . import core

LOOP_GAIN = 0.5
B = core.SOS_B0_ZERO[:3].copy()  # [0, 0.5, 0.2]
A = core.SOS_B0_ZERO[3:].copy()  # [1, -1.2, 0.5]
MATCH_TOL = 1e-9
INSTALL_HINT = "pip install -e '.[peers]'"


# ---------------------------------------------------------------------------------------------
# closed-form references and semantics classification


def reference_output(x: np.ndarray) -> np.ndarray:
    """Exact loop (a) output: ``y = lfilter(b, a + 0.5 b, x)``."""
    return signal.lfilter(B, A + LOOP_GAIN * B, x)


def _candidate_models(x: np.ndarray) -> dict[str, np.ndarray]:
    """Outputs of loop (a) under the timing semantics a peer tool may have.

    - exact: ``y = lfilter(b, a + 0.5 b, x)``;
    - one extra sample of delay inside the loop (the feedback sees ``y[k-1]``):
      ``y = lfilter(b, [a, 0] + 0.5 [0, b], x)``;
    - first input sample ignored: the exact loop on ``x`` with ``x[0] = 0``;
    - output delayed by one sample: ``y[k] = y_exact[k-1]``, ``y[0] = 0``.
    """
    exact = reference_output(x)
    x_first_zeroed = np.array(x, dtype=np.float64, copy=True)
    x_first_zeroed[:1] = 0.0
    return {
        "exact": exact,
        "adds one sample of delay inside the loop (feedback uses y[k-1])": signal.lfilter(
            B, np.r_[A, 0.0] + LOOP_GAIN * np.r_[0.0, B], x
        ),
        "drops the first input sample (acts as if x[0] = 0)": reference_output(x_first_zeroed),
        "delays the output by one sample": np.r_[0.0, exact[:-1]],
    }


def classify_timing(x: np.ndarray, y: np.ndarray) -> tuple[float, str]:
    """Return ``(max |y - y_exact|, semantics)`` for a peer output ``y`` of loop (a) on ``x``.

    ``semantics`` names the first candidate model (see ``_candidate_models``) that ``y`` matches
    to ``MATCH_TOL``, or says that none matches and which came closest.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64).ravel()
    if y.shape != x.shape:
        raise ValueError(f"peer output has shape {y.shape}, expected {x.shape} (one per input)")
    errors = {name: float(np.max(np.abs(y - ref))) for name, ref in _candidate_models(x).items()}
    max_abs_error = errors["exact"]
    for name, err in errors.items():
        if err < MATCH_TOL:
            return max_abs_error, name
    closest = min(errors, key=errors.get)
    return max_abs_error, f"unknown (closest: {closest}, max|diff| {errors[closest]:.1e})"


# ---------------------------------------------------------------------------------------------
# peer implementations of loop (a); each takes x and returns y (one sample per input sample)


def python_control_loop(x: np.ndarray) -> np.ndarray:
    """Loop (a) as a python-control discrete ``nlsys`` run by ``input_output_response``.

    H in observable canonical form (``x1' = -a1 x1 + x2 + b1 e``, ``x2' = -a2 x1 + b2 e``,
    ``y = x1``), closed by ``control.feedback(H, 0.5)`` (negative feedback), wrapped in
    ``nlsys`` so the simulation runs the generic per-step Python update.
    """
    import control

    a1, a2 = A[1], A[2]
    b1, b2 = B[1], B[2]
    H = control.ss([[-a1, 1.0], [-a2, 0.0]], [[b1], [b2]], [[1.0, 0.0]], 0.0, dt=1.0)
    loop = control.feedback(H, LOOP_GAIN)
    Acl, Bcl, Ccl = np.asarray(loop.A), np.asarray(loop.B), np.asarray(loop.C)
    sys_ = control.nlsys(
        lambda t, xs, u, params: Acl @ xs + Bcl @ np.atleast_1d(u),
        lambda t, xs, u, params: Ccl @ xs,
        states=2,
        inputs=1,
        outputs=1,
        dt=1.0,
    )
    resp = control.input_output_response(sys_, np.arange(len(x), dtype=np.float64), x)
    return np.asarray(resp.outputs, dtype=np.float64).ravel()


def bdsim_loop(x: np.ndarray) -> np.ndarray:
    """Loop (a) as a bdsim diagram on a 1 s clock, simulated to ``T = n - 1``.

    TIME -> FUNCTION (``x[round(t)]``) -> SUM("+-") -> LTI_SISO_S(N = [0.5, 0.2],
    D = [1, -1.2, 0.5]) -> GAIN(0.5) -> SUM input 1; the LTI block's output is watched.
    """
    import bdsim

    x = np.asarray(x, dtype=np.float64)
    n = len(x)
    sim = bdsim.BDSim(
        banner=False, quiet=True, graphics=False, progress=False, sysargs=False, toolboxes=False
    )
    bd = sim.blockdiagram()
    clock = bd.clock(1.0, unit="s")
    t_src = bd.TIME()
    w = bd.FUNCTION(lambda t: x[min(int(round(t)), n - 1)])
    s = bd.SUM("+-")
    H = bd.LTI_SISO_S(clock, N=list(B[1:]), D=list(A))
    k = bd.GAIN(LOOP_GAIN)
    bd.connect(t_src, w)
    bd.connect(w, s[0])
    bd.connect(s, H)
    bd.connect(H, k)
    bd.connect(k, s[1])
    bd.compile()
    out = sim.run(bd, T=float(n - 1), watch=[H])
    t = np.asarray(out.t, dtype=np.float64)
    if t.shape != (n,) or np.any(np.abs(t - np.arange(n)) > 1e-9):
        raise RuntimeError(f"bdsim logged {t.size} samples, expected {n} at t = 0, 1, ..., n-1")
    return np.asarray(out.y, dtype=np.float64)[:, 0]


def pathsim_loop(x: np.ndarray) -> np.ndarray:
    """Loop (a) as a PathSim simulation with dt = 1, run for ``n - 1`` time units.

    Source (``x[round(t)]``) -> Adder("+-") -> DiscreteTransferFunction(Num = [0.5, 0.2],
    Den = [1, -1.2, 0.5], T = 1) -> Amplifier(0.5) -> Adder input 1; a Scope records the
    transfer function's output every time step.
    """
    from pathsim import Connection, Simulation
    from pathsim.blocks import Adder, Amplifier, DiscreteTransferFunction, Scope, Source

    x = np.asarray(x, dtype=np.float64)
    n = len(x)
    w = Source(lambda t: x[min(int(round(t)), n - 1)])
    s = Adder("+-")
    H = DiscreteTransferFunction(Num=list(B[1:]), Den=list(A), T=1.0)
    k = Amplifier(LOOP_GAIN)
    scope = Scope()
    sim = Simulation(
        [w, s, H, k, scope],
        [Connection(w, s[0]), Connection(s, H), Connection(H, k, scope), Connection(k, s[1])],
        dt=1.0,
        log=False,
    )
    sim.run(duration=float(n - 1))
    t, data = scope.read()
    t = np.asarray(t, dtype=np.float64)
    if t.shape != (n,) or np.any(np.abs(t - np.arange(n)) > 1e-9):
        raise RuntimeError(f"PathSim recorded {t.size} samples, expected {n} at t = 0, 1, ..., n-1")
    return np.asarray(data, dtype=np.float64).ravel()


PEERS: tuple[tuple[str, str, Callable[[np.ndarray], np.ndarray]], ...] = (
    ("python-control", "control", python_control_loop),
    ("bdsim", "bdsim", bdsim_loop),
    ("pathsim", "pathsim", pathsim_loop),
)


# ---------------------------------------------------------------------------------------------
# timing


def _freqsep_us(n: int, repeats: int = 3) -> float:
    """Median microseconds per step of freqsep's compiled loop (a) graph on n samples."""
    x = np.random.default_rng(1).standard_normal(n)
    sim = core.loop_graph(x).compile()
    sim.run(0)
    times = []
    for _ in range(repeats):
        sim.reset()
        t0 = time.perf_counter()
        sim.run(n)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) / n * 1e6


def _time_peer(
    fn: Callable[[np.ndarray], np.ndarray], x: np.ndarray, repeats: int
) -> tuple[float, np.ndarray]:
    """Warm ``fn`` up on a short input, then return (median us/step over repeats, last output)."""
    fn(x[: min(len(x), 16)])
    times = []
    y = np.empty(0)
    for _ in range(repeats):
        t0 = time.perf_counter()
        y = fn(x)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) / len(x) * 1e6, y


def bench_peers(n: int = 20_000, repeats: int = 3, freqsep_n: int = 200_000) -> list[dict]:
    """Time loop (a) in each installed peer tool on n white-noise samples; check it in closed form.

    Rows: ``{"tool", "us_per_step", "ratio_to_freqsep", "max_abs_error", "timing_semantics"}``
    where ``max_abs_error = max |y - lfilter(b, a + 0.5 b, x)|``; or ``{"tool", "status"}`` when
    the tool is not installed or its run raised (``"failed: <message>"``). Peers run at about
    60-230 us/step, so n = 20 000 takes 1-5 s per tool and run.
    """
    if n < 2:
        raise ValueError(f"n must be >= 2 samples to tell timing semantics apart, got {n}")
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    x = np.random.default_rng(1).standard_normal(n)
    base = _freqsep_us(freqsep_n)
    rows: list[dict] = []
    for tool, module, fn in PEERS:
        if importlib.util.find_spec(module) is None:
            rows.append({"tool": tool, "status": f"not installed ({INSTALL_HINT})"})
            continue
        try:
            us, y = _time_peer(fn, x, repeats)
            max_abs_error, semantics = classify_timing(x, y)
        except Exception as exc:  # a broken peer must not stop the bench
            rows.append({"tool": tool, "status": f"failed: {type(exc).__name__}: {exc}"})
            continue
        rows.append(
            {
                "tool": tool,
                "us_per_step": us,
                "ratio_to_freqsep": us / base,
                "max_abs_error": max_abs_error,
                "timing_semantics": semantics,
            }
        )
    return rows


def format_peer_row(row: dict) -> str:
    """One printable line for a bench_peers row."""
    if "us_per_step" not in row:
        return f"peer     {row['tool']:<16} {row['status']}"
    return (
        f"peer     {row['tool']:<16} {row['us_per_step']:9.2f} us/step "
        f"({row['ratio_to_freqsep']:.0f} x freqsep)  max|err| {row['max_abs_error']:.1e}  "
        f"{row['timing_semantics']}"
    )


if __name__ == "__main__":
    for r in bench_peers():
        print(format_peer_row(r), flush=True)
