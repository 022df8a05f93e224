"""anisomesh: guaranteed-quality anisotropic triangle meshes of domains with curves.

The public entry points are re-exported here lazily so that importing one subpackage does not
pull in the others (and so that a partially installed tree still imports).
"""
from __future__ import annotations

__version__ = "0.1.0"

__all__ = ["Domain", "Mesh", "generate", "verify", "adapt", "geometry", "metric", "errors"]

# bound eagerly: a lazy attribute would be shadowed by the submodule of the same name as soon
# as anything imports ``anisomesh.verify`` (the module), and ``anisomesh.verify(...)`` would
# then call a module
from .verify import verify  # noqa: E402


def __getattr__(name):  # PEP 562 lazy re-exports
    if name == "Domain":
        from .geometry.domain import Domain
        return Domain
    if name == "Mesh":
        from .mesh import Mesh
        return Mesh
    if name == "generate":
        from .engine import generate
        return generate
    if name == "adapt":
        from .adaptive import adapt  # not adapt.py: the submodule would shadow the function
        return adapt
    if name in ("geometry", "metric", "errors", "examples"):
        import importlib
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'anisomesh' has no attribute {name!r}")
