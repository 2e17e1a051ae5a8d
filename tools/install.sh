#!/usr/bin/env bash
# Installs racer_real and what it needs on a fresh Debian machine (Python 3.11).
#   bash tools/install.sh          # runtime (the Drake twin, training, serving)
#   bash tools/install.sh --dev    # + test tools, franky-sim, pyrealsense2, the openpi peer for benches
set -euo pipefail
cd "$(dirname "$0")/.."
extras=""
if [[ "${1:-}" == "--dev" ]]; then extras="[dev]"; fi

# Open3D and pyrealsense2 load libusb-1.0 at import time.
if ! ldconfig -p | grep -q 'libusb-1.0.so.0'; then
  if [[ $(id -u) -eq 0 ]]; then apt-get update -qq && apt-get install -y -qq libusb-1.0-0; else sudo apt-get install -y libusb-1.0-0; fi
fi
# The CPU build of torch; a plain `torch` requirement would pull a multi-GB CUDA build.
python -m pip install -q "torch==2.13.0"
python -m pip install -q -e ".${extras}"
if [[ -n "$extras" ]]; then
  # openpi-client pins numpy<2 but works with numpy 2: it is only the peer in bench/serve.py.
  python -m pip install -q --no-deps "openpi-client==0.1.2"
fi
python -c "import racer_real, pydrake, torch, open3d, cv2; print('racer_real installed; torch', torch.__version__)"
