#!/usr/bin/env bash
# Runs make targets of this checkout on a fresh, stock Debian, the way a new user meets it:
#
#   .ci/fresh-debian.sh SUITE TARGET...      e.g.  .ci/fresh-debian.sh trixie test example
#
# A minimal Debian SUITE (bookworm = 12, FreeCAD 0.20; trixie = 13, FreeCAD 1.0; sid, FreeCAD
# 1.1 at the time of writing) with nothing but
# make and git is made once by debootstrap and kept in $ANISOMESH_CI_CACHE
# (default /var/cache/anisomesh-ci) between runs on the same machine.  Every run copies it to a
# scratch root, clones the committed HEAD of this checkout into it (as the Addon Manager or a
# user would clone), and runs `make TARGET...` there as root with a clean environment: every
# apt, venv and pip step happens anew.  Downloaded .deb files and pip wheels are cached between
# runs (downloads only; nothing installed is kept).  Needs root and debootstrap.
set -euo pipefail

suite=${1:?usage: $0 SUITE TARGET...}
shift
[ $# -gt 0 ] || { echo "usage: $0 SUITE TARGET..." >&2; exit 2; }
repo=$(cd "$(dirname "$0")/.." && pwd)
cache=${ANISOMESH_CI_CACHE:-/var/cache/anisomesh-ci}
mirror=${ANISOMESH_CI_MIRROR:-http://deb.debian.org/debian}
base="$cache/$suite-base-make-git"
root="$cache/$suite-run"
mkdir -p "$cache/$suite-debs" "$cache/$suite-pip"

if ! command -v debootstrap >/dev/null; then
    apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q debootstrap
fi
if [ ! -f "$base/.complete" ]; then
    echo "== debootstrap $suite (minbase, make, git) into $base"
    rm -rf "$base"
    debootstrap --variant=minbase --include=make,git "$suite" "$base" "$mirror" \
        > "$cache/$suite-debootstrap.log" 2>&1 || { tail -20 "$cache/$suite-debootstrap.log"; exit 1; }
    rm -f "$base"/var/cache/apt/archives/*.deb
    touch "$base/.complete"
fi

mounts=()
cleanup() {
    local m
    for ((i = ${#mounts[@]} - 1; i >= 0; i--)); do
        m=${mounts[i]}
        umount -R "$m" 2>/dev/null || umount -l "$m" 2>/dev/null || true
    done
}
trap cleanup EXIT
bind() {  # bind SOURCE TARGET-INSIDE-ROOT [--rbind]
    mkdir -p "$root$2"
    mount "${3:---bind}" "$1" "$root$2"
    mount --make-rslave "$root$2"
    mounts+=("$root$2")
}

echo "== fresh $suite root at $root"
rm -rf "$root"
cp -a "$base" "$root"
cp /etc/resolv.conf "$root/etc/resolv.conf"
# this machine's own network set-up (a CA bundle that may hold a proxy's certificate, proxies)
# is handed on, so the chroot reaches the same package registries as the host
mkdir -p "$root/etc/ssl"
cp /etc/ssl/certs/ca-certificates.crt "$root/etc/ssl/host-ca-bundle.crt"
ca=/etc/ssl/host-ca-bundle.crt
net_env=(PIP_CERT=$ca SSL_CERT_FILE=$ca REQUESTS_CA_BUNDLE=$ca CURL_CA_BUNDLE=$ca GIT_SSL_CAINFO=$ca)
for v in http_proxy https_proxy no_proxy HTTP_PROXY HTTPS_PROXY NO_PROXY PIP_INDEX_URL PIP_DEFAULT_TIMEOUT; do
    [ -n "${!v:-}" ] && net_env+=("$v=${!v}")
done
printf '#!/bin/sh\nexit 101\n' > "$root/usr/sbin/policy-rc.d"   # no services start in the chroot
chmod +x "$root/usr/sbin/policy-rc.d"
rm -f "$root/etc/apt/apt.conf.d/docker-clean"
echo 'Binary::apt::APT::Keep-Downloaded-Packages "true";' > "$root/etc/apt/apt.conf.d/01keep-debs"
# the archive this machine reaches may be a dated snapshot, whose sid Release file has expired
[ "$suite" = sid ] && echo 'Acquire::Check-Valid-Until "false";' > "$root/etc/apt/apt.conf.d/01snapshot"
bind /proc /proc
bind /sys /sys --rbind
bind /dev /dev --rbind
bind "$cache/$suite-debs" /var/cache/apt/archives
bind "$cache/$suite-pip" /root/.cache/pip
mkdir -p "$root/tmp" && chmod 1777 "$root/tmp"

git clone -q --no-local "$repo" "$root/root/anisomesh"
git -C "$root/root/anisomesh" checkout -q "$(git -C "$repo" rev-parse HEAD)"

echo "== $suite: make $*"
chroot "$root" /usr/bin/env -i HOME=/root LANG=C.UTF-8 TERM=dumb CI="${CI:-}" \
    PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
    ANISOMESH_REQUIRE_CCX=1 "${net_env[@]}" \
    /bin/sh -c "cd /root/anisomesh && make $*"
