"""Metric fields for anisotropic meshing.

A metric is any callable ``(N, 2) points -> (N, 2, 2)`` symmetric positive definite tensors;
``M = R(angle) diag(1/h1^2, 1/h2^2) R(angle)^T`` has size ``h1`` along the direction at
``angle`` (radians) and ``h2`` across.  The builders return :class:`Metric` objects with
``describe()`` and ``h_min``/``h_max`` estimates:

- :func:`constant`, :func:`from_sizes`, :func:`from_expressions`, :func:`intersect`
- :func:`boundary_layer` (thin cells along curves, graded growth beyond the layer)
- :func:`curvature` (elements per turn of curved curves), :func:`region` (a finer size on
  chosen curves and points), both graded back by the gradation bound's growth
- :func:`graded` (Borouchaki-Hecht-Frey gradation control on a background grid);
  :func:`grade_for_domain` (graded, then bounded along the long directions near a domain:
  the field ``generate`` meshes for)
- :func:`conform_to_curves` (a tangential size bound where a thin metric meets a tight curve,
  so that straight edges can follow it; ``generate`` applies it itself)
- :func:`expected_count` (the number of unit triangles a metric asks for over a domain)
- :func:`from_field` (the adapted metric of nodal solution fields on a mesh, for a target
  triangle count: Hessian recovery by :func:`recover_hessian`, Lp normalisation), returning
  a :class:`NodalMetric` (nodal tensors interpolated anywhere; ``to_dict``/``from_dict``);
  :func:`peak_weights` (the goal weights of a field's peak, for ``from_field(weights=...)``)

Tensor algebra (vectorised, closed form) is in :mod:`anisomesh.metric.tensors`.
"""
from .boundary import BoundaryLayer, boundary_layer
from .check import check_metric, check_vanishing
from .conformity import conform_to_curves
from .count import expected_count
from .curvature import Curvature, curvature
from .fields import (Constant, FromSizes, Intersection, Metric, as_metric, constant,
                     from_expressions, from_sizes, intersect)
from .gradation import Graded, graded
from .turning import grade_for_domain
from .nodal import NodalMetric
from .recovery import recover_hessian
from .region import Region, region
from .solution import from_field, peak_weights
from .tensors import (deformation, eig_bounds, exp_tensor, intersect_tensors, log_tensor,
                      sizes_to_tensor, tensor_to_sizes)

__all__ = [
    "Metric", "Constant", "FromSizes", "Intersection", "BoundaryLayer", "Graded",
    "as_metric", "constant", "from_sizes", "from_expressions", "intersect", "boundary_layer",
    "graded", "grade_for_domain", "conform_to_curves", "expected_count", "check_metric", "check_vanishing",
    "sizes_to_tensor", "tensor_to_sizes", "deformation", "eig_bounds", "intersect_tensors",
    "log_tensor", "exp_tensor",
    "Curvature", "curvature", "Region", "region", "from_field", "peak_weights", "NodalMetric",
    "recover_hessian",
]
