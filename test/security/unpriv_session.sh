#!/bin/sh
# Runs INSIDE the vcan0 harness as root (tools/vcan/mrobs_vcan.py; QEMU guest on CI): mrobs-ecu
# without privileges against mrobs-hostsim in lock-step, for test_ecu_unprivileged.py.
#   usage: unpriv_session.sh OUTDIR ECU_EXE HOSTSIM_EXE DURATION_S
# Cases (each leaves <case>.proc = the ECU's /proc/PID/status id/capability lines once its socket
# is bound, <case>.ecu_rc, <case>.ecu.stdout/.stderr, and for the runs <case>.hostsim.json,
# <case>.ecu.json):
#   unpriv  started as uid/gid 65534 by setpriv (no groups, empty inheritable and bounding
#           capability sets, no-new-privs): the ECU never had a privilege;
#   runas   started as root with --run-as 65534:65534: it drops after opening the socket;
#   root    started as root without --run-as (control: the /proc reading does see root);
#   badrun  uid 65534 asking --run-as 1000: must refuse with exit 4 and one line;
#   badspec root asking --run-as 0 (not an unprivileged id): likewise.
set -u
out=$1 ecu=$2 hostsim=$3 dur=$4
work=$(mktemp -d /tmp/mrobs-unpriv.XXXXXX) || exit 21
# the unprivileged ECU writes its --stats-json here (tmpfs in the guest)
chmod 0755 "$work"; mkdir "$work/ecu"; chown 65534:65534 "$work/ecu"
cd "$work" || exit 21
drop="setpriv --reuid=65534 --regid=65534 --clear-groups --inh-caps=-all --bounding-set=-all --no-new-privs --"

start_ecu() { # case, then the command prefix and arguments
  c=$1; shift
  "$@" >"$c.ecu.stdout" 2>"$c.ecu.stderr" &
  pid=$!
  i=0
  until grep -q "^mrobs-ecu: .* on vcan0" "$c.ecu.stderr" 2>/dev/null; do
    if ! kill -0 $pid 2>/dev/null; then wait $pid; echo $? >"$c.ecu_rc"; pid=""; return 1; fi
    i=$((i + 1)); [ $i -gt 400 ] && { kill $pid; echo "unpriv_session: $c: mrobs-ecu did not start in 20 s" >&2; exit 23; }
    sleep 0.05
  done
  grep -E '^(Uid|Gid|Groups|CapInh|CapPrm|CapEff|CapBnd|CapAmb|NoNewPrivs|Seccomp):' "/proc/$pid/status" >"$c.proc"
  return 0
}

stop_ecu() {
  kill -TERM $pid 2>/dev/null
  wait $pid
  echo $? >"$1.ecu_rc"
}

rc=0
for c in unpriv runas; do
  if [ $c = unpriv ]; then
    start_ecu $c $drop "$ecu" --can vcan0 --lockstep --lockstep-wait-ms 2000 --stats-json "$work/ecu/$c.ecu.json" || { rc=24; continue; }
  else
    start_ecu $c "$ecu" --can vcan0 --lockstep --lockstep-wait-ms 2000 --run-as 65534:65534 \
      --stats-json "$work/ecu/$c.ecu.json" || { rc=24; continue; }
  fi
  # generous reply limit (> the ECU's 2 s half-sample wait): a loaded emulated guest may stall
  "$hostsim" --can vcan0 --lockstep --reply-timeout-ms 5000 --duration "$dur" --stats "$c.hostsim.json" --quiet >"$c.hostsim.stdout" 2>"$c.hostsim.stderr"
  echo $? >"$c.hostsim_rc"
  stop_ecu $c
  cp "$work/ecu/$c.ecu.json" . 2>/dev/null
done
# control: root without --run-as keeps root (so the reading above is not vacuous)
if start_ecu root "$ecu" --can vcan0 --lockstep; then stop_ecu root; fi
# an unprivileged process cannot switch to another uid: refused before the loop
start_ecu badrun $drop "$ecu" --can vcan0 --lockstep --run-as 1000 && { stop_ecu badrun; echo "unpriv_session: badrun started" >&2; rc=25; }
# a malformed --run-as (uid 0 is root) is refused too
start_ecu badspec "$ecu" --can vcan0 --lockstep --run-as 0 && { stop_ecu badspec; echo "unpriv_session: badspec started" >&2; rc=27; }
cp -p "$work"/*.* "$out"/ || { echo "unpriv_session: cannot copy results to $out" >&2; rc=26; }
cd / && rm -rf "$work"
exit $rc
