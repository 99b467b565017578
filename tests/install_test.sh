#!/usr/bin/env bash
# The install works on its own: `cmake --install` into a temporary prefix, a project outside the
# tree built against find_package(rbs) runs both embedding examples, and the installed `rbs demo`
# (the shortest: --steps 512) runs from an empty directory (it finds its data under <prefix>/share/rbs).
#   tests/install_test.sh BUILD_DIR SOURCE_DIR
set -euo pipefail
build="$1" src="$2"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
prefix="$tmp/prefix"

cmake --install "$build" --prefix "$prefix" >/dev/null
for f in bin/rbs lib/librbs_loop.a include/loop/training_session.h lib/cmake/rbs/rbsConfig.cmake \
         share/rbs/rules/highway.rules share/rbs/schemas/highway.json \
         share/rbs/configs/paper-fallback.conf; do
  [[ -e "$prefix/$f" ]] || { echo "install_test: $prefix/$f was not installed"; exit 1; }
done

# A sanitized build (make sanitize) installs instrumented libraries: the consumer is built by
# the same compiler and links the same sanitizer runtimes.
cache() { sed -n "s/^$1:[A-Z]*=//p" "$build/CMakeCache.txt"; }
consumer_flags=()
if [[ "$(cache RBS_SANITIZE)" == ON || "$(cache RBS_BUILD_FUZZERS)" == ON ]]; then
  consumer_flags=(-DCMAKE_CXX_COMPILER="$(cache CMAKE_CXX_COMPILER)"
                  -DCMAKE_CXX_FLAGS="-fsanitize=address,undefined"
                  -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined")
fi
cmake -S "$src/tests/install_consumer" -B "$tmp/consumer" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$prefix" -DRBS_EXAMPLES="$src/examples/embed" --log-level=WARNING \
  "${consumer_flags[@]}" >/dev/null
cmake --build "$tmp/consumer" -j 2 >/dev/null

mkdir "$tmp/empty"
cd "$tmp/empty"
"$tmp/consumer/embed_shield" | grep -q "observation 2: allowed stop" ||
  { echo "install_test: embed_shield gave other answers"; exit 1; }
"$tmp/consumer/train_ppo_rs" 512 "$tmp/run" "$prefix/share/rbs" | tee "$tmp/train.txt"
grep -q "rules accepted" "$tmp/train.txt"
[[ -s "$tmp/run/episodes.csv" ]] || { echo "install_test: no episodes.csv"; exit 1; }

"$prefix/bin/rbs" demo --steps 512 > "$tmp/demo.txt"
grep -q "summary: ppo-rs on multi_task" "$tmp/demo.txt" ||
  { cat "$tmp/demo.txt"; echo "install_test: rbs demo printed no summary"; exit 1; }
grep -q "share/rbs/rules/highway.rules" "$tmp/demo.txt" ||
  { echo "install_test: rbs demo did not use the installed library"; exit 1; }
[[ -s demo-out/episodes.csv ]] || { echo "install_test: rbs demo wrote no demo-out/"; exit 1; }
# The Python package, when the build has it: importable from the prefix's site-packages alone.
pydir="$(sed -n 's/^RBS_PYTHON_INSTALL_DIR:STRING=//p' "$build/CMakeCache.txt")"
python="$(sed -n 's/^Python3_EXECUTABLE:FILEPATH=//p' "$build/CMakeCache.txt")"
if [[ -n "$pydir" && -e "$build/python/rbs/__init__.py" ]]; then
  [[ -e "$prefix/$pydir/rbs/__init__.py" ]] || { echo "install_test: no $prefix/$pydir/rbs"; exit 1; }
  PYTHONPATH="$prefix/$pydir" "$python" -c '
import rbs
env = rbs.Env("highway", seed=1)
obs, info = env.reset()
shield = rbs.Shield("rule f: forbid faster when ego.vx > -100\n")
assert shield.allowed(obs).tolist() == [True, True, True, False, True]
assert rbs.__file__.startswith("'"$prefix"'"), rbs.__file__
print("python: ok")' || { echo "install_test: the installed Python package does not work"; exit 1; }
fi
echo "install_test: ok"
