#!/usr/bin/env bash
# A tiny grid (two algorithms x two seeds, a few thousand steps) is killed midway, resumed, and
# plotted: finished runs are kept byte for byte, the interrupted one is redone, the figures and
# the table are written. Then a grid with a failing run: it is reported, the others go on.
#   tests/experiment_resume_test.sh RBS_BINARY TMP_DIR
set -uo pipefail
rbs="$1"
tmp="$2"
rm -rf "$tmp" && mkdir -p "$tmp"
fail() { echo "FAIL: $*"; exit 1; }

cat > "$tmp/tiny.json" <<'EOF'
{"name": "tiny", "steps": 6144, "seeds": [1, 2], "algorithms": ["ppo", "ppo-rs"],
 "args": ["--verify-timeout", "2000"]}
EOF
grid="$tmp/grid"

# --print-commands: one line per run.
"$rbs" experiment "$tmp/tiny.json" --out "$tmp/printed" --print-commands > "$tmp/commands.txt" ||
  fail "--print-commands exited $?"
[[ $(wc -l < "$tmp/commands.txt") -eq 4 ]] || fail "--print-commands: want 4 lines, got $(cat "$tmp/commands.txt")"
grep -q -- "--run default/ppo-rs/seed-2" "$tmp/commands.txt" || fail "--print-commands: no --run line"

unfinished_runs() {
  find "$grid" -name command.txt -printf '%h\n' 2>/dev/null | while read -r d; do
    [[ -f "$d/done.json" ]] || echo "$d"; done
}
# Start; once a run has finished and the next one is under way, kill the runner (its children
# die with it).
"$rbs" experiment "$tmp/tiny.json" --out "$grid" --jobs 1 > "$tmp/first.log" 2>&1 &
pid=$!
for _ in $(seq 1 6000); do
  [[ -n "$(find "$grid" -name done.json 2>/dev/null)" && -n "$(unfinished_runs)" ]] && break
  kill -0 "$pid" 2>/dev/null || break
  sleep 0.05
done
sleep 0.2  # let the run write part of its files
kill -9 "$pid" 2>/dev/null
wait "$pid" 2>/dev/null
done_before=$(find "$grid" -name done.json | wc -l)
[[ $done_before -ge 1 && $done_before -lt 4 ]] ||
  fail "the kill should leave 1-3 finished runs, found $done_before ($(cat "$tmp/first.log"))"
first=$(dirname "$(find "$grid" -name done.json | sort | head -1)")
sum_before=$(md5sum "$first/episodes.csv" "$first/done.json")
unfinished=$(unfinished_runs | head -1)
[[ -n "$unfinished" ]] || fail "no half-written run after the kill"

# Without --resume the folder is refused; with it, the grid completes.
"$rbs" experiment "$tmp/tiny.json" --out "$grid" > "$tmp/refused.log" 2>&1
[[ $? -eq 2 ]] || fail "a second start without --resume should exit 2"
grep -q "pass --resume" "$tmp/refused.log" || fail "no hint to --resume: $(cat "$tmp/refused.log")"
sed 's/"seeds": \[1, 2\]/"seeds": [1, 3]/' "$tmp/tiny.json" > "$tmp/other.json"
"$rbs" experiment "$tmp/other.json" --out "$grid" --resume > "$tmp/other.log" 2>&1
[[ $? -eq 2 ]] || fail "resuming with another grid should exit 2"
grep -q "holds another grid" "$tmp/other.log" || fail "no 'another grid' error: $(cat "$tmp/other.log")"
"$rbs" experiment "$tmp/tiny.json" --out "$grid" --jobs 2 --resume > "$tmp/resume.log" 2>&1 ||
  fail "--resume exited $?: $(cat "$tmp/resume.log")"
grep -q "4 runs: $done_before kept from before, $((4 - done_before)) run now (0 failed)" "$tmp/resume.log" ||
  fail "resume summary: $(cat "$tmp/resume.log")"
grep -q "grid: 4/4 runs done" "$tmp/resume.log" || fail "no progress line: $(cat "$tmp/resume.log")"
[[ $(find "$grid" -name done.json | wc -l) -eq 4 ]] || fail "not all runs finished"
[[ "$(md5sum "$first/episodes.csv" "$first/done.json")" == "$sum_before" ]] ||
  fail "the finished run $first was redone"
[[ -f "$unfinished/done.json" && -f "$unfinished/run.txt" ]] || fail "$unfinished was not redone"

# The plots and the table.
"$rbs" plot "$grid" > "$tmp/plot.log" 2>&1 || fail "rbs plot exited $?: $(cat "$tmp/plot.log")"
for f in figure5.png figure5.svg cumulative.png cumulative.svg summary.md; do
  [[ -s "$grid/plots/$f" ]] || fail "rbs plot did not write $f: $(cat "$tmp/plot.log")"
done
head -c 8 "$grid/plots/figure5.png" | od -An -c | grep -q "P   N   G" || fail "figure5.png is no PNG"
grep -q "<svg" "$grid/plots/figure5.svg" || fail "figure5.svg is no SVG"
grep -q "| ppo-rs | 2 |" "$grid/plots/summary.md" || fail "summary.md lacks the ppo-rs row"
grep -q "| ppo | 2 |" "$grid/plots/summary.md" || fail "summary.md lacks the ppo row"
# The last-fifth mistake rate is the training summary's: the mean of the runs' run.txt values.
want=$(cat "$grid"/default/ppo-rs/seed-*/run.txt | awk -F' = ' '$1 == "crash_rate.last_fifth" {
  s += $2; n++ } END { printf "%.3f", s / n }')
row=$(grep "^| ppo-rs | 2 |" "$grid/plots/summary.md" | head -1)
[[ "$(echo "$row" | awk -F' [|] ' '{ print $5 }' | cut -d' ' -f1)" == "$want" ]] ||
  fail "summary.md's last-fifth mistake rate is not run.txt's mean $want: $row"
# A program that is no gnuplot is an input error (exit 2, docs/bad-inputs.md), and nothing is
# written (it was an "internal failure", exit 3, after the data files were written).
code=0
"$rbs" plot "$grid" --gnuplot /bin/false --out "$tmp/noplots" > "$tmp/false.log" 2>&1 || code=$?
[[ $code -eq 2 ]] || fail "plot --gnuplot /bin/false exited $code: $(cat "$tmp/false.log")"
grep -qxF 'error: --gnuplot /bin/false: not a working gnuplot ("/bin/false --version" failed; expected "gnuplot 5..."); nothing was written' \
  "$tmp/false.log" || fail "plot --gnuplot /bin/false said: $(cat "$tmp/false.log")"
[[ ! -e "$tmp/noplots" ]] || fail "plot --gnuplot /bin/false wrote $tmp/noplots"

# A failing run is reported with its command and log; the others finish.
cat > "$tmp/bad.json" <<'EOF'
{"name": "bad", "steps": 1024, "seeds": [1], "algorithms": ["ppo"],
 "settings": [{"name": "ok"}, {"name": "broken", "args": ["--config", "/nonexistent/x.conf"]}]}
EOF
"$rbs" experiment "$tmp/bad.json" --out "$tmp/bad" --jobs 2 > "$tmp/bad.log" 2>&1
[[ $? -eq 1 ]] || fail "a grid with a failed run should exit 1: $(cat "$tmp/bad.log")"
grep -q "run broken/ppo/seed-1 failed (exit 2)" "$tmp/bad.log" || fail "failure not reported: $(cat "$tmp/bad.log")"
grep -q "log: $tmp/bad/broken/ppo/seed-1/log.txt" "$tmp/bad.log" || fail "no log path: $(cat "$tmp/bad.log")"
[[ -f "$tmp/bad/ok/ppo/seed-1/done.json" ]] || fail "the good run did not finish"
echo "ok: killed with $done_before of 4 finished, resumed, plotted; a failed run reported"
