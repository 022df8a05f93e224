# anisomesh: the two commands are `make example` (main job) and `make test` (all tests).
# Both install what they need on a fresh Debian 12 machine (apt as root, pip for python3).
PYTHON ?= python3
FC_PYTHON ?= /usr/bin/python3
OUT ?= out
APT_PACKAGES = freecad-python3 calculix-ccx xvfb python3-numpy python3-scipy python3-shapely \
               python3-matplotlib python3-pytest
PIP_STAMP = .deps-pip.stamp
APT_STAMP = .deps-apt.stamp

.PHONY: deps deps-core example test test-core test-freecad bench clean

$(APT_STAMP):
	@if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  missing=""; for p in $(APT_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	  if [ -n "$$missing" ]; then apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q $$missing; fi; \
	else echo "not root or no apt-get: install$(APT_PACKAGES) yourself"; fi
	@touch $@

$(PIP_STAMP): pyproject.toml bench/requirements.txt
	$(PYTHON) -m pip install -q -e '.[test]'
	$(PYTHON) -m pip install -q -r bench/requirements.txt
	@touch $@

deps-core: $(PIP_STAMP)
deps: $(APT_STAMP) $(PIP_STAMP)

# the built-in example sketch (lines, arcs, a B-spline, a hole) meshed through FreeCAD:
# writes $(OUT)/freecad/example.FCStd, example.inp, example.unv and example.png
example: deps
	$(FC_PYTHON) -m anisomesh.freecad.cli example --out $(OUT)/freecad

test-core: deps-core
	$(PYTHON) -m pytest -q tests --ignore=tests/freecad

test-freecad: deps
	$(FC_PYTHON) -m pytest -q tests/freecad

test: test-core test-freecad

bench: deps
	$(PYTHON) -m bench run --out bench/results

clean:
	rm -rf $(OUT) $(PIP_STAMP) $(APT_STAMP) .pytest_cache
