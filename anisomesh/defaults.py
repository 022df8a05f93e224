"""The core's default options, defined once: :func:`anisomesh.generate` uses them, and so does
everything that sets the same options (the refiner's ``RefineOptions``, front ends), so
that a default cannot differ between them (docs/design.md section 5)."""

#: default bound (degrees) on every angle measured by each vertex's metric: the team notes'
#: choice, above the proven 14.4 degrees
MIN_ANGLE = 20.0
#: default gradation bound.  MMG's default; measured on the reference cases, 1.5 let sizes
#: change too fast for angles measured by every vertex's metric, and refinement then made
#: 1.9-2.4x the graded metric's expected count (shock, boundary_layer_hole), against
#: 1.30-1.43x at 1.3 for about the same triangle count.
DEFAULT_GRADATION = 1.3
#: largest Voronoi radius of a triangle, in metric units.  An equilateral unit triangle has
#: 1/sqrt(3) = 0.58; refinement stops short of the bound, so 0.9 is what centres the metric
#: edge lengths on 1 (measured on the reference cases: mean 1.00-1.07, count 0.93-1.06x the
#: expected; 0.72 gave means of 0.83-0.99 and up to 1.43x).
SIZE_BOUND = 0.9
#: default site budget; more raises SiteBudgetError with the partial mesh
MAX_SITES = 1_000_000
