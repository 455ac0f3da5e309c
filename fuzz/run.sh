#!/usr/bin/env bash
# Runs every fuzz target for SECONDS each (default 60) and prints, per target,
# the executions, the rate and the crashes found: `bash fuzz/run.sh [SECONDS]
# [TARGET...]`. Needs the nightly toolchain (cargo fuzz uses libFuzzer and
# AddressSanitizer); installs cargo-fuzz when missing. New inputs go to a
# scratch corpus under fuzz/target/; the seeds in fuzz/corpus/ are not changed
# (refresh them with `cargo run --manifest-path fuzz/Cargo.toml --bin
# seed-corpus`). A crash leaves its input in fuzz/artifacts/TARGET/; turn it
# into a regression test and fix it before anything lands.
set -euo pipefail
cd "$(dirname "$0")"
secs=${1:-60}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=(model_file checkpoint session_log npy robot_toml settings_toml calibration_yaml serial_frames joystick_events camera_frames)
fi
command -v cargo-fuzz >/dev/null || cargo install cargo-fuzz --locked
cargo +nightly fuzz build >/dev/null
printf '| target | seconds | executions | per second | crashes |\n|---|---|---|---|---|\n' >target/fuzz-summary.md
status=0
for t in "${targets[@]}"; do
  work=target/corpus-work/$t
  mkdir -p "$work" "artifacts/$t"
  before=$(find "artifacts/$t" -type f | wc -l)
  log=target/fuzz-$t.log
  set +e
  cargo +nightly fuzz run "$t" "$work" "corpus/$t" -- -max_total_time="$secs" -rss_limit_mb=2048 -max_len=131072 -print_final_stats=1 >"$log" 2>&1
  rc=$?
  set -e
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  rate=$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | grep -o '[0-9]*$' | tail -1)
  crashes=$(( $(find "artifacts/$t" -type f | wc -l) - before ))
  if [ "$rc" -ne 0 ] || [ "$crashes" -gt 0 ]; then
    status=1
    echo "fuzz $t: exit $rc, $crashes new artefact(s) in fuzz/artifacts/$t (log $log)" >&2
  fi
  printf '| %s | %s | %s | %s | %s |\n' "$t" "$secs" "${runs:-?}" "${rate:-?}" "$crashes" | tee -a target/fuzz-summary.md
done
echo "summary: fuzz/target/fuzz-summary.md"
exit $status
