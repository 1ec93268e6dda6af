# Shared by the command-line test scripts (cli_test.sh, sequence_test.sh): a scratch folder
# $dir removed on exit, pass/fail counters, and expect_error. Source it after `set -u`.
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fails=0
pass=0

ok() { pass=$((pass + 1)); }
bad() { fails=$((fails + 1)); echo "FAIL: $*"; }

# expect_error NAME EXIT_CODE OUTPUT -- COMMAND...: fails with that code, one stderr line
# naming the problem, and leaves neither OUTPUT nor a temporary file (ours are hidden,
# named after the output) behind in $dir or $dir/out.
expect_error() {
  local name=$1 code=$2 out=$3
  shift 4
  "$@" >"$dir/stdout" 2>"$dir/stderr"
  local rc=$?
  local lines
  lines=$(wc -l <"$dir/stderr")
  if [ "$rc" != "$code" ]; then bad "$name: exit $rc, expected $code ($(cat "$dir/stderr"))"; return; fi
  if [ "$lines" != 1 ]; then bad "$name: $lines stderr lines: $(cat "$dir/stderr")"; return; fi
  if ! grep -q "error:" "$dir/stderr"; then bad "$name: no 'error:' in: $(cat "$dir/stderr")"; return; fi
  if [ -e "$out" ]; then bad "$name: left $out behind"; return; fi
  if ls -a "$dir" "$dir/out" 2>/dev/null | grep -q -e sirvdb- -e '^\.[^.]'; then bad "$name: left a temporary file"; return; fi
  ok
}
