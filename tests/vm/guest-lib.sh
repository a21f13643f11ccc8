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
# VCAN_CAPTURE_ON=any captures every CAN interface instead (a socket bound to
# "any" survives its interface going down, or being deleted and re-added);
# VCAN_CAPTURE_OPTS adds candump options (e.g. "-d -r 8388608").
vcan_capture_start() {
    _spec=${VCAN_CAPTURE_ON:-$VCAN_IF}
    [ -n "${2:-}" ] && _spec="$_spec,$2,$VCAN_MARK_ID:1FFFFFFF"
    : >"$1"
    # shellcheck disable=SC2086 # options are words on purpose
    candump ${VCAN_CAPTURE_OPTS:-} -L "$_spec" >"$1" &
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

# vcan_event NAME: an event marker on the bus (extended ID 1FFFFFFE, NAME as
# ASCII data, at most 8 characters), so the capture has the instant of a
# script action (e.g. just before `ip link set down`) on the kernel's clock,
# the one every captured frame is stamped with. tests/vcan.rs reads them.
VCAN_EVENT_ID=1FFFFFFE
vcan_event() {
    _hex=$(printf '%s' "$1" | od -An -tx1 | tr -d ' \n')
    cansend "$VCAN_IF" "$VCAN_EVENT_ID#$_hex"
}

# vcan_daemon_start LOG ARGS...: `inertiad ARGS...` in the background with
# its log (stderr, INERTIAD_LOG=info unless set) in LOG; returns once it has
# opened its output socket (after the inputs), i.e. reads and sends.
vcan_daemon_start() {
    _log=$1
    shift
    INERTIAD_LOG=${INERTIAD_LOG:-info} inertiad "$@" 2>"$_log" &
    VCAN_DAEMON_PID=$!
    if ! vcan_wait_for "$_log" "opened.*link=Output"; then
        cat "$_log" >&2
        return 1
    fi
}

# vcan_daemon_stop STATUSFILE: SIGTERM to the daemon, waits for it to exit
# (at most 10 s) and writes its exit status to STATUSFILE.
vcan_daemon_stop() {
    kill -TERM "$VCAN_DAEMON_PID"
    _n=500
    while kill -0 "$VCAN_DAEMON_PID" 2>/dev/null && [ "$_n" -gt 0 ]; do
        # A zombie answers kill -0 too: wait reaps it below.
        grep -q '^State:.*Z' "/proc/$VCAN_DAEMON_PID/status" 2>/dev/null && break
        sleep 0.02
        _n=$((_n - 1))
    done
    _rc=0
    wait "$VCAN_DAEMON_PID" || _rc=$?
    echo "$_rc" >"$1"
}

# vcan_proc_cpu PID: utime+stime of PID in clock ticks (/proc/PID/stat
# fields 14 and 15, counted after the command name, which may hold spaces).
vcan_proc_cpu() {
    sed 's/^.*) //' "/proc/$1/stat" | awk '{ print $12 + $13 }'
}
