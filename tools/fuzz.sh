#!/usr/bin/env bash
# Runs every libFuzzer target of tests/fuzz for FUZZ_SECONDS (default 60) each, on the debug build
# (PRESET=debug bash tools/test.sh makes it). Seed corpora are made fresh each time, in
# build/debug/fuzz/seeds/<target>: the generated ones (fuzz_seeds), the shipped pipelines (as
# they are, and with --set lines before them), the golden cases of ../shared/golden, and
# checkpoints of short real training runs. What the fuzzers add is kept in
# build/debug/fuzz/corpus/<target>; a crashing input goes to build/debug/fuzz/artifacts/<target>/
# and fails the script. The last line is a JSON summary (executions, corpus sizes, crashes).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${FUZZ_SECONDS:-60}
# libFuzzer's random seed: fixed by default so that a CI run is repeatable; FUZZ_SEED=0 draws one.
seed=${FUZZ_SEED:-1}
build=build/debug
fuzz=$build/tests/fuzz
work=$build/fuzz
targets=(fuzz_pipeline fuzz_checkpoint fuzz_replay_checkpoint fuzz_golden)
for t in "${targets[@]}" fuzz_seeds; do
  [ -x "$fuzz/$t" ] || { echo "fuzz: $fuzz/$t is missing: run PRESET=debug bash tools/test.sh" >&2; exit 1; }
done
export UBSAN_OPTIONS="suppressions=$PWD/tools/sanitizers/ubsan.supp:print_stacktrace=1"

rm -rf "$work/seeds" "$work/runs" "$work/artifacts" "$work/logs"
mkdir -p "$work/seeds" "$work/runs" "$work/artifacts" "$work/logs"
seeds=$work/seeds
"$fuzz/fuzz_seeds" "$seeds"

mkdir -p "$seeds/fuzz_pipeline" "$seeds/fuzz_golden"
for f in pipelines/*.json; do
  n=$(basename "$f" .json)
  cp "$f" "$seeds/fuzz_pipeline/$n.json"
  { printf 'seed=3\nschedule.episodes=2\nresources.env.params.agents=4\n---\n'; cat "$f"; } \
    > "$seeds/fuzz_pipeline/$n.set"
done
cp ../shared/golden/simple_spread_v3/*.json "$seeds/fuzz_golden/"

# Checkpoints of real runs (two schedule episodes; QMIX with a replay of 8 episodes so that the
# replay seeds stay small), each with the harness's mode byte: 0 repaired, 1 raw.
mv "$seeds/checkpoint" "$seeds/fuzz_checkpoint"
mv "$seeds/replay_checkpoint" "$seeds/fuzz_replay_checkpoint"
for p in mappo_smoke qmix_smoke gacrl_smoke; do
  extra=()
  [ "$p" = qmix_smoke ] && extra=(--set resources.replay.params.capacity=8)
  MARLFLOW_PLUGIN_PATH=$build/plugins "$build/tools/marlflow" train "pipelines/$p.json" --seed 1 \
    --set schedule.episodes=2 "${extra[@]}" --out "$work/runs/$p" --quiet > "$work/logs/train_$p.log" 2>&1
  for c in "$work/runs/$p"/checkpoints/*.ckpt; do
    for dest in fuzz_checkpoint $([ "$p" = qmix_smoke ] && echo fuzz_replay_checkpoint); do
      { printf '\0'; cat "$c"; } > "$seeds/$dest/${p}_$(basename "$c" .ckpt).repaired"
      { printf '\1'; cat "$c"; } > "$seeds/$dest/${p}_$(basename "$c" .ckpt).raw"
    done
  done
done

status=0
json="{\"seconds_each\": $seconds, \"targets\": {"
sep=""
printf '%-24s %12s %10s %8s %8s\n' target executions exec/s corpus crashes
for t in "${targets[@]}"; do
  corpus=$work/corpus/$t
  mkdir -p "$corpus" "$work/artifacts/$t"
  seeds_n=$(find "$seeds/$t" -type f | wc -l)
  rc=0
  "$fuzz/$t" -seed="$seed" -max_total_time="$seconds" -timeout=20 -rss_limit_mb=2560 -print_final_stats=1 \
    -artifact_prefix="$work/artifacts/$t/" "$corpus" "$seeds/$t" > "$work/logs/$t.log" 2>&1 || rc=$?
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$work/logs/$t.log" | tail -1)
  rate=$(sed -n 's/^stat::average_exec_per_sec: *//p' "$work/logs/$t.log" | tail -1)
  corpus_n=$(find "$corpus" -type f | wc -l)
  crashes=$(find "$work/artifacts/$t" -type f | wc -l)
  if [ "$rc" -ne 0 ] || [ "$crashes" -ne 0 ]; then
    status=1
    echo "fuzz: $t failed (exit $rc); its log: $work/logs/$t.log" >&2
    grep -m1 -A30 "ERROR\|==ERROR\|runtime error\|deadly signal" "$work/logs/$t.log" >&2 || tail -30 "$work/logs/$t.log" >&2
  fi
  printf '%-24s %12s %10s %8s %8s\n' "$t" "${execs:-0}" "${rate:-0}" "$corpus_n" "$crashes"
  json+="$sep\"$t\": {\"executions\": ${execs:-0}, \"exec_per_second\": ${rate:-0}, \"seed_inputs\": $seeds_n, \"corpus_inputs\": $corpus_n, \"crashes\": $crashes, \"exit_code\": $rc}"
  sep=", "
done
json+="}}"
echo "$json"
exit $status
