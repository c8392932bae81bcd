r"""Mechanism parameters of the 3PPS PKM, in SI units.

:class:`Params` is frozen and validated on construction. :meth:`Params.paper`
is Table 1 of Zhu et al. 2023 read as ``docs/table1-reading.md``
explains (the extracted table is shifted by one row from the platform COM on):

======================================  ===========================  =========
quantity                                value                        unit
======================================  ===========================  =========
gravity in base frame B, ``g``          (0, 0, +9.80665)             m/s^2
active slider masses ``m1..m3``         1.26425865111                kg
passive slider masses ``m4..m6``        0.14013865914                kg
platform mass ``m7``                    2.06684394668                kg
platform inertia at COM, axes of M      diag 7.0039e-3, 7.0044e-3,   kg m^2
                                        3.2562e-3; products 1e-9
platform COM in frame M                 (0, 0, 0.06481)              m
circumcircle radius ``r``               0.064                        m
home distance ``H_BM``                  0.1835                       m
flexure stiffness ``k_s4..k_s6``        10000                        N/m
active stroke                           0 .. 0.025                   m
passive flexure range                   -0.005 .. +0.005             m
======================================  ===========================  =========

Gravity points along +z of the base frame (Sec. 3.2: the end-effector hangs
from a robot); it is a full vector so that any mounting can be modelled.

The TOML form (``pps3 params``) uses the keys of :data:`TOML_KEYS`, whose names
carry the unit. Every key is required; unknown keys are rejected.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ParameterError

#: TOML key -> (attribute name, shape, description). Shapes: () scalar, (n,) vector.
TOML_KEYS: dict[str, tuple[str, tuple[int, ...], str]] = {
    "gravity_m_per_s2": ("gravity", (3,), "gravity acceleration vector in base frame B"),
    "active_slider_mass_kg": ("m_active", (3,), "masses m1..m3 of the active sliders"),
    "passive_slider_mass_kg": ("m_passive", (3,), "masses m4..m6 of the passive (flexure) sliders"),
    "platform_mass_kg": ("m_platform", (), "mass m7 of the moving platform"),
    "platform_inertia_kg_m2": ("inertia_platform", (3, 3), "platform inertia at its COM, axes of frame M (Eq. 19)"),
    "platform_com_m": ("com_platform", (3,), "platform COM in frame M"),
    "radius_m": ("r", (), "circumcircle radius r of the sphere centres"),
    "home_height_m": ("H", (), "home distance H_BM between frames B and M"),
    "flexure_stiffness_N_per_m": ("stiffness", (3,), "driving-direction stiffness k_s4..k_s6 of the flexures"),
    "active_stroke_m": ("active_stroke", (2,), "active joint stroke [min, max]"),
    "passive_range_m": ("passive_range", (2,), "passive flexure range [min, max]"),
}


def _frozen_array(value: Any, shape: tuple[int, ...], key: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except OverflowError:  # a TOML integer too big for a float (hundreds of digits)
        raise ParameterError(f"parameter '{key}' holds a number too large for a float (more than ~1.8e308)") from None
    except (TypeError, ValueError):
        raise ParameterError(f"parameter '{key}' must be numeric, got {value!r}") from None
    if arr.shape != shape:
        want = "a number" if shape == () else f"an array of shape {shape}"
        raise ParameterError(f"parameter '{key}' must be {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"parameter '{key}' must be finite, got {value!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Params:
    """Parameters of the 3PPS mechanism (SI units). See the module docstring."""

    gravity: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 9.80665]))
    m_active: np.ndarray = field(default_factory=lambda: np.full(3, 1.26425865111))
    m_passive: np.ndarray = field(default_factory=lambda: np.full(3, 0.14013865914))
    m_platform: float = 2.06684394668
    inertia_platform: np.ndarray = field(
        default_factory=lambda: np.array(
            [
                [7.003898473e-3, 0.701e-9, 3.111e-9],
                [0.701e-9, 7.004407761e-3, 0.439e-9],
                [3.111e-9, 0.439e-9, 3.256238466e-3],
            ]
        )
    )
    com_platform: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 64.81e-3]))
    r: float = 64e-3
    H: float = 183.5e-3
    stiffness: np.ndarray = field(default_factory=lambda: np.full(3, 10e3))
    active_stroke: np.ndarray = field(default_factory=lambda: np.array([0.0, 25e-3]))
    passive_range: np.ndarray = field(default_factory=lambda: np.array([-5e-3, 5e-3]))

    def __post_init__(self) -> None:
        for key, (name, shape, _) in TOML_KEYS.items():
            value = getattr(self, name)
            if isinstance(value, bool):
                raise ParameterError(f"parameter '{key}' must be numeric, got {value!r}")
            arr = _frozen_array(value, shape, key)
            object.__setattr__(self, name, float(arr) if shape == () else arr)
        self._validate()
        # computed once: Params keys the caches of the models, whose hot paths look it up per call
        object.__setattr__(self, "_hash", hash(repr(self)))

    # ------------------------------------------------------------------ checks
    def _validate(self) -> None:
        def positive(key: str, values: Any) -> None:
            if np.any(np.asarray(values) <= 0.0):
                raise ParameterError(f"parameter '{key}' must be positive, got {np.asarray(values).tolist()}")

        positive("active_slider_mass_kg", self.m_active)
        positive("passive_slider_mass_kg", self.m_passive)
        positive("platform_mass_kg", self.m_platform)
        positive("radius_m", self.r)
        positive("home_height_m", self.H)
        if np.any(self.stiffness < 0.0):
            raise ParameterError(
                f"parameter 'flexure_stiffness_N_per_m' must be >= 0, got {self.stiffness.tolist()}"
            )
        I = self.inertia_platform
        if not np.allclose(I, I.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(I).max())):
            raise ParameterError("parameter 'platform_inertia_kg_m2' must be symmetric")
        eig = np.linalg.eigvalsh(I)
        if eig[0] <= 0.0:
            raise ParameterError(
                f"parameter 'platform_inertia_kg_m2' must be positive definite, eigenvalues {eig.tolist()}"
            )
        if eig[0] + eig[1] < eig[2] * (1.0 - 1e-12):
            raise ParameterError(
                "parameter 'platform_inertia_kg_m2' violates the triangle inequality of principal moments"
            )
        for key, name in (("active_stroke_m", "active_stroke"), ("passive_range_m", "passive_range")):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ParameterError(f"parameter '{key}' must be [min, max] with min < max, got [{lo}, {hi}]")
        lo, hi = self.passive_range
        if not lo <= 0.0 <= hi:
            raise ParameterError(f"parameter 'passive_range_m' must contain 0 (the flexure rest), got [{lo}, {hi}]")

    # ------------------------------------------------------------ constructors
    @classmethod
    def paper(cls) -> "Params":
        """Table 1 of Zhu et al. 2023 (as read in ``docs/table1-reading.md``)."""
        return cls()

    def replace(self, **changes: Any) -> "Params":
        """A copy with some attributes changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def with_stiffness(self, k: float | np.ndarray) -> "Params":
        """A copy whose three flexure stiffnesses are ``k`` (N/m, scalar or 3 values)."""
        return self.replace(stiffness=np.broadcast_to(np.asarray(k, dtype=float), (3,)).copy())

    @property
    def total_mass(self) -> float:
        """Total moving mass, kg."""
        return float(self.m_active.sum() + self.m_passive.sum() + self.m_platform)

    # ------------------------------------------------------------------- TOML
    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for key, (name, _, _) in TOML_KEYS.items():
            value = getattr(self, name)
            out[key] = value.tolist() if isinstance(value, np.ndarray) else float(value)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Params":
        unknown = sorted(set(data) - set(TOML_KEYS))
        if unknown:
            raise ParameterError(f"unknown parameter '{unknown[0]}' (known: {', '.join(TOML_KEYS)})")
        missing = [k for k in TOML_KEYS if k not in data]
        if missing:
            raise ParameterError(f"missing parameter '{missing[0]}'")
        for key, value in data.items():
            if isinstance(value, (str, bool, dict)) or (
                isinstance(value, list) and any(isinstance(v, (str, bool, dict)) for v in _flatten(value))
            ):
                raise ParameterError(f"parameter '{key}' must be numeric, got {value!r}")
        return cls(**{TOML_KEYS[k][0]: v for k, v in data.items()})

    def to_toml(self) -> str:
        """TOML text, one commented ``key = value`` line per parameter; floats round-trip exactly."""
        lines = ["# pps3-pin mechanism parameters, SI units (key names carry the unit)."]
        for key, value in self.to_dict().items():
            lines.append(f"# {TOML_KEYS[key][2]}")
            lines.append(f"{key} = {_toml_value(value)}")
        return "\n".join(lines) + "\n"

    @classmethod
    def from_toml(cls, path: str | Path) -> "Params":
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ParameterError(f"cannot read parameter file '{path}': {exc.strerror or exc}") from None
        except UnicodeDecodeError:
            raise ParameterError(f"parameter file '{path}' is not UTF-8 text (a TOML file is expected)") from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ParameterError(f"parameter file '{path}' is not valid TOML: {exc}") from None
        try:
            return cls.from_dict(data)
        except ParameterError as exc:
            raise ParameterError(f"{path}: {exc}") from None

    def __repr__(self) -> str:
        body = ", ".join(f"{k}={v}" for k, v in self.to_dict().items())
        return f"Params({body})"

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Params):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return self._hash


def _toml_value(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value))


def _flatten(values: Any) -> list[Any]:
    if isinstance(values, list):
        return [x for v in values for x in _flatten(v)]
    return [values]


def leg_directions() -> np.ndarray:
    r"""Unit radial directions :math:`e_i` of the legs in frame B, shape (3, 3), row i is leg i.

    Exact values (no rounding residue): :math:`e_1=(0,1,0)`,
    :math:`e_2=(-\sqrt3/2,-1/2,0)`, :math:`e_3=(\sqrt3/2,-1/2,0)`.
    """
    s = math.sqrt(3.0) / 2.0
    return np.array([[0.0, 1.0, 0.0], [-s, -0.5, 0.0], [s, -0.5, 0.0]])
