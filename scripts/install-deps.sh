#!/usr/bin/env bash
# Installs the Debian packages rbs needs, and only the missing ones.
# Quiet and fast when everything is present.
# Usage: scripts/install-deps.sh [--with-demo] [--with-sanitize] [--with-torch]
set -euo pipefail

packages=(g++ cmake make ninja-build pkg-config libz3-dev libsqlite3-dev libeigen3-dev
          nlohmann-json3-dev catch2
          python3-dev pybind11-dev python3-pybind11 python3-numpy python3-pytest
          gnuplot-nox)  # gnuplot-nox: `rbs plot` and its test
# Optional: python3-torch (--with-torch) for examples/python/torch_masked_ppo.py and its test,
# which is skipped without it.
for arg in "$@"; do
  case "$arg" in
    --with-demo) ;;  # the demo needs nothing beyond the list above (gnuplot-nox is in it)
    # `make sanitize` / `make fuzz`: clang, its sanitizer and libFuzzer runtimes, llvm-symbolizer.
    --with-sanitize) packages+=(clang libclang-rt-14-dev llvm-14) ;;
    --with-torch) packages+=(python3-torch) ;;
  esac
done

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if [[ ${#missing[@]} -eq 0 ]]; then
  exit 0
fi

if [[ $(id -u) -ne 0 ]]; then
  echo "error: missing Debian packages: ${missing[*]}; run as root or: sudo apt-get install -y ${missing[*]}" >&2
  exit 2
fi

echo "installing missing Debian packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
echo "installed: ${missing[*]}"
