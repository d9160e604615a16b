"""The vehicle descriptions shipped with the package, without SymPy: their names, their text
and its digest, and the name of the module generated from each.

A built-in's committed module (``vbigen.generated.<module name>``) carries the digest of the
text it was generated from, so that the runtime tells a stale module without deriving anything.
"""

from __future__ import annotations

import hashlib
import re
from functools import lru_cache
from importlib.resources import files

DESCRIPTIONS = files("vbigen.modelgen.vehicles")


MOVING_FORCE_SUFFIX = "-as-forces"
"""The name's suffix of a vehicle's variant with its moving masses as moving forces; the
built-ins' variants are committed beside them."""


def builtin_names() -> list[str]:
    """Names of the vehicle descriptions shipped with the package."""
    return list(_builtin_names())


@lru_cache(maxsize=1)
def _builtin_names() -> tuple[str, ...]:
    return tuple(sorted(p.name[:-5] for p in DESCRIPTIONS.iterdir() if p.name.endswith(".toml")))


def builtin_text(name: str) -> str:
    """The TOML text of the built-in description ``name``."""
    return DESCRIPTIONS.joinpath(f"{name}.toml").read_text(encoding="utf-8")


def text_digest(text: str) -> str:
    """SHA-256 of a description's text, 16 hex digits."""
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def module_name(model_name: str) -> str:
    """The Python module name of a model: ``paper-truck`` → ``paper_truck``."""
    return re.sub(r"[^0-9a-zA-Z_]", "_", model_name)
