#!/usr/bin/env bash
# The FreeCAD 1.0 test root: Debian 13 ("trixie") made with debootstrap, with
# Debian's FreeCAD 1.0 (Python 3.13, numpy 2, OCCT 7.8, PySide2) and the test
# packages.  Kept outside the checkout, built once and reused.
#
#   scripts/fc1_root.sh build            build or complete the root (idempotent)
#   scripts/fc1_root.sh run CMD...       run CMD inside the root, in a fresh copy
#                                        of this checkout at /work/main, with
#                                        ../shared bind-mounted at /work/shared
#   scripts/fc1_root.sh shell            an interactive shell there (for debugging)
#
# SIZINGWB_FC1_ROOT overrides the place (default /var/cache/sizingwb/trixie).
# Needs root, debootstrap (installed when missing) and the Debian mirror.
# The first build took 2 minutes here (a fast mirror); the root then takes
# about 2.3 GB of disk.
set -euo pipefail

REPO="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
ROOT="${SIZINGWB_FC1_ROOT:-/var/cache/sizingwb/trixie}"
MIRROR="${SIZINGWB_DEBIAN_MIRROR:-http://deb.debian.org/debian}"
SUITE=trixie
# What the 1.0 stages need inside the root: the project's own list (the same
# as this machine's, scripts/apt-packages.txt) plus pip and CA certificates.
# The marker holds the list installed; a changed list is installed on the
# next build.
# Debian 13 has no calculix-ccx: the root gets Debian 12's ccx 2.20 and its
# spooles library unpacked under /opt/calculix (install_ccx), with the
# libraries they need from Debian 13.
CCX_DEBS=(calculix-ccx libspooles2.2)
CCX_LIBS=(libarpack2t64 libopenblas0 libgfortran5 libopenmpi40)
mapfile -t ROOT_PACKAGES < <( { grep -v '^\s*#' "$REPO/scripts/apt-packages.txt";
                               echo python3-pip python3-venv ca-certificates "${CCX_LIBS[@]}"; } \
                             | tr -s ' \t' '\n' | grep . | grep -vxF "${CCX_DEBS[0]}" | sort -u)
MARK="$ROOT/.sizingwb-packages"
HOST_CA=/etc/ssl/certs/ca-certificates.crt

log() { echo "fc1_root: $*"; }
die() { echo "fc1_root: $*" >&2; exit 1; }

[ "$(id -u)" -eq 0 ] || die "needs root (debootstrap, chroot and bind mounts)"

MOUNTED=()
unmount_all() {
    local i
    for ((i = ${#MOUNTED[@]} - 1; i >= 0; i--)); do
        umount -l "${MOUNTED[$i]}" 2>/dev/null || true
    done
    MOUNTED=()
}
trap unmount_all EXIT

bind() {  # bind SRC DEST [ro]
    mkdir -p "$2"
    if mountpoint -q "$2"; then
        umount -l "$2" || true
    fi
    mount --bind "$1" "$2"
    [ "${3:-}" = ro ] && mount -o remount,bind,ro "$2"
    MOUNTED+=("$2")
}

mount_system() {
    bind /proc "$ROOT/proc"
    bind /sys "$ROOT/sys"
    bind /dev "$ROOT/dev"
    bind /dev/pts "$ROOT/dev/pts"
    # name resolution and the host's CA bundle: pip (and apt over https)
    # inside the root refuse the package index without the same trust
    cp -L /etc/resolv.conf "$ROOT/etc/resolv.conf"
    if [ -f "$HOST_CA" ]; then
        mkdir -p "$ROOT/etc/ssl/certs"
        cp -L "$HOST_CA" "$ROOT/etc/ssl/certs/sizingwb-host-ca.crt"
    fi
}

in_root() {  # run a command in the root with a clean environment
    chroot "$ROOT" /usr/bin/env -i HOME=/root LANG=C.UTF-8 LC_ALL=C.UTF-8 \
        PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin \
        DEBIAN_FRONTEND=noninteractive TERM=dumb \
        PIP_CERT=/etc/ssl/certs/sizingwb-host-ca.crt \
        REQUESTS_CA_BUNDLE=/etc/ssl/certs/sizingwb-host-ca.crt \
        SSL_CERT_FILE=/etc/ssl/certs/sizingwb-host-ca.crt \
        QTWEBENGINE_DISABLE_SANDBOX=1 "$@"
}

build() {
    if [ -f "$MARK" ] && [ "$(cat "$MARK")" = "${ROOT_PACKAGES[*]}" ]; then
        return 0
    fi
    if ! command -v debootstrap >/dev/null 2>&1; then
        log "installing debootstrap"
        DEBIAN_FRONTEND=noninteractive apt-get update
        DEBIAN_FRONTEND=noninteractive apt-get install -y debootstrap
    fi
    if [ ! -x "$ROOT/usr/bin/apt-get" ] || [ -d "$ROOT/debootstrap" ]; then
        # a missing or half-made root (debootstrap leaves /debootstrap
        # behind until it has finished): start again
        log "debootstrap --variant=minbase $SUITE $ROOT (first run: several minutes)"
        rm -rf "$ROOT"
        mkdir -p "$ROOT"
        debootstrap --variant=minbase "$SUITE" "$ROOT" "$MIRROR"
    fi
    mount_system
    # debootstrap's own sources list has main only; FreeCAD is in main
    printf 'deb %s %s main\n' "$MIRROR" "$SUITE" > "$ROOT/etc/apt/sources.list"
    log "apt-get install ${ROOT_PACKAGES[*]} (inside the root)"
    in_root apt-get update
    in_root apt-get install -y --no-install-recommends "${ROOT_PACKAGES[@]}"
    in_root apt-get clean
    install_ccx
    in_root /usr/bin/python3 - <<'EOF'
import sys
sys.path.append("/usr/lib/freecad-python3/lib")
import FreeCAD, numpy
print("fc1_root: FreeCAD %s, Python %s, numpy %s"
      % (".".join(FreeCAD.Version()[:3]), sys.version.split()[0], numpy.__version__))
EOF
    unmount_all
    printf '%s\n' "${ROOT_PACKAGES[*]}" > "$MARK"
}

install_ccx() {
    # `ccx -v` prints its version and exits with 201
    if [ -x "$ROOT/usr/local/bin/ccx" ] && { in_root ccx -v 2>&1 || true; } | grep -q "This is Version"; then
        return 0
    fi
    local tmp deb
    tmp="$(mktemp -d)"
    log "CalculiX: Debian 12's ${CCX_DEBS[*]} unpacked under /opt/calculix"
    (cd "$tmp" && apt-get download "${CCX_DEBS[@]}") || { rm -rf "$tmp"; return 1; }
    for deb in "$tmp"/*.deb; do dpkg-deb -x "$deb" "$tmp/x"; done
    rm -rf "$ROOT/opt/calculix"
    mkdir -p "$ROOT/opt/calculix/bin" "$ROOT/opt/calculix/lib"
    cp -a "$tmp/x/usr/bin/ccx" "$ROOT/opt/calculix/bin/"
    cp -a "$tmp"/x/usr/lib/x86_64-linux-gnu/libspooles.so.* "$ROOT/opt/calculix/lib/"
    printf '#!/bin/sh\nLD_LIBRARY_PATH=/opt/calculix/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH} exec /opt/calculix/bin/ccx "$@"\n' \
        > "$ROOT/usr/local/bin/ccx"
    chmod +x "$ROOT/usr/local/bin/ccx"
    rm -rf "$tmp"
    { in_root ccx -v 2>&1 || true; } | grep "This is Version"
}

# A fresh copy of the checkout (tracked and untracked files, no virtualenvs,
# no caches) at /work/main inside the root, with ../shared beside it.
copy_checkout() {
    local dest="$ROOT/work/main"
    mkdir -p "$ROOT/work"
    if mountpoint -q "$ROOT/work/shared"; then umount -l "$ROOT/work/shared" || true; fi
    rm -rf "$dest"
    mkdir -p "$dest"
    (cd "$REPO" && tar --exclude=./.git --exclude='./.venv*' --exclude='./out' \
        --exclude='__pycache__' --exclude='.pytest_cache' -cf - .) | tar -xf - -C "$dest"
    if [ -d "$REPO/../shared" ]; then
        bind "$(cd "$REPO/../shared" && pwd)" "$ROOT/work/shared" ro
    fi
}

run() {
    build
    mount_system
    copy_checkout
    local rc=0
    in_root bash -c 'cd /work/main && "$@"' run "$@" || rc=$?
    unmount_all
    return $rc
}

LOCK="${TMPDIR:-/tmp}/sizingwb-fc1-root.lock"
exec 8>"$LOCK"
flock 8

cmd="${1:-build}"
shift || true
case "$cmd" in
    build) build ;;
    run) [ $# -gt 0 ] || die "run needs a command"; run "$@" ;;
    shell) build; mount_system; copy_checkout; in_root bash -i || true ;;
    *) die "unknown command $cmd (build, run, shell)" ;;
esac
