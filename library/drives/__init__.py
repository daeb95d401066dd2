"""Disk-drive models for feed-forward studies: the :class:`Drive` interface and its sources.

* :func:`benchmark` -- the IEEJ dual-stage HDD benchmark (T. Atsumi), nine cases, with the
  baseline loop reduced exactly to the servo rate, plus a vibration path and an accelerometer
  (:mod:`~freqsep.library.drives.vibration`); :func:`benchmark_loop_graph` is its full loop as a
  freqsep graph.
* :func:`from_mat` -- the paper's four measured models from the authors' ``Model.mat``.

Units of the benchmark drive: metres for head position and PES (``TRACK_PITCH`` = 5.2697e-8 m),
rad/s^2 for the vibration and the accelerometer.
"""

from freqsep.library.drives.atsumi import (
    CASES,
    FS,
    TRACK_PITCH,
    TS,
    BaselineResult,
    BenchmarkDisturbances,
    BenchmarkError,
    BenchmarkLoop,
    benchmark,
    benchmark_disturbances,
    benchmark_loop,
    benchmark_pes_noise,
    simulate_baseline,
    simulate_head_position,
)
from freqsep.library.drives.drive import Drive, DriveError
from freqsep.library.drives.loop import (
    benchmark_loop_graph,
    benchmark_sequences,
    benchmark_sources,
)
from freqsep.library.drives.matfile import MatFileError, from_mat, read_tf
from freqsep.library.drives.vibration import VibrationModel, default_vibration

__all__ = [
    "CASES",
    "FS",
    "TS",
    "TRACK_PITCH",
    "BaselineResult",
    "BenchmarkDisturbances",
    "BenchmarkError",
    "BenchmarkLoop",
    "Drive",
    "DriveError",
    "MatFileError",
    "VibrationModel",
    "benchmark",
    "benchmark_disturbances",
    "benchmark_loop",
    "benchmark_loop_graph",
    "benchmark_pes_noise",
    "benchmark_sequences",
    "benchmark_sources",
    "default_vibration",
    "from_mat",
    "read_tf",
    "simulate_baseline",
    "simulate_head_position",
]
