"""The filtered reference never filters through an unstable identified model."""

from __future__ import annotations

import numpy as np
from scipy import signal

from freqsep import blocks
from freqsep.blocks.feedforward import schur_stable
from freqsep.testing import run_block


def test_schur_test_agrees_with_numpy_roots():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        n = int(rng.integers(1, 8))
        th = rng.standard_normal(n) * rng.uniform(0.1, 1.5)
        radius = rng.uniform(0.5, 1.0)
        roots = np.roots(np.concatenate([[1.0], -th]))
        assert schur_stable(th, n, radius, np.zeros(n + 1)) == bool(np.all(abs(roots) < radius))
    assert not schur_stable(np.array([np.nan, 0.0]), 2, 0.999, np.zeros(3))


def test_an_unstable_model_is_rejected_and_the_last_stable_one_kept():
    n_a, n_b, n_m = 2, 2, 1
    stable = np.array([1.2, -0.5, 0.3, 0.1, 0.0])  # A = 1 - 1.2 z^-1 + 0.5 z^-2: |p| = 0.71
    unstable = np.array([0.0, 1.02**2, 0.3, 0.1, 0.0])  # poles at +-1.02: outside
    n = 600
    theta = np.tile(stable, (n, 1))
    theta[200:] = unstable
    a = np.random.default_rng(1).standard_normal(n)
    out = run_block(blocks.FilteredReference(n_a, n_b, n_m), {"a": a, "theta": theta}, n)["x"]
    # x = R_hat a with R_hat = B/A of the stable model throughout (B = 0.3 z^-1 + 0.1 z^-2)
    ref = signal.lfilter([0.0, 0.3, 0.1], [1.0, -1.2, 0.5], a)
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)
    # the same model, unstable from the start: nothing stable yet, x = 0 (theta = 0 model)
    theta[:] = unstable
    out = run_block(blocks.FilteredReference(n_a, n_b, n_m), {"a": a, "theta": theta}, n)["x"]
    assert np.all(out == 0.0)


def test_without_the_check_the_same_input_diverges():
    """The reference case: filtering through the unstable model grows without bound."""
    a = np.random.default_rng(1).standard_normal(600)
    x = signal.lfilter([0.0, 0.3, 0.1], [1.0, 0.0, -(1.02**2)], a)
    assert np.max(np.abs(x[-50:])) > 1e4 * np.max(np.abs(x[:50]))


def test_b_only_filters_through_the_numerator_alone_whatever_the_poles():
    n_a, n_b, n_m = 2, 2, 1
    stable = np.array([1.2, -0.5, 0.3, 0.1, 0.0])
    unstable = np.array([0.0, 1.02**2, -0.4, 0.2, 0.7])
    n = 600
    theta = np.tile(stable, (n, 1))
    theta[300:] = unstable
    a = np.random.default_rng(2).standard_normal(n)
    blk = blocks.FilteredReference(n_a, n_b, n_m, b_only=True)
    out = run_block(blk, {"a": a, "theta": theta}, n)["x"]
    # x(k) = thB_1(k-1) a(k-1) + thB_2(k-1) a(k-2): theta enters a priori, B terms only
    ref = np.zeros(n)
    for k in range(n):
        for j, lag in enumerate((1, 2)):
            if k - lag >= 0:
                ref[k] += theta[k, n_a + j] * a[k - lag]
    np.testing.assert_allclose(out, ref, rtol=1e-13, atol=1e-13)
    assert np.all(np.isfinite(out))


def test_b_only_is_a_variant_by_name():
    from freqsep.application.builder import variant
    from freqsep.application.config import default_config

    spec = default_config({"regions.blocks.reference": "b_only"}).spec
    assert isinstance(spec.blocks["reference"], variant)
    assert spec.blocks["reference"].kind == "b_only"
