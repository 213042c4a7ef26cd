#!/bin/sh
# mrobs soak session: runs INSIDE the vcan0 harness (tools/vcan/mrobs_vcan.py: host network
# namespace or QEMU guest), started by tools/soak/mrobs_soak.py. In order:
#   1. mrobs-ecu --can vcan0 (real time, 1 kHz), waited for its start line;
#   2. mrobs-hostsim --can vcan0 --realtime ... (the plant; runs DURATION s, then exits);
#   3. meanwhile THIS shell is the memory sampler: every SAMPLE_S seconds it reads
#      /proc/<pid>/smaps_rollup (Rss, Anonymous) and /proc/<pid>/status (VmRSS, VmHWM, VmSize,
#      VmData, RssAnon, RssFile) of both processes into memory.csv and prints one progress line
#      (with host_sim's latest progress line);
#   4. after host_sim exited: a last sample of the ECU, then SIGTERM (it writes its stats).
# Exit: host_sim's exit code, or 20 + step when a step failed (21 scratch dir, 23 ECU start,
# 24 copy-out, 25 ECU exit code).
#
# usage: soak_session.sh OUTDIR ECU_EXE HOSTSIM_EXE SAMPLE_S -- HOSTSIM_ARGS...
# Environment knobs (measurements only; defaults are what the soak uses):
#   MROBS_SOAK_RT=0    no SCHED_FIFO (ECU 50, host_sim 40, ksoftirqd 60 in the guest)
#
# The sampler uses shell builtins only per sample (read from /proc, arithmetic) plus one `sleep`
# and one `tail` per period, at normal (CFS) priority below the two SCHED_FIFO processes, so it
# takes the emulated CPU only when both are idle.
set -u
out=$1 ecu=$2 hostsim=$3 sample_s=$4
shift 4
[ "${1:-}" = "--" ] && shift
# Scratch on the machine's own /tmp (tmpfs in the guest), copied to OUTDIR at the end: file I/O
# through the guest's 9p export during the run costs milliseconds per write under TCG.
work=$(mktemp -d /tmp/mrobs-soak.XXXXXX) || exit 21
cd "$work" || exit 21

uptime_s() { read -r up _rest </proc/uptime; echo "${up%.*}"; }

# A 10 ms ticker whenever neither node's 1 ms timer is armed (before the ECU started, after it
# stopped). Under the soak's `-icount shift=0,sleep=off` an idle guest's clock jumps straight to its
# next timer: waiting for host I/O (9p) with no near timer armed would jump guest time to the
# harness's `timeout` deadline (seen: 300 s in one wait, exit 124). With a 10 ms timer pending
# every jump is at most 10 ms.
tick_pid=""
ticker_start() { (while :; do sleep 0.01; done) & tick_pid=$!; }
ticker_stop() {
  if [ -n "$tick_pid" ]; then kill $tick_pid 2>/dev/null; wait $tick_pid 2>/dev/null; tick_pid=""; fi
}
ticker_start

# Executables and their libraries into the page cache first (demand paging over 9p mid-run
# costs milliseconds).
cat "$ecu" "$hostsim" >/dev/null 2>&1
for lib in $(ldd "$ecu" "$hostsim" 2>/dev/null | awk '/=>/ {print $3}' | sort -u); do cat "$lib" >/dev/null 2>&1; done

rt_ecu="" rt_hs=""
if [ "${MROBS_SOAK_RT:-1}" = "1" ] && chrt -f 50 true 2>/dev/null; then
  rt_ecu="chrt -f 50" rt_hs="chrt -f 40"
  # In the harness's QEMU guest (our own VM): softirq frame delivery above both nodes (as in
  # tools/demo/demo_session.sh: a deferred delivery must not wait behind CFS tasks for a tick).
  case "${MROBS_VCAN_TRANSPORT:-}" in
    "QEMU guest"*) for p in $(pgrep ksoftirqd); do chrt -f -p 60 "$p" 2>/dev/null; done ;;
  esac
fi

# 1. the ECU (chrt execs it: $! is the ECU's pid)
$rt_ecu "$ecu" --can vcan0 --stats-json "$work/ecu_stats.json" >ecu.stdout 2>ecu.stderr &
ecu_pid=$!
i=0
until grep -q "^mrobs-ecu: .* on vcan0" ecu.stderr 2>/dev/null; do
  if ! kill -0 $ecu_pid 2>/dev/null; then
    echo "soak_session: mrobs-ecu exited at start: $(tail -n 1 ecu.stderr)" >&2; ticker_stop; exit 23
  fi
  i=$((i + 1)); [ $i -gt 400 ] && { echo "soak_session: mrobs-ecu did not start within 20 s" >&2; kill $ecu_pid; ticker_stop; exit 23; }
  sleep 0.05
done
ticker_stop   # from here on the ECU's 1 ms timer bounds every jump of the guest clock

# 2. the plant (its progress lines go to a file; the sampler relays the latest one)
$rt_hs "$hostsim" --can vcan0 "$@" 2>hostsim.stderr &
hs_pid=$!
t0=$(uptime_s)

# 3. the sampler. memory.csv: t_s, proc, then from /proc/<pid>/smaps_rollup Rss and Anonymous (exact:
# counted by walking the page tables) and from /proc/<pid>/status VmRSS, VmHWM, VmSize, VmData,
# RssAnon, RssFile. The status RSS figures come from per-task counters that kernels before 6.2
# (the guest runs 6.1) fold into the process's total only every 64 page faults, so a few new pages
# can stay invisible there; VmSize/VmData (mapping sizes) are exact.
echo "t_s,proc,rss_kB,anon_kB,vmrss_kB,vmhwm_kB,vmsize_kB,vmdata_kB,rssanon_kB,rssfile_kB" >memory.csv
last=""
sample() { # $1 pid, $2 name, $3 t: appends one row; sets $last to "name RSS kB (HWM kB)"
  rss="" anon="" vmrss="" hwm="" size="" data="" ranon="" rfile=""
  [ -r /proc/$1/status ] || return 1
  while read -r key val _unit; do
    case $key in
      Rss:) rss=$val ;; Anonymous:) anon=$val ;;
    esac
  done </proc/$1/smaps_rollup
  while read -r key val _unit; do
    case $key in
      VmRSS:) vmrss=$val ;; VmHWM:) hwm=$val ;; VmSize:) size=$val ;; VmData:) data=$val ;;
      RssAnon:) ranon=$val ;; RssFile:) rfile=$val ;;
    esac
  done </proc/$1/status
  [ -n "$rss" ] && [ -n "$vmrss" ] || return 1
  echo "$3,$2,$rss,$anon,$vmrss,$hwm,$size,$data,$ranon,$rfile" >>memory.csv
  last="$2 RSS $rss kB (HWM $hwm)"
}
next=0
while kill -0 $hs_pid 2>/dev/null; do
  now=$(uptime_s)
  t=$((now - t0))
  if [ $t -ge $next ]; then
    sample $hs_pid hostsim $t && m_hs=$last || m_hs="hostsim gone"
    sample $ecu_pid ecu $t && m_ecu=$last || m_ecu="ecu gone"
    prog=$(grep "t = " hostsim.stderr 2>/dev/null | tail -n 1 | sed 's/^mrobs-hostsim: //')
    echo "soak: ${t} s: ${m_ecu}, ${m_hs}; host_sim ${prog:-starting}"
    next=$((next + sample_s))
  fi
  sleep 1
done
wait $hs_pid
rc=$?
t=$(($(uptime_s) - t0))
sample $ecu_pid ecu_end $t || true
cat hostsim.stderr >&2

# 4. stop the ECU: it writes its statistics on SIGTERM
ticker_start
kill -TERM $ecu_pid 2>/dev/null
wait $ecu_pid
ecu_rc=$?
cat ecu.stdout
if [ $ecu_rc -ne 0 ]; then
  echo "soak_session: mrobs-ecu exit code $ecu_rc: $(tail -n 1 ecu.stderr)" >&2
  [ $rc -eq 0 ] && rc=25
fi
cp -p "$work"/* "$out"/ || { echo "soak_session: cannot copy results to $out" >&2; rc=24; }
cd / && rm -rf "$work"
ticker_stop
exit $rc
