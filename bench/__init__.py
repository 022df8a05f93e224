"""Benchmark suite: anisomesh against Gmsh BAMG, Gmsh's default 2-D mesher, Triangle and MMG2D.

Run everything with ``python3 -m bench run --out bench/results`` (``--quick`` for a small
smoke run, ``--scale`` to add the 1M-triangle case).  Each (case, mesher) pair runs in its
own subprocess (``bench.worker``) so that peak memory is that run's alone; the parent
verifies every mesh with :func:`anisomesh.verify`, draws the pictures and writes
``results.md`` and ``results.json``.  This package is not part of the installed library: it
runs on the pip environment only and may use the peers' Python packages (see
``bench/requirements.txt``).
"""
