"""Road profiles r(x) under the wheels (DESIGN §5): elevation upward positive, in metres.

A profile enters the tyre force of eqs 15 and 34 through r(x_i) and, for a tyre damper, through
the rate dr/dt = v r'(x_i). Each profile gives both, vectorised over positions x (m).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
from dataclasses import dataclass

import numpy as np

from ..modelgen.errors import InputError, require_keys, require_number
from .bridge import span_bounds_m
from .limits import MAX_TABLE_POINTS, PLAUSIBLE


@dataclass(frozen=True)
class Smooth:
    """A perfectly smooth road, r = 0."""

    #: r = 0 and r' = 0 for every x below this (m): a vehicle there is not excited.
    level_until_m = math.inf
    #: r = 0 and r' = 0 for every x above this (m): the same for a vehicle travelling left.
    level_beyond_m = -math.inf

    def elevation_m(self, x_m) -> np.ndarray:
        return np.zeros_like(np.asarray(x_m, float))

    def slope(self, x_m) -> np.ndarray:
        return np.zeros_like(np.asarray(x_m, float))


def _extent_m(extent: str, span_m: float) -> tuple[float, float]:
    """The x (m) from and to which a profile of ``extent`` "bridge" (the deck, 0 ≤ x ≤ L, to
    rounding: ``on_span``) or "everywhere" lies."""
    return (-math.inf, math.inf) if extent == "everywhere" else span_bounds_m(span_m)


def _on(x: np.ndarray, extent: str, span_m: float) -> np.ndarray:
    """Where a profile of ``extent`` lies (``_extent_m``)."""
    low, high = _extent_m(extent, span_m)
    return (x >= low) & (x <= high)


@dataclass(frozen=True)
class Sine:
    """r = A sin(2πx/λ), phase zero at the left support (the paper: A = 0.01 m, λ = 5 m).

    extent "bridge" (the paper's deck imperfection, DESIGN §5): on 0 ≤ x ≤ L only, smooth
    elsewhere, so r steps at x = L unless L is a whole number of wavelengths; "everywhere": on
    the approach and beyond as well.
    """

    amplitude_m: float
    wavelength_m: float
    span_m: float
    extent: str = "bridge"

    def __post_init__(self):
        require_number("amplitude_m", self.amplitude_m, low=0.0)
        require_number("wavelength_m", self.wavelength_m, low=0.0, low_open=True)
        require_number("span_m", self.span_m, low=0.0, low_open=True)
        if self.extent not in ("bridge", "everywhere"):
            raise InputError("extent", self.extent, "'bridge' or 'everywhere'")

    @property
    def level_until_m(self) -> float:
        return 0.0 if self.extent == "bridge" else -math.inf

    @property
    def level_beyond_m(self) -> float:
        return self.span_m if self.extent == "bridge" else math.inf

    def _on(self, x: np.ndarray) -> np.ndarray:
        return _on(x, self.extent, self.span_m)

    @property
    def extent_m(self) -> tuple[float, float]:
        """The x (m) from and to which the sine lies (its ``extent``, to rounding)."""
        return _extent_m(self.extent, self.span_m)

    def elevation_m(self, x_m) -> np.ndarray:
        x = np.asarray(x_m, float)
        phase = 2 * np.pi * x / self.wavelength_m
        return np.where(self._on(x), self.amplitude_m * np.sin(phase), 0.0)

    def slope(self, x_m) -> np.ndarray:
        x = np.asarray(x_m, float)
        wavenumber = 2 * np.pi / self.wavelength_m
        return np.where(self._on(x), self.amplitude_m * wavenumber * np.cos(wavenumber * x), 0.0)


@dataclass(frozen=True)
class Ramp:
    """r = 0 before start, linear up to height at end, height beyond; slope on [start, end)."""

    start_m: float
    end_m: float
    height_m: float

    def __post_init__(self):
        require_number("start_m", self.start_m)
        require_number("end_m", self.end_m, low=self.start_m, low_open=True)
        require_number("height_m", self.height_m)

    @property
    def level_until_m(self) -> float:
        return self.start_m

    @property
    def level_beyond_m(self) -> float:
        return math.inf if self.height_m else -math.inf

    def elevation_m(self, x_m) -> np.ndarray:
        x = np.asarray(x_m, float)
        rise = np.clip((x - self.start_m) / (self.end_m - self.start_m), 0.0, 1.0)
        return self.height_m * rise

    def slope(self, x_m) -> np.ndarray:
        x = np.asarray(x_m, float)
        on_ramp = (x >= self.start_m) & (x < self.end_m)
        return np.where(on_ramp, self.height_m / (self.end_m - self.start_m), 0.0)


@dataclass(frozen=True)
class Step:
    """r = 0 before ``at``, height from ``at`` on: a jump.

    Its slope is zero everywhere (the jump's delta is left out): a tyre damper sees no impulse,
    only the tyre spring feels the step.
    """

    at_m: float
    height_m: float

    def __post_init__(self):
        require_number("at_m", self.at_m)
        require_number("height_m", self.height_m)

    @property
    def level_until_m(self) -> float:
        return self.at_m

    @property
    def level_beyond_m(self) -> float:
        return math.inf if self.height_m else -math.inf

    def elevation_m(self, x_m) -> np.ndarray:
        x = np.asarray(x_m, float)
        return np.where(x >= self.at_m, self.height_m, 0.0)

    def slope(self, x_m) -> np.ndarray:
        return np.zeros_like(np.asarray(x_m, float))


@dataclass(frozen=True)
class Table:
    """Measured points (x, r), linearly interpolated, constant beyond the first and last points.

    The slope is that of the segment to the right of x (of the last segment at the last point)
    inside the table, zero outside.
    """

    x_m: tuple[float, ...]
    r_m: tuple[float, ...]

    def __post_init__(self):
        x, r = _finite_sequence("x_m", self.x_m), _finite_sequence("r_m", self.r_m)
        if x.size < 2 or np.any(np.diff(x) <= 0):
            raise InputError("x_m", self.x_m, "at least 2 strictly increasing positions (m)")
        if r.size != x.size:
            raise InputError("r_m", self.r_m, f"{x.size} elevations (m), one for each x_m")
        object.__setattr__(self, "x_m", tuple(x.tolist()))
        object.__setattr__(self, "r_m", tuple(r.tolist()))

    @property
    def level_until_m(self) -> float:
        return self.x_m[0] if self.r_m[0] == 0 else -math.inf

    @property
    def level_beyond_m(self) -> float:
        return self.x_m[-1] if self.r_m[-1] == 0 else math.inf

    def elevation_m(self, x_m) -> np.ndarray:
        return np.interp(np.asarray(x_m, float), self.x_m, self.r_m)

    def slope(self, x_m) -> np.ndarray:
        x = np.asarray(x_m, float)
        points, elevations = np.asarray(self.x_m), np.asarray(self.r_m)
        segment_slopes = np.diff(elevations) / np.diff(points)
        segment = np.clip(np.searchsorted(points, x, side="right") - 1, 0, points.size - 2)
        inside = (x >= points[0]) & (x <= points[-1])
        return np.where(inside, segment_slopes[segment], 0.0)


ISO_8608_N0 = 0.1
"""The reference spatial frequency n0 of ISO 8608 (cycle/m)."""
ISO_8608_CLASSES = {letter: 16e-6 * 4 ** i for i, letter in enumerate("ABCDEFGH")}
"""G_d(n0) (m³) of each ISO 8608 class, its geometric mean: A 16e-6, each class four times the
previous one, H 262144e-6 (DESIGN §10.1)."""
ISO_8608_DEFAULTS = {"class": None, "gd_n0": None, "waviness": 2.0, "seed": 0, "n_min": 0.01,
                     "n_max": 10.0, "extent": "everywhere"}
"""The standard's waviness, seed 0, the band 0.01–10 cycle/m, the road and not only the deck;
one of ``class`` and ``gd_n0`` is required."""
BEYOND_DECK_M = 1000.0
"""The approach and the exit a period holds at least, each (m): a vehicle's suspension forgets
the road within a few of its damping times, well under a kilometre of driving."""
POINTS_PER_SHORTEST_WAVE = 16
"""Grid points per wavelength 1/n_max at least: linear interpolation scales the PSD at n by
sinc⁴(n Δx), at n_max by at most sinc⁴(1/16), a loss of about 0.11 dB."""
MAX_GRID_POINTS = 2 ** 22
"""Points of one ISO 8608 profile's grid (32 MiB of elevations)."""


@dataclass(frozen=True, kw_only=True)
class Iso8608:
    """A random road with the displacement PSD of ISO 8608 (DESIGN §10.1),

        G_d(n) = G_d(n0) (n/n0)^(−w),  one-sided,  n0 = 0.1 cycle/m,  n_min ≤ n ≤ n_max,

    G_d(n0) the class's geometric mean (``road_class`` A–H) or ``gd_n0_m3``, w the waviness.
    r(x) = Σ_k √(2 G_d(n_k) Δn) cos(2π n_k x + φ_k) over the lines n_k = k/P of the band,
    Δn = 1/P, φ_k uniform on [0, 2π), the k-th draw of PCG64(seed): the profile repeats with
    period P (``period_m``). It is tabulated on a grid of spacing Δx ≤ 1/(16 n_max) by an inverse
    FFT and interpolated linearly; r′ is the slope of the interpolant.

    extent "everywhere" (default): the road before, on and after the deck, so that a vehicle
    arrives already shaken by it; "bridge": on 0 ≤ x ≤ L only, less r(0) so that the deck starts
    level with the smooth approach (it steps at x = L).
    """

    span_m: float
    road_class: str | None = None
    gd_n0_m3: float | None = None
    waviness: float = 2.0
    seed: int = 0
    n_min_cycles_m: float = 0.01
    n_max_cycles_m: float = 10.0
    extent: str = "everywhere"

    def __post_init__(self):
        require_number("span_m", self.span_m, low=0.0, low_open=True)
        self._check_roughness()
        require_number("waviness", self.waviness, low=0.0, low_open=True)
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral) \
                or self.seed < 0:
            raise InputError("seed", self.seed, "an integer ≥ 0 (the seed of the random phases)")
        object.__setattr__(self, "seed", int(self.seed))
        require_number("n_min_cycles_m", self.n_min_cycles_m, low=0.0, low_open=True)
        require_number("n_max_cycles_m", self.n_max_cycles_m, low=self.n_min_cycles_m,
                       low_open=True)
        if self.extent not in ("bridge", "everywhere"):
            raise InputError("extent", self.extent, "'bridge' or 'everywhere'")
        if self.grid_points > MAX_GRID_POINTS:
            raise InputError("n_max_cycles_m", self.n_max_cycles_m, "at most "
                             f"{MAX_GRID_POINTS / (POINTS_PER_SHORTEST_WAVE * self.period_m):g} "
                             f"cycle/m: a grid of {POINTS_PER_SHORTEST_WAVE} points a shortest "
                             f"wave over the period of {self.period_m:g} m holds at most "
                             f"{MAX_GRID_POINTS:,} points")

    def _check_roughness(self) -> None:
        """Exactly one of the class and G_d(n0)."""
        if self.road_class is None:
            if self.gd_n0_m3 is None:
                raise InputError("road_class", None, f"one of {list(ISO_8608_CLASSES)}, or "
                                 "G_d(n0) (m³) instead")
            require_number("gd_n0_m3", self.gd_n0_m3, low=0.0, low_open=True)
        elif not isinstance(self.road_class, str) or self.road_class not in ISO_8608_CLASSES:
            raise InputError("road_class", self.road_class, f"one of {list(ISO_8608_CLASSES)}")
        elif self.gd_n0_m3 is not None:
            raise InputError("gd_n0_m3", self.gd_n0_m3, "absent when the class is given (the "
                             "class sets G_d(n0))")

    @property
    def psd_n0_m3(self) -> float:
        """G_d(n0) (m³): the class's geometric mean, or as given."""
        return ISO_8608_CLASSES[self.road_class] if self.road_class else float(self.gd_n0_m3)

    def psd_m3(self, n_cycles_m) -> np.ndarray:
        """G_d(n) = G_d(n0) (n/n0)^(−w) (m³), the target PSD inside the band (zero outside)."""
        n = np.asarray(n_cycles_m, float)
        in_band = (n >= self.n_min_cycles_m) & (n <= self.n_max_cycles_m)
        with np.errstate(divide="ignore"):
            spectrum = self.psd_n0_m3 * (n / ISO_8608_N0) ** -self.waviness
        return np.where(in_band, spectrum, 0.0)

    @property
    def period_m(self) -> float:
        """P (m): the smallest power of two ≥ L + 2 km (the deck, an approach and an exit) and
        ≥ 1/n_min (the longest wave); a crossing that starts further back meets the road again."""
        longest = max(self.span_m + 2 * BEYOND_DECK_M, 1 / self.n_min_cycles_m)
        return 2.0 ** math.ceil(math.log2(longest))

    @property
    def grid_points(self) -> int:
        """N, the smallest power of two giving Δx = P/N ≤ 1/(16 n_max); a power of two P and N
        make Δx a binary fraction, so x/Δx and its cell are exact."""
        least = POINTS_PER_SHORTEST_WAVE * self.n_max_cycles_m * self.period_m
        return 2 ** math.ceil(math.log2(least))

    @property
    def spacing_m(self) -> float:
        """Δx = P/N (m), the grid's spacing."""
        return self.period_m / self.grid_points

    @property
    def level_until_m(self) -> float:
        return 0.0 if self.extent == "bridge" else -math.inf

    @property
    def level_beyond_m(self) -> float:
        return self.span_m if self.extent == "bridge" else math.inf

    @functools.cached_property
    def _grid(self) -> np.ndarray:
        return _random_phase_profile(self)

    def __getstate__(self) -> dict:
        """Pickle the parameters only: the grid is rebuilt where it is used."""
        return {field.name: getattr(self, field.name) for field in dataclasses.fields(self)}

    def _cell(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The grid cell j (mod N) holding x, and the fraction t ∈ [0, 1) of it."""
        u = x / self.spacing_m
        cell = np.floor(u)
        return np.mod(cell, self.grid_points).astype(np.int64), u - cell

    def _on(self, x: np.ndarray) -> np.ndarray:
        return _on(x, self.extent, self.span_m)

    def elevation_m(self, x_m) -> np.ndarray:
        x = np.asarray(x_m, float)
        (j, t), grid = self._cell(x), self._grid
        r = grid[j] + t * (grid[j + 1] - grid[j])
        return np.where(self._on(x), r - grid[0] if self.extent == "bridge" else r, 0.0)

    def slope(self, x_m) -> np.ndarray:
        x = np.asarray(x_m, float)
        (j, _), grid = self._cell(x), self._grid
        return np.where(self._on(x), (grid[j + 1] - grid[j]) / self.spacing_m, 0.0)


@functools.lru_cache(maxsize=4)
def _random_phase_profile(road: Iso8608) -> np.ndarray:
    """r(x_j) at x_j = j P/N, j = 0 … N (the last repeats the first), of
    r = Σ_k a_k cos(2π k x/P + φ_k), a_k = √(2 G_d(k/P)/P), by one inverse real FFT.

    φ_k is the k-th draw of PCG64(seed): a line keeps its phase when the band changes within
    one period. Equal profiles share the result.
    """
    period, points = road.period_m, road.grid_points
    lines = np.arange(points // 2 + 1) / period
    amplitudes = np.sqrt(2 * road.psd_m3(lines) / period)
    top = int(np.flatnonzero(amplitudes)[-1]) + 1
    phases = 2 * np.pi * np.random.Generator(np.random.PCG64(road.seed)).random(top)
    spectrum = np.zeros(lines.size, complex)
    spectrum[:top] = amplitudes[:top] / 2 * np.exp(1j * phases)
    r = np.fft.irfft(spectrum, n=points, norm="forward")
    grid = np.append(r, r[0])
    grid.setflags(write=False)  # shared by equal profiles
    return grid


def _finite_sequence(field: str, values: object) -> np.ndarray:
    if isinstance(values, (list, tuple)) and len(values) > MAX_TABLE_POINTS:
        raise InputError(field, f"{len(values)} values", f"at most {MAX_TABLE_POINTS:,} points")
    try:
        array = np.asarray(values, float)
    except (TypeError, ValueError):
        array = None
    if array is None or array.ndim != 1 or not np.all(np.isfinite(array)):
        raise InputError(field, values, "a list of finite numbers (m)")
    return array


Profile = Smooth | Sine | Ramp | Step | Table | Iso8608

SINE_DEFAULTS = {"amplitude": 0.01, "wavelength": 5.0, "extent": "bridge"}
"""The paper's sinusoid: 1 cm amplitude, 5 m wavelength, on the deck (section 7, Fig 6)."""

_PROFILES = {
    "smooth": (Smooth, {}, {}),
    "sine": (Sine, {"amplitude": "amplitude_m", "wavelength": "wavelength_m",
                    "extent": "extent"}, SINE_DEFAULTS),
    "ramp": (Ramp, {"start": "start_m", "end": "end_m", "height": "height_m"}, {}),
    "step": (Step, {"at": "at_m", "height": "height_m"}, {}),
    "table": (Table, {"x": "x_m", "r": "r_m"}, {}),
    "iso8608": (Iso8608, {"class": "road_class", "gd_n0": "gd_n0_m3", "waviness": "waviness",
                          "seed": "seed", "n_min": "n_min_cycles_m", "n_max": "n_max_cycles_m",
                          "extent": "extent"}, ISO_8608_DEFAULTS),
}
"""Case-file name of each profile: its class, key → field, and defaults (other keys required; a
default None leaves the check to the class)."""


def profile_keys() -> set[str]:
    """Every key a ``[road]`` table may hold, whatever its profile (besides ``profile``)."""
    return {key for _, fields, _ in _PROFILES.values() for key in fields}


def road_from_table(table: dict, span_m: float, plausibility=None) -> Profile:
    """The profile of a case file's ``[road]`` table; refusals name the key as ``road.<key>``.

    ``plausibility`` (a ``limits.Plausibility``) checks the heights and lengths that have a
    plausible range.
    """
    name = table.get("profile")
    if not isinstance(name, str) or name not in _PROFILES:
        raise InputError("road.profile", name, f"one of {sorted(_PROFILES)}")
    profile, fields, defaults = _PROFILES[name]
    require_keys("road", table, {"profile", *fields}, set(fields) - set(defaults))
    given = {**defaults, **{key: value for key, value in table.items() if key != "profile"}}
    arguments = {fields[key]: value for key, value in given.items()}
    if profile in (Sine, Iso8608):
        arguments["span_m"] = span_m
    try:
        road = profile(**arguments)
    except InputError as refusal:
        keys = {field: key for key, field in fields.items()}
        if refusal.field not in keys:
            raise
        raise InputError(f"road.{keys[refusal.field]}", refusal.value, refusal.valid) \
            from refusal
    for key, field in fields.items():
        if plausibility is not None and f"road.{key}" in PLAUSIBLE \
                and getattr(road, field) is not None:
            values = np.atleast_1d(getattr(road, field))
            for value in sorted({float(values.min()), float(values.max())}):
                plausibility.check(f"road.{key}", value)
    return road


def describe(road: Profile) -> str:
    """The case-file name of a profile and its given numbers and words, for people."""
    name = next(name for name, (kind, _, _) in _PROFILES.items() if isinstance(road, kind))
    given = [f"{field.name} = {value!r}" for field in dataclasses.fields(road)
             if (value := getattr(road, field.name)) is not None and not isinstance(value, tuple)]
    return f"{name} ({', '.join(given)})" if given else name


def sample_positions(x_from_m: float, x_to_m: float, dx_m: float) -> np.ndarray:
    """The positions of ``vbigen road --from --to --dx``: x_from, x_from + dx, … up to x_to
    (included when a whole number of steps reaches it), rounded to the nanometre so that they
    print as short decimals; at most as many as a ``table`` profile may hold, counted before any
    is made."""
    require_number("--from", x_from_m)
    require_number("--to", x_to_m, low=x_from_m, low_open=True)
    require_number("--dx", dx_m, low=0.0, low_open=True)
    steps = (x_to_m - x_from_m) / dx_m * (1 + 1e-12)  # a whole number up to rounding stays one
    if not steps < MAX_TABLE_POINTS:
        raise InputError("--dx", dx_m, f"a step giving at most {MAX_TABLE_POINTS:,} points "
                         f"from {x_from_m:g} m to {x_to_m:g} m (this one: {steps + 1:.3g})")
    return np.round(x_from_m + dx_m * np.arange(math.floor(steps) + 1), 9)
