# The daemon on CAN FD signing its broadcasts with SecOC ([can.output_secoc],
# docs/e2e.md; tests/vcan.rs:
# daemon_on_vcan_signs_its_fd_broadcasts_with_the_persisted_trip), in two
# runs on one state directory: canplayer plays $VCAN_IN/drive-fd.log each
# time, the daemon (trip 1, then restarted: trip 2) broadcasts, candump -L
# captures the bus. The key is the systemd credential `inertiad-secoc-key`
# ($CREDENTIALS_DIRECTORY), as the packaged unit gives it. Back to the host:
# capture<run>.log, daemon<run>.log, status<run>, trip<run>.json.
set -eu
. "$VCAN_LIB"

cp "$VCAN_IN/inertiad.toml" "$VCAN_IN/reference_vehicle_fd.dbc" "$VCAN_IN/inertiad_fd.dbc" .
rm -rf state creds
mkdir creds
cp "$VCAN_IN/secoc-key" creds/inertiad-secoc-key
CREDENTIALS_DIRECTORY=$PWD/creds
export CREDENTIALS_DIRECTORY

for run in 1 2; do
    vcan_capture_start "$VCAN_OUT/capture$run.log"
    vcan_daemon_start "$VCAN_OUT/daemon$run.log" run --config inertiad.toml
    cp state/secoc-trip.json "$VCAN_OUT/trip$run.json"
    canplayer -I "$VCAN_IN/drive-fd.log" "$VCAN_IF=can0"
    # Two more update periods, so the last frames' update goes out.
    sleep 0.25
    vcan_daemon_stop "$VCAN_OUT/status$run"
    vcan_capture_stop
    echo "run $run: daemon exit $(cat "$VCAN_OUT/status$run")"
done
