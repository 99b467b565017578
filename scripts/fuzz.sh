#!/usr/bin/env bash
# Runs the libFuzzer targets of fuzz/ (built by `make fuzz` in build-sanitize/) on the committed
# corpus, each for SECONDS (default 60), JOBS targets at a time (default 2). A target fails the
# run when it finds a crash, a leak, undefined behaviour or a timeout; the input is written to
# BUILD/fuzz-artifacts/ and its name printed. The committed corpus is copied, never changed.
#
#   scripts/fuzz.sh [--build DIR] [--seconds N] [--jobs N] [TARGET...]
#
# Longer local runs that grow the corpus: see docs/fuzzing.md.
set -euo pipefail
cd "$(dirname "$0")/.."

build=build-sanitize
seconds=60
jobs=2
targets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --seconds) seconds="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    -h|--help) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "error: unknown option '$1' (see --help)" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
all=(rule_parser_fuzz rule_encode_fuzz compiled_exact_fuzz json_fuzz schema_fuzz obs_csv_fuzz scene_fuzz config_fuzz)
[[ ${#targets[@]} -gt 0 ]] || targets=("${all[@]}")

# Seeds besides the committed corpus, and the dictionary, per target.
seeds_of() {
  case "$1" in
    rule_parser_fuzz|rule_encode_fuzz) echo "examples/rules" ;;
    json_fuzz) echo "examples/schemas examples/scenes" ;;
    schema_fuzz) echo "examples/schemas" ;;
    obs_csv_fuzz) echo "fuzz/seeds/obs_csv" ;;
    scene_fuzz) echo "examples/scenes" ;;
    config_fuzz) echo "fuzz/seeds/config" ;;
  esac
}
dict_of() {
  case "$1" in
    rule_parser_fuzz|rule_encode_fuzz) echo "fuzz/rules.dict" ;;
    json_fuzz|schema_fuzz|scene_fuzz) echo "fuzz/json.dict" ;;
    obs_csv_fuzz) echo "fuzz/csv.dict" ;;
    config_fuzz) echo "fuzz/config.dict" ;;
  esac
}

work="$build/fuzz-work"
artifacts="$build/fuzz-artifacts"
mkdir -p "$work" "$artifacts"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

run_one() {
  local t="$1" bin="$build/fuzz/$1"
  if [[ ! -x "$bin" ]]; then
    echo "$t: not built ($bin); run: make fuzz" >&2
    return 1
  fi
  rm -rf "$work/$t"
  mkdir -p "$work/$t"
  [[ -d "fuzz/corpus/$t" ]] && cp -r "fuzz/corpus/$t/." "$work/$t/"
  local log="$work/$t.log" rc=0
  # A target without a dictionary (compiled_exact_fuzz reads bytes, not text) gets no -dict.
  local dict=()
  [[ -n "$(dict_of "$t")" ]] && dict=(-dict="$(dict_of "$t")")
  # shellcheck disable=SC2046
  "$bin" "$work/$t" $(seeds_of "$t") "${dict[@]}" -max_total_time="$seconds" \
    -timeout=20 -rss_limit_mb=2048 -print_final_stats=1 \
    -artifact_prefix="$artifacts/$t-" >"$log" 2>&1 || rc=$?
  local execs
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  if [[ $rc -ne 0 ]]; then
    echo "$t: FAILED (exit $rc) after ${execs:-?} runs; log $log:" >&2
    grep -E 'ERROR|runtime error|SUMMARY|Test unit written|Violated|_fuzz: ' "$log" | head -20 >&2
    return 1
  fi
  echo "$t: ok, ${execs:-?} runs in ${seconds} s, corpus $(ls "$work/$t" | wc -l) inputs"
}

echo "fuzzing ${#targets[@]} targets for $seconds s each, $jobs at a time"
failed=0
pids=()
names=()
for t in "${targets[@]}"; do
  run_one "$t" &
  pids+=($!)
  names+=("$t")
  if [[ ${#pids[@]} -ge $jobs ]]; then
    wait "${pids[0]}" || failed=1
    pids=("${pids[@]:1}")
    names=("${names[@]:1}")
  fi
done
for p in "${pids[@]}"; do wait "$p" || failed=1; done
[[ $failed -eq 0 ]] || { echo "fuzzing found a problem (inputs in $artifacts)" >&2; exit 1; }
echo "fuzzing: all ${#targets[@]} targets ok"
