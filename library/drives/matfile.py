"""The paper's measured drive models from the authors' ``Model.mat``.

``Model.mat`` (MATLAB 5 MAT-file of the paper's authors) holds four discrete-time transfer
functions at ``Ts = 1/41,760 s``, as MATLAB ``tf`` and ``idtf`` objects:

=============  =========  ===================================================================
variable       path        meaning (paper)
=============  =========  ===================================================================
``TF_vib2pes``  ``P``      shaker vibration -> PES (``idtf``, order 125)
``TF_vib2acc``  ``S_D``    shaker vibration -> accelerometer (``idtf``, order 100)
``VCM``         ``R:vcm``  VCM feed-forward input -> PES, closed loop (``tf``, order 50, b0 = 0)
``MA``          ``R:ma``   micro-actuator feed-forward input -> PES, closed loop (``tf``, 17)
=============  =========  ===================================================================

The file is read with the PyPI package ``mat-io`` (``from matio import load_from_mat``), which
decodes MATLAB's opaque (MCOS) objects into :class:`matio.utils.matclass.MatlabOpaque` with a
``properties`` dict:

* ``tf``: ``properties["Data_"]`` is an ``ltipack.tfdata`` object whose properties ``num`` and
  ``den`` are 1 x 1 cell arrays of coefficient rows, ``Ts`` the sample time and ``Delay`` a
  struct with ``Input``, ``Output``, ``IO`` (samples);
* ``idtf``: ``properties["Data_"]`` is an ``idpack.tfdata`` whose ``Structure`` (``pmodel.tf``)
  holds ``Numerator.Value_``, ``Denominator.Value_`` and ``IODelay.Value_``; ``Ts`` and ``Delay``
  (``Input``, ``Output``) as for ``tf``.

Coefficient rows are equal-length (MATLAB pads them), so descending powers of ``z`` and ascending
powers of ``z^-1`` coincide; a shorter numerator is aligned according to the object's
``Variable_`` (``z``/``q``: descending in ``z``; ``z^-1``/``q^-1``: ascending in ``z^-1``).
Delays are added as leading zero numerator coefficients. Nothing of the file is stored in
freqsep: the path is given by the user.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from freqsep.library import lti
from freqsep.library.drives.drive import Drive

__all__ = ["MatFileError", "DEFAULT_VARIABLES", "read_tf", "from_mat"]

DEFAULT_VARIABLES = {
    "P": "TF_vib2pes",
    "S_D": "TF_vib2acc",
    "R:vcm": "VCM",
    "R:ma": "MA",
}
"""Drive path -> ``Model.mat`` variable (the paper's R_V = ``VCM``, R_M = ``MA``)."""


class MatFileError(ValueError):
    """A MAT-file lacks a variable or holds something that is not a discrete SISO tf/idtf."""


def _scalar(x: Any) -> float:
    a = np.asarray(x, dtype=np.float64).ravel()
    if a.size == 0:
        return 0.0
    if a.size != 1:
        raise ValueError(f"expected a scalar, got shape {np.shape(x)}")
    return float(a[0])


def _row(x: Any) -> np.ndarray:
    a = np.asarray(x)
    while a.dtype == object:
        if a.size != 1:
            raise ValueError("only SISO models (1 x 1 cell arrays) are supported")
        a = np.asarray(a.ravel()[0])
    return np.asarray(a, dtype=np.float64).ravel()


def _struct_field(s: Any, name: str) -> float:
    if (
        s is None
        or np.size(s) == 0
        or name not in (getattr(np.asarray(s).dtype, "names", None) or ())
    ):
        return 0.0
    return _scalar(np.asarray(s).ravel()[0][name])


def _variable(props: Mapping[str, Any]) -> str:
    v = props.get("Variable_")
    if v is None or np.size(v) == 0:
        return "z"
    return str(np.asarray(v).ravel()[0])


def _tf_parts(obj: Any, where: str) -> tuple[np.ndarray, np.ndarray, float, int, str]:
    classname = getattr(obj, "classname", None)
    props = getattr(obj, "properties", None)
    if classname not in ("tf", "idtf") or not isinstance(props, Mapping):
        raise MatFileError(f"{where} is a {classname or type(obj).__name__}, not a MATLAB tf/idtf")
    data = props.get("Data_")
    dprops = getattr(data, "properties", None)
    if not isinstance(dprops, Mapping):
        raise MatFileError(f"{where}: no decodable Data_ in the {classname} object")
    size = np.asarray(props.get("IOSize_", [[1, 1]])).ravel()
    if size.size == 2 and tuple(size.astype(int)) != (1, 1):
        raise MatFileError(f"{where}: only SISO models are supported, IOSize is {tuple(size)}")
    try:
        if classname == "tf":
            num, den = _row(dprops["num"]), _row(dprops["den"])
            delay_s = dprops.get("Delay")
            delay = sum(_struct_field(delay_s, k) for k in ("Input", "Output", "IO"))
        else:
            st = dprops["Structure"].properties
            num = _row(st["Numerator"].properties["Value_"])
            den = _row(st["Denominator"].properties["Value_"])
            delay = _scalar(st["IODelay"].properties["Value_"])
            delay_s = dprops.get("Delay")
            delay += sum(_struct_field(delay_s, k) for k in ("Input", "Output"))
        ts = _scalar(dprops["Ts"])
    except (KeyError, AttributeError, TypeError, ValueError) as exc:
        raise MatFileError(f"{where}: unexpected {classname} layout ({exc})") from None
    if ts <= 0.0:
        raise MatFileError(f"{where}: continuous-time model (Ts = {ts}); need a discrete model")
    if delay != int(delay) or delay < 0:
        raise MatFileError(f"{where}: delay of {delay} samples is not a whole number")
    return num, den, ts, int(delay), _variable(props)


def _align(num: np.ndarray, den: np.ndarray, variable: str) -> tuple[np.ndarray, np.ndarray]:
    n = max(num.size, den.size)
    if variable in ("z^-1", "q^-1"):
        pad = lambda c: np.concatenate([c, np.zeros(n - c.size)])  # noqa: E731
    else:
        pad = lambda c: np.concatenate([np.zeros(n - c.size), c])  # noqa: E731
    return pad(num), pad(den)


def _load(path: Path, names: list[str]) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"from_mat: MAT-file not found: {path}")
    with warnings.catch_warnings():
        # mat-io warns on import (pandas options) and on Model.mat's plot-options handle object,
        # which it does not decode and which is not needed
        warnings.simplefilter("ignore")
        from matio import load_from_mat

        try:
            return load_from_mat(str(path), variable_names=names)
        except Exception as exc:  # mat-io raises several types for unreadable files
            raise MatFileError(f"from_mat: cannot read {path} as a MAT-file ({exc})") from exc


def read_tf(path: str | Path, variable: str) -> lti.DiscreteTF:
    """One MATLAB ``tf``/``idtf`` variable of a MAT-file as a :class:`~.lti.DiscreteTF`."""
    path = Path(path)
    content = _load(path, [variable])
    if variable not in content:
        raise MatFileError(f"{path}: no variable {variable!r} (found: {sorted(content)})")
    num, den, ts, delay, var = _tf_parts(content[variable], f"{path}:{variable}")
    num, den = _align(num, den, var)
    num = np.concatenate([np.zeros(delay), num])
    return lti.DiscreteTF(num, den, 1.0 / ts)


def from_mat(path: str | Path, variables: Mapping[str, str] | None = None) -> Drive:
    """The paper's drive from ``Model.mat``: paths ``P``, ``S_D``, ``R:vcm``, ``R:ma``.

    ``variables`` overrides the path -> variable mapping (:data:`DEFAULT_VARIABLES`); its keys
    ``R:<name>`` define the actuators. All models must share one sample time.
    """
    path = Path(path)
    mapping = dict(DEFAULT_VARIABLES if variables is None else variables)
    content = _load(path, list(mapping.values()))
    missing = [v for v in mapping.values() if v not in content]
    if missing:
        raise MatFileError(
            f"{path}: missing variable(s) {missing}; found {sorted(content)}; "
            f"needed {sorted(mapping.values())}"
        )
    models: dict[str, lti.DiscreteTF] = {}
    ts_all: dict[str, float] = {}
    for key, var in mapping.items():
        num, den, ts, delay, v = _tf_parts(content[var], f"{path}:{var}")
        num, den = _align(num, den, v)
        ts_all[var] = ts
        models[key] = (np.concatenate([np.zeros(delay), num]), den)
    ts0 = next(iter(ts_all.values()))
    if any(abs(t - ts0) > 1e-12 * ts0 for t in ts_all.values()):
        raise MatFileError(f"{path}: the models have different sample times {ts_all}")
    fs = 1.0 / ts0
    paths = {k: lti.DiscreteTF(b, a, fs) for k, (b, a) in models.items()}
    actuators = tuple(k.split(":", 1)[1] for k in mapping if k.startswith("R:"))
    return Drive(
        fs=fs,
        actuators=actuators,
        paths=paths,
        name=f"mat:{path.name}",
        info={"source": str(path), "variables": dict(mapping)},
    )
