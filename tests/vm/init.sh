#!/bin/sh
# /init of the vcan test VM (runs under busybox sh as PID 1).
#
# Built into the initramfs by tests/vm/vcan-run.py. It mounts the pseudo file
# systems, loads the CAN modules, lets guest-run.sh create the vcan
# interfaces and run the test script, then ships /vcan/result (the script's
# output files, its log and exit status) to the host as a base64 tar on the
# second serial port (ttyS1), prints the exit-status marker on the console
# (ttyS0) and powers off. Lines starting with @@VCAN: are read by the host.

PATH=/bin:/vcan/bin
export PATH

mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev 2>/dev/null || mdev -s
mount -t tmpfs -o mode=1777 tmpfs /tmp

echo "@@VCAN:init uptime=$(cut -d' ' -f1 /proc/uptime)"

# Kernel version, module list (VCAN_MODULES) from the cached base archive;
# the run's settings (VCAN_IFACES, VCAN_TIMEOUT, ...) from the per-run one.
set -a
. /vcan/base.sh
. /vcan/config.sh
set +a

rc=0
mkdir -p /vcan/result /vcan/out /tmp/work
for m in $VCAN_MODULES; do
    if ! out=$(insmod "/lib/modules/$m.ko" 2>&1); then
        echo "@@VCAN:error insmod $m.ko failed: $out"
        echo "insmod $m.ko failed: $out" >/vcan/result/harness-error
        rc=125
        break
    fi
done

if [ "$rc" -eq 0 ]; then
    VCAN_MODE=vm VCAN_SCRIPT=/vcan/script.sh VCAN_IN=/vcan/in VCAN_OUT=/vcan/out \
        VCAN_RESULT=/vcan/result VCAN_WORK=/tmp/work VCAN_LIB=/vcan/lib.sh \
        sh /vcan/guest-run.sh
    rc=$?
    # The script's output, on the console too, so console.log tells the story.
    if [ -s /vcan/result/script.log ]; then
        echo "@@VCAN:script-log-begin"
        cat /vcan/result/script.log
        echo "@@VCAN:script-log-end"
    fi
fi
echo "$rc" >/vcan/result/status
cp -a /vcan/out /vcan/result/files 2>/dev/null

# Results to the host: base64 of a tar between two markers on ttyS1. close()
# of the tty waits until the UART has sent everything.
{
    echo "@@VCAN:results-begin"
    tar -C /vcan/result -cf - . | base64
    echo "@@VCAN:results-end"
} >/dev/ttyS1

echo "@@VCAN:exit=$rc uptime=$(cut -d' ' -f1 /proc/uptime)"
sync
poweroff -f
# Not reached unless ACPI power-off failed; -no-reboot turns this into an exit.
reboot -f
