# The daemon on vcan0 (input and output on the same interface), fed by
# canplayer in real time, in two runs with a SIGTERM and a restart between
# them (tests/vcan.rs: daemon_on_vcan_matches_replay_degrades_on_gaps_and_restores):
#
#   run 1: $VCAN_IN/drive-a.log (a clean drive) -> capture1.log, daemon1.log,
#          status1, estimate1.json (the state file after SIGTERM), cpu1.txt
#          (the daemon's CPU time and memory over the replay)
#   run 2: the same state directory; $VCAN_IN/drive-b.log (the drive goes on,
#          with gaps in the sensor frames) -> capture2.log, daemon2.log,
#          status2, estimate2.json, cpu2.txt
#
# candump captures the whole bus, the daemon's broadcasts and the replayed
# frames alike, on the kernel's clock; the host compares.
set -eu
. "$VCAN_LIB"

cp "$VCAN_IN/inertiad.toml" "$VCAN_IN/reference_vehicle.dbc" "$VCAN_IN/inertiad.dbc" .
rm -rf state

for run in 1 2; do
    drive=$VCAN_IN/drive-a.log
    [ "$run" = 2 ] && drive=$VCAN_IN/drive-b.log
    vcan_capture_start "$VCAN_OUT/capture$run.log"
    vcan_daemon_start "$VCAN_OUT/daemon$run.log" run --config inertiad.toml
    t0=$(vcan_uptime)
    d0=$(vcan_proc_cpu "$VCAN_DAEMON_PID")
    canplayer -I "$drive" "$VCAN_IF=can0"
    d1=$(vcan_proc_cpu "$VCAN_DAEMON_PID")
    t1=$(vcan_uptime)
    # The daemon's CPU time over the replay (clock ticks of 10 ms) and memory.
    {
        echo "seconds=$(echo "$t1 $t0" | awk '{ print $1 - $2 }')"
        echo "daemon_ticks=$((d1 - d0))"
        awk '$1 == "VmRSS:" { print "rss_kb=" $2 } $1 == "VmHWM:" { print "hwm_kb=" $2 }' \
            "/proc/$VCAN_DAEMON_PID/status"
    } >"$VCAN_OUT/cpu$run.txt"
    # Two more update periods, so the last frames' update goes out.
    sleep 0.25
    vcan_daemon_stop "$VCAN_OUT/status$run"
    vcan_capture_stop
    cp state/estimate.json "$VCAN_OUT/estimate$run.json" 2>/dev/null || true
    echo "run $run: canplayer from uptime $t0 to $t1, daemon exit $(cat "$VCAN_OUT/status$run")"
    ls -l state
done
