#!/usr/bin/env bash
# Runs every libFuzzer target for SECONDS each on a copy of its committed seed corpus
# (tests/fuzz/corpus/TARGET; fuzz_snc also gets the shipped models) and prints, per target,
# the executions, the coverage reached and any finding. Exit 1 if a target found a crash.
#   scripts/fuzz.sh BUILD_FUZZ_DIR SECONDS   (FUZZ_TARGETS="fuzz_ply ..." for a subset)
# (build it with: CC=clang CXX=clang++ cmake -S . -B build-fuzz -DSIRVDB_FUZZ=ON &&
#  cmake --build build-fuzz --target fuzz_ply ...)
set -uo pipefail
cd "$(dirname "$0")/.."
bdir=$(cd "${1:?usage: scripts/fuzz.sh BUILD_FUZZ_DIR SECONDS}" && pwd)
secs=${2:-30}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
found=0
# third-party leaks and UB are not ours to fix: suppressed, each with its reason, in the file
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=0:allocator_may_return_null=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:suppressions=$PWD/tests/ubsan.supp}
printf '%-16s %10s %8s %8s  %s\n' target execs cov ft findings
for t in ${FUZZ_TARGETS:-fuzz_ply fuzz_mesh_sniff fuzz_snc fuzz_octree fuzz_sirz fuzz_sirs fuzz_mesh fuzz_vdb fuzz_roundtrip fuzz_sealed fuzz_sir_pack}; do
  exe=$bdir/tests/fuzz/$t
  [ -x "$exe" ] || { echo "fuzz.sh: $exe not built" >&2; found=1; continue; }
  mkdir -p "$work/$t/corpus" "$work/$t/art"
  cp tests/fuzz/corpus/$t/* "$work/$t/corpus/" 2>/dev/null || true
  extra=()
  [ $t = fuzz_snc ] && extra=(models)
  # a unit slower than libFuzzer's default 10 s is not a finding unless it reaches the
  # timeout: fuzz_roundtrip runs the whole codec on the instrumented C reference, and a
  # random model's decode with its surface reruns takes 5-18 s on a loaded 2-core machine
  (cd "$work/$t" && "$exe" -max_total_time="$secs" -timeout=25 -report_slow_units=25 -rss_limit_mb=2048 -print_final_stats=1 \
      -artifact_prefix="$work/$t/art/" corpus "${extra[@]/#/$OLDPWD/}" >log 2>&1)
  rc=$?
  execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$work/$t/log" | grep -o '[0-9]*$')
  cov=$(grep -o 'cov: [0-9]*' "$work/$t/log" | tail -1 | grep -o '[0-9]*')
  ft=$(grep -o 'ft: [0-9]*' "$work/$t/log" | tail -1 | grep -o '[0-9]*')
  arts=$(ls "$work/$t/art" | wc -l)
  note=none
  if [ $rc != 0 ] || [ "$arts" != 0 ]; then
    found=1; note="rc $rc, $arts artifact(s): $(grep -m1 -E 'ERROR|SUMMARY|deadly' "$work/$t/log")"
    mkdir -p fuzz-findings && cp -r "$work/$t/art" "fuzz-findings/$t" && cp "$work/$t/log" "fuzz-findings/$t.log"
  fi
  printf '%-16s %10s %8s %8s  %s\n' $t "${execs:-?}" "${cov:-?}" "${ft:-?}" "$note"
  # the finding's input in the log (a CI clone's fuzz-findings/ is gone with it): up to
  # 3 KiB of each artifact, base64, to rebuild with `base64 -d`
  for a in "$work/$t/art"/*; do
    [ -f "$a" ] || continue
    echo "  $(basename "$a"), $(stat -c %s "$a") bytes, base64 (first 3 KiB): $(head -c 3072 "$a" | base64 -w0)"
  done
done
exit $found
