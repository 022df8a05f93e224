# anisomesh: the two commands are `make example` (main job) and `make test` (all tests).
# On a stock Debian 12 (FreeCAD 0.20) or Debian 13 (FreeCAD 1.0), as root, they set up
# everything themselves from nothing but make and git:
#   - tools/setup-debian.sh installs Debian's FreeCAD, Python, numpy/scipy/shapely, Xvfb and
#     CalculiX (on Debian 13, which has none, Debian 12's CalculiX unpacked into .deps/);
#   - a virtual environment .venv made from Debian's Python holds the pip packages of the core
#     tier and the benchmark (pytest, meshio, ruff, numba, gmsh, triangle, mmgpy), apart from
#     the system, which Debian's Python refuses pip into (PEP 668);
#   - the FreeCAD tier runs under Debian's own Python (FreeCAD's), with Debian's packages only.
SYS_PYTHON ?= /usr/bin/python3
VENV ?= .venv
PYTHON = $(VENV)/bin/python
OUT ?= out
DEPS = .deps
APT_STAMP = $(DEPS)/apt.stamp
VENV_STAMP = $(DEPS)/venv.stamp
# The FreeCAD tier ignores DeprecationWarnings: FreeCAD's PySide2 on Python 3.13 emits hundreds.
# (Its ccx fixture finds Debian 12's CalculiX in .deps/calculix on Debian 13: tools/setup-debian.sh.)
PYTEST_FLAGS ?= -q -rs

.PHONY: deps deps-core example lint test test-core test-freecad bench clean

$(APT_STAMP): tools/setup-debian.sh
	sh tools/setup-debian.sh
	@mkdir -p $(DEPS) && touch $@

$(VENV_STAMP): $(APT_STAMP) pyproject.toml bench/requirements.txt
	$(SYS_PYTHON) -m venv $(VENV)
	$(PYTHON) -m pip install -q --upgrade pip
	$(PYTHON) -m pip install -q -e '.[test]' -r bench/requirements.txt
	@touch $@

deps-core: $(VENV_STAMP)
deps: $(APT_STAMP) $(VENV_STAMP)

# the built-in example sketch (lines, arcs, a B-spline, a hole) meshed through FreeCAD:
# writes $(OUT)/freecad/example.FCStd, example.inp, example.unv and example.png
example: $(APT_STAMP)
	$(SYS_PYTHON) -m anisomesh.freecad.cli example --out $(OUT)/freecad

test-core: deps-core
	$(PYTHON) -m pytest $(PYTEST_FLAGS) tests --ignore=tests/freecad

test-freecad: $(APT_STAMP)
	$(SYS_PYTHON) -m pytest $(PYTEST_FLAGS) -W ignore::DeprecationWarning tests/freecad

# ruff (pyproject.toml [tool.ruff]): pyflakes, pycodestyle and bugbear rules
lint: deps-core
	$(VENV)/bin/ruff check .

test: lint test-core test-freecad

bench: deps-core
	$(PYTHON) -m bench run --out bench/results

clean:
	rm -rf $(OUT) $(DEPS) $(VENV) .pytest_cache
