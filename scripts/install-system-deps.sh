#!/usr/bin/env bash
# Installs the Debian (bookworm) packages the project needs: the C++ toolchain and libraries of the
# renderer, headless EGL/Mesa, the test and bench tools. Idempotent: it asks dpkg which packages are
# already installed and runs apt-get (update + install) only for the missing ones, so a second run
# takes well under a second.
set -euo pipefail

export DEBIAN_FRONTEND=noninteractive
export NEEDRESTART_SUSPEND=1  # no service-restart prompt or report after installing

packages=(
  # toolchain
  build-essential cmake ninja-build pkg-config
  # renderer libraries (Embree 3.13, tinygltf 2.7, OpenEXR 3.1, GLM, nlohmann-json, CGAL 5.5, stb)
  libembree-dev libtinygltf-dev libopenexr-dev libglm-dev nlohmann-json3-dev libcgal-dev libstb-dev
  # C++ tests; the glTF-loader fuzzer (clang with libFuzzer and the sanitizer runtimes)
  libgtest-dev googletest clang libclang-rt-14-dev
  # headless OpenGL 4.5 through EGL (Mesa llvmpipe on CPU machines)
  libegl-dev libgl-dev libopengl-dev libegl-mesa0 libgl1-mesa-dri libgbm1
  # checks of the repository frame, browser tests, the Mitsuba 3 bench (llvm_ad_rgb needs LLVM >= 16)
  docker-compose chromium libllvm19
)

# The .venv is made by whatever `python3` is. Debian's own python3 needs python3-venv (ensurepip)
# and python3-dev (Python.h for the pybind11 module); another one (pyenv, ...) brings both itself.
py="$(command -v python3 || true)"
if [[ -z "$py" ]]; then
  packages+=(python3 python3-venv python3-dev)
else
  py_prefix="$("$py" -c 'import sys; print(sys.base_prefix)' 2>/dev/null || echo /usr)"
  if [[ "$py_prefix" == /usr ]]; then
    packages+=(python3 python3-venv python3-dev)
  fi
fi

# Node.js (for tools/gltf-validate and the web build): Debian's only where none is on PATH, since a
# node installed otherwise (e.g. NodeSource's nodejs, which bundles npm) conflicts with Debian's npm.
if ! command -v node >/dev/null 2>&1; then
  packages+=(nodejs npm)
fi

missing=()
for p in "${packages[@]}"; do
  # `dpkg -s` alone would accept a package removed but for its configuration files.
  if ! dpkg -s "$p" 2>/dev/null | grep -qx 'Status: install ok installed'; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  exit 0
fi

echo "install-system-deps: installing ${missing[*]}"
sudo=()
if ((EUID != 0)); then
  sudo=(sudo)
fi
"${sudo[@]}" apt-get update
"${sudo[@]}" apt-get install -y --no-install-recommends "${missing[@]}"
