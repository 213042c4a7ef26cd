#!/bin/sh
# Runs inside the vcan harness: start candump (log format, exits after as many frames as we send),
# wait until its raw socket is registered on vcan0 (/proc/net/can/rcvlist_all), send each FRAME
# with cansend, then print what candump saw.   candump_roundtrip.sh FRAME...
set -u
out=${MROBS_VCAN_OUT:?run me through tools/vcan/mrobs_vcan.py}
n=$#
timeout 20 candump -L -n "$n" vcan0 >"$out/candump.log" &
dump=$!
i=0
until grep -q '^ *vcan0 .* raw$' /proc/net/can/rcvlist_all 2>/dev/null; do
  i=$((i + 1))
  if [ $i -gt 1000 ] || ! kill -0 $dump 2>/dev/null; then
    echo "candump_roundtrip.sh: candump never registered on vcan0" >&2
    exit 2
  fi
  sleep 0.01
done
for f in "$@"; do
  cansend vcan0 "$f" || { echo "candump_roundtrip.sh: cansend vcan0 $f failed" >&2; exit 2; }
done
wait $dump
rc=$?
cat "$out/candump.log"
[ $rc -eq 0 ] || echo "candump_roundtrip.sh: candump exit $rc (timeout 124: frames missing)" >&2
exit $rc
