r"""Mechanism parameters of the 3PPS PKM, in SI units.

:class:`Params` is frozen and validated on construction. :meth:`Params.paper`
is Table 1 of Zhu et al. 2023 read as ``docs/table1-reading.md``
explains (the extracted table is shifted by one row from the platform COM on); its
values are written once, in :data:`TABLE_1`:

======================================  ======================  =========
quantity                                attribute               unit
======================================  ======================  =========
gravity in base frame B, ``g``          ``gravity``             m/s^2
active slider masses ``m1..m3``         ``m_active``            kg
passive slider masses ``m4..m6``        ``m_passive``           kg
platform mass ``m7``                    ``m_platform``          kg
platform inertia at COM, axes of M      ``inertia_platform``    kg m^2
platform COM in frame M                 ``com_platform``        m
circumcircle radius ``r``               ``r``                   m
home distance ``H_BM``                  ``H``                   m
flexure stiffness ``k_s4..k_s6``        ``stiffness``           N/m
active stroke                           ``active_stroke``       m
passive flexure range                   ``passive_range``       m
======================================  ======================  =========

Gravity points along +z of the base frame (Sec. 3.2: the end-effector hangs
from a robot); it is a full vector so that any mounting can be modelled.

The TOML form (``pps3 params``) uses the keys of :data:`TOML_KEYS`, whose names
carry the unit. Every key is required; unknown keys are rejected.

Every value must lie in its range of :data:`RANGES` (gravity components up to 1e4 m/s^2, masses 1e-12..1e4 kg,
inertia entries up to 1e4 kg m^2 and principal moments from 1e-12 kg m^2, COM within 10 m, r and H
1e-3..10 m, stiffness 0..1e9 N/m, strokes within 10 m): the bounds within which every engine builds
the mechanism and gives finite results, so that the engines accept and refuse the same parameter sets.
"""

from __future__ import annotations

import dataclasses
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from closed_loop import shown
from pps3_pin.errors import ParameterError
from pps3_pin.mechanism.geometry import leg_directions  # noqa: F401  (re-exported: the legs belong to the geometry)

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


#: Table 1 of Zhu et al. 2023 (as read in ``docs/table1-reading.md``), attribute -> value in SI units:
#: the defaults of :class:`Params`.
TABLE_1: dict[str, Any] = {
    "gravity": [0.0, 0.0, 9.80665],  # m/s^2, along +z of B (Sec. 3.2: the end-effector hangs from a robot)
    "m_active": [1.26425865111] * 3,  # kg
    "m_passive": [0.14013865914] * 3,  # kg
    "m_platform": 2.06684394668,  # kg
    "inertia_platform": [  # kg m^2, at the COM, axes of frame M; products of inertia unchanged
        [7.003898473e-3, 0.701e-9, 3.111e-9],
        [0.701e-9, 7.004407761e-3, 0.439e-9],
        [3.111e-9, 0.439e-9, 3.256238466e-3],
    ],
    "com_platform": [0.0, 0.0, 64.81e-3],  # m, in frame M
    "r": 64e-3,  # m
    "H": 183.5e-3,  # m
    "stiffness": [10e3] * 3,  # N/m (10 N/mm)
    "active_stroke": [0.0, 25e-3],  # m
    "passive_range": [-5e-3, 5e-3],  # m
}


#: TOML key -> (low, high, unit): the accepted range of each value (each component of a vector). Within these
#: bounds the three engines (closed form, Pinocchio, MuJoCo) build the mechanism and give finite,
#: agreeing results (tested at the corners); outside them one of them fails (a radius of 1e-5 m makes
#: Pinocchio's closure rank test fail; 1e300 kg or N/m overflow to NaN or inf).
RANGES: dict[str, tuple[float, float, str]] = {
    "gravity_m_per_s2": (-1e4, 1e4, "m/s^2"),
    "active_slider_mass_kg": (1e-12, 1e4, "kg"),
    "passive_slider_mass_kg": (1e-12, 1e4, "kg"),
    "platform_mass_kg": (1e-12, 1e4, "kg"),
    "platform_inertia_kg_m2": (-1e4, 1e4, "kg m^2"),
    "platform_com_m": (-10.0, 10.0, "m"),
    "radius_m": (1e-3, 10.0, "m"),
    "home_height_m": (1e-3, 10.0, "m"),
    "flexure_stiffness_N_per_m": (0.0, 1e9, "N/m"),
    "active_stroke_m": (-10.0, 10.0, "m"),
    "passive_range_m": (-10.0, 10.0, "m"),
}
#: the smallest principal moment of the platform inertia, kg m^2
INERTIA_MIN_KG_M2 = 1e-12


def _paper(name: str):
    """A dataclass field defaulting to the array of ``TABLE_1[name]``."""
    return field(default_factory=lambda: np.array(TABLE_1[name], dtype=float))


def _frozen_array(value: Any, shape: tuple[int, ...], key: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except OverflowError:  # a TOML integer too big for a float (hundreds of digits)
        raise ParameterError(f"parameter '{key}' holds a number too large for a float (more than ~1.8e308)") from None
    except (TypeError, ValueError):
        raise ParameterError(f"parameter '{key}' must be numeric, got {shown(value)}") from None
    if arr.shape != shape:
        want = "a number" if shape == () else f"an array of shape {shape}"
        raise ParameterError(f"parameter '{key}' must be {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"parameter '{key}' must be finite, got {shown(value)}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class Params:
    """Parameters of the 3PPS mechanism (SI units). See the module docstring."""

    gravity: np.ndarray = _paper("gravity")
    m_active: np.ndarray = _paper("m_active")
    m_passive: np.ndarray = _paper("m_passive")
    m_platform: float = TABLE_1["m_platform"]
    inertia_platform: np.ndarray = _paper("inertia_platform")
    com_platform: np.ndarray = _paper("com_platform")
    r: float = TABLE_1["r"]
    H: float = TABLE_1["H"]
    stiffness: np.ndarray = _paper("stiffness")
    active_stroke: np.ndarray = _paper("active_stroke")
    passive_range: np.ndarray = _paper("passive_range")

    def __post_init__(self) -> None:
        for key, (name, shape, _) in TOML_KEYS.items():
            value = getattr(self, name)
            if isinstance(value, bool):
                raise ParameterError(f"parameter '{key}' must be numeric, got {shown(value)}")
            arr = _frozen_array(value, shape, key)
            object.__setattr__(self, name, float(arr) if shape == () else arr)
        self._validate()
        # computed once: Params keys the caches of the models, whose hot paths look it up per call
        object.__setattr__(self, "_hash", hash(repr(self)))

    # ------------------------------------------------------------------ checks
    def _validate(self) -> None:
        """Every value within :data:`RANGES`, then the shape rules (inertia, strokes); see the module docstring."""
        for key, (lo, hi, unit) in RANGES.items():
            value = getattr(self, TOML_KEYS[key][0])
            x = np.asarray(value)
            if not ((x >= lo) & (x <= hi)).all():
                raise ParameterError(f"parameter '{key}': each value must be in [{lo:g}, {hi:g}] {unit}, got "
                                     f"{x.tolist()} (the range within which the engines agree)")
        I = self.inertia_platform
        if not np.allclose(I, I.T, rtol=0.0, atol=1e-12 * np.abs(I).max()):  # relative to the largest entry
            raise ParameterError("parameter 'platform_inertia_kg_m2' must be symmetric")
        eig = np.linalg.eigvalsh(I)
        if eig[0] <= 0.0:
            raise ParameterError(
                f"parameter 'platform_inertia_kg_m2' must be positive definite, eigenvalues {eig.tolist()}"
            )
        if eig[0] < INERTIA_MIN_KG_M2:
            raise ParameterError(f"parameter 'platform_inertia_kg_m2': its principal moments must be at least "
                                 f"{INERTIA_MIN_KG_M2:g} kg m^2, eigenvalues {eig.tolist()}")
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
                raise ParameterError(f"parameter '{key}' must be numeric, got {shown(value)}")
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


def resolve(params: Params | None) -> Params:
    """``params``, or the paper's parameters (:meth:`Params.paper`) when it is None."""
    return Params.paper() if params is None else params
