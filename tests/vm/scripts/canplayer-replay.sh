# Replays $VCAN_IN/drive.log (recorded on can0) onto vcan0 with the log's own
# timestamps while candump -L captures vcan0 into $VCAN_OUT/capture.log.
# tests/vcan.rs compares the capture with the log.
set -eu
. "$VCAN_LIB"

vcan_capture_start "$VCAN_OUT/capture.log"
t0=$(vcan_uptime)
# Real-time replay (no -t: that floods), loopback on (no -x: on vcan nobody
# would see the frames), log interface can0 sent on vcan0.
canplayer -I "$VCAN_IN/drive.log" "$VCAN_IF=can0"
t1=$(vcan_uptime)
vcan_capture_stop

echo "canplayer ran from uptime $t0 to $t1"
echo "captured $(grep -c . "$VCAN_OUT/capture.log") lines (with the two markers)"
