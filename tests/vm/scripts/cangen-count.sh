# cangen sends 1000 random frames, one per millisecond; candump captures them
# into $VCAN_OUT/capture.log. tests/vcan.rs counts them.
set -eu
. "$VCAN_LIB"

vcan_capture_start "$VCAN_OUT/capture.log"
cangen "$VCAN_IF" -g 1 -n 1000
vcan_capture_stop

echo "captured $(grep -c . "$VCAN_OUT/capture.log") lines (with the two markers)"
