#!/usr/bin/env bash
# Make sure python3 can build robolang's compiled servo loop (robolang.control._servoloop,
# README.md "Set-up"): a C compiler and Python's headers. Installs them with apt-get only when
# missing (needs root, or sudo); exits non-zero, saying what is missing, when it cannot.
set -euo pipefail
PY="${PYTHON:-python3}"
# the compiler Python was built with (sysconfig CC, e.g. "gcc -pthread"), else cc
cc_cmd() { "$PY" -c "import sysconfig; print((sysconfig.get_config_var('CC') or 'cc').split()[0])"; }
headers() { "$PY" -c "import os, sysconfig; p = os.path.join(sysconfig.get_paths()['include'], 'Python.h'); print(p) if os.path.exists(p) else exit(1)"; }
have_cc() { command -v "$(cc_cmd)" >/dev/null 2>&1; }
have_headers() { headers >/dev/null 2>&1; }
if have_cc && have_headers; then
  echo "C compiler present: $(command -v "$(cc_cmd)"); Python headers: $(headers)"
  exit 0
fi
missing=()
have_cc || missing+=("a C compiler ($(cc_cmd))")
have_headers || missing+=("Python's headers (Python.h for $("$PY" -c 'import sys; print(sys.version.split()[0])'))")
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null 2>&1; then SUDO="sudo"; else
    echo "install-compiler: missing ${missing[*]}; not root and no sudo, cannot install them" >&2
    exit 1
  fi
fi
if ! command -v apt-get >/dev/null 2>&1; then
  echo "install-compiler: missing ${missing[*]}; no apt-get to install them with" >&2
  exit 1
fi
# Debian's packages: gcc, and the headers of Debian's python3.X (python3.X-dev); a Python of
# its own (pyenv, a container's /usr/local) carries its headers, so only the compiler is needed
ver="$("$PY" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')"
pkgs=()
have_cc || pkgs+=(gcc libc6-dev)
have_headers || pkgs+=("python${ver}-dev")
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update
$SUDO apt-get install -y --no-install-recommends "${pkgs[@]}"
if ! (have_cc && have_headers); then
  echo "install-compiler: still missing after apt-get install ${pkgs[*]}:" \
       "$(have_cc || echo "compiler $(cc_cmd)") $(have_headers || echo "Python.h")" >&2
  exit 1
fi
echo "C compiler: $(command -v "$(cc_cmd)"); Python headers: $(headers)"
