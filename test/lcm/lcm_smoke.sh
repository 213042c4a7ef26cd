#!/bin/sh
# Runs inside an isolated network (a namespace of the test's own, or the vcan guest): Python
# subscriber first (waits until it signals readiness), then the C publisher; prints both JSON lines.
#   lcm_smoke.sh PUB_BIN SUB_PY OUT_DIR URL COUNT RATE_HZ
set -u
pub=$1 sub=$2 out=$3 url=$4 count=$5 rate=$6
py=${MROBS_PYTHON:-python3}
ready=$out/sub.ready
rm -f "$ready" "$out/smoke.lcm"
"$py" "$sub" --url "$url" --count "$count" --ready-file "$ready" --timeout-s $((count / rate + 30)) >"$out/sub.json" &
subpid=$!
i=0
while [ ! -e "$ready" ]; do
  i=$((i + 1))
  if [ $i -gt 3000 ] || ! kill -0 $subpid 2>/dev/null; then
    echo "lcm_smoke.sh: subscriber never became ready" >&2
    kill $subpid 2>/dev/null
    exit 2
  fi
  sleep 0.01
done
"$pub" --url "$url" --log "$out/smoke.lcm" --channel MROBS_SMOKE --count "$count" --rate-hz "$rate" >"$out/pub.json"
pubrc=$?
wait $subpid
subrc=$?
cat "$out/pub.json" "$out/sub.json"
echo "lcm_smoke.sh: publisher exit $pubrc, subscriber exit $subrc" >&2
[ $pubrc -eq 0 ] && [ $subrc -eq 0 ]
