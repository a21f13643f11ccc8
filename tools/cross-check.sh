#!/bin/sh
# The same numbers on every architecture (README, "Determinism contract"):
# the release binary cross-built for each ARM target runs under qemu-user and
# must write, byte for byte, what the amd64 (build host) binary writes in the
# same run:
#
#  * `simulate` of every scenario in tests/scenarios/ and
#    tests/scenarios/boarding/ (the reference vehicle) and
#    tests/scenarios/mpv7/ (the seven-seat MPV of config/mpv7.toml): the
#    candump log and the truth JSON;
#  * `replay --json -o OUT.log` of each of those logs (the host's) and of the
#    bundled drive (tests/data/drives/): the JSON lines and the broadcast log;
#  * the bundled drive and boarded configuration F once more with the Monte
#    Carlo allocator (its draws, Phi^-1 and the ziggurat; the ledger's
#    evidence).
#
# Usage: tools/cross-check.sh [TRIPLE ...]
# (default: aarch64-unknown-linux-gnu armv7-unknown-linux-gnueabihf)
#
# Needs what systemd/build-deb.sh --target needs (rustup targets, Debian's
# cross gcc and libc6-dev-*-cross, qemu-user). Exits 1 at the first file
# that differs, showing where. Everything it writes is in a temporary
# directory, removed at exit.
set -eu
cd "$(dirname "$0")/.."
targets=${*:-aarch64-unknown-linux-gnu armv7-unknown-linux-gnueabihf}

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
elapsed() { echo $(($(date +%s) - $1)); }

# One configuration for every run, with absolute DBC paths (the built-in
# default would give way to an installed /etc/inertiad/inertiad.toml).
sed -e "s|\"\.\./dbc/|\"$PWD/dbc/|" config/inertiad.toml >"$work/exact.toml"
sed -e 's|^allocator = "exact"$|allocator = "monte-carlo"|' "$work/exact.toml" >"$work/mc.toml"
grep -q '^allocator = "monte-carlo"$' "$work/mc.toml" || {
    echo "cross-check.sh: config/inertiad.toml no longer says allocator = \"exact\"" >&2
    exit 1
}
# The second vehicle (config/mpv7.toml) and its scenarios, the same way.
sed -e "s|\"\.\./dbc/|\"$PWD/dbc/|" config/mpv7.toml >"$work/mpv7.toml"
bundled=tests/data/drives/d_three_adults_210kg.log

# A command with its messages (replay's summary line) kept back unless it fails.
quiet() {
    "$@" 2>"$work/stderr" || {
        rc=$?
        echo "cross-check.sh: failed ($rc): $*" >&2
        cat "$work/stderr" >&2
        return "$rc"
    }
}

# run DIR BINARY...: every output of one binary into DIR. Logs are replayed
# from the host's simulation, so that a replay difference is the estimator's
# own and not the simulator's.
run() {
    dir=$1
    shift
    mkdir -p "$dir"
    for scenario in tests/scenarios/*.toml; do
        n=$(basename "$scenario" .toml)
        quiet "$@" simulate --config "$work/exact.toml" --scenario "$scenario" \
            -o "$dir/$n.log" --truth "$dir/$n.truth.json" >/dev/null
    done
    for scenario in tests/scenarios/*.toml; do
        n=$(basename "$scenario" .toml)
        quiet "$@" replay --config "$work/exact.toml" --quiet --json -o "$dir/$n.replay.log" \
            "$work/host/$n.log" >"$dir/$n.replay.json"
    done
    for scenario in tests/scenarios/boarding/*.toml; do
        n=boarding-$(basename "$scenario" .toml)
        quiet "$@" simulate --config "$work/exact.toml" --scenario "$scenario" \
            -o "$dir/$n.log" --truth "$dir/$n.truth.json" >/dev/null
    done
    for scenario in tests/scenarios/boarding/*.toml; do
        n=boarding-$(basename "$scenario" .toml)
        quiet "$@" replay --config "$work/exact.toml" --quiet --json -o "$dir/$n.replay.log" \
            "$work/host/$n.log" >"$dir/$n.replay.json"
    done
    # The ledger's evidence in the Monte Carlo allocator too.
    quiet "$@" replay --config "$work/mc.toml" --quiet --json -o "$dir/boarding-f-mc.replay.log" \
        "$work/host/boarding-f_three_children_luggage.log" >"$dir/boarding-f-mc.replay.json"
    for scenario in tests/scenarios/mpv7/*.toml; do
        n=mpv7-$(basename "$scenario" .toml)
        quiet "$@" simulate --config "$work/mpv7.toml" --scenario "$scenario" \
            -o "$dir/$n.log" --truth "$dir/$n.truth.json" >/dev/null
    done
    for scenario in tests/scenarios/mpv7/*.toml; do
        n=mpv7-$(basename "$scenario" .toml)
        quiet "$@" replay --config "$work/mpv7.toml" --quiet --json -o "$dir/$n.replay.log" \
            "$work/host/$n.log" >"$dir/$n.replay.json"
    done
    quiet "$@" replay --config "$work/exact.toml" --quiet --json -o "$dir/bundled.replay.log" \
        "$bundled" >"$dir/bundled.replay.json"
    quiet "$@" replay --config "$work/mc.toml" --quiet --json -o "$dir/bundled-mc.replay.log" \
        "$bundled" >"$dir/bundled-mc.replay.json"
}

start=$(date +%s)
cargo build --release --locked --quiet
for t in $targets; do
    cargo build --release --locked --quiet --target "$t"
done
echo "cross-check: built host and $targets in $(elapsed "$start") s"

start=$(date +%s)
run "$work/host" target/release/inertiad
count=$(find "$work/host" -type f | wc -l)
echo "cross-check: host ($(uname -m)): $count files in $(elapsed "$start") s"

status=0
for t in $targets; do
    case $t in
        aarch64-unknown-linux-gnu) qemu="qemu-aarch64 -L /usr/aarch64-linux-gnu" ;;
        armv7-unknown-linux-gnueabihf) qemu="qemu-arm -L /usr/arm-linux-gnueabihf" ;;
        *) echo "cross-check.sh: no qemu known for $t" >&2; exit 2 ;;
    esac
    start=$(date +%s)
    # shellcheck disable=SC2086 # qemu is a command with its arguments
    run "$work/$t" $qemu "target/$t/release/inertiad"
    same=0
    for f in "$work"/host/*; do
        g=$work/$t/$(basename "$f")
        if cmp -s "$f" "$g"; then
            same=$((same + 1))
        else
            echo "cross-check: $t: $(basename "$f") differs from the host's:" >&2
            cmp "$f" "$g" >&2 || true
            diff "$f" "$g" | head -n 6 >&2 || true
            status=1
        fi
    done
    echo "cross-check: $t: $same of $count files byte-identical to the host's, in $(elapsed "$start") s under qemu"
done
[ "$status" -eq 0 ] || {
    echo "cross-check: FAILED: the architectures disagree" >&2
    exit 1
}
echo "cross-check: every architecture agrees"
