# The daemon on vcan0 with its seat-belt input secured by SecOC (Toyota's
# layout, docs/e2e.md), in two runs on one state directory (tests/vcan.rs:
# daemon_on_vcan_with_secoc_accepts_no_forged_or_replayed_frame):
#
#   run 1 (trip 1): $VCAN_IN/drive-1.log (its belt frames secured in trip 1)
#          while, from event FLOOD to event CLEAN (FLOOD_S seconds), cangen
#          floods the belts' ID 320 with random 8-byte frames; then (event
#          REPLAY) the drive's start as candump recorded it (the input IDs'
#          frames before FLOOD) played again: old freshness values.
#   run 2 (trip 2, the daemon restarted): $VCAN_IN/drive-2.log (the drive
#          goes on, its belt frames secured in trip 2, as the sender after
#          a new start; in the middle Toyota's synchronisation message on
#          00F, and the belts from its reset counter), then (event REPLAY)
#          the same recording again.
#
# The key is the systemd credential `inertiad-secoc-key`
# ($CREDENTIALS_DIRECTORY), as the packaged unit gives it. Back to the
# host: capture<run>.log.gz (the input, sync and VIPE IDs and the markers of the
# run's capture, gzip: the serial line is slow), daemon<run>.log,
# status<run>, trip<run>.json (the state directory's trip counter after
# the start), count<run> (every frame captured) and drops<run> (candump's
# DROPCOUNT lines).
set -eu
. "$VCAN_LIB"
[ -f "$VCAN_IN/params.sh" ] && . "$VCAN_IN/params.sh"
: "${FLOOD_AT_S:=6}" "${FLOOD_S:=60}" "${FLOOD_GAP_MS:=5}"

cp "$VCAN_IN/inertiad.toml" "$VCAN_IN/reference_vehicle.dbc" "$VCAN_IN/inertiad.dbc" .
rm -rf state creds
mkdir creds
cp "$VCAN_IN/secoc-key" creds/inertiad-secoc-key
CREDENTIALS_DIRECTORY=$PWD/creds
export CREDENTIALS_DIRECTORY

# The capture's input frames before the FLOOD marker (hex of "FLOOD"), as
# a candump log canplayer can play on vcan0 again.
recording() {
    awk '/ 1FFFFFFE#464C4F4F44$/ { exit } / (200|210|300|320)#/ { print }' "$1"
}

for run in 1 2; do
    full=$VCAN_WORK/full$run.log
    VCAN_CAPTURE_OPTS="-d -r 8388608" vcan_capture_start "$full"
    vcan_daemon_start "$VCAN_OUT/daemon$run.log" run --config inertiad.toml
    cp state/secoc-trip.json "$VCAN_OUT/trip$run.json"
    if [ "$run" = 1 ]; then
        canplayer -I "$VCAN_IN/drive-1.log" "$VCAN_IF=can0" &
        player=$!
        sleep "$FLOOD_AT_S"
        vcan_event FLOOD
        cangen "$VCAN_IF" -g "$FLOOD_GAP_MS" -I 320 -L 8 -D r &
        flood=$!
        sleep "$FLOOD_S"
        kill "$flood"
        wait "$flood" || true
        vcan_event CLEAN
        wait "$player"
        recording "$full" >"$VCAN_WORK/recorded.log"
    else
        canplayer -I "$VCAN_IN/drive-2.log" "$VCAN_IF=can0"
    fi
    vcan_event REPLAY
    canplayer -I "$VCAN_WORK/recorded.log" "$VCAN_IF=$VCAN_IF"
    sleep 0.25
    vcan_daemon_stop "$VCAN_OUT/status$run"
    vcan_capture_stop
    grep -c . "$full" >"$VCAN_OUT/count$run"
    grep DROPCOUNT "$full" >"$VCAN_OUT/drops$run" || true
    grep -E ' (00F|200|210|300|320|6A[0-467]|1FFFFFFE|1FFFFFFF)#' "$full" | gzip >"$VCAN_OUT/capture$run.log.gz"
    echo "run $run: captured $(cat "$VCAN_OUT/count$run") lines, recording $(grep -c . "$VCAN_WORK/recorded.log")"
done
