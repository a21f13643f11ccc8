#!/bin/sh
# Creates the vcan interfaces and runs one test script; shared by both ways
# of running a vcan test (POSIX sh: busybox sh in the VM, dash/bash on a host).
#
#  * in the VM, /init (tests/vm/init.sh) calls it after loading the modules;
#  * on a host whose kernel has vcan, tests/vm/vcan-run.py calls it inside a
#    fresh network namespace (`unshare -n`), so the host's interfaces are
#    neither seen nor touched.
#
# Environment in (set by the caller):
#   VCAN_SCRIPT   the test script (run with sh, working directory VCAN_WORK)
#   VCAN_IN       directory with the test's input files (read-only by convention)
#   VCAN_OUT      directory for the script's output files (brought back to the host)
#   VCAN_RESULT   directory for script.log, status and timing
#   VCAN_WORK     scratch directory, the script's working directory
#   VCAN_IFACES   vcan interfaces to create (default "vcan0")
#   VCAN_MTU      their MTU (default 72: CAN FD capable; 16 = classic only)
#   VCAN_TIMEOUT  seconds before the script is killed (default 60)
#   VCAN_MODE     "vm" or "host", passed on to the script
#   VCAN_LIB      helper functions for the script (tests/vm/guest-lib.sh)
# The script sees all of these, plus VCAN_IF (the first interface).
# Exit status: the script's (124/137/143: killed by the timeout), 125 if an
# interface could not be created.

: "${VCAN_IFACES:=vcan0}" "${VCAN_MTU:=72}" "${VCAN_TIMEOUT:=60}"
export VCAN_SCRIPT VCAN_IN VCAN_OUT VCAN_RESULT VCAN_WORK VCAN_IFACES VCAN_MTU VCAN_TIMEOUT VCAN_MODE VCAN_LIB
mkdir -p "$VCAN_OUT" "$VCAN_RESULT" "$VCAN_WORK"

fail() {
    echo "guest-run: $*" >&2
    echo "$*" >"$VCAN_RESULT/harness-error"
    echo 125 >"$VCAN_RESULT/status"
    exit 125
}

ip link set lo up 2>/dev/null
for ifc in $VCAN_IFACES; do
    ip link add dev "$ifc" type vcan || fail "cannot create $ifc (ip link add dev $ifc type vcan)"
    ip link set dev "$ifc" mtu "$VCAN_MTU" || fail "cannot set the MTU of $ifc to $VCAN_MTU"
    ip link set dev "$ifc" up || fail "cannot bring $ifc up"
done
set -- $VCAN_IFACES
VCAN_IF=$1
export VCAN_IF

uptime_s() { cut -d' ' -f1 /proc/uptime; }
t0=$(uptime_s)
cd "$VCAN_WORK" || fail "cannot enter $VCAN_WORK"
timeout "$VCAN_TIMEOUT" sh "$VCAN_SCRIPT" >"$VCAN_RESULT/script.log" 2>&1 </dev/null
rc=$?
t1=$(uptime_s)
echo "$rc" >"$VCAN_RESULT/status"
echo "script_start=$t0 script_end=$t1" >"$VCAN_RESULT/timing"
exit "$rc"
