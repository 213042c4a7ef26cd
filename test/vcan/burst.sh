#!/bin/sh
# Runs inside the vcan harness: receiver first (waits until it signals readiness), then the 1 kHz
# sender; prints both JSON result lines. Exit 0 only when both tools report success.
#   burst.sh RX_BIN TX_BIN COUNT RATE_HZ
set -u
rx=$1 tx=$2 count=$3 rate=$4
out=${MROBS_VCAN_OUT:?run me through tools/vcan/mrobs_vcan.py}
ready=$out/rx.ready
rm -f "$ready"
"$rx" --iface vcan0 --count "$count" --ready-file "$ready" --timeout-s $((count / rate + 30)) >"$out/rx.json" &
rxpid=$!
i=0
while [ ! -e "$ready" ]; do
  i=$((i + 1))
  if [ $i -gt 1000 ] || ! kill -0 $rxpid 2>/dev/null; then
    echo "burst.sh: receiver never became ready" >&2
    kill $rxpid 2>/dev/null
    exit 2
  fi
  sleep 0.01
done
"$tx" --iface vcan0 --count "$count" --rate-hz "$rate" >"$out/tx.json"
txrc=$?
wait $rxpid
rxrc=$?
cat "$out/tx.json" "$out/rx.json"
echo "burst.sh: tx exit $txrc, rx exit $rxrc" >&2
[ $txrc -eq 0 ] && [ $rxrc -eq 0 ]
