#!/usr/bin/env bash
# Install what kagami needs on a fresh Debian machine (idempotent; a few seconds when done before).
#  - Debian: the GL libraries pyrender loads even offscreen (libgl1, libxrender1), Mesa's software
#    renderers (libosmesa6, libegl1), chromium (the live view's browser test drives it headless).
#  - Python: kagami in editable mode with its test extras. pyrender 0.1.45 pins PyOpenGL 3.1.0,
#    which lacks OSMesaCreateContextAttribs, so PyOpenGL is upgraded after it (pip reports the pin
#    as a conflict; it is harmless). Asking for both in one resolve makes pip fall back to an old
#    pyrender, hence the three steps.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}

if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  need=()
  for pkg in libgl1 libxrender1 libosmesa6 libegl1 chromium; do
    dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
  done
  if ((${#need[@]})); then
    echo "setup: apt-get install ${need[*]}" >&2
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${need[@]}" >/dev/null
  fi
fi

pipq() { "$PY" -m pip install -q --disable-pip-version-check "$@" 2>&1 | grep -v -e "dependency conflicts" -e "pyrender 0.1.45 requires PyOpenGL" -e "Running pip as the 'root' user" || true; }
echo "setup: pip install kagami (editable, with test extras)" >&2
pipq "pyrender==0.1.45"
pipq -e ".[test]"
pipq "PyOpenGL==3.1.10"
"$PY" -c "import kagami.runtime, zmq, msgpack, cv2, pyrender" || { echo "setup: the install is incomplete" >&2; exit 1; }
if command -v pyenv >/dev/null 2>&1; then pyenv rehash || true; fi  # make the new `kagami` shim visible
command -v kagami >/dev/null 2>&1 || echo "setup: 'kagami' is not on PATH; run it as '$PY -m kagami.cli.main'" >&2
echo "setup: done ($("$PY" -c 'import kagami; print("kagami", kagami.__version__)'))" >&2
