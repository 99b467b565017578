#!/usr/bin/env bash
# Fails when the module graph of overview.md is broken (house-style rule 1).
#   tests/check_layering.sh ROOT        check the tree at ROOT
#   tests/check_layering.sh --self-test check that each rule catches a planted violation
set -uo pipefail

check_tree() {
  local root="$1" bad=0
  report() { echo "layering: $1"; bad=1; }
  local src_dirs=(sim rulebase solver rl audit cli examples bench tests)
  local files=()
  for d in "${src_dirs[@]}"; do
    [[ -d "$root/$d" ]] || continue
    while IFS= read -r f; do files+=("$f"); done < <(find "$root/$d" -type f \
      \( -name '*.h' -o -name '*.cc' -o -name '*.cpp' -o -name '*.hpp' -o -name '*.in' \) | sort)
  done
  for f in "${files[@]}"; do
    local rel top base
    rel="${f#"$root"/}"
    top="${rel%%/*}"
    base="$(basename "$rel")"
    # sqlite3.h only in rulebase/ (and the rulebase tests).
    if grep -qE '^\s*#\s*include\s*[<"]sqlite3\.h[>"]' "$f"; then
      [[ "$top" == rulebase || ( "$top" == tests && "$base" == rulebase_* ) ]] ||
        report "$rel includes sqlite3.h (only rulebase/ may)"
    fi
    # z3 only in solver/ (and the solver tests).
    if grep -qE '^\s*#\s*include\s*[<"]z3(\+\+)?\.h[>"]' "$f"; then
      [[ "$top" == solver || ( "$top" == tests && "$base" == solver_* ) ]] ||
        report "$rel includes Z3 (only solver/ may)"
    fi
    local forbidden=""
    case "$top" in
      sim) forbidden="rulebase|solver|rl|audit|cli" ;;
      rulebase) forbidden="sim|solver|rl|audit|cli" ;;
      solver) forbidden="sim|rl|audit|cli" ;;
      rl) forbidden="sim|rulebase|solver|audit|cli" ;;
      audit) forbidden="sim|rl|cli" ;;
    esac
    if [[ -n "$forbidden" ]] &&
       grep -qE "^\s*#\s*include\s*\"($forbidden)/" "$f"; then
      report "$rel includes $(grep -oE "^\s*#\s*include\s*\"($forbidden)/[^\"]*\"" "$f" | head -1 |
        sed 's/.*"\(.*\)"/\1/') ($top/ may not depend on it)"
    fi
    # No global or nondeterministic RNG in library code.
    case "$top" in
      sim|rulebase|solver|rl|audit)
        if grep -nE '(^|[^A-Za-z0-9_])s?rand\s*\(|std::random_device' "$f" | grep -vE '^\s*[0-9]+:\s*//' >/dev/null; then
          report "$rel uses rand(), srand() or std::random_device (use a seeded std::mt19937_64)"
        fi ;;
    esac
  done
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
  plant sim/b.cc 'int x = rand();'
  plant rl/d.cc 'void f() { std::srand(3); }'
  plant solver/a.cc 'std::random_device rd;'
  rm -rf "$tmp/t" && mkdir -p "$tmp/t/rulebase" "$tmp/t/sim"
  printf '#include <sqlite3.h>\n' > "$tmp/t/rulebase/a.cc"
  printf 'int operand(int);\n' > "$tmp/t/sim/b.cc"
  if ! check_tree "$tmp/t"; then echo "self-test: a clean tree was rejected"; fails=1; fi
  [[ $fails -eq 0 ]] && echo "self-test: every planted violation was caught"
  return $fails
}

if [[ "${1:-}" == "--self-test" ]]; then
  self_test
else
  check_tree "${1:?usage: check_layering.sh ROOT | --self-test}" && echo "layering: ok"
fi
