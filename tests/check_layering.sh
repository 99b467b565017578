#!/usr/bin/env bash
# Fails when the module graph of overview.md is broken (house-style rule 1).
#   tests/check_layering.sh ROOT        check the tree at ROOT
#   tests/check_layering.sh --self-test check that each rule catches a planted violation
set -uo pipefail

check_tree() {
  local root="$1" bad=0
  local src_dirs=() d
  for d in json sim rulebase solver rl audit loop experiment cli python examples bench tests fuzz; do
    [[ -d "$root/$d" ]] && src_dirs+=("$root/$d")
  done
  [[ ${#src_dirs[@]} -eq 0 ]] && return 0
  local globs=(--include='*.h' --include='*.cc' --include='*.cpp' --include='*.hpp' --include='*.in')
  # One grep over the tree; the rest is string work in bash (fast on large trees).
  local line rel top base inc forbidden
  while IFS= read -r line; do
    rel="${line%%:*}"
    rel="${rel#"$root"/}"
    top="${rel%%/*}"
    base="${rel##*/}"
    inc="${line#*:}"
    inc="${inc#*:}"
    if [[ "$inc" =~ [\<\"]sqlite3\.h[\>\"] ]]; then
      [[ "$top" == rulebase || ( "$top" == tests && "$base" == rulebase_* ) ]] ||
        { echo "layering: $rel includes sqlite3.h (only rulebase/ may)"; bad=1; }
    fi
    if [[ "$inc" =~ [\<\"]z3(\+\+)?\.h[\>\"] ]]; then
      [[ "$top" == solver || ( "$top" == tests && "$base" == solver_* ) ]] ||
        { echo "layering: $rel includes Z3 (only solver/ may)"; bad=1; }
    fi
    if [[ "$inc" =~ [\<\"]nlohmann/ ]]; then
      [[ "$top" == json ]] ||
        { echo "layering: $rel includes nlohmann-json (only json/ may; use json/json.h)"; bad=1; }
    fi
    if [[ "$inc" =~ [\<\"]pybind11/ ]]; then
      [[ "$top" == python ]] ||
        { echo "layering: $rel includes pybind11 (only python/ may)"; bad=1; }
    fi
    forbidden=""
    case "$top" in
      json) forbidden="sim|rulebase|solver|rl|audit|loop|cli|python" ;;
      sim) forbidden="rulebase|solver|rl|audit|loop|cli|python" ;;
      rulebase) forbidden="sim|solver|rl|audit|loop|cli|python" ;;
      solver) forbidden="json|sim|rl|audit|loop|cli|python" ;;
      rl) forbidden="json|sim|rulebase|solver|audit|loop|cli|python" ;;
      audit) forbidden="sim|rl|loop|cli|python" ;;
      loop) forbidden="cli|python" ;;
      experiment) forbidden="sim|rulebase|solver|rl|audit|loop|cli|python" ;;
      python) forbidden="cli" ;;
    esac
    if [[ -n "$forbidden" && "$inc" =~ \"($forbidden)/([^\"]*)\" ]]; then
      echo "layering: $rel includes ${BASH_REMATCH[1]}/${BASH_REMATCH[2]} ($top/ may not depend on it)"
      bad=1
    fi
  done < <(grep -rnE "${globs[@]}" '^[[:space:]]*#[[:space:]]*include' "${src_dirs[@]}")
  # No global or nondeterministic RNG in library code (comment lines excepted).
  local lib_dirs=()
  for d in json sim rulebase solver rl audit loop; do
    [[ -d "$root/$d" ]] && lib_dirs+=("$root/$d")
  done
  if [[ ${#lib_dirs[@]} -gt 0 ]]; then
    while IFS= read -r line; do
      rel="${line%%:*}"
      echo "layering: ${rel#"$root"/} uses rand(), srand() or std::random_device (use a seeded std::mt19937_64)"
      bad=1
    done < <(grep -rnE "${globs[@]}" '(^|[^A-Za-z0-9_])s?rand[[:space:]]*\(|std::random_device' \
               "${lib_dirs[@]}" | grep -vE '^[^:]*:[0-9]+:[[:space:]]*//')
  fi
  return $bad
}

self_test() {
  local tmp fails=0
  tmp="$(mktemp -d)"
  trap 'rm -rf "$tmp"' RETURN
  plant() {  # plant DIR/FILE TEXT -> expect failure
    rm -rf "$tmp/t" && mkdir -p "$tmp/t/$(dirname "$1")"
    printf '%s\n' "$2" > "$tmp/t/$1"
    if check_tree "$tmp/t" >/dev/null; then echo "self-test: not caught: $1: $2"; fails=1; fi
  }
  plant sim/a.cc '#include "rulebase/schema.h"'
  plant rl/a.cc '#include "sim/world.h"'
  plant rl/b.h '#include "solver/z3_info.h"'
  plant rl/c.h '#include "rulebase/store.h"'
  plant audit/a.cc '#include <sqlite3.h>'
  plant cli/a.cc '#include <z3++.h>'
  plant rulebase/a.cc '#include <z3++.h>'
  plant json/a.cc '#include "sim/world.h"'
  plant rl/e.cc '#include "json/json.h"'
  plant sim/c.cc '#include <nlohmann/json.hpp>'
  plant audit/b.cc '#include "loop/rule_shield.h"'
  plant loop/a.cc '#include "cli/args.h"'
  plant loop/b.h '#include <sqlite3.h>'
  plant python/a.cc '#include "cli/args.h"'
  plant python/b.cc '#include <sqlite3.h>'
  plant python/c.cc '#include <z3++.h>'
  plant python/d.cc '#include <nlohmann/json.hpp>'
  plant loop/d.cc '#include <pybind11/pybind11.h>'
  plant loop/e.cc '#include "python/bindings.h"'
  plant loop/c.cc 'std::random_device rd;'
  plant sim/b.cc 'int x = rand();'
  plant rl/d.cc 'void f() { std::srand(3); }'
  plant solver/a.cc 'std::random_device rd;'
  rm -rf "$tmp/t" && mkdir -p "$tmp/t/rulebase" "$tmp/t/sim"
  printf '#include <sqlite3.h>\n' > "$tmp/t/rulebase/a.cc"
  printf 'int operand(int);\n' > "$tmp/t/sim/b.cc"
  mkdir -p "$tmp/t/python"
  printf '#include <pybind11/pybind11.h>\n#include "loop/sim_env.h"\n' > "$tmp/t/python/a.cc"
  if ! check_tree "$tmp/t"; then echo "self-test: a clean tree was rejected"; fails=1; fi
  [[ $fails -eq 0 ]] && echo "self-test: every planted violation was caught"
  return $fails
}

if [[ "${1:-}" == "--self-test" ]]; then
  self_test
else
  check_tree "${1:?usage: check_layering.sh ROOT | --self-test}" && echo "layering: ok"
fi
