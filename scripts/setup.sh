#!/usr/bin/env bash
# Sets up everything simuser needs on a fresh Debian machine: system libraries for headless
# rendering, Chromium and Node.js for the browser tests, a virtual environment and the project with
# its development tools.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=${VENV:-.venv}
SYSTEM_PACKAGES=(libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 chromium)
BROWSER_TESTS=tests/frontend/browser

missing=()
for package in "${SYSTEM_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
done
# A Node.js from elsewhere (the machine's own) is fine; Debian's only when there is none.
command -v node >/dev/null && command -v npm >/dev/null || missing+=(nodejs npm)
if ((${#missing[@]})); then
    if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
        echo "setup: installing ${missing[*]}"
        apt-get update -qq
        DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
    else
        echo "setup: missing system packages ${missing[*]}; install them with apt-get (needs root)" >&2
        exit 1
    fi
fi

if [[ ! -x $VENV/bin/python ]]; then
    python3 -m venv "$VENV"
fi
"$VENV/bin/python" -m pip install --quiet --upgrade pip
# torch first and alone, so pip takes the local CPU wheel instead of resolving a CUDA build.
"$VENV/bin/python" -m pip install --quiet torch==2.13.0
"$VENV/bin/python" -m pip install --quiet -e '.[dev]'
# playwright-core for the browser tests, at the version package-lock.json pins (it drives Debian's Chromium).
npm ci --prefix "$BROWSER_TESTS" --no-audit --no-fund --loglevel=error
