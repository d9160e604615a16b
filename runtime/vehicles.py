"""Vehicle models at run time: a generated NumPy module plus one set of parameter values.

A generated module carries all that running a vehicle takes: its matrices and static axle loads,
the names of its DOFs, axles and parameters, the parameters' defaults and the ranges that values
given at run time must keep. The built-in models run on the modules committed in
``vbigen.generated``, without SymPy; a description file or dict is derived first
(:mod:`.derived_vehicles`).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, replace
from functools import cached_property, lru_cache
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np

from ..modelgen.builtin_models import (
    MOVING_FORCE_SUFFIX,
    builtin_names,
    builtin_text,
    module_name,
    text_digest,
)
from ..modelgen.definiteness import definiteness
from ..modelgen.errors import InputError, require_number

if TYPE_CHECKING:
    from ..modelgen.description import VehicleDescription


def _generated(function: str, doc: str) -> cached_property:
    """A cached attribute: the generated module's ``function`` at the model's parameters."""
    def evaluate(model):
        return getattr(model.module, function)(np.array(model.parameter_values))

    evaluate.__doc__ = doc
    return cached_property(evaluate)


@dataclass(frozen=True)
class VehicleModel:
    """A vehicle ready to run: matrices of eq 7 and static axle loads, in SI units."""

    module: ModuleType
    parameter_values: tuple[float, ...]
    #: the description a model that is not built in was derived from (None for a built-in)
    description: VehicleDescription | None = None

    def __post_init__(self):
        if self.dofs:
            for label, matrix in (("mass", self.mass_matrix), ("stiffness",
                                                                self.stiffness_matrix)):
                definite, lowest, _ = definiteness(matrix)
                if not definite:
                    raise InputError(f"{self.name}.params", self.parameters,
                                     f"values that keep the {label} matrix positive definite "
                                     f"(lowest eigenvalue {lowest:g})")
        loads = self.static_axle_loads_n
        if np.any(loads <= 0):
            axle = self.axles[int(np.argmin(loads))]
            raise InputError(f"{self.name}.params", self.parameters,
                             f"values that leave every axle a positive static load (axle "
                             f"{axle}: {loads.min():g} N)")

    @classmethod
    def at_defaults(cls, module: ModuleType,
                    description: VehicleDescription | None = None) -> VehicleModel:
        """A model at its description's parameter values (the module's DEFAULTS)."""
        return cls(module, tuple(module.DEFAULTS[n] for n in module.PARAMETERS), description)

    @classmethod
    def from_name(cls, name: str, params: dict | None = None) -> VehicleModel:
        """A built-in model (``paper-truck``, ``sprung-mass``, …), parameters overridden."""
        if name not in builtin_names():
            raise InputError("model", name, f"a built-in model {builtin_names()}")
        return load_vehicle(name, params)

    @classmethod
    def from_toml(cls, path: str | Path, params: dict | None = None) -> VehicleModel:
        """A vehicle description file, derived and cached (:mod:`.derived_vehicles`)."""
        if not str(path).endswith(".toml"):
            raise InputError("model", str(path), "the path of a .toml vehicle description")
        return load_vehicle(str(path), params)

    @classmethod
    def from_dict(cls, description: dict, params: dict | None = None) -> VehicleModel:
        """A vehicle description given as a dict (the shape of its TOML file)."""
        from . import derived_vehicles as derived

        parsed = derived.read_description(description)
        model = cls.at_defaults(derived.generated_module(parsed), parsed)
        return model.with_parameters(params or {})

    @property
    def name(self) -> str:
        return self.module.NAME

    @property
    def summary(self) -> str:
        return self.module.SUMMARY

    def without_inertia(self) -> VehicleModel:
        """The same vehicle with every moving mass (eqs 4–5) a moving force of the same weight
        (eq 3), parameters kept: the comparison that shows what the inertia adds."""
        if not np.any(self.rigid_mass > 0):
            return self
        if self.description is None:  # a built-in: its committed variant
            return VehicleModel(committed_module(self.name, MOVING_FORCE_SUFFIX),
                                self.parameter_values)
        from . import derived_vehicles as derived

        forces = self.description.as_moving_forces()
        return VehicleModel(derived.generated_module(forces), self.parameter_values, forces)

    @property
    def parameters(self) -> dict[str, float]:
        return dict(zip(self.module.PARAMETERS, self.parameter_values, strict=True))

    @property
    def dofs(self) -> tuple[str, ...]:
        return tuple(self.module.DOFS)

    @property
    def axles(self) -> tuple[str, ...]:
        return tuple(self.module.AXLES)

    def _evaluate(self, function: str) -> np.ndarray:
        return getattr(self.module, function)(np.array(self.parameter_values))

    mass_matrix = _generated("mass_matrix", "M of eq 7 (kg, kg·m, kg·m²)")
    damping_matrix = _generated("damping_matrix", "C of eq 7 on a rigid road (N·s/m)")
    stiffness_matrix = _generated("stiffness_matrix", "K of eq 7 on a rigid road (N/m)")
    suspension_damping = _generated("suspension_damping",
                                    "C_s: dashpots inside the vehicle (N·s/m)")
    suspension_stiffness = _generated("suspension_stiffness",
                                      "K_s: springs inside the vehicle (N/m)")
    wheel_map = _generated("wheel_map", "W: wheel displacements = W u")
    tyre_stiffness = _generated("tyre_stiffness", "Kt per axle (N/m)")
    tyre_damping = _generated("tyre_damping", "Ct per axle (N·s/m)")
    rigid_mass = _generated("rigid_mass", "mass a rigid-contact axle adds to the deck (kg)")
    static_axle_loads_n = _generated("static_axle_loads",
                                     "static axle loads P0, front to rear (N)")

    @property
    def rigid_contact(self) -> np.ndarray:
        """True for axles that follow the deck (moving force or moving mass)."""
        return np.array([kind == "rigid" for kind in self.module.AXLE_KINDS])

    @property
    def convective(self) -> np.ndarray:
        """True for rigid axles with the full convective acceleration (eq 5)."""
        return np.array([kind == "convective" for kind in self.module.AXLE_INERTIA])

    @property
    def total_weight_n(self) -> float:
        return float(self._evaluate("total_mass")) * self.parameters["g"]

    @cached_property
    def axle_offsets_m(self) -> np.ndarray:
        """Distance of each axle behind the front axle (m)."""
        x = self._evaluate("axle_positions")
        return x - x[0]

    @property
    def length_m(self) -> float:
        """Front axle to rear axle (m)."""
        return float(self.axle_offsets_m[-1])

    @cached_property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped natural frequencies on a rigid road, ascending (Hz)."""
        if not self.dofs:
            return np.zeros(0)
        # K φ = ω² M φ as the symmetric L⁻¹ K L⁻ᵀ, M = L Lᵀ (M is positive definite)
        lower = np.linalg.cholesky(self.mass_matrix)
        reduced = np.linalg.solve(lower, np.linalg.solve(lower, self.stiffness_matrix).T)
        return np.sqrt(np.linalg.eigvalsh(reduced)) / (2 * np.pi)

    def _check_bounds(self, values: dict, overrides: dict, field: str) -> None:
        """The description's ranges (mass > 0, damping ≥ 0, …) hold for the new values."""
        numbers = self.module.bounded_fields(np.array(list(values.values())))
        for (where, low, low_open, names), number in zip(self.module.BOUNDS, numbers,
                                                          strict=True):
            used = [n for n in names if n in overrides]
            if used and (number < low or (low_open and number == low)):
                raise InputError(f"{field}.{used[0]}", overrides[used[0]],
                                 f"a value that keeps {where} {'>' if low_open else '≥'} {low:g}"
                                 f" (it gives {number:g})")

    def with_parameters(self, overrides: dict, field: str = "params") -> VehicleModel:
        """The same model with some parameters changed by name (validated)."""
        if not overrides:
            return self
        values = self.parameters
        for key, value in overrides.items():
            if key not in values:
                raise InputError(f"{field}.{key}", value,
                                 f"a parameter of {self.name}: {sorted(values)}")
            values[key] = require_number(f"{field}.{key}", value,
                                         low=0 if key == "g" else None, low_open=key == "g")
        self._check_bounds(values, overrides, field)
        try:
            return replace(self, parameter_values=tuple(values.values()))
        except InputError as error:  # name the case key and the overrides that did it
            raise InputError(field, dict(overrides), error.valid) from error

def load_vehicle(model: str | Path, params: dict | None = None,
                 field: str = "model") -> VehicleModel:
    """A built-in model by name or a description file by path, with optional overrides."""
    if str(model) not in builtin_names() and not str(model).endswith(".toml"):
        raise InputError(field, str(model),
                         f"a built-in model {builtin_names()} or a path to a .toml description")
    key = str(model)
    if key.endswith(".toml"):
        if not Path(model).is_file():
            raise InputError(field, key, "an existing vehicle description file (.toml)")
        stat = Path(model).stat()  # a changed file is another model
        key = (str(Path(model).resolve()), stat.st_mtime_ns, stat.st_size)
    vehicle = _load(key)
    return vehicle.with_parameters(params, f"{field}.params") if params else vehicle



@lru_cache(maxsize=64)
def _load(model: str | tuple[str, int, int]) -> VehicleModel:
    """Vehicles are immutable, so a study's thousands of cases share one per model."""
    if isinstance(model, str):
        return VehicleModel.at_defaults(committed_module(model))
    from . import derived_vehicles as derived

    description = derived.read_description(model[0])
    return VehicleModel.at_defaults(derived.generated_module(description), description)


def committed_module(name: str, variant: str = "") -> ModuleType:
    """The committed module of a built-in model (or of its ``variant``, a name suffix such as
    MOVING_FORCE_SUFFIX), refused if its description changed since."""
    module = importlib.import_module(f"vbigen.generated.{module_name(name + variant)}")
    if module.DESCRIPTION_DIGEST != text_digest(builtin_text(name)):
        raise InputError(f"model {name}", module.__name__,
                         "a generated module that matches its description (regenerate it "
                         "with `vbigen generate`)")
    return module
