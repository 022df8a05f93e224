#!/bin/sh
# Installs the Debian packages anisomesh's two commands need, on Debian 12 (FreeCAD 0.20) and
# Debian 13 (FreeCAD 1.0), run as root from a stock system; `make example` and `make test` call it.
#
#   tools/setup-debian.sh [--fem-bench]
#
# Debian's own Python and FreeCAD run the FreeCAD tier; the core tier runs in a virtual
# environment made from that Python (the Makefile makes it), so no pip ever touches the system.
# Debian 13 ships no calculix-ccx: Debian 12's CalculiX 2.20 package (and the two libraries it
# needs that Debian 13 lacks) are fetched from Debian 12's archive with apt-get download and
# unpacked with dpkg -x into .deps/calculix/ of the checkout, never into the system; the CalculiX
# test runs .deps/calculix/ccx, a wrapper that sets the library path.
set -eu

ROOT=$(cd "$(dirname "$0")/.." && pwd)
PACKAGES="ca-certificates python3 python3-venv freecad-python3 xvfb xauth python3-numpy python3-scipy python3-shapely
python3-matplotlib python3-pytest
libglu1-mesa libxcursor1 libxfixes3 libxinerama1"
# (the last line: libraries the benchmark's gmsh wheel links that FreeCAD's packages do not bring)
# `tools/setup-debian.sh --fem-bench` also installs Debian's gmsh binary, which only the FEM bench
# (`python3 -m bench fem`: FreeCAD's own Gmsh mesh object) needs; no test tier does.
if [ "${1:-}" = "--fem-bench" ]; then
    PACKAGES="$PACKAGES gmsh"
fi
#: optional: numba compiles the gradation sweeps (anisomesh/accel.py); without it (or where
#: Debian cannot install it) anisomesh takes its numpy path, with the same results
OPTIONAL="python3-numba"
#: what Debian 12's ccx 2.20 links against that Debian 13 still ships
CCX_RUNTIME="libgfortran5 libblas3 liblapack3 libgomp1"
#: Debian 12 packages unpacked into .deps/calculix on a system without calculix-ccx
CCX_DEBS="calculix-ccx libspooles2.2 libarpack2"
CCX_DIR="$ROOT/.deps/calculix"

installed() {
    dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "ok installed"
}

missing_packages() {
    for p in $PACKAGES; do installed "$p" || printf '%s ' "$p"; done
}

#: FreeCAD 1.1's FEM imports VTK's Python modules to read CalculiX results, and Debian's
#: freecad-python3 1.1 does not depend on them; prints python3-vtk9 when it is so needed
vtk_if_needed() {
    v=$(dpkg-query -W -f='${Version}' freecad-python3 2>/dev/null || true)
    [ -n "$v" ] || v=$(apt-cache policy freecad-python3 2>/dev/null | sed -n 's/.*Candidate: *//p')
    if [ -n "$v" ] && [ "$v" != "(none)" ] && dpkg --compare-versions "$v" ge 1.1~; then
        installed python3-vtk9 || echo python3-vtk9
    fi
}

missing_optional() {
    for p in $OPTIONAL; do installed "$p" || printf '%s ' "$p"; done
}

install_optional() {
    o=$(missing_optional)
    [ -n "$(echo $o)" ] || return 0
    if [ "$(id -u)" != 0 ]; then
        echo "setup-debian: optional, not installed: $o(as root: apt-get install $o)" >&2
        return 0
    fi
    # shellcheck disable=SC2086
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $o \
        || echo "setup-debian: optional $o not installable here; anisomesh runs without it" >&2
}

have_ccx() {
    command -v ccx >/dev/null 2>&1 || [ -x "$CCX_DIR/ccx" ]
}

if ! command -v apt-get >/dev/null 2>&1 || ! command -v dpkg-query >/dev/null 2>&1; then
    echo "setup-debian: not a Debian system; install FreeCAD (with its Python), Xvfb, CalculiX (ccx)," \
         "python3 with venv, numpy, scipy, shapely, matplotlib and pytest yourself" >&2
    exit 0
fi
m="$(missing_packages) $(vtk_if_needed)"
if [ -z "$(echo $m)" ] && have_ccx; then
    install_optional
    exit 0
fi
if [ "$(id -u)" != 0 ]; then
    echo "setup-debian: run as root (or sudo) to install:$m$(have_ccx || echo ' calculix-ccx')" >&2
    exit 1
fi

export DEBIAN_FRONTEND=noninteractive
apt-get update -q
m="$(missing_packages) $(vtk_if_needed)"
if ! have_ccx; then
    if apt-cache policy calculix-ccx 2>/dev/null | grep -q 'Candidate: [0-9]'; then
        m="$m calculix-ccx"
        CCX_FROM_DEBIAN12=no
    else
        m="$m $CCX_RUNTIME"
        CCX_FROM_DEBIAN12=yes
    fi
else
    CCX_FROM_DEBIAN12=no
fi
# shellcheck disable=SC2086  # word splitting of the package list is intended
apt-get install -y -q --no-install-recommends $m
install_optional

if [ "$CCX_FROM_DEBIAN12" = yes ]; then
    echo "setup-debian: this Debian has no calculix-ccx; unpacking Debian 12's into $CCX_DIR"
    tmp=$(mktemp -d)
    trap 'rm -rf "$tmp"' EXIT
    mirror=$(grep -rhoE 'https?://[^ ]+/debian/?' /etc/apt/sources.list /etc/apt/sources.list.d 2>/dev/null \
             | grep -v security | head -n 1)
    mirror=${mirror:-http://deb.debian.org/debian}
    mkdir -p "$tmp/lists/partial" "$tmp/cache/archives/partial"
    echo "deb [signed-by=/usr/share/keyrings/debian-archive-keyring.gpg] $mirror bookworm main" \
        > "$tmp/bookworm.list"
    apt_12="-o Dir::Etc::SourceList=$tmp/bookworm.list -o Dir::Etc::SourceParts=/nonexistent
            -o Dir::State::Lists=$tmp/lists -o Dir::Cache=$tmp/cache -o APT::Get::List-Cleanup=0"
    # shellcheck disable=SC2086
    apt-get $apt_12 update -q
    # shellcheck disable=SC2086
    (cd "$tmp" && apt-get $apt_12 download $CCX_DEBS)
    rm -rf "$CCX_DIR"
    mkdir -p "$CCX_DIR/root"
    for deb in "$tmp"/*.deb; do dpkg -x "$deb" "$CCX_DIR/root"; done
    real="$CCX_DIR/root/usr/bin/ccx"
    libdir=$(dirname "$(find "$CCX_DIR/root" -name 'libspooles.so*' | head -n 1)")
    cat > "$CCX_DIR/ccx" <<EOF
#!/bin/sh
# Debian 12's CalculiX, unpacked by tools/setup-debian.sh (this Debian has no calculix-ccx)
LD_LIBRARY_PATH="$libdir\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH}" exec "$real" "\$@"
EOF
    chmod +x "$CCX_DIR/ccx"
    "$CCX_DIR/ccx" -v 2>&1 | grep -i version || { echo "setup-debian: the unpacked ccx does not run" >&2; exit 1; }
fi
