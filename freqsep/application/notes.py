"""``metrics.json`` as strict JSON: no NaN or Infinity, and a reason for every missing value.

:func:`strict_metrics` replaces each non-finite number of a run's metrics by ``None`` (JSON
``null``) and adds to the top-level ``notes`` list one line per replaced value saying why it
could not be computed, plus a line when the schedule did not finish within the run (a run
shorter than the schedule) or finished too late for its own evaluation window, and one per
region whose identification was poor (not adapted) and one per region whose cross-correlation
model was not significant (left out of a joint phase). It is
idempotent, and ``json.dumps(strict_metrics(m), allow_nan=False)`` always succeeds.
"""

from __future__ import annotations

import math
from typing import Any

NOTES_SCHEMA = (
    "list of sentences: why a value is null (could not be computed), and whether the schedule "
    "did not finish within the run"
)
"""The ``notes`` entry of the metrics schema."""


def _why(path: str, metrics: dict[str, Any]) -> str:
    """Why the value at ``path`` (``regions[1].controller_gain_error_db_max``) is not finite."""
    if path.startswith("regions["):
        i = int(path[len("regions[") : path.index("]")])
        key = path.rsplit(".", 1)[-1]
        region = metrics.get("regions", [{}] * (i + 1))[i]
        theta = region.get("theta_q") or []
        zero = bool(theta) and all(t == 0 for t in theta)
        events = (metrics.get("schedule") or {}).get("events") or []
        started = i < len(events) and events[i][0] >= 0
        poor = _poor(metrics, i)
        if key.startswith("controller_") and zero and poor:
            return f"W_{i} is still zero (region {i} was poorly identified, so not adapted)"
        if key.startswith("controller_") and zero:
            when = (
                "its controller phase never started within the run"
                if not started
                else "it has not adapted yet"
            )
            return f"W_{i} is still zero ({when}), so its error against W_{i}* is infinite"
        if key == "model_error_median":
            return f"R_hat_{i} has no finite response over the band (the identifier diverged?)"
    if path.startswith("pes_peak"):
        return "the evaluation window holds no samples"
    if path.startswith(("attenuation_db", "regions[")):
        return "the PES power with or without feed-forward is zero or not finite in the band"
    if path.startswith("fraction_of_structure_bound"):
        return "the structure bound is not positive"
    return "it could not be computed"


def _poor(metrics: dict[str, Any], i: int) -> bool:
    regions = (metrics.get("supervisor") or {}).get("regions") or []
    return i < len(regions) and bool(regions[i].get("poorly_identified"))


def _identification_notes(metrics: dict[str, Any]) -> list[str]:
    regions = (metrics.get("supervisor") or {}).get("regions") or []
    out = []
    for i, r in enumerate(regions):
        if r.get("poorly_identified"):
            err = r.get("model_error_online")
            out.append(
                f"Region {i} was poorly identified (in-band model error {err:.2f} against the "
                "cross-correlation model, above schedule.poor_model_error): its controller was "
                "not adapted. Raise its excitation (regions.excitation, or 'auto') or the model "
                "orders (regions.n_a, regions.n_b)."
            )
        if r.get("model_significant") is False:
            ratio = r.get("model_noise_ratio")
            out.append(
                f"Region {i}'s cross-correlation model G_{i} was not significant in its band "
                f"(noise ratio {ratio:.2f}, above the check's noise_max): the region's model "
                "could not be verified against it, and a joint phase leaves the region out. "
                "Raise the excitation of its actuator's regions (regions.excitation), or "
                "schedule.excitation_ratio_db with automatic levels."
            )
    return out


def _walk(value: Any, path: str, metrics: dict, notes: list[str]) -> Any:
    if isinstance(value, dict):
        return {
            k: _walk(v, f"{path}.{k}" if path else str(k), metrics, notes) for k, v in value.items()
        }
    if isinstance(value, (list, tuple)):
        return [_walk(v, f"{path}[{i}]", metrics, notes) for i, v in enumerate(value)]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if hasattr(value, "tolist"):  # NumPy arrays and scalars
        value = value.tolist()
        if isinstance(value, list):
            return _walk(value, path, metrics, notes)
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            notes.append(f"{path} is null: {_why(path, metrics)} (it was {value}).")
            return None
        return value
    return value


def _schedule_notes(metrics: dict[str, Any]) -> list[str]:
    sched = metrics.get("schedule") or {}
    done = sched.get("done_at")
    events = sched.get("events") or []
    n_reg = len(metrics.get("regions") or events)
    n = metrics.get("samples")
    start = sched.get("evaluated_from")
    out = []
    if done is not None and done < 0:
        open_ = [str(i) for i, ev in enumerate(events[:n_reg]) if ev[1] < 0]
        text = (
            f"The schedule did not finish: the run ({n:,} samples) is shorter than the schedule; "
            f"region(s) {', '.join(open_) or '-'} never froze."
        )
        if start is not None:
            text += (
                f" The evaluation window is the fallback [{start:,}, {n:,}), so the figures "
                "are those of controllers still adapting (or not started), not converged ones."
            )
        out.append(text)
    elif done is not None and start is not None and start != done:
        out.append(
            f"The schedule finished at sample {done:,}, too close to the end of the run for an "
            f"evaluation window of its own; evaluated over the fallback [{start:,}, {n:,})."
        )
    return out


def strict_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """A copy of ``metrics`` that is strict JSON, with ``notes`` explaining each ``null``."""
    notes = [str(x) for x in metrics.get("notes") or []]
    found: list[str] = []
    body = {k: v for k, v in metrics.items() if k != "notes"}
    out = _walk(body, "", metrics, found)
    for line in _schedule_notes(metrics) + _identification_notes(metrics) + found:
        if line not in notes:
            notes.append(line)
    out["notes"] = notes
    return out
