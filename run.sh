#!/usr/bin/env bash
# One entry point that sets up a fresh machine (Python 3.11 and nothing else) and runs a job.
#   ./run.sh report    regenerate the quick validation report into build/report (index.html)
#   ./run.sh test      every test, the slow ones included, and the gates of both validation
#                      profiles (quick and full, built in the background while the other tests
#                      run): what CI runs (.ci/run)
#   ./run.sh quick     the tests not marked slow and the quick profile's gate (a few minutes
#                      less, for a quick look; not what CI gates on)
#   ./run.sh nightly   the same as test
#   ./run.sh bench     the solver benchmark (when present)
# It creates .venv when missing, installs the Debian libraries that Mitsuba's LLVM backend
# (libLLVM) and OpenCascade (libGL, libX11) load and Chromium (the headless browser the test
# suite opens the HTML report in), and (re)installs the package when pyproject.toml changed
# since the last install.
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$(pwd)

have_lib() { ldconfig -p 2>/dev/null | grep -q "$1"; }

ensure_system_libs() {
    local missing=()
    have_lib 'libLLVM' || missing+=(llvm)
    have_lib 'libGL.so.1' || missing+=(libgl1)
    have_lib 'libX11.so.6' || missing+=(libx11-6)
    have_lib 'libXrender.so.1' || missing+=(libxrender1)
    have_lib 'libgomp.so.1' || missing+=(libgomp1)
    command -v chromium >/dev/null 2>&1 || missing+=(chromium)
    if ((${#missing[@]})); then
        echo "run.sh: installing system libraries: ${missing[*]}" >&2
        local sudo=""
        [[ $(id -u) -ne 0 ]] && sudo="sudo"
        $sudo apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
    fi
}

ensure_venv() {
    local py=${PYTHON:-python3.11}
    command -v "$py" >/dev/null || py=python3
    if [[ ! -x .venv/bin/python ]]; then
        echo "run.sh: creating .venv with $py" >&2
        "$py" -m venv .venv
    fi
    local stamp=.venv/.cornercal-install-stamp
    local want
    want=$(sha256sum pyproject.toml | cut -d' ' -f1)
    if [[ ! -f $stamp || $(cat "$stamp") != "$want" ]] || ! .venv/bin/python -c 'import geometry, reports' 2>/dev/null; then
        echo "run.sh: installing cornercal and its dependencies into .venv" >&2
        .venv/bin/python -m pip install -q --upgrade pip
        .venv/bin/python -m pip install -q -e ".[dev]"
        echo "$want" > "$stamp"
    fi
}

ensure_system_libs
ensure_venv
export PATH="$ROOT/.venv/bin:$PATH"

job=${1:-report}
shift || true
case "$job" in
    report)
        exec .venv/bin/cornercal report --profile quick --out build/report "$@" ;;
    test|nightly)
        exec .venv/bin/python -m pytest -q --durations=25 "$@" ;;
    quick)
        exec .venv/bin/python -m pytest -m "not slow" -q --durations=15 "$@" ;;
    bench)
        exec .venv/bin/cornercal bench "$@" ;;
    *)
        echo "run.sh: unknown job '$job' (allowed: report, test, quick, nightly, bench)" >&2
        exit 2 ;;
esac
