"""The benchmark's full baseline loop as a freqsep graph, and its disturbances as source blocks.

:func:`benchmark_loop_graph` builds, at the servo rate ``fs = 50,400 Hz``::

    rro ──────────────────────────────────────────────(+)
                                                       e ──> Cd_vcm ──(+)── u_vcm ─┐
    d_head ─────────────┐                  ┌─(-)── yd  └──> Cd_pzt ──(+)── u_ma  ─┐│
    vib ─> vib_delay ─┬─> G_s ─────────────┤                      ff_vcm ┘    ff_ma┘│
                      └─> k_t ─> df_mux ─> Pd_vcm ──> head (sum) <── Pd_pzt <────────┘
    vib ─> S_D ─> acc

Blocks (names): ``Cd_vcm``, ``Cd_pzt`` (baseline controllers, :class:`~freqsep.blocks.StateSpace`
at ``Ts``), ``Pd_vcm`` (the lifted VCM plant with two inputs, ``[u_vcm, df]``: Fm input and a
VCM-input disturbance held over ``Ts``, through ``df_mux``), ``Pd_pzt`` (lifted PZT plant),
``u_vcm``/``u_ma`` (:class:`~freqsep.blocks.Sum`: controller output + feed-forward), ``head``
(sum of the plant outputs, of the structural vibration path ``G_s`` and of the benchmark
head disturbance ``d_head``), ``pes`` (``e = rro - yd``), ``S_D`` (accelerometer). Probes:
``probe:pes`` [m], ``probe:yd`` [m], ``probe:acc`` [rad/s^2], ``probe:u:vcm``, ``probe:u:ma``.

Feed-forward (``feedforward=``):

* ``"sources"`` (default): :class:`~freqsep.blocks.ArraySource` blocks ``ff_vcm`` and ``ff_ma``
  drive ``u_vcm.in1``/``u_ma.in1`` (zeros over ``duration``, or empty when
  ``disturbances=False``); stream signals with ``sim.run(n, inputs={"ff_vcm": x})``.
* ``"open"``: ``u_vcm.in1`` and ``u_ma.in1`` are left for the caller to connect (e.g. a
  feed-forward controller reading ``S_D``) before compiling.
* ``None``: no feed-forward sums (the controllers drive the plants directly).

The feed-forward injection points are those of ``R:vcm``/``R:ma`` of
:func:`~freqsep.library.drives.atsumi.benchmark`, so injecting ``x`` at ``ff_vcm`` changes the
PES by exactly ``R:vcm x``.
"""

from __future__ import annotations

import numpy as np

from freqsep.library.drives import atsumi as bm
from freqsep.library.drives.vibration import VibrationModel, default_vibration

__all__ = ["benchmark_sequences", "benchmark_sources", "benchmark_loop_graph"]


def benchmark_sequences(
    case: int = 2,
    duration: float = bm.data.T_SIM,
    vib: np.ndarray | str | None = "default",
    vib_rms: float | None = None,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Disturbance sequences at the servo rate, with the benchmark's seeds and scaling.

    Keys: ``"rro"`` [m] (enters ``e = rro - yd``), ``"rv"`` [m] (head motion of the benchmark's
    rotational vibration through the VCM, open loop), ``"fan"`` [m] (fan-induced vibration at
    the head), ``"d_head" = rv + fan`` [m], and ``"vib"`` [rad/s^2] (feed-forward vibration:
    :func:`~freqsep.library.drives.vibration.default_vibration` with ``seed``/``vib_rms`` when
    ``vib="default"``, the given array, or zeros for ``None``). All have
    ``(round(duration/Tsc)) // 20 + 1`` samples (55,441 for the benchmark's 1.1 s).
    """
    dist = bm.benchmark_disturbances(case, duration)
    n = dist.n
    if isinstance(vib, str):
        if vib != "default":
            raise bm.BenchmarkError(f"vib must be 'default', an array or None, got {vib!r}")
        kw = {} if vib_rms is None else {"rms": vib_rms}
        v = default_vibration(n, bm.FS, seed=seed, **kw)
    elif vib is None:
        v = np.zeros(n)
    else:
        v = np.asarray(vib, dtype=np.float64)
        if v.shape != (n,):
            raise bm.BenchmarkError(f"vib must have shape ({n},) for this duration, got {v.shape}")
    return {
        "rro": dist.rro,
        "rv": dist.rv_head,
        "fan": dist.fan,
        "d_head": dist.d_head,
        "vib": v,
    }


def benchmark_sources(case: int = 2, duration: float = bm.data.T_SIM, **kwargs) -> dict:
    """:func:`benchmark_sequences` as :class:`freqsep.blocks.ArraySource` blocks (same keys)."""
    from freqsep import blocks

    return {
        k: blocks.ArraySource(v, fs=bm.FS)
        for k, v in benchmark_sequences(case, duration, **kwargs).items()
    }


def benchmark_loop_graph(
    case: int = 2,
    *,
    duration: float = bm.data.T_SIM,
    disturbances: bool = True,
    vib: np.ndarray | str | None = "default",
    vib_rms: float | None = None,
    seed: int = 0,
    feedforward: str | None = "sources",
    vibration: VibrationModel | None = None,
):
    """Graph of the baseline loop of ``case`` (module docstring for blocks and names).

    ``disturbances=False`` replaces the benchmark disturbances and the vibration by
    streamable empty :class:`~freqsep.blocks.ArraySource` blocks (``rro``, ``d_head``, ``vib``),
    which ``sim.run(n, inputs={...})`` can fill.
    """
    from freqsep import blocks, graphs

    if feedforward not in ("sources", "open", None):
        raise bm.BenchmarkError(
            f"feedforward must be 'sources', 'open' or None, got {feedforward!r}"
        )
    loop = bm.benchmark_loop(case, vibration)
    vm = loop.vibration
    fs = bm.FS
    g = graphs.Graph(fs=fs, name=f"atsumi-loop-case{loop.case}")

    if disturbances:
        seqs = benchmark_sequences(case, duration, vib=vib, vib_rms=vib_rms, seed=seed)
        for k in ("rro", "d_head", "vib"):
            g.add(k, blocks.ArraySource(seqs[k], fs=fs))
    else:
        for k in ("rro", "d_head", "vib"):
            g.add(k, blocks.ArraySource(None, fs=fs))

    def ss(model):
        return blocks.StateSpace(model.A, model.B, model.C, model.D, fs=fs)

    g.add("Cd_vcm", ss(loop.Cd_vcm))
    g.add("Cd_pzt", ss(loop.Cd_pzt))
    Pv = loop.Pd_vcm
    b_df = bm.lifted_input_disturbance(loop.case).reshape(-1, 1)
    g.add("Pd_vcm", blocks.StateSpace(Pv.A, np.hstack([Pv.B, b_df]), Pv.C, np.zeros((1, 2)), fs=fs))
    g.add("df_mux", blocks.Mux((1, 1), fs=fs))
    g.add("Pd_pzt", ss(loop.Pd_pzt))
    g.add("vib_delay", blocks.Delay(vm.delay_samples, fs=fs))
    g.add("k_t", blocks.Gain(vm.torque_gain(bm.data.KP_VCM), fs=fs))
    g.add("G_s", ss(vm.structural_path().c2d(fs)))
    g.add("S_D", ss(vm.accelerometer(fs)))
    g.add("head", blocks.Sum("++++", fs=fs))
    g.add("pes", blocks.Sum("+-", fs=fs))

    # vibration paths
    g.connect("vib", "vib_delay")
    g.connect("vib_delay", "k_t")
    g.connect("k_t", "df_mux.in1")
    g.connect("vib_delay", "G_s")
    g.connect("vib", "S_D")
    # feedback loop
    g.connect("rro", "pes.in0")
    g.connect("head", "pes.in1")
    g.connect("pes", "Cd_vcm")
    g.connect("pes", "Cd_pzt")
    if feedforward is None:
        g.connect("Cd_vcm", "df_mux.in0")
        g.connect("Cd_pzt", "Pd_pzt")
        u_vcm, u_ma = "Cd_vcm", "Cd_pzt"
    else:
        g.add("u_vcm", blocks.Sum("++", fs=fs))
        g.add("u_ma", blocks.Sum("++", fs=fs))
        g.connect("Cd_vcm", "u_vcm.in0")
        g.connect("Cd_pzt", "u_ma.in0")
        g.connect("u_vcm", "df_mux.in0")
        g.connect("u_ma", "Pd_pzt")
        u_vcm, u_ma = "u_vcm", "u_ma"
        if feedforward == "sources":
            zeros = np.zeros(seqs["rro"].size) if disturbances else None
            g.add("ff_vcm", blocks.ArraySource(zeros, fs=fs))
            g.add("ff_ma", blocks.ArraySource(zeros, fs=fs))
            g.connect("ff_vcm", "u_vcm.in1")
            g.connect("ff_ma", "u_ma.in1")
    g.connect("df_mux", "Pd_vcm")
    g.connect("Pd_vcm", "head.in0")
    g.connect("Pd_pzt", "head.in1")
    g.connect("G_s", "head.in2")
    g.connect("d_head", "head.in3")
    # probes
    for name, src in (
        ("probe:pes", "pes"),
        ("probe:yd", "head"),
        ("probe:acc", "S_D"),
        ("probe:u:vcm", u_vcm),
        ("probe:u:ma", u_ma),
    ):
        g.add(name, blocks.Probe())
        g.connect(src, name)
    return g
