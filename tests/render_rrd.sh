#!/usr/bin/env bash
# A screenshot of the Rerun viewer showing a recording, without a display.
#
#   bash tests/render_rrd.sh FILE.rrd OUT.png [WIDTHxHEIGHT]
#
# Runs the viewer of the rerun-sdk in .venv (the same version as the recorder) under a virtual X
# server (xvfb-run) with Mesa's software Vulkan driver (lavapipe), lets it open the recording
# with its embedded blueprint, and saves one frame with --screenshot-to. The viewer exits with a
# non-zero status after it has saved the frame, so success is judged by the PNG, not the status.
set -euo pipefail

if [[ $# -lt 2 || $# -gt 3 ]]; then
    echo "usage: $0 FILE.rrd OUT.png [WIDTHxHEIGHT]" >&2
    exit 2
fi
rrd=$1
out=$2
size=${3:-1600x900}
root=$(cd "$(dirname "$0")/.." && pwd)
python=${PYTHON:-$root/.venv/bin/python}

if [[ ! -f $rrd ]]; then
    echo "$0: no such recording: $rrd" >&2
    exit 1
fi

icd=/usr/share/vulkan/icd.d/lvp_icd.x86_64.json
if ! command -v xvfb-run >/dev/null || ! command -v xauth >/dev/null || [[ ! -f $icd ]]; then
    echo "== installing xvfb, xauth and Mesa's Vulkan drivers" >&2
    sudo=""
    [[ $(id -u) -ne 0 ]] && sudo=sudo
    $sudo apt-get update -qq
    $sudo apt-get install -y -qq xvfb xauth mesa-vulkan-drivers libvulkan1 >&2
fi
if [[ ! -f $icd ]]; then
    icd=$(ls /usr/share/vulkan/icd.d/lvp_icd.*.json 2>/dev/null | head -n 1 || true)
    [[ -n $icd ]] || { echo "$0: Mesa's lavapipe Vulkan ICD is not installed" >&2; exit 1; }
fi

# The real viewer binary (the `rerun` on PATH is a Python wrapper around it).
viewer=$("$python" -c 'import os, rerun_cli; print(os.path.join(os.path.dirname(rerun_cli.__file__), "rerun"))')
if [[ ! -x $viewer ]]; then
    echo "$0: the rerun viewer is missing ($viewer): run tests/setup_venv.sh" >&2
    exit 1
fi
# A free port, so that the viewer's gRPC server never meets another one.
port=$("$python" -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')

mkdir -p "$(dirname "$out")"
rm -f "$out"
log=$(mktemp)
trap 'rm -f "$log"' EXIT
status=0
VK_ICD_FILENAMES=$icd RUST_LOG=error RERUN_ANALYTICS=0 \
    timeout --kill-after=10 180 \
    xvfb-run -a -s "-screen 0 ${size}x24" \
    "$viewer" "$rrd" --renderer vulkan --window-size "$size" --port "$port" \
    --screenshot-to "$out" >"$log" 2>&1 || status=$?

if [[ ! -s $out ]]; then
    echo "$0: the viewer saved no screenshot (exit status $status); its output:" >&2
    cat "$log" >&2
    exit 1
fi
echo "$out"
