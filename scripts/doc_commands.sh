#!/usr/bin/env bash
# Runs every command of README.md's and docs/usage.md's code blocks (and the
# README's inline `cargo ...` commands) that needs no robot and no person, in
# the documents' order, in one scratch folder, so the documented examples keep
# working as written: a file one command writes is there for the next.
#
# Shortened so the whole takes a few minutes, and named as it runs: `cargo run
# --release [-p dcoach-host] --` and the bare `dcoach-robot` / `dcoach` run the
# suite's debug build (the numeric crates are optimised in it too); desk runs
# last --minutes 0.1 with --eval-episodes 2, `dcoach experiment` two seeds of
# 0.2 minutes, `eval` 2 tracks, `explore` and `--record-frames` 300 frames,
# `train-encoder` 2 epochs. `[--flag]` is run with the flag, `…` is a glob.
# A command this script neither runs nor skips with a reason fails the stage.
#
# Needs the debug dcoach-robot and dcoach, and the aarch64 robot build for
# `dcoach deploy --dry-run` (scripts/test.sh builds all three first).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
target=${CARGO_TARGET_DIR:-target}
[[ $target == /* ]] || target=$root/$target
# `dcoach deploy` runs cargo build from the scratch folder (inside the
# workspace, so cargo finds it) and looks for the binary under this folder.
export CARGO_TARGET_DIR=$target
ROBOT=$target/debug/dcoach-robot
DCOACH=$target/debug/dcoach
for b in "$ROBOT" "$DCOACH"; do
  [[ -x $b ]] || { echo "doc_commands: $b is missing: cargo build -p dcoach-robot --bin dcoach-robot -p dcoach-host --bin dcoach" >&2; exit 1; }
done
scratch=$target/doc-commands
rm -rf "$scratch"
mkdir -p "$scratch"
ln -s "$root/models" "$scratch/models"
ln -s "$root/config" "$scratch/config"
# The README's robot step 2: a robot.toml beside the binary.
cp "$root/config/robot.db21.toml" "$scratch/robot.toml"

# FILE: "FILE:LINE<TAB>COMMAND" for each command line in the file's code
# blocks (lines of sample output start with other words and are left out),
# and for README.md its inline `cargo ...` spans.
extract() {
  awk -v f="$1" -v inline="$2" '
    /^[ \t]*```/ { inside = !inside; next }
    inside {
      l = $0; sub(/^[ \t]+/, "", l)
      if (l ~ /^(cargo|dcoach|dcoach-robot|bash|sudo|scp|hw-check)( |$)/) print f ":" NR "\t" l
      next
    }
    inline == 1 {
      s = $0
      while (match(s, /`cargo [^`]*`/)) {
        print f ":" NR "\t" substr(s, RSTART + 1, RLENGTH - 2)
        s = substr(s, RSTART + RLENGTH)
      }
    }
  ' "$root/$1"
}

# Replaces flag $2's value with $3 in $1, or appends the flag.
set_flag() {
  local cmd=$1 flag=$2 value=$3
  if [[ " $cmd " =~ \ $flag\ [^\ ]+ ]]; then
    sed -E "s#(^| )$flag [^ ]+#\\1$flag $value#" <<<"$cmd"
  else
    echo "$cmd $flag $value"
  fi
}

ran=0
skipped=0
while IFS=$'\t' read -r where doc; do
  cmd=$(sed -E 's/[[:space:]]+#.*$//' <<<"$doc")
  why=""
  case $cmd in
    "bash scripts/test.sh"*) why="the test suite itself" ;;
    "bash scripts/setup.sh"*) why="the suite's first step" ;;
    "cargo build --release -p dcoach-robot --no-default-features --features drivers --target "*)
      why="the suite's robot-build stages build it" ;;
    sudo*|scp*|hw-check*) why="needs a Duckiebot" ;;
    "dcoach teach"*) why="a person teaches in the window: host-tools/tests/teach_window.rs drives it under Xvfb" ;;
    *...*) why="a placeholder (...)" ;;
  esac
  if [[ -n $why ]]; then
    echo "-- $where: $doc"
    echo "   skipped: $why"
    skipped=$((skipped + 1))
    continue
  fi
  cmd=$(sed -E 's/\[([^]]*)\]/\1/g; s/…/*/g' <<<"$cmd")
  cmd=$(sed -E 's#^cargo run --release -p dcoach-host --( |$)#DCOACH #; s#^cargo run --release( --)?( |$)#ROBOT #; s#^dcoach-robot( |$)#ROBOT #; s#^dcoach( |$)#DCOACH #; s/ +$//' <<<"$cmd")
  case $cmd in
    ROBOT*--help*|ROBOT*--version*|ROBOT*--print-settings*|"ROBOT bench"*) ;;
    ROBOT*--record-frames*) cmd=$(set_flag "$cmd" --frames 300) ;;
    ROBOT*) cmd=$(set_flag "$(set_flag "$cmd" --minutes 0.1)" --eval-episodes 2) ;;
    "DCOACH experiment"*)
      cmd=$(set_flag "$(set_flag "$cmd" --minutes 0.2)" --eval-episodes 2)
      if [[ $cmd =~ --seeds\ ([0-9]+)\.\.[0-9]+ ]]; then
        a=${BASH_REMATCH[1]}
        cmd=${cmd/"${BASH_REMATCH[0]}"/--seeds $a..$((a + 1))}
      fi ;;
    "DCOACH explore"*) cmd=$(set_flag "$cmd" --frames 300) ;;
    "DCOACH eval"*) cmd=$(set_flag "$cmd" --tracks 2) ;;
    "DCOACH train-encoder"*) cmd=$(set_flag "$cmd" --epochs 2) ;;
    DCOACH*) ;;
    *) echo "doc_commands: $where: \"$doc\": neither run nor skipped; teach scripts/doc_commands.sh how to run it, or why not" >&2
       exit 1 ;;
  esac
  cmd=${cmd/#ROBOT/\"\$ROBOT\"}
  cmd=${cmd/#DCOACH/\"\$DCOACH\"}
  echo "-- $where: $doc"
  echo "   runs: $cmd"
  start=$SECONDS
  if ! (cd "$scratch" && eval "$cmd") >"$scratch/.out" 2>&1; then
    tail -n 30 "$scratch/.out" >&2
    echo "doc_commands: $where: \"$doc\" failed (run in $scratch as: $cmd)" >&2
    exit 1
  fi
  # Whatever the command says it writes must be there.
  read -ra words <<<"$cmd"
  for ((i = 0; i + 1 < ${#words[@]}; i++)); do
    case ${words[i]} in
      --out|--save|--summary|--json|-o|">")
        f=${words[i + 1]}
        (cd "$scratch" && compgen -G "$f" >/dev/null) \
          || { echo "doc_commands: $where: \"$doc\" did not write $f" >&2; exit 1; } ;;
    esac
  done
  echo "   ok in $((SECONDS - start)) s: $(grep -v '^\s*$' "$scratch/.out" | tail -n 1 | cut -c1-110)"
  ran=$((ran + 1))
done < <(extract README.md 1; extract docs/usage.md 0)
echo "doc commands: $ran run, $skipped skipped (robot, person, the suite itself)"
(( ran >= 15 )) || { echo "doc_commands: only $ran commands found to run: is the extraction broken?" >&2; exit 1; }
rm -rf "$scratch"
