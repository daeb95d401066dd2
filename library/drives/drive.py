"""The :class:`Drive`: the paper's single-rate model of a disk drive for feed-forward control.

PES and accelerometer (Pan, Chen, Wang, Horowitz):

    e = P vib + sum_x R_x u_x + n,     a = S_D vib,

with ``P`` the path from the vibration to the PES, ``S_D`` from the vibration to the accelerometer
and ``R_x`` the closed-loop path from actuator ``x``'s feed-forward injection point to the PES
(the baseline feedback loop is inside ``R_x`` and ``P``). ``n`` collects what the accelerometer
does not see.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np

from freqsep.library import lti

__all__ = ["Drive", "DriveError"]


class DriveError(ValueError):
    """A drive was built or queried with a wrong key, actuator or sample rate."""


@dataclass(frozen=True, eq=False)
class Drive:
    """``fs`` [Hz], ``actuators`` (e.g. ``("vcm", "ma")``) and ``paths``.

    ``paths`` maps ``"P"``, ``"S_D"`` and ``"R:<actuator>"`` for every actuator to discrete LTI
    models (:mod:`freqsep.library.lti`) at ``fs``. ``loop`` holds the full baseline loop when the
    drive knows it (the benchmark drive); it is ``None`` for measured models (``from_mat``).
    """

    fs: float
    actuators: tuple[str, ...]
    paths: Mapping[str, lti.DiscreteLTI]
    name: str = "drive"
    loop: Any = None
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        acts = tuple(str(a) for a in self.actuators)
        if not acts or len(set(acts)) != len(acts):
            raise DriveError(f"actuators must be distinct names, got {self.actuators!r}")
        required = ("P", "S_D") + tuple(f"R:{a}" for a in acts)
        converted = {}
        for key, model in dict(self.paths).items():
            converted[key] = lti.as_model(model, fs=self.fs)
        missing = [k for k in required if k not in converted]
        if missing:
            raise DriveError(f"paths is missing {missing}; a drive needs keys {list(required)}")
        object.__setattr__(self, "actuators", acts)
        object.__setattr__(self, "fs", float(self.fs))
        object.__setattr__(self, "paths", MappingProxyType(converted))
        object.__setattr__(self, "info", MappingProxyType(dict(self.info)))

    def __repr__(self) -> str:
        return f"Drive({self.name!r}, fs={self.fs:g}, actuators={self.actuators})"

    def path(self, key: str) -> lti.DiscreteLTI:
        """The model of ``key`` (``"P"``, ``"S_D"`` or ``"R:<actuator>"``)."""
        try:
            return self.paths[key]
        except KeyError:
            raise DriveError(f"unknown path {key!r}; this drive has {sorted(self.paths)}") from None

    @property
    def P(self) -> lti.DiscreteLTI:
        """Vibration -> PES."""
        return self.paths["P"]

    @property
    def S_D(self) -> lti.DiscreteLTI:
        """Vibration -> accelerometer."""
        return self.paths["S_D"]

    def R(self, actuator: str) -> lti.DiscreteLTI:
        """Feed-forward injection point of ``actuator`` -> PES (closed loop)."""
        if actuator not in self.actuators:
            raise DriveError(f"unknown actuator {actuator!r}; this drive has {self.actuators}")
        return self.paths[f"R:{actuator}"]

    def freqresp(self, key: str, f_hz: Any) -> np.ndarray:
        """Frequency response of path ``key`` at ``f_hz`` [Hz]."""
        return self.path(key).freqresp(f_hz)

    def blocks(self) -> dict[str, Any]:
        """Every path as a freqsep block, keyed like ``paths``."""
        return {k: m.to_block() for k, m in self.paths.items()}

    def pes(self, vib: Any, u: Mapping[str, Any] | None = None, n: Any = None) -> np.ndarray:
        """``e = P vib + sum_x R_x u_x + n`` from zero initial state (all at ``fs``)."""
        vib = np.asarray(vib, dtype=np.float64)
        e = np.asarray(self.P.simulate(vib), dtype=np.float64)
        for act, sig in (u or {}).items():
            sig = np.asarray(sig, dtype=np.float64)
            if sig.shape != vib.shape:
                raise DriveError(f"u[{act!r}] has shape {sig.shape}, vib has {vib.shape}")
            e = e + self.R(act).simulate(sig)
        if n is not None:
            e = e + np.asarray(n, dtype=np.float64)
        return e

    def accelerometer(self, vib: Any) -> np.ndarray:
        """``a = S_D vib`` from zero initial state."""
        return np.asarray(self.S_D.simulate(np.asarray(vib, dtype=np.float64)))
