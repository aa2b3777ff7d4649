# Sourced by scripts/build-wheel.sh and scripts/test-python.sh.
#
# ensure_venv PY: makes sure interpreter PY exists and can create virtual
# environments with pip. On Debian/Ubuntu the system python3 lacks `venv`/
# `ensurepip` until python3-venv is installed: install it (and python3 itself)
# with apt-get, as root or through sudo. Idempotent: does nothing when PY works.

_apt_install() {
  local sudo=""
  if [ "$(id -u)" -ne 0 ]; then
    command -v sudo >/dev/null 2>&1 || { echo "need root (or sudo) to apt-get install $*" >&2; return 1; }
    sudo="sudo"
  fi
  command -v apt-get >/dev/null 2>&1 || { echo "no apt-get: install $* by hand" >&2; return 1; }
  printf '\033[1m[python-env]\033[0m apt-get install %s\n' "$*" >&2
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get update -qq >&2 &&
    $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >&2
}

ensure_venv() {
  local py=$1
  if ! command -v "$py" >/dev/null 2>&1; then
    [ "$py" = python3 ] || { echo "interpreter $py not found" >&2; return 1; }
    _apt_install python3 python3-venv || return 1
  fi
  if ! "$py" -c 'import venv, ensurepip' >/dev/null 2>&1; then
    # Debian splits venv/ensurepip out as python3-venv (python3.X-venv on some releases).
    local minor
    minor=$("$py" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
    _apt_install python3-venv || _apt_install "python$minor-venv" || return 1
    "$py" -c 'import venv, ensurepip' >/dev/null 2>&1 || { echo "$py still cannot create a venv" >&2; return 1; }
  fi
}
