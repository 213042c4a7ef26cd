#!/bin/sh
# Allocation test session (inside the vcan harness): the demo session twice, 1 s and 3 s, with the
# malloc-counting shim preloaded into mrobs-hostsim and mrobs-ecu only; counts in OUT/<d>/counts/.
# usage: alloc_session.sh OUT SHIM ECU HOSTSIM DESIGN
set -u
out=$1 shim=$2 ecu=$3 hs=$4 design=$5
for d in 1 3; do
  mkdir -p "$out/$d/counts"
  # wrappers so that only the two processes under test get the shim
  cat >"$out/$d/ecu.sh" <<W
#!/bin/sh
MROBS_MALLOC_COUNT_DIR=$out/$d/counts LD_PRELOAD=$shim exec $ecu "\$@"
W
  cat >"$out/$d/hs.sh" <<W
#!/bin/sh
MROBS_MALLOC_COUNT_DIR=$out/$d/counts LD_PRELOAD=$shim exec $hs "\$@"
W
  chmod +x "$out/$d/ecu.sh" "$out/$d/hs.sh"
  MROBS_DEMO_CANDUMP=0 sh "$(dirname "$0")/../../tools/demo/demo_session.sh" "$out/$d" "$out/$d/ecu.sh" "$out/$d/hs.sh" lockstep -- \
    --duration $d --design "$design" --record r.csv --stats s.json --lcm-log d.lcm \
    --lcm-url 'udpm://239.255.76.67:7667?ttl=0' --quiet || exit $?
done
