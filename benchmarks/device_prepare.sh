#!/bin/bash
# Prepare, on this machine, what the GPU machine lacks (issue 19): it has Python 3.12 and torch with CUDA,
# but no mujoco, tyro, gymnasium or pybullet, and no registry. Writes (both ignored by git, ~20 MB):
#   .whl/   cp312 manylinux wheels of the packages missing there (no dependencies resolved: named one by one)
#   .data/  the pybullet_data files ampkit reads (humanoid URDF, laikago, a1, the DeepMimic clips)
#   .wpa/ .wpb/ .wpc/  the warp-lang wheel (150 MB) in three parts: a call carries 64 MiB at most, and files
#           stay on a warm machine between calls, so the parts go first, one call each
# Then, with a device lent (one warm machine, back to back):
#   run(command="true", carry=[".wpa"]); run(command="true", carry=[".wpb"])
#   run(command="bash benchmarks/device_run.sh", carry=[".whl", ".data", ".wpc"], timeout_s=540)
set -euo pipefail
cd "$(dirname "$0")/.."
grep -qx '/.whl/' .git/info/exclude 2>/dev/null || echo /.whl/ >> .git/info/exclude
grep -qx '/.data/' .git/info/exclude 2>/dev/null || echo /.data/ >> .git/info/exclude
for d in .wpa .wpb .wpc; do grep -qx "/$d/" .git/info/exclude || echo "/$d/" >> .git/info/exclude; done
PY=.venv/bin/python
plat=(--platform manylinux_2_28_x86_64 --platform manylinux_2_27_x86_64 --platform manylinux_2_17_x86_64
      --platform manylinux2014_x86_64 --platform manylinux1_x86_64)
ver() { $PY -c "import importlib.metadata as m; print(m.version('$1'))"; }
rm -rf .whl && mkdir -p .whl
for pkg in mujoco mujoco-core mujoco-studio glfw pyopengl tyro docstring-parser typeguard gymnasium farama-notifications \
           mujoco-warp absl-py etils zipp fsspec; do
  $PY -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp "${plat[@]}" \
      -d .whl "$pkg==$(ver "$pkg")"
done
src=$($PY -c "import pybullet_data; print(pybullet_data.getDataPath())")
rm -rf .data && mkdir -p .data/data/motions
cp -r "$src/humanoid" "$src/laikago" "$src/a1" .data/
cp "$src"/data/motions/humanoid3d_*.txt "$src"/data/motions/laikago_*.txt .data/data/motions/
# warp-lang: one wheel for every Python 3 (py3-none), split; device_run.sh joins the parts again
rm -rf .wpa .wpb .wpc /tmp/wp_wheel && mkdir -p .wpa .wpb .wpc /tmp/wp_wheel
$PY -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp "${plat[@]}" \
    -d /tmp/wp_wheel "warp-lang==$(ver warp-lang)"
wheel=$(ls /tmp/wp_wheel/warp_lang-*.whl)
split -n 3 -d "$wheel" "/tmp/wp_wheel/part"
mv /tmp/wp_wheel/part00 .wpa/; mv /tmp/wp_wheel/part01 .wpb/; mv /tmp/wp_wheel/part02 .wpc/
basename "$wheel" > .wpc/name
du -sh .whl .data .wpa .wpb .wpc
