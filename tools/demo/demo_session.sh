#!/bin/sh
# mrobs demo session: runs INSIDE the vcan0 harness (tools/vcan/mrobs_vcan.py: host network
# namespace or QEMU guest), started by tools/demo/mrobs_demo.py. Brings up, in order:
#   1. candump -l on vcan0 (the independent capture), waited for in /proc/net/can/rcvlist_all;
#   2. mrobs-ecu --can vcan0 [--lockstep], waited for its start line (socket bound, table checked);
#   3. mrobs-hostsim --can vcan0 ... (the plant; runs the scenario, then exits);
# then stops the ECU (SIGTERM: it writes its stats) and candump (SIGINT), and exits with
# hostsim's exit code (or 20 + step when a step failed to start).
#
# usage: demo_session.sh OUTDIR ECU_EXE HOSTSIM_EXE ECU_MODE_ARGS -- HOSTSIM_ARGS...
#   ECU_MODE_ARGS is one word: "lockstep" or "realtime".
# Environment knobs (for measurements; the defaults are what the demo and the tests use):
#   MROBS_DEMO_CANDUMP=0        no candump capture
#   MROBS_DEMO_RT=0             no SCHED_FIFO for the ECU and ksoftirqd; MROBS_DEMO_ECU_RT=0 ECU only
#   MROBS_DEMO_CANDUMP_PREFIX   command prefix for candump (e.g. "nice -n 5")
#   MROBS_DEMO_DEBUG=1          print the scheduling policies on stderr
#   MROBS_DEMO_ECU_ARGS         more mrobs-ecu options (set by mrobs_demo.py: --bias-store PATH)
set -u
out=$1 ecu=$2 hostsim=$3 mode=$4
shift 4
[ "${1:-}" = "--" ] && shift
# Everything is written to a scratch dir on the machine's own /tmp (tmpfs in the guest) and
# copied to OUTDIR at the end: file I/O through the guest's 9p export during the run costs
# milliseconds per write under TCG and would show up as latency. Relative paths in
# HOSTSIM_ARGS are relative to that scratch dir.
work=$(mktemp -d /tmp/mrobs-demo.XXXXXX) || exit 21
cd "$work" || exit 21
t0=$(cut -d' ' -f1 /proc/uptime)

count_rx() { grep -c . /proc/net/can/rcvlist_all 2>/dev/null || echo 0; }

# Pull both executables (and the libraries they map) into the page cache first: in the guest the
# root is 9p, and demand-paging code over 9p in the middle of the first sample costs milliseconds.
cat "$ecu" "$hostsim" >/dev/null 2>&1
for lib in $(ldd "$ecu" "$hostsim" 2>/dev/null | awk '/=>/ {print $3}' | sort -u); do cat "$lib" >/dev/null 2>&1; done

# 1. capture: -l writes candump-<date>.log in the cwd; a large receive buffer so a busy emulated
#    CPU cannot make candump drop frames (-d would report drops on stdout).
cd_pid=""
if [ "${MROBS_DEMO_CANDUMP:-1}" = "1" ]; then
  n0=$(count_rx)
  ${MROBS_DEMO_CANDUMP_PREFIX:-} candump -l -r 4194304 vcan0 &
  cd_pid=$!
  i=0
  while [ "$(count_rx)" -le "$n0" ]; do
    i=$((i + 1)); [ $i -gt 200 ] && { echo "demo_session: candump did not start" >&2; kill $cd_pid; exit 22; }
    sleep 0.05
  done
fi

# Inside the harness's QEMU guest (our own VM, nothing else runs there): frame delivery that the
# kernel defers to ksoftirqd (it does once softirq work exceeds its budget, which the slow
# emulated CPU hits) must not queue behind the CFS tasks (candump, the plant) for a 4 ms tick:
# run ksoftirqd above the ECU, as real-time Linux setups do. Never done on the host transport.
case "${MROBS_VCAN_TRANSPORT:-}" in
  "QEMU guest"*)
    if [ "${MROBS_DEMO_RT:-1}" = "1" ]; then
      for p in $(pgrep ksoftirqd); do chrt -f -p 60 "$p" 2>/dev/null; done
    else
      for p in $(pgrep ksoftirqd); do chrt -o -p 0 "$p" 2>/dev/null; done
    fi ;;
esac

# 2. the ECU
ecu_args="--can vcan0 --stats-json $work/ecu_stats.json"
# lock-step: host_sim sends a sample's frames back to back and never stalls between them on
# purpose, so the ECU's half-sample wait limit only has to ride out emulation hiccups: 2 s.
[ "$mode" = "lockstep" ] && ecu_args="$ecu_args --lockstep --lockstep-wait-ms 2000"
# extra ECU options from tools/demo/mrobs_demo.py (e.g. --bias-store PATH; words without spaces)
[ -n "${MROBS_DEMO_ECU_ARGS:-}" ] && ecu_args="$ecu_args $MROBS_DEMO_ECU_ARGS"
# The ECU is the real-time task: SCHED_FIFO when allowed (root, as in the guest), so that a frame's
# arrival preempts candump and the plant on a single CPU, as the ECU's scheduler would.
rt=""
[ "${MROBS_DEMO_RT:-1}" = "1" ] && [ "${MROBS_DEMO_ECU_RT:-1}" = "1" ] && chrt -f 50 true 2>/dev/null && rt="chrt -f 50"
$rt "$ecu" $ecu_args >ecu.stdout 2>ecu.stderr &
ecu_pid=$!
i=0
until grep -q "^mrobs-ecu: .* on vcan0" ecu.stderr 2>/dev/null; do
  if ! kill -0 $ecu_pid 2>/dev/null; then
    echo "demo_session: mrobs-ecu exited at start: $(tail -n 1 ecu.stderr)" >&2
    [ -n "$cd_pid" ] && kill -INT $cd_pid; exit 23
  fi
  i=$((i + 1)); [ $i -gt 400 ] && { echo "demo_session: mrobs-ecu did not start within 20 s" >&2; kill $ecu_pid $cd_pid; exit 23; }
  sleep 0.05
done
t1=$(cut -d' ' -f1 /proc/uptime)

[ -n "${MROBS_DEMO_DEBUG:-}" ] && { chrt -p $ecu_pid; [ -n "$cd_pid" ] && chrt -p $cd_pid; for p in $(pgrep ksoftirqd); do chrt -p $p; done; } >&2
# 3. the plant
"$hostsim" --can vcan0 "$@"
rc=$?
t2=$(cut -d' ' -f1 /proc/uptime)

kill -TERM $ecu_pid 2>/dev/null
wait $ecu_pid
ecu_rc=$?
if [ -n "$cd_pid" ]; then
  # let candump drain its socket queue: stop it once its log stopped growing (at most ~5 s)
  last=-1 i=0
  while [ $i -lt 25 ]; do
    size=$(cat candump-*.log 2>/dev/null | wc -c)
    [ "$size" = "$last" ] && break
    last=$size i=$((i + 1))
    sleep 0.2
  done
  kill -INT $cd_pid 2>/dev/null
  wait $cd_pid
fi
echo "{\"setup_s\": $(echo "$t1 - $t0" | awk '{print $1 - $3}'), \"hostsim_s\": $(echo "$t2 - $t1" | awk '{print $1 - $3}'), \"hostsim_rc\": $rc, \"ecu_rc\": $ecu_rc}" >session.json
cat ecu.stdout
if [ $ecu_rc -ne 0 ]; then
  echo "demo_session: mrobs-ecu exit code $ecu_rc: $(tail -n 1 ecu.stderr)" >&2
  [ $rc -eq 0 ] && rc=25
fi
cp -p "$work"/* "$out"/ || { echo "demo_session: cannot copy results to $out" >&2; rc=24; }
cd / && rm -rf "$work"
exit $rc
