//! CAN FD end to end through the binary: `simulate` writing FD frames when
//! the input DBC marks its messages FD, `replay` of the FD log, `VIPE_*`
//! broadcast as FD frames when the output DBC marks them FD, and the FD
//! DBCs against cantools (`is_fd`, and every frame's values).
//!
//! The FD configuration (`config/inertiad-fd.toml`) is the reference one
//! with the inputs of `dbc/reference_vehicle_fd.dbc`, whose signals have the
//! classic DBC's scalings and ranges in longer frames on other IDs, and the
//! outputs of `dbc/inertiad_fd.dbc`, `dbc/inertiad.dbc`'s layouts marked FD
//! with BRS. So the same scenario must give the same readings, hence the
//! same estimates, bit for bit: the strongest check of the FD path there is.
//! The classic side is the bundled drive, which `tests/cli.rs` checks is
//! what `simulate` writes today.

// Tests and benchmarks read and write their own files and print what they
// measure (clippy.toml keeps that out of the core); their casts are on small
// known values.
#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_macros,
    clippy::cast_possible_truncation,
    clippy::cast_possible_wrap,
    clippy::cast_sign_loss,
    clippy::float_cmp
)]

use inertiad_testkit::{DRIVE, root, run, temp_dir};

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

const SCENARIO: &str = "tests/scenarios/d_three_adults_210kg.toml";
const FD_CONFIG: &str = "config/inertiad-fd.toml";

/// Classic ID → (FD ID, FD payload length, flags nibble: BRS 1) of the
/// reference vehicle's inputs, as `dbc/reference_vehicle_fd.dbc` defines
/// them (`VFrameFormat` 14 for all four, `CANFD_BRS` 0 for `VEH_StatusFD` and
/// `SEAT_BeltsFD`).
const FD_OF: [(u32, u32, usize, u8); 4] = [
    (0x200, 0x220, 12, 1),
    (0x210, 0x230, 16, 1),
    (0x300, 0x310, 8, 0),
    (0x320, 0x330, 8, 0),
];

fn ok(o: Output, what: &str) -> Output {
    assert!(
        o.status.success(),
        "{what}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Scenario D simulated through the FD configuration (once for all tests).
fn fd_drive() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let out = temp_dir("sim").join("d-fd.log");
        ok(
            run(&[
                "simulate",
                "--config",
                FD_CONFIG,
                "--scenario",
                SCENARIO,
                "-o",
                out.to_str().unwrap(),
            ]),
            "simulate",
        );
        out
    })
}

/// `(stamp, interface, id, flags or None for classic, data hex)` of a
/// `candump -l` line.
fn split(line: &str) -> (&str, &str, u32, Option<u8>, &str) {
    let mut parts = line.split_whitespace();
    let (stamp, iface, frame) = (
        parts.next().unwrap(),
        parts.next().unwrap(),
        parts.next().unwrap(),
    );
    let (id, rest) = frame.split_once('#').unwrap();
    let id = u32::from_str_radix(id, 16).unwrap();
    match rest.strip_prefix('#') {
        Some(fd) => (
            stamp,
            iface,
            id,
            Some(u8::from_str_radix(&fd[..1], 16).unwrap()),
            &fd[1..],
        ),
        None => (stamp, iface, id, None, rest),
    }
}

/// `text` without its `[can.<role>.e2e]` sections (each up to the next blank
/// line).
fn without_e2e(text: &str) -> String {
    let mut out = String::new();
    let mut skipping = false;
    for line in text.lines() {
        if line.starts_with("[can.") && line.ends_with(".e2e]") {
            skipping = true;
        } else if skipping && line.is_empty() {
            skipping = false;
            continue;
        }
        if !skipping {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// One broadcast frame decoded: its stamp, its message, its signals.
type Decoded = (String, String, Vec<(String, f64)>);

/// A broadcast log's frames decoded with `dbc`: per line the stamp, the
/// message and its signals but the E2E header (`Crc`, `AliveCounter`).
fn decoded_broadcasts(log: &str, dbc: &str) -> Vec<Decoded> {
    let text = std::fs::read_to_string(root().join(dbc)).unwrap();
    let db = inertiad::codec::Database::from_dbc_str(&text, dbc).unwrap();
    log.lines()
        .map(|l| {
            let (stamp, _, id, _, data) = split(l);
            let bytes: Vec<u8> = (0..data.len() / 2)
                .map(|i| u8::from_str_radix(&data[2 * i..2 * i + 2], 16).unwrap())
                .collect();
            let m = db.message(id, false).unwrap();
            let values = m
                .decode(&bytes)
                .unwrap()
                .into_iter()
                // SecOC's fields (FD only) are 0 with SecOC off: a value
                // that is not stays and makes the comparison fail.
                .filter(|(n, v)| {
                    *n != "Crc"
                        && *n != "AliveCounter"
                        && !(n.starts_with("SecOc") && v.abs() < 0.5)
                })
                .map(|(n, v)| (n.to_owned(), v))
                .collect();
            (stamp.to_owned(), m.name().to_owned(), values)
        })
        .collect()
}

/// The FD configuration is the reference one but for its `[can]` inputs and
/// outputs (and the comment that says so): nothing else can drift apart.
#[test]
fn fd_configuration_differs_from_the_reference_only_in_its_dbcs_and_messages() {
    let classic =
        without_e2e(&std::fs::read_to_string(root().join("config/inertiad.toml")).unwrap());
    let fd = std::fs::read_to_string(root().join(FD_CONFIG)).unwrap();
    // The E2E sections differ by profile (2 on classic CAN, 5 on FD): each
    // checked by check-config below; the rest must be the same.
    let mut back = without_e2e(&fd);
    // The FD paragraph of the header comment: from "# The CAN FD variant"
    // to the next bare "#" line.
    let start = back.find("#\n# The CAN FD variant").unwrap();
    let end = start + 2 + back[start + 2..].find("#\n").unwrap();
    back.replace_range(start..end, "");
    for (f, c) in [
        ("reference_vehicle_fd.dbc", "reference_vehicle.dbc"),
        ("inertiad_fd.dbc", "inertiad.dbc"),
        ("\"SUSP_DisplacementFD\"", "\"SUSP_Displacement\""),
        ("\"IMU_AccelFD\"", "\"IMU_Accel\""),
        ("\"VEH_StatusFD\"", "\"VEH_Status\""),
        ("\"SEAT_BeltsFD\"", "\"SEAT_Belts\""),
    ] {
        assert_eq!(back.matches(f).count(), 1, "{f} once in {FD_CONFIG}");
        back = back.replace(f, c);
    }
    assert!(
        back == classic,
        "{FD_CONFIG} differs beyond its [can] names"
    );
    ok(
        run(&["check-config", "--config", FD_CONFIG]),
        "check-config",
    );
}

/// `simulate` through the FD DBC writes FD frames: the bundled classic
/// drive line for line, at the same stamps, each frame on its FD ID with
/// the DBC's length (12 and 16 bytes padded from 9 and 13) and flags.
#[test]
fn simulate_writes_fd_frames_with_the_length_and_brs_the_dbc_gives() {
    let fd = std::fs::read_to_string(fd_drive()).unwrap();
    let classic = std::fs::read_to_string(root().join(DRIVE)).unwrap();
    assert_eq!(fd.lines().count(), classic.lines().count());
    let mut seen = [0usize; 4];
    for (f, c) in fd.lines().zip(classic.lines()) {
        let (fs, fi, fid, fflags, fdata) = split(f);
        let (cs, ci, cid, cflags, _) = split(c);
        assert_eq!((fs, fi, cflags), (cs, ci, None), "{f} vs {c}");
        let k = FD_OF.iter().position(|m| m.0 == cid).unwrap();
        let (_, id, len, flags) = FD_OF[k];
        assert_eq!(
            (fid, fflags, fdata.len()),
            (id, Some(flags), 2 * len),
            "{f}"
        );
        seen[k] += 1;
    }
    // 200 s: 100 Hz suspension and IMU, 10 Hz status, less the drops;
    // 10 Hz belts, which the simulator never drops.
    assert!(
        seen[0] > 19_000 && seen[1] > 19_000 && seen[2] > 1_900 && seen[3] == 2_000,
        "{seen:?}"
    );
}

/// `replay` of the FD log with the FD configuration: the estimates of the
/// classic log with the reference configuration, byte for byte
/// (`--json`), and the same `VIPE_*` frames, each an FD frame with BRS
/// (`-o`: the classic output with `#` written `##1`), which `monitor`
/// shows as it shows the classic ones.
#[test]
fn replay_of_the_fd_log_gives_the_classic_estimates_bit_for_bit() {
    let dir = temp_dir("replay");
    let (out_fd, out_classic) = (dir.join("fd-out.log"), dir.join("classic-out.log"));
    let fd = ok(
        run(&[
            "replay",
            "--config",
            FD_CONFIG,
            "--json",
            "-o",
            out_fd.to_str().unwrap(),
            fd_drive().to_str().unwrap(),
        ]),
        "replay FD",
    );
    let classic = ok(
        run(&[
            "replay",
            "--config",
            "config/inertiad.toml",
            "--json",
            "-o",
            out_classic.to_str().unwrap(),
            DRIVE,
        ]),
        "replay classic",
    );
    // 200 s at 10 Hz.
    assert_eq!(String::from_utf8_lossy(&fd.stdout).lines().count(), 2000);
    assert!(
        fd.stdout == classic.stdout,
        "the FD log's estimates differ from the classic log's"
    );
    let fd_frames = std::fs::read_to_string(&out_fd).unwrap();
    let classic_frames = std::fs::read_to_string(&out_classic).unwrap();
    assert_eq!(fd_frames.lines().count(), 14_000);
    assert!(fd_frames.lines().all(|l| split(l).3 == Some(1)));
    // The same values in the same messages at the same stamps; only the
    // E2E header (Profile 5 on FD, 2 on classic) and the layout differ.
    assert!(
        decoded_broadcasts(&fd_frames, "dbc/inertiad_fd.dbc")
            == decoded_broadcasts(&classic_frames, "dbc/inertiad.dbc"),
        "the FD broadcasts do not carry the classic ones' values"
    );
    // `monitor` reads the FD broadcasts as it reads the classic ones.
    let monitor = |config: &str, log: &Path| {
        let o = ok(
            run(&[
                "monitor",
                "--config",
                config,
                "--json",
                log.to_str().unwrap(),
            ]),
            "monitor",
        );
        let text = String::from_utf8(o.stdout).unwrap();
        let mut view: serde_json::Value =
            serde_json::from_str(text.lines().last().unwrap()).unwrap();
        // The differences: the file read, and the E2E header (profile, CRC
        // and counter width).
        let o = view.as_object_mut().unwrap();
        o.remove("source");
        for key in ["Crc", "AliveCounter", "SecOcFreshness", "SecOcMac"] {
            o["values"].as_object_mut().unwrap().remove(key);
        }
        for m in o["messages"].as_object_mut().unwrap().values_mut() {
            m["e2e"].as_object_mut().unwrap().remove("profile");
        }
        view.to_string()
    };
    let (fd_view, classic_view) = (
        monitor(FD_CONFIG, &out_fd),
        monitor("config/inertiad.toml", &out_classic),
    );
    assert!(fd_view.contains("\"VALID\"") && fd_view.contains("\"frames\":2000"));
    assert_eq!(fd_view, classic_view);
}

/// The FD DBCs in cantools (an independent DBC implementation): its
/// `is_fd` is ours (every message of both DBCs is FD, as the frames our
/// `simulate` and `replay` write are), and every frame of the simulated FD
/// log decodes to the values cantools decodes from the classic log's frame
/// on the same line (the same signals, scalings and ranges), exactly.
#[test]
fn fd_frames_decode_in_cantools_to_the_values_of_the_classic_frames() {
    let script = r#"
import sys, json, cantools
fd_in = cantools.database.load_file(sys.argv[1])
fd_out = cantools.database.load_file(sys.argv[2])
classic = cantools.database.load_file(sys.argv[3])
print(json.dumps({m.name: [m.frame_id, m.length, m.is_fd] for m in fd_in.messages + fd_out.messages}))
def frame(line):
    ident, data = line.split()[2].split('#', 1)
    return int(ident, 16), bytes.fromhex(data[2:] if data.startswith('#') else data)
n = 0
for a, b in zip(open(sys.argv[4]), open(sys.argv[5])):
    (fi, fd), (ci, cd) = frame(a), frame(b)
    # The E2E header differs (Profile 5 on FD, 2 on classic): the rest not.
    x = {k: v for k, v in fd_in.decode_message(fi, fd, decode_choices=False).items() if not k.endswith(("Crc", "AliveCounter"))}
    y = {k: v for k, v in classic.decode_message(ci, cd, decode_choices=False).items() if not k.endswith(("Crc", "AliveCounter"))}
    if x != y:
        print("differ", a.strip(), b.strip(), x, y)
        sys.exit(1)
    n += 1
print(n)
"#;
    let py = Command::new("python3")
        .args(["-c", script])
        .arg(root().join("dbc/reference_vehicle_fd.dbc"))
        .arg(root().join("dbc/inertiad_fd.dbc"))
        .arg(root().join("dbc/reference_vehicle.dbc"))
        .arg(fd_drive())
        .arg(root().join(DRIVE))
        .output()
        .expect("python3 runs");
    let out = String::from_utf8_lossy(&py.stdout);
    assert!(
        py.status.success(),
        "cantools is needed (python3 -m pip install cantools): {out}{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let mut lines = out.lines();
    let messages: serde_json::Value = serde_json::from_str(lines.next().unwrap()).unwrap();
    let expected = serde_json::json!({
        "SUSP_DisplacementFD": [0x220, 12, true],
        "IMU_AccelFD": [0x230, 16, true],
        "VEH_StatusFD": [0x310, 8, true],
        "SEAT_BeltsFD": [0x330, 8, true],
        "VIPE_Mass": [0x6A0, 16, true],
        "VIPE_Cog": [0x6A1, 16, true],
        "VIPE_Inertia": [0x6A2, 16, true],
        "VIPE_Occupancy": [0x6A3, 16, true],
        "VIPE_Uncertainty": [0x6A4, 16, true],
        "VIPE_UncertaintyInertia": [0x6A6, 16, true],
        "VIPE_SeatSigma": [0x6A7, 16, true],
    });
    assert_eq!(messages, expected);
    // And ours, through the library: the same is_fd, the frame lengths and
    // BRS the simulated and broadcast frames have.
    for (path, names) in [
        (
            "dbc/reference_vehicle_fd.dbc",
            &["SUSP_DisplacementFD", "IMU_AccelFD", "VEH_StatusFD"][..],
        ),
        (
            "dbc/inertiad_fd.dbc",
            &[
                "VIPE_Mass",
                "VIPE_Cog",
                "VIPE_Inertia",
                "VIPE_Occupancy",
                "VIPE_Uncertainty",
                "VIPE_UncertaintyInertia",
                "VIPE_SeatSigma",
            ][..],
        ),
    ] {
        let text = std::fs::read_to_string(root().join(path)).unwrap();
        let db = inertiad::codec::Database::from_dbc_str(&text, path).unwrap();
        for name in names {
            let m = db.message_by_name(name).unwrap();
            let theirs = &expected[*name];
            assert_eq!(m.is_fd(), theirs[2].as_bool().unwrap(), "{name}");
            assert_eq!(m.size() as u64, theirs[1].as_u64().unwrap(), "{name}");
            let brs = name != &"VEH_StatusFD";
            assert_eq!(m.brs(), brs, "{name}: CANFD_BRS");
        }
    }
    let decoded: usize = lines.next().unwrap().parse().unwrap();
    assert!(decoded > 40_000, "{decoded} frames compared");
}

/// `inertiad decode` of FD log lines (`220##1…`, with BRS; `310##0…`
/// without) prints what `cantools decode` prints, line for line.
#[test]
fn decode_of_the_fd_log_prints_what_cantools_decode_prints() {
    let dir = temp_dir("decode");
    let head: String = std::fs::read_to_string(fd_drive())
        .unwrap()
        .lines()
        .take(3000)
        .map(|l| format!("{l}\n"))
        .collect();
    let log = dir.join("head.log");
    std::fs::write(&log, &head).unwrap();
    let dbc = root().join("dbc/reference_vehicle_fd.dbc");
    let theirs = Command::new("python3")
        .args(["-m", "cantools", "decode"])
        .arg(&dbc)
        .stdin(std::fs::File::open(&log).unwrap())
        .output()
        .expect("python3 runs");
    assert!(
        theirs.status.success(),
        "cantools decode (python3 -m pip install cantools): {}",
        String::from_utf8_lossy(&theirs.stderr)
    );
    let ours = ok(
        run(&[
            "decode",
            "--dbc",
            dbc.to_str().unwrap(),
            log.to_str().unwrap(),
        ]),
        "decode",
    );
    let (theirs, ours) = (
        String::from_utf8(theirs.stdout).unwrap(),
        String::from_utf8(ours.stdout).unwrap(),
    );
    // One header line and the signals of each frame: 7, 6 or 4 lines.
    assert!(
        theirs.lines().count() > 15_000,
        "{}",
        theirs.lines().count()
    );
    for (n, (t, o)) in theirs.lines().zip(ours.lines()).enumerate() {
        assert_eq!(o, t, "line {}", n + 1);
    }
    assert_eq!(ours.lines().count(), theirs.lines().count());
}
