#!/bin/sh
# bench_row_adds' argument checks, and every variant's matrix bits equal to the scalar loop's on a
# small run (no timing asserted).
set -u
bin="$1"
fail=0
expect_refused() {
  if "$bin" "$@" >/dev/null 2>err.txt; then
    echo "accepted: $*"; fail=1
  elif ! grep -q "bench_row_adds:" err.txt; then
    echo "no message for: $*"; fail=1
  fi
}
expect_refused --samples
expect_refused --samples 0
expect_refused --samples -5
expect_refused --samples 1e3
expect_refused --samples 99999999999999999999
expect_refused --samples 2000001
expect_refused --repeats 1001
expect_refused --repeats nan
expect_refused --samples ../../etc/passwd
expect_refused --bogus
"$bin" --help | grep -q "usage: bench_row_adds" || { echo "no usage"; fail=1; }
out=$("$bin" --samples 3000 --repeats 1) || { echo "small run failed"; fail=1; }
echo "$out"
echo "$out" | grep -q "DIFFER" && { echo "a variant's bits differ"; fail=1; }
[ "$(echo "$out" | grep -c "bits equal")" -ge 2 ] || { echo "fewer than two variants compared"; fail=1; }
exit $fail
