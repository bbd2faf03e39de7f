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
# since the last install. Each set-up step prints one line; apt-get's and pip's output goes to
# .venv/setup.log, whose path is printed when a step fails.
set -euo pipefail
cd "$(dirname "$0")"
ROOT=$(pwd)

have_lib() { ldconfig -p 2>/dev/null | grep -q "$1"; }

# Set-up prints one line per step; what apt-get and pip print goes to $SETUP_LOG, whose path
# is named when a step fails (issue 23 §7).
SETUP_LOG=.venv/setup.log

step() {  # step "what it does" command args...: one line, the command's output into the log
    local what=$1
    shift
    mkdir -p .venv
    echo "run.sh: $what" >&2
    printf '\n=== %s: %s\n' "$(date -u +%FT%TZ)" "$what" >> "$SETUP_LOG"
    if ! "$@" >> "$SETUP_LOG" 2>&1; then
        echo "run.sh: failed: $what; its output is in $ROOT/$SETUP_LOG" >&2
        exit 1
    fi
}

ensure_system_libs() {
    local missing=()
    have_lib 'libLLVM' || missing+=(llvm)
    have_lib 'libGL.so.1' || missing+=(libgl1)
    have_lib 'libX11.so.6' || missing+=(libx11-6)
    have_lib 'libXrender.so.1' || missing+=(libxrender1)
    have_lib 'libgomp.so.1' || missing+=(libgomp1)
    command -v chromium >/dev/null 2>&1 || missing+=(chromium)
    if ((${#missing[@]})); then
        local sudo=()
        [[ $(id -u) -ne 0 ]] && sudo=(sudo)
        step "updating the apt package lists" "${sudo[@]}" apt-get update -q
        step "installing system libraries: ${missing[*]}" \
            "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive \
            apt-get install -y -q --no-install-recommends "${missing[@]}"
    fi
}

ensure_venv() {
    local py=${PYTHON:-python3.11}
    command -v "$py" >/dev/null || py=python3
    if [[ ! -x .venv/bin/python ]]; then
        step "creating .venv with $py" "$py" -m venv .venv
    fi
    local stamp=.venv/.cornercal-install-stamp
    local want
    want=$(sha256sum pyproject.toml | cut -d' ' -f1)
    if [[ ! -f $stamp || $(cat "$stamp") != "$want" ]] || ! .venv/bin/python -c 'import geometry, reports' 2>/dev/null; then
        step "upgrading pip in .venv" .venv/bin/python -m pip install --upgrade pip
        step "installing cornercal and its dependencies into .venv (a few minutes)" \
            .venv/bin/python -m pip install -e ".[dev]"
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
