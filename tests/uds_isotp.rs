//! The daemon's UDS server on the kernel's ISO-TP sockets, with real
//! vcan and the `can-isotp` module in the qemu VM (`tests/vm/vcan-run.py`,
//! as `tests/vcan.rs` runs it) and can-utils' `isotpsend`/`isotprecv` as
//! the tester (`tests/vm/scripts/uds-isotp.sh`): the software version
//! (0xF195, a multi-frame response that needs the tester's flow control),
//! the estimate's state and mass, TesterPresent with and without the
//! suppress-positive-response bit, a functional request on 0x7DF
//! (answered) and a functional unknown service (not answered: no 0x11 to
//! functional requests). Every response's first frame follows its
//! request's frame within P2 (50 ms) less a 10 ms margin for the tester's
//! side, on the kernel's receive stamps of one candump.
//!
//! And python-udsoncan with can-isotp as the tester
//! (`tests/uds/udsoncan_isotp.py` through `tests/vm/scripts/uds-udsoncan.sh`):
//! a session change, SecurityAccess with the AES-CMAC key of a secret given
//! with `run --uds-key`, routine 0xF000 on a standing log canplayer plays
//! (made with `inertiad simulate` from
//! `tests/scenarios/calibration/standing_empty.toml`), a DID write, a DTC
//! read and clear, and after a restart of the daemon the DTCs and offsets
//! as persisted. The guest runs the host's Debian Python
//! (`/usr/bin/python3`) with the modules the tester imports, copied by the
//! tester's `--pack` mode: no Python in the guest's base image.
//!
//! The same tester, through `tests/vm/scripts/uds-reset.sh`, on the bundled
//! drive as canplayer plays it: ECUReset restarts the estimator in the
//! same process (its PID and sockets kept, the estimate restored), routine
//! 0xF001 starts it from nothing (as replay does) and removes the state
//! file. (The estimate under a tester's polls: `tests/vcan.rs`.)
//!
//! Fails, never skips, when the harness, can-utils, Python or udsoncan and
//! can-isotp are missing (`tools/install-test-deps.sh` installs them).

#![allow(
    clippy::disallowed_methods,
    clippy::disallowed_macros,
    clippy::cast_precision_loss,
    clippy::cast_possible_truncation,
    clippy::cast_sign_loss
)]

use inertiad_testkit::{root, vm_guest_config};
use serde_json::Value;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The VM tests run one at a time: one emulated VM needs a host core of its
/// own to keep its schedule (as in tests/vcan.rs).
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// A tool's path on the host's PATH, or a panic saying what to install.
fn which(tool: &str, install: &str) -> String {
    let out = Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .output()
        .unwrap();
    let path = String::from_utf8(out.stdout).unwrap().trim().to_owned();
    assert!(!path.is_empty(), "{tool} not found: {install}");
    path
}

/// One harness run of `script` with `inputs` and `bins` (and the daemon,
/// the can-isotp module); the result directory.
fn vm_run(
    name: &str,
    script: &str,
    inputs: &[(&str, PathBuf)],
    bins: &[(String, String)],
    timeout_s: u32,
) -> PathBuf {
    let _one = ONE_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let out = tmp.join("vcan").join(name);
    let mut cmd = Command::new("python3");
    cmd.arg(root().join("tests/vm/vcan-run.py"))
        .arg("--script")
        .arg(root().join("tests/vm/scripts").join(script))
        .arg("--out")
        .arg(&out)
        .arg("--cache-dir")
        .arg(tmp.join("vm-cache"))
        .args(["--module", "can-isotp"])
        .args(["--script-timeout", &timeout_s.to_string()])
        // Two CPUs, as a gateway has: the daemon's loop, its estimator's
        // rebuild, canplayer, candump and the tester each need one now and
        // then, and on one emulated CPU they queue behind each other.
        .args(["--smp", "2"]);
    for (name, path) in inputs {
        cmd.arg("--input").arg(format!("{name}={}", path.display()));
    }
    cmd.arg("--bin")
        .arg(format!("inertiad={}", env!("CARGO_BIN_EXE_inertiad")));
    for (name, path) in bins {
        cmd.arg("--bin").arg(format!("{name}={path}"));
    }
    let o = cmd.output().expect("python3 runs the harness");
    let log = fs::read_to_string(out.join("script.log")).unwrap_or_default();
    assert!(
        o.status.success(),
        "harness: {}\n{}\n--- script ---\n{log}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    out
}

/// The daemon's inputs: configuration and DBCs.
fn daemon_inputs(dir: &Path) -> Vec<(&'static str, PathBuf)> {
    vec![
        (
            "inertiad.toml",
            vm_guest_config(dir, &[DIAGNOSTICS_ON_VCAN0]),
        ),
        (
            "reference_vehicle.dbc",
            root().join("dbc/reference_vehicle.dbc"),
        ),
        ("inertiad.dbc", root().join("dbc/inertiad.dbc")),
    ]
}

/// The slowest time from a request's last frame on 0x7B0 (its single
/// frame, or its last consecutive frame) to the first frame of its first
/// response on 0x7B8 (a single or first frame: not the server's flow
/// control), ms, and how many were timed; and the slowest time from a
/// response pending (`7F 31 78`) to the next response, ms (the P2* case).
fn answer_times(capture: &[(u64, u32, Vec<u8>)]) -> (f64, usize, f64) {
    let pci = |d: &[u8]| d.first().map_or(0xF, |b| b >> 4);
    let (mut worst, mut n, mut worst_pending) = (0.0f64, 0, 0.0f64);
    let mut request_end: Option<u64> = None;
    for (t, id, data) in capture {
        match (*id, pci(data)) {
            (0x7B0, 0..=2) => request_end = Some(*t),
            (0x7B8, 0 | 1) => {
                if let Some(t0) = request_end.take() {
                    worst = worst.max((t - t0) as f64 / 1000.0);
                    n += 1;
                }
            }
            _ => {}
        }
    }
    for (i, (t, id, data)) in capture.iter().enumerate() {
        if *id == 0x7B8
            && data.get(..4) == Some(&[0x03, 0x7F, 0x31, 0x78][..])
            && let Some((t2, _, _)) = capture[i + 1..]
                .iter()
                .find(|f| f.1 == 0x7B8 && pci(&f.2) <= 1)
        {
            worst_pending = worst_pending.max((t2 - t) as f64 / 1000.0);
        }
    }
    (worst, n, worst_pending)
}

/// The UDS server on the guest's interface (the other VM tests leave it on
/// can0, which the guest has not).
const DIAGNOSTICS_ON_VCAN0: (&str, &str) = ("interface = \"can0\"", "interface = \"vcan0\"");

/// P2server_max of config/inertiad.toml, ms.
const P2_MS: f64 = 50.0;
/// What the measured answer may not use of P2: the tester's own
/// scheduling and the frames' way back to it, ms.
const MARGIN_MS: f64 = 10.0;

/// One frame of the capture: time, µs; identifier; data.
fn frames(capture: &str) -> Vec<(u64, u32, Vec<u8>)> {
    capture
        .lines()
        .filter_map(|l| {
            let mut w = l.split_whitespace();
            let t = w.next()?.trim_matches(|c| c == '(' || c == ')');
            let (s, us) = t.split_once('.')?;
            let t_us = s.parse::<u64>().ok()? * 1_000_000 + us.parse::<u64>().ok()?;
            let (id, data) = w.nth(1)?.split_once('#')?;
            let id = u32::from_str_radix(id, 16).ok()?;
            let data = (0..data.len() / 2)
                .map(|i| u8::from_str_radix(&data[2 * i..2 * i + 2], 16).unwrap())
                .collect();
            Some((t_us, id, data))
        })
        .collect()
}

#[test]
fn isotpsend_and_isotprecv_read_the_daemon_within_p2_and_the_suppress_bit_holds_the_answer() {
    let dir = inertiad_testkit::temp_dir("uds-isotp-vm");
    let requests = dir.join("requests.txt");
    // Software version (multi-frame answer), state and mass, TesterPresent
    // suppressed, TesterPresent answered, an unknown service.
    // Then functionally (0x7DF): the active session, and the unknown
    // service, whose 0x11 a server keeps to itself when addressed so.
    fs::write(
        &requests,
        "22 F1 95\n22 01 00 01 01\n3E 80\n3E 00\n85 01\n7DF:22 F1 86\n7DF:85 01\n",
    )
    .unwrap();
    let mut inputs = daemon_inputs(&dir);
    inputs.push(("requests.txt", requests));
    let bins: Vec<(String, String)> = ["isotpsend", "isotprecv"]
        .iter()
        .map(|t| ((*t).to_owned(), which(t, "apt-get install can-utils")))
        .collect();
    let out = vm_run("uds-isotp", "uds-isotp.sh", &inputs, &bins, 60);
    let log = fs::read_to_string(out.join("script.log")).unwrap_or_default();
    let responses = fs::read_to_string(out.join("files/responses.txt")).unwrap();
    let lines: Vec<String> = responses
        .lines()
        .map(|l| {
            l.split_whitespace()
                .collect::<Vec<_>>()
                .join(" ")
                .to_uppercase()
        })
        .collect();
    let version: String = env!("CARGO_PKG_VERSION")
        .bytes()
        .map(|b| format!(" {b:02X}"))
        .collect();
    // Before any input frame the estimate is INIT, waiting for inputs
    // (state 0, reason 0) at the empty vehicle (config/inertiad.toml:
    // vehicle.empty.mass_kg 1680 kg, 16800 = 0x41A0 in 0.1 kg).
    let config = inertiad::config::Config::reference();
    let raw = (config.vehicle.empty.mass_kg / 0.1).round() as u16;
    assert_eq!(raw, 0x41A0);
    assert_eq!(
        lines,
        [
            format!("62 F1 95{version}"),
            format!("62 01 00 00 00 01 01 {:02X} {:02X}", raw >> 8, raw & 0xFF),
            "7E 00".to_owned(),
            "7F 85 11".to_owned(),
            "62 F1 86 01".to_owned(),
        ],
        "{log}"
    );
    // Each request's single frame on 0x7B0, then the next frame on 0x7B8:
    // the answer's first frame (or, after 3E 80, the next request's).
    let capture = frames(&fs::read_to_string(out.join("files/capture.log")).unwrap());
    // config/inertiad.toml pads with 0xCC: TesterPresent's answer is one
    // single frame of 8 bytes.
    assert!(
        capture
            .iter()
            .any(|(_, id, d)| *id == 0x7B8
                && d[..] == [0x02, 0x7E, 0x00, 0xCC, 0xCC, 0xCC, 0xCC, 0xCC]),
        "no padded 02 7E 00 on 0x7B8"
    );
    // Nothing on 0x7B8 after the last functional request.
    let last_functional = capture.iter().rposition(|f| f.1 == 0x7DF).unwrap();
    assert!(
        capture[last_functional + 1..].iter().all(|f| f.1 != 0x7B8),
        "the functional 85 01 was answered"
    );
    let mut worst_ms: f64 = 0.0;
    let mut answered = 0;
    for (i, (t, id, data)) in capture.iter().enumerate() {
        if *id != 0x7B0 || data.first().is_some_and(|pci| pci >> 4 == 3) {
            continue;
        }
        let next = capture[i + 1..]
            .iter()
            .find(|(_, id, _)| *id == 0x7B8 || *id == 0x7B0);
        if data[1..3] == [0x3E, 0x80] {
            assert!(
                next.is_none_or(|(_, id, _)| *id == 0x7B0),
                "3E 80 was answered: {next:?}"
            );
            continue;
        }
        let (t2, id2, _) = next.unwrap_or_else(|| panic!("no answer to {data:02X?}"));
        assert_eq!(*id2, 0x7B8, "request {data:02X?} unanswered");
        let ms = (t2 - t) as f64 / 1000.0;
        worst_ms = worst_ms.max(ms);
        answered += 1;
    }
    println!(
        "uds-isotp: {answered} answers, slowest first frame {worst_ms:.2} ms after its request"
    );
    assert_eq!(answered, 4);
    assert!(
        worst_ms <= P2_MS - MARGIN_MS,
        "slowest answer {worst_ms:.2} ms: beyond P2 {P2_MS} ms less {MARGIN_MS} ms"
    );
}

/// The tester's steps of one phase, by name.
fn steps(text: &str) -> std::collections::HashMap<String, Value> {
    text.lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .map(|v| (v["step"].as_str().unwrap_or_default().to_owned(), v))
        .collect()
}

/// The udsoncan tester's interpreter and extension modules (bins for the
/// guest's PATH) and its modules' folder: the tester's modules as the
/// guest's interpreter (the host's Debian Python) imports them, copied by
/// its `--pack` mode into `dir/pack`.
fn packed_tester(dir: &Path) -> (Vec<(String, String)>, PathBuf) {
    let python = "/usr/bin/python3";
    assert!(
        Path::new(python).exists(),
        "{python} not found: apt-get install python3"
    );
    let site = |module: &str| {
        let o = Command::new("python3")
            .args([
                "-c",
                &format!("import os, {module}; print(os.path.dirname(os.path.dirname({module}.__file__)))"),
            ])
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "python3 has no {module}: tools/install-test-deps.sh (pip install udsoncan can-isotp)"
        );
        String::from_utf8(o.stdout).unwrap().trim().to_owned()
    };
    let pack = dir.join("pack");
    fs::create_dir_all(&pack).unwrap();
    let packed = Command::new(python)
        .arg("-S")
        .arg(root().join("tests/uds/udsoncan_isotp.py"))
        .arg("--pack")
        .arg(&pack)
        .env(
            "PYTHONPATH",
            format!("{}:{}", site("udsoncan"), site("isotp")),
        )
        .output()
        .unwrap();
    assert!(
        packed.status.success(),
        "packing the tester: {}",
        String::from_utf8_lossy(&packed.stderr)
    );
    let mut bins = vec![(
        "python3".to_owned(),
        fs::canonicalize(python).unwrap().display().to_string(),
    )];
    for so in fs::read_to_string(pack.join("so.txt")).unwrap().lines() {
        let name = Path::new(so)
            .file_name()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        bins.push((name, so.to_owned()));
    }
    (bins, pack.join("pylib"))
}

/// The SecurityAccess secret of the test (never a real vehicle's).
const SECRET_HEX: &str = "000102030405060708090a0b0c0d0e0f";
/// C1220-54, calibration never done (docs/diagnostics.md).
const CALIBRATION_NEVER_DONE: &str = "522054";

#[test]
fn udsoncan_unlocks_zeroes_the_sensors_writes_offsets_and_clears_dtcs_that_stay_cleared() {
    let dir = inertiad_testkit::temp_dir("uds-udsoncan-vm");
    // The standing log: the empty vehicle, 30 s, with known sensor zeros.
    let standing = dir.join("standing.log");
    let sim = Command::new(env!("CARGO_BIN_EXE_inertiad"))
        .args(["simulate", "--config"])
        .arg(root().join("config/inertiad.toml"))
        .arg("--scenario")
        .arg(root().join("tests/scenarios/calibration/standing_empty.toml"))
        .arg("-o")
        .arg(&standing)
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "{}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let key = dir.join("uds-key");
    fs::write(&key, format!("{SECRET_HEX}\n")).unwrap();
    let version = dir.join("version");
    fs::write(&version, env!("CARGO_PKG_VERSION")).unwrap();
    let (bins, pylib) = packed_tester(&dir);
    let mut inputs = daemon_inputs(&dir);
    inputs.extend([
        ("standing.log", standing),
        ("uds-key", key),
        ("version", version),
        ("pylib", pylib),
        (
            "udsoncan_isotp.py",
            root().join("tests/uds/udsoncan_isotp.py"),
        ),
    ]);
    let out = vm_run("uds-udsoncan", "uds-udsoncan.sh", &inputs, &bins, 120);
    let log = fs::read_to_string(out.join("script.log")).unwrap_or_default();
    let first = steps(&fs::read_to_string(out.join("files/first.jsonl")).unwrap());
    let second = steps(&fs::read_to_string(out.join("files/second.jsonl")).unwrap());
    let step = |s: &std::collections::HashMap<String, Value>, name: &str| {
        s.get(name)
            .unwrap_or_else(|| panic!("no step {name}: {log}"))
            .clone()
    };

    // DiagnosticSessionControl's timing record: config/inertiad.toml's
    // P2 and P2*.
    let session = step(&first, "session");
    assert_eq!(session["p2_ms"].as_f64(), Some(P2_MS), "{session}");
    assert_eq!(session["p2_star_ms"].as_f64(), Some(5000.0), "{session}");
    assert_eq!(step(&first, "unlock")["ok"], true);
    assert_eq!(
        step(&first, "version")["value"],
        env!("CARGO_PKG_VERSION"),
        "0xF195 is the package version"
    );
    // At the first start the offsets are all zero and there is no
    // overlay: C1220-54 failed (testFailed, confirmed, failed since clear).
    let before = step(&first, "dtcs_before")["dtcs"][CALIBRATION_NEVER_DONE]
        .as_u64()
        .unwrap_or_else(|| panic!("C1220-54 not reported: {log}"));
    assert_eq!(before & 0x29, 0x29, "C1220-54 status 0x{before:02X}");

    // The fit: the scenario's sensors read 2.5, -1.0, 2.0 and 3.0 mm too
    // much (tests/scenarios/calibration/standing_empty.toml); without
    // corner loads the fit sees the axles' means, so the front offsets
    // average -0.75 mm and the rear -2.5 mm. Tolerance: 0.05 mm, ten
    // times the fit's 1-sigma on 11 s (`inertiad calibrate` of such a
    // slice: 0.003 to 0.005 mm) and five steps of the record's 0.01 mm.
    let routine = step(&first, "routine");
    assert_eq!(routine["status"], 0, "the fit failed: {routine}\n{log}");
    let o: Vec<f64> = routine["offsets_mm"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let (front, rear) = ((o[0] + o[1]) / 2.0, (o[2] + o[3]) / 2.0);
    assert!(
        (front + 0.75).abs() <= 0.05 && (rear + 2.5).abs() <= 0.05,
        "front {front:.3} mm (truth -0.75), rear {rear:.3} mm (truth -2.5): {routine}"
    );
    // DID 0x0140 then holds the fitted offsets, in 0.01 mm.
    let fitted: Vec<i64> = o.iter().map(|v| (v * 100.0).round() as i64).collect();
    assert_eq!(
        step(&first, "offsets")["raw"],
        serde_json::json!(fitted),
        "0x0140 after the fit"
    );
    let written = serde_json::json!([120, -50, 0, 250]);
    assert_eq!(step(&first, "written")["raw"], written);
    // After the fit C1220-54 passes (testFailed off, the history stays);
    // after the clear no DTC has failed since.
    let after = step(&first, "dtcs_after_fit")["dtcs"][CALIBRATION_NEVER_DONE]
        .as_u64()
        .unwrap();
    assert_eq!(after & 0x01, 0, "C1220-54 still failing: 0x{after:02X}");
    for phase in [
        step(&first, "dtcs_cleared"),
        step(&second, "dtcs_restarted"),
    ] {
        let dtcs = phase["dtcs"].as_object().unwrap();
        assert_eq!(dtcs.len(), 15, "{phase}");
        for (dtc, status) in dtcs {
            assert_eq!(
                status.as_u64().unwrap() & 0x20,
                0,
                "{dtc} failed since the clear: {phase}"
            );
        }
    }
    // The written offsets survive the restart (the overlay).
    assert_eq!(step(&second, "offsets_restarted")["raw"], written);
    let state = fs::read_to_string(out.join("files/state.txt")).unwrap();
    assert!(
        state.contains("sensor-offsets.json") && state.contains("dtcs.bin"),
        "{state}"
    );

    // Every answer's first frame within P2 less the margin; the final
    // answer after each response pending within P2*.
    let capture = frames(&fs::read_to_string(out.join("files/capture.log")).unwrap());
    let (worst_ms, n, pending_ms) = answer_times(&capture);
    println!(
        "uds-udsoncan: {n} answers, slowest first frame {worst_ms:.2} ms; after 0x78 the next response within {pending_ms:.0} ms"
    );
    assert!(n >= 12, "only {n} answers timed");
    assert!(
        worst_ms <= P2_MS - MARGIN_MS,
        "slowest answer {worst_ms:.2} ms: beyond P2 {P2_MS} ms less {MARGIN_MS} ms"
    );
    assert!(
        pending_ms > 0.0 && pending_ms <= 5000.0 - 500.0,
        "after 0x78: {pending_ms:.0} ms, beyond P2* 5000 ms less 500 ms"
    );
}

/// One `VIPE_Mass` broadcast (dbc/inertiad.dbc): capture stamp, µs; state;
/// vehicle and payload mass, kg.
#[derive(Debug, Clone, Copy)]
struct MassBroadcast {
    t_us: u64,
    state: inertiad::estimator::estimate::EstimateState,
    mass: f64,
    payload: f64,
}

fn mass_broadcasts(capture: &[(u64, u32, Vec<u8>)]) -> Vec<MassBroadcast> {
    let text = fs::read_to_string(root().join("dbc/inertiad.dbc")).unwrap();
    let db = inertiad::codec::Database::from_dbc_str(&text, "inertiad.dbc").unwrap();
    let m = db.message(0x6A0, false).unwrap();
    capture
        .iter()
        .filter(|f| f.1 == 0x6A0)
        .map(|(t, _, data)| {
            let v: std::collections::HashMap<&str, f64> =
                m.decode(data).unwrap().into_iter().collect();
            MassBroadcast {
                t_us: *t,
                state: inertiad::estimator::estimate::EstimateState::from_code(
                    v["EstimateState"] as u8,
                )
                .unwrap(),
                mass: v["VehicleMass"],
                payload: v["PayloadMass"],
            }
        })
        .collect()
}

/// The first `seconds` of the bundled drive (three adults, 210 kg).
fn drive_head(path: &Path, seconds: f64) {
    let text =
        fs::read_to_string(root().join("tests/data/drives/d_three_adults_210kg.log")).unwrap();
    let stamp = |l: &str| {
        let t = l
            .split_whitespace()
            .next()?
            .trim_matches(|c| c == '(' || c == ')');
        t.parse::<f64>().ok()
    };
    let t0 = text.lines().find_map(stamp).unwrap();
    let head: String = text
        .lines()
        .filter(|l| stamp(l).is_some_and(|t| t - t0 < seconds))
        .map(|l| format!("{l}\n"))
        .collect();
    fs::write(path, head).unwrap();
}

/// ECUReset restarts the estimator in the running process; routine 0xF001
/// forgets the load. canplayer plays the first 120 s of the bundled drive
/// (three adults, 210 kg) into the daemon; once its first VALID estimate is
/// in the state file, udsoncan sends `11 01`, then, in the extended session
/// after SecurityAccess, `31 01 F0 01` (`tests/vm/scripts/uds-reset.sh`).
///
/// After the reset: the same PID, the same sockets (their inodes in
/// `/proc/PID/fd`), the ISO-TP sockets opened once, and the new estimator
/// restored from the last VALID estimate (docs/diagnostics.md, the
/// actions): CONVERGING with its mass. After the forget: the state file
/// gone at once, and the estimate started from nothing: INIT or CONVERGING
/// with the payload of the run's own fresh start, not the 210 kg it had.
#[test]
fn ecu_reset_restarts_the_estimator_in_the_same_process_and_forget_starts_it_from_nothing() {
    use inertiad::estimator::estimate::EstimateState;
    let dir = inertiad_testkit::temp_dir("uds-reset-vm");
    let drive = dir.join("drive.log");
    drive_head(&drive, 120.0);
    let key = dir.join("uds-key");
    fs::write(&key, format!("{SECRET_HEX}\n")).unwrap();
    let (bins, pylib) = packed_tester(&dir);
    let mut inputs = daemon_inputs(&dir);
    inputs.extend([
        ("drive.log", drive),
        ("uds-key", key),
        ("pylib", pylib),
        (
            "udsoncan_isotp.py",
            root().join("tests/uds/udsoncan_isotp.py"),
        ),
    ]);
    let out = vm_run("uds-reset", "uds-reset.sh", &inputs, &bins, 150);
    let file = |name: &str| fs::read_to_string(out.join("files").join(name)).unwrap();
    let log = file("daemon.log");
    assert_eq!(file("status").trim(), "0", "exit status; log:\n{log}");
    let reset = steps(&file("reset.jsonl"));
    assert_eq!(reset["reset"]["reset_type"], 1, "51 01");
    let forget = steps(&file("forget.jsonl"));
    assert_eq!(forget["forget"]["routine"], 0xF001, "71 01 F0 01");

    // The process and its sockets.
    let fds: Vec<String> = (0..3).map(|i| file(&format!("fds{i}.txt"))).collect();
    // The PID and the socket inodes (the state line aside: running or
    // sleeping, never a zombie).
    let kept = |f: &str| -> Vec<String> {
        assert!(
            f.lines()
                .any(|l| l.starts_with("State:") && !l.contains('Z')),
            "the daemon: {f}"
        );
        f.lines()
            .filter(|l| !l.starts_with("State:"))
            .map(str::to_owned)
            .collect()
    };
    let sockets = fds[0].lines().filter(|l| l.starts_with("socket:")).count();
    // The input and output raw sockets and the two ISO-TP sockets at least.
    assert!(sockets >= 4, "{sockets} sockets: {}", fds[0]);
    assert_eq!(
        kept(&fds[1]),
        kept(&fds[0]),
        "after the reset: PID or sockets changed"
    );
    assert_eq!(
        kept(&fds[2]),
        kept(&fds[0]),
        "after the forget: PID or sockets changed"
    );
    let count = |what: &str| log.lines().filter(|l| l.contains(what)).count();
    assert_eq!(count("serving UDS on ISO-TP"), 1, "{log}");
    assert_eq!(count("ECU reset; restarting the estimator"), 1, "{log}");
    assert_eq!(count("forgetting the load"), 1, "{log}");
    let restarts: Vec<u64> = log
        .lines()
        .filter(|l| l.contains("estimator restarted"))
        .filter_map(inertiad_testkit::log_stamp_us)
        .collect();
    assert_eq!(restarts.len(), 2, "{log}");

    // The state file: written at the first VALID, still there after the
    // reset, gone after the forget.
    assert!(file("state0.txt").contains("estimate.json"));
    assert!(file("state1.txt").contains("estimate.json"));
    assert!(
        !file("state2.txt").contains("estimate.json"),
        "after the forget: {}",
        file("state2.txt")
    );

    let capture = frames(&file("capture.log"));
    let bs = mass_broadcasts(&capture);
    let first_input = capture
        .iter()
        .find(|f| [0x200, 0x210, 0x300, 0x320].contains(&f.1))
        .unwrap()
        .0;
    let before = |t: u64| *bs.iter().rfind(|b| b.t_us < t).unwrap();
    let after = |t: u64| {
        *bs.iter()
            .find(|b| b.t_us > t)
            .unwrap_or_else(|| panic!("no broadcast after {t} µs"))
    };
    // The reset: VALID before, then the restored estimate settling.
    let (last_valid, restored) = (before(restarts[0]), after(restarts[0]));
    assert_eq!(last_valid.state, EstimateState::Valid, "before the reset");
    assert_eq!(restored.state, EstimateState::Converging, "after the reset");
    // The last VALID estimate to the broadcast's 0.1 kg (and the one VALID
    // update that may have gone out while the new estimator was built).
    assert!(
        (restored.mass - last_valid.mass).abs() <= 0.1 + 1e-9
            && (restored.payload - last_valid.payload).abs() <= 0.1 + 1e-9,
        "restored {restored:?}, last VALID {last_valid:?}"
    );
    // The forget: from nothing. A fresh start on the standing or moving
    // car estimates the load from its first samples (INIT with the
    // quasi-static payload, not zero), so the reference is replay, a fresh
    // estimator, of the frames the daemon read from the restart on: its
    // first estimate's state and payload, to the 10 kg of canplayer's
    // timing (tests/vcan.rs, `TOLERANCE`), and its time to VALID, to two
    // update periods. The forget restarts the estimator, not the gateway:
    // its E2E state machines stay VALID and use every frame, so the
    // reference replays with the checks off (a fresh gateway would hold
    // back each message's first frames while its state machines leave
    // INIT).
    let forgotten = after(restarts[1]);
    let config = fs::read_to_string(root().join("config/inertiad.toml"))
        .unwrap()
        .replace("\"../dbc/", &format!("\"{}/dbc/", root().display()))
        .replace("\ne2e = true\n", "\ne2e = false\n");
    assert!(config.contains("\ne2e = false\n"));
    let config_path = dir.join("inertiad-e2e-off.toml");
    fs::write(&config_path, config).unwrap();
    let inputs: String = capture
        .iter()
        .filter(|f| f.0 >= restarts[1] && [0x200, 0x210, 0x300, 0x320].contains(&f.1))
        .map(|(t, id, data)| {
            let hex: String = data.iter().map(|b| format!("{b:02X}")).collect();
            format!(
                "({}.{:06}) can0 {id:03X}#{hex}\n",
                t / 1_000_000,
                t % 1_000_000
            )
        })
        .collect();
    let after_forget = dir.join("after-forget.log");
    fs::write(&after_forget, &inputs).unwrap();
    let replayed = Command::new(env!("CARGO_BIN_EXE_inertiad"))
        .arg("replay")
        .arg("--config")
        .arg(&config_path)
        .args(["--json", "-q"])
        .arg(&after_forget)
        .output()
        .unwrap();
    assert!(
        replayed.status.success(),
        "{}",
        String::from_utf8_lossy(&replayed.stderr)
    );
    let estimates: Vec<inertiad::estimator::estimate::Estimate> =
        String::from_utf8(replayed.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
    let first_replayed = estimates
        .first()
        .expect("no estimate from the frames after the forget (the drive ended before it?)");
    let replay_state = first_replayed.state;
    let replay_payload = first_replayed.payload_mass_kg;
    assert_eq!(
        forgotten.state, replay_state,
        "after the forget {forgotten:?}; replay's first {first_replayed:?}"
    );
    assert_ne!(
        forgotten.state, restored.state,
        "the forget restored the estimate"
    );
    // The INIT payload is the quasi-static reading of the first samples of
    // a moving car, which depends on where in the road's bumps the first
    // update falls; the first VALID one is the converged estimate.
    let replay_t0 = first_replayed.t_s.unwrap();
    let replay_valid = estimates
        .iter()
        .find(|e| e.state == EstimateState::Valid)
        .expect("replay never VALID after the forget");
    let replay_valid_s = replay_valid.t_s.unwrap() - replay_t0;
    let live_valid = bs
        .iter()
        .find(|b| b.t_us > restarts[1] && b.state == EstimateState::Valid)
        .unwrap_or_else(|| panic!("never VALID after the forget"));
    let live_valid_s = (live_valid.t_us - forgotten.t_us) as f64 / 1e6;
    assert!(
        (live_valid.payload - replay_valid.payload_mass_kg).abs() <= 10.0,
        "first VALID after the forget {live_valid:?}; replay's {:.1} kg",
        replay_valid.payload_mass_kg
    );
    assert!(
        (live_valid_s - replay_valid_s).abs() <= 0.2 + 1e-9,
        "VALID {live_valid_s:.2} s after the forget's first update, replay {replay_valid_s:.2} s"
    );
    let fresh = bs.iter().find(|b| b.t_us > first_input + 50_000).unwrap();
    let reset_request = capture
        .iter()
        .find(|f| f.1 == 0x7B0 && f.2.get(..3) == Some(&[0x02, 0x11, 0x01][..]))
        .unwrap()
        .0;
    let forget_request = capture
        .iter()
        .find(|f| f.1 == 0x7B0 && f.2.get(..5) == Some(&[0x04, 0x31, 0x01, 0xF0, 0x01][..]))
        .unwrap()
        .0;
    let (worst_ms, n, _) = answer_times(&capture);
    println!(
        "uds-reset: {sockets} sockets kept; reset: restarted {:.0} ms after the request, \
         {} {:.1} kg / payload {:.1} kg (last VALID {:.1} / {:.1}); forget: restarted {:.0} ms after \
         the request, {} payload {:.1} kg (replay of the frames from then on: {replay_state} {replay_payload:.1} kg; \
         the run's own start {} {:.1} kg), VALID {live_valid_s:.2} s later (replay {replay_valid_s:.2} s); \
         {n} answers, slowest first frame {worst_ms:.2} ms",
        (restarts[0] - reset_request) as f64 / 1e3,
        restored.state,
        restored.mass,
        restored.payload,
        last_valid.mass,
        last_valid.payload,
        (restarts[1] - forget_request) as f64 / 1e3,
        forgotten.state,
        forgotten.payload,
        fresh.state,
        fresh.payload,
    );
    assert!(
        worst_ms <= P2_MS - MARGIN_MS,
        "slowest answer {worst_ms:.2} ms: beyond P2 {P2_MS} ms less {MARGIN_MS} ms"
    );
}
