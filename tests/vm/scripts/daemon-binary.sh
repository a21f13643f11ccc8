# The inertiad binary passed with --bin starts in the guest (its shared
# libraries, libgcc_s and libc, came along) and answers --help.
set -u
command -v inertiad
inertiad --help >"$VCAN_OUT/inertiad-help.txt" 2>&1
echo $? >"$VCAN_OUT/inertiad-status"
cat "$VCAN_OUT/inertiad-help.txt"
