# Helpers for vcan test scripts (POSIX sh; busybox sh in the VM, dash/bash on
# a host). A test script loads them with:  . "$VCAN_LIB"
#
# Capturing with candump races with the traffic: a frame sent before candump
# has bound its socket is simply not seen. vcan_capture_start therefore sends
# a marker frame until candump has written it, and vcan_capture_stop sends an
# end marker and waits for it, so every frame sent between the two calls is
# in the file. The markers are extended frames with ID 1FFFFFFF (data "SYNC"
# and "END"); the reader on the host drops them (tests/vcan.rs).

VCAN_MARK_ID=1FFFFFFF
VCAN_MARK_SYNC=$VCAN_MARK_ID#53594E43
VCAN_MARK_END=$VCAN_MARK_ID#454E44

vcan_uptime() { cut -d' ' -f1 /proc/uptime; }

# vcan_wait_for FILE TEXT [tries]: polls (every 20 ms) until FILE contains TEXT.
vcan_wait_for() {
    _n=${3:-250}
    while [ "$_n" -gt 0 ]; do
        grep -q "$2" "$1" 2>/dev/null && return 0
        sleep 0.02
        _n=$((_n - 1))
    done
    echo "vcan_wait_for: '$2' never appeared in $1" >&2
    return 1
}

# vcan_capture_start FILE [FILTER]: candump -L of $VCAN_IF (optionally with a
# candump filter such as 7E0:7F0, to which the marker ID is added) into FILE.
vcan_capture_start() {
    _spec=$VCAN_IF
    [ -n "${2:-}" ] && _spec="$VCAN_IF,$2,$VCAN_MARK_ID:1FFFFFFF"
    : >"$1"
    candump -L "$_spec" >"$1" &
    VCAN_CAPTURE_PID=$!
    VCAN_CAPTURE_FILE=$1
    _tries=100
    while [ "$_tries" -gt 0 ]; do
        cansend "$VCAN_IF" "$VCAN_MARK_SYNC" || return 1
        vcan_wait_for "$1" "$VCAN_MARK_SYNC" 5 2>/dev/null && return 0
        _tries=$((_tries - 1))
    done
    echo "vcan_capture_start: candump on $VCAN_IF never saw the marker frame" >&2
    return 1
}

# vcan_capture_stop: sends the end marker, waits until candump has written it
# (so it has read everything before it), then stops candump.
vcan_capture_stop() {
    cansend "$VCAN_IF" "$VCAN_MARK_END" || return 1
    vcan_wait_for "$VCAN_CAPTURE_FILE" "$VCAN_MARK_END" || return 1
    kill "$VCAN_CAPTURE_PID"
    wait "$VCAN_CAPTURE_PID" 2>/dev/null || true
}
