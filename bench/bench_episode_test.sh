#!/bin/sh
# bench_episode's own checks (ctest): bad arguments are refused with a message, and the
# fingerprint of a run is the same on one thread and on two, with and without the opponent.
set -u
bin=$1
fail=0
refuse() {
  if "$bin" "$@" >/dev/null 2>err.txt; then
    echo "accepted: $*"; fail=1
  elif ! grep -q 'bench_episode:' err.txt; then
    echo "no message for: $*"; fail=1
  fi
}
refuse --episodes 1x
refuse --episodes 0
refuse --episodes -5
refuse --episodes 99999999999999999999
refuse --particles nan
refuse --particles 0
refuse --threads 0
refuse --policies foo
refuse --policies ball,,pointing
refuse --policies ../ball
refuse --episodes
refuse --bogus
"$bin" --help | grep -q usage || { echo "--help prints no usage"; fail=1; }
for opp in "" --opponent; do
  one=$("$bin" --episodes 6 --particles 50 --policies ball,random --threads 1 $opp | awk 'NR>2{print $1, $NF}')
  two=$("$bin" --episodes 6 --particles 50 --policies ball,random --threads 2 $opp | awk 'NR>2{print $1, $NF}')
  [ -n "$one" ] || { echo "no rows${opp:+ with $opp}"; fail=1; }
  [ "$one" = "$two" ] || { echo "fingerprints differ between 1 and 2 threads${opp:+ with $opp}: $one / $two"; fail=1; }
done
rm -f err.txt
exit $fail
