"""Shared fixtures for system tests: the authors' models, read from ../shared (never copied)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "aafc"
FS = 41_760.0


def shared_file(name: str) -> Path:
    path = SHARED / name
    if not path.exists():
        pytest.fail(
            f"missing {path}: these tests need the authors' files in ../shared/data/aafc "
            "beside the repository (present in CI)",
            pytrace=False,
        )
    return path


@pytest.fixture(scope="session")
def model_mat() -> Path:
    """Path of the authors' Model.mat (fails the test loudly when it is missing)."""
    return shared_file("Model.mat")


@pytest.fixture(scope="session")
def paper_models() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The paper's four models as (b, a) in ascending powers of z^-1 (lfilter convention)."""
    data = json.loads(shared_file("models_extracted.json").read_text())
    out = {}
    for key, m in data.items():
        num = np.atleast_1d(np.squeeze(np.asarray(m["num"], dtype=float)))
        den = np.atleast_1d(np.squeeze(np.asarray(m["den"], dtype=float)))
        out[key] = (np.concatenate([np.zeros(den.size - num.size), num]), den)
    return out
