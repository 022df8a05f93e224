"""The differences between the FreeCAD versions anisomesh supports (0.20, 1.0, 1.1), in one place.

Each helper detects the feature it needs (a factory's name, a property's type), not a version
number, so that a point release that back-ports or renames something is still handled.
"""
from __future__ import annotations

import FreeCAD


def make_ccx_solver(doc, name: str = "CalculiXccxTools"):
    """A CalculiX solver object driven by ``femtools.ccxtools``.

    FreeCAD 0.20 spells the factory ``ObjectsFem.makeSolverCalculixCcxTools``; 1.x spells it
    ``makeSolverCalculiXCcxTools``.
    """
    import ObjectsFem

    make = (getattr(ObjectsFem, "makeSolverCalculiXCcxTools", None)
            or getattr(ObjectsFem, "makeSolverCalculixCcxTools"))
    return make(doc, name)


def set_force(constraint, newtons: float) -> None:
    """Set a ``Fem::ConstraintForce``'s total force to ``newtons`` N.

    In FreeCAD 0.20 ``Force`` is a float in N (a string is refused); in 1.x it is a force
    quantity, where a bare number is read in mN, so the unit is given explicitly.
    """
    if constraint.getTypeIdOfProperty("Force") == "App::PropertyFloat":
        constraint.Force = float(newtons)
    else:
        constraint.Force = FreeCAD.Units.Quantity(f"{float(newtons)!r} N")


def load_fem_solver_proxies() -> None:
    """Import FEM's CalculiX solver object module before a document is opened.

    Seen on FreeCAD 0.20 from plain Python: a document opened before
    ``femobjects.solver_ccxtools`` was imported restores its ccxtools solver without its
    Python proxy (``Proxy`` None), while FEM's other objects come back whole.
    """
    try:
        import femobjects.solver_ccxtools  # noqa: F401
    except ImportError:          # a FreeCAD without the module: nothing to restore
        pass
