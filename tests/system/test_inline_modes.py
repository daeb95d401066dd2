"""Inlined and called kernels give the same run, bit for bit (graphs.compiler.compile_plan).

The built-in FREQ_SEPA run in two regions, one per actuator (every block family of the product
graph: bank, identifiers, filtered references, supervised FxRLS controllers, the tracking
scheduler, automatic excitation per actuator; half the built-in run's blocks, so half its
inlined compile), is run once with ``inline=True`` and once with ``inline=False``, into the
second region's control, so every block has identified, controlled or excited.
"""

from __future__ import annotations

import numpy as np

import freqsep
from freqsep.application.config import default_config
from freqsep.graphs import compiler

SAMPLES = 800_000
TWO_REGIONS = {"regions.count": 2, "regions.actuator": ["vcm", "ma"], "samples": SAMPLES}


def _run(monkeypatch, inline: str):
    monkeypatch.setenv(compiler.INLINE_ENV, inline)
    assert compiler.default_inline() is (inline == "1")
    res = freqsep.run(default_config(TWO_REGIONS), save_signals=True)
    return res, {k: np.array(res.signals[k]) for k in ("e", "u_vcm", "u_ma")}


def test_inlined_and_called_kernels_give_the_same_run(monkeypatch):
    res_in, sig_in = _run(monkeypatch, "1")
    res_call, sig_call = _run(monkeypatch, "0")
    for key, val in sig_in.items():
        assert np.any(val != 0.0), key  # the run did control and excite
        np.testing.assert_array_equal(val, sig_call[key], err_msg=key)
    a, b = res_in.metrics, res_call.metrics
    assert a["attenuation_db"] == b["attenuation_db"]
    assert a["schedule"] == b["schedule"]
    assert a["schedule"]["events"][1][0] > 0  # the second region identified and controlled
