"""Vehicles that are not built in: a description file, a dict, and their moving-force variants.

Each is parsed and derived with SymPy (``modelgen``), rendered, and cached by the hash of its
intermediate form and the generator version (``$VBIGEN_CACHE``, default ``~/.cache/vbigen``),
so a file is rendered again only when it or the generator changes. The built-ins run on their
committed modules alone: this module is imported for the others only.
"""

from __future__ import annotations

import importlib.util
import os
import sys
from pathlib import Path
from types import ModuleType

from ..modelgen import render
from ..modelgen.builtin_models import module_name
from ..modelgen.description import VehicleDescription, load_description, parse_description
from ..modelgen.ir import to_ir
from ..modelgen.mechanics import derive


def read_description(source: str | Path | dict) -> VehicleDescription:
    """The description of a built-in name, a file path or a dict (the shape of the TOML)."""
    if isinstance(source, dict):
        return parse_description(source, "<memory>")
    return load_description(source)


def cache_directory() -> Path:
    return Path(os.environ.get("VBIGEN_CACHE", Path.home() / ".cache" / "vbigen"))


def generated_module(description: VehicleDescription) -> ModuleType:
    """The generated module of a description, from the cache (rendered there if absent)."""
    ir = to_ir(derive(description))
    stem = f"{module_name(ir.name)}_{ir.content_hash}_{render.generator_version()}"
    return cached_module(stem, lambda: render.render_vehicle(ir))


def cached_module(stem: str, render) -> ModuleType:
    """Import ``stem`` from the cache directory, rendering it first (atomically) if absent."""
    path = cache_directory() / f"{stem}.py"
    if not path.is_file():
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_suffix(f".{os.getpid()}.tmp")
        partial.write_text(render())
        partial.replace(path)
    return import_module_file(path, f"vbigen_cache.{stem}")


def import_module_file(path: Path, name: str) -> ModuleType:
    """Import one generated module from a file path."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    sys.modules[name] = module
    return module
