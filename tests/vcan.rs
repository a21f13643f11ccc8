//! SocketCAN on vcan with the real can-utils, through `tests/vm/vcan-run.py`.
//!
//! The harness runs a guest script next to a live `vcan0`: directly on a host
//! whose kernel has vcan (in a fresh network namespace), otherwise inside a
//! small qemu VM with Debian's kernel, which is the case on the build and CI
//! machines (their kernel has no CAN at all). See `docs/vcan-tests.md`.
//!
//! These tests fail, never skip, when python3, qemu, busybox-static,
//! can-utils or the kernel package are missing: CI installs them
//! (`apt-get install qemu-system-x86 busybox-static can-utils`).
//!
//! [`VcanRun`] is the interface for later tests (the daemon): a guest script,
//! named input files, named binaries put on the guest's `PATH` with their
//! shared libraries, and named output files read back.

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

use inertiad::codec::Database;
use inertiad::estimator::estimate::{Estimate, EstimateState};
use inertiad::frame::FrameKind;
use inertiad::shell::daemon::persist::StateFile;
use inertiad_testkit::{root, vm_guest_config};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The ID of the marker frames that `vcan_capture_start`/`_stop` in
/// `tests/vm/guest-lib.sh` put around every capture (extended, data "SYNC"
/// and "END").
const MARKER_ID: u32 = 0x1FFF_FFFF;

/// The tests replay in real time and measure time, CPU and latency, and a
/// VM under software emulation needs a host core of its own to keep its
/// schedule: two at once on the 2-core machines (cargo runs the tests of a
/// binary in parallel) made canplayer fall behind by up to 1.7 s and moved
/// estimates by their tolerance. So the harness runs one at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// One run of the harness: a guest script with its inputs and binaries.
struct VcanRun {
    name: String,
    script: PathBuf,
    inputs: Vec<(String, PathBuf)>,
    bins: Vec<(String, PathBuf)>,
    extra_args: Vec<String>,
}

/// What came back: the script's output files, its log and the timings.
struct VcanResult {
    dir: PathBuf,
}

impl VcanRun {
    /// `script` is relative to `tests/vm/scripts/`; `name` names the result
    /// directory `target/tmp/vcan/<name>`.
    fn new(name: &str, script: &str) -> Self {
        VcanRun {
            name: name.to_string(),
            script: root().join("tests/vm/scripts").join(script),
            inputs: Vec::new(),
            bins: Vec::new(),
            extra_args: Vec::new(),
        }
    }

    /// An input file, `$VCAN_IN/<name>` in the guest.
    fn input(mut self, name: &str, path: &Path) -> Self {
        self.inputs.push((name.to_string(), path.to_path_buf()));
        self
    }

    /// An executable on the guest's `PATH` as `<name>`.
    fn bin(mut self, name: &str, path: &Path) -> Self {
        self.bins.push((name.to_string(), path.to_path_buf()));
        self
    }

    /// A harness option (`--script-timeout 120`, `--iface vcan1`, ...).
    fn arg(mut self, arg: &str) -> Self {
        self.extra_args.push(arg.to_string());
        self
    }

    /// Runs the harness; panics with its reason, the script's log and where
    /// the VM's console log is when anything fails. One run at a time (see
    /// [`ONE_AT_A_TIME`]).
    fn run(self) -> VcanResult {
        let _one = ONE_AT_A_TIME
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner);
        let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
        let dir = tmp.join("vcan").join(&self.name);
        let harness = root().join("tests/vm/vcan-run.py");
        let mut cmd = Command::new("python3");
        cmd.arg(&harness)
            .arg("--script")
            .arg(&self.script)
            .arg("--out")
            .arg(&dir)
            .arg("--cache-dir")
            .arg(tmp.join("vm-cache"));
        for (name, path) in &self.inputs {
            cmd.arg("--input").arg(format!("{name}={}", path.display()));
        }
        for (name, path) in &self.bins {
            cmd.arg("--bin").arg(format!("{name}={}", path.display()));
        }
        cmd.args(&self.extra_args);
        let out = match cmd.output() {
            Ok(out) => out,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => panic!(
                "python3 not found: the vcan test harness needs it (apt-get install python3)"
            ),
            Err(e) => panic!("running {}: {e}", harness.display()),
        };
        let stderr = String::from_utf8_lossy(&out.stderr);
        if !out.status.success() {
            let what = match out.status.code() {
                Some(3) => "the vcan harness could not run the test",
                Some(2) => "the vcan harness was called wrongly",
                _ => "the guest script failed",
            };
            let mut msg = format!(
                "{what} ({}): {}\n--- harness output ---\n{stderr}",
                self.script.display(),
                out.status
            );
            let console = dir.join("console.log");
            if console.exists() {
                let _ = write!(msg, "--- VM console log: {} ---", console.display());
            }
            panic!("{msg}");
        }
        // Timings, shown with `cargo test -- --nocapture`.
        print!("{stderr}");
        VcanResult { dir }
    }
}

impl VcanResult {
    /// An output file the script wrote to `$VCAN_OUT/<name>`.
    fn file(&self, name: &str) -> String {
        let path = self.dir.join("files").join(name);
        fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!(
                "the guest script wrote no {name} ({}: {e}); its log:\n{}",
                path.display(),
                self.script_log()
            )
        })
    }

    fn script_log(&self) -> String {
        fs::read_to_string(self.dir.join("script.log")).unwrap_or_default()
    }
}

/// One frame of a candump log line.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Frame {
    t_us: u64,
    iface: String,
    id: u32,
    extended: bool,
    /// A remote frame (`#R`); `data` is empty then.
    remote: bool,
    /// A CAN FD frame (`##`) with its flags nibble (BRS 1, ESI 2).
    fd: Option<u8>,
    data: Vec<u8>,
}

/// Parses `candump -l`/`-L` lines of classic and CAN FD frames, dropping
/// the capture markers.
fn parse_log(text: &str) -> Vec<Frame> {
    let mut frames = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let bad = |what: &str| -> ! { panic!("line {}: {what}: {line:?}", n + 1) };
        let mut parts = line.split_whitespace();
        let (Some(stamp), Some(iface), Some(frame)) = (parts.next(), parts.next(), parts.next())
        else {
            bad("expected (sec.usec) iface id#data")
        };
        let stamp = stamp
            .strip_prefix('(')
            .and_then(|s| s.strip_suffix(')'))
            .unwrap_or_else(|| bad("timestamp"));
        let (sec, usec) = stamp.split_once('.').unwrap_or_else(|| bad("timestamp"));
        if usec.len() != 6 {
            bad("timestamp needs 6 decimals");
        }
        let t_us = sec.parse::<u64>().unwrap_or_else(|_| bad("timestamp")) * 1_000_000
            + usec.parse::<u64>().unwrap_or_else(|_| bad("timestamp"));
        let (id, data) = frame.split_once('#').unwrap_or_else(|| bad("no #"));
        // `##F...`: CAN FD, one hex digit of flags, then up to 64 bytes.
        let (fd, data) = match data.strip_prefix('#') {
            Some(rest) if !rest.is_empty() => {
                let flags = u8::from_str_radix(&rest[..1], 16).unwrap_or_else(|_| bad("FD flags"));
                (Some(flags), &rest[1..])
            }
            Some(_) => bad("FD flags"),
            None => (None, data),
        };
        let remote = fd.is_none() && data.starts_with(['R', 'r']);
        let data = if remote { "" } else { data };
        let extended = match id.len() {
            3 => false,
            8 => true,
            _ => bad("ID width"),
        };
        let id = u32::from_str_radix(id, 16).unwrap_or_else(|_| bad("ID"));
        if data.len() % 2 != 0 || data.len() > if fd.is_some() { 128 } else { 16 } {
            bad("data");
        }
        let data = (0..data.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&data[i..i + 2], 16).unwrap_or_else(|_| bad("data")))
            .collect();
        if extended && id == MARKER_ID {
            continue;
        }
        frames.push(Frame {
            t_us,
            iface: iface.to_string(),
            id,
            extended,
            remote,
            fd,
            data,
        });
    }
    frames
}

/// A drive of about 3 s in `candump -l` format on `can0`: 0x200 and 0x210
/// at 100 Hz (0x210 5 ms after 0x200), 0x300 at 10 Hz (2 ms after), 8 bytes
/// each, with counters in the data so every frame is distinct.
fn drive_log() -> String {
    let start_us: u64 = 1_700_000_000_000_000;
    let mut frames: Vec<(u64, u32, [u8; 8])> = Vec::new();
    for i in 0..300u64 {
        let k = i as u8;
        frames.push((
            i * 10_000,
            0x200,
            [k, k ^ 0x55, 1, 2, 3, 4, k.wrapping_mul(3), 0x20],
        ));
        frames.push((
            i * 10_000 + 5_000,
            0x210,
            [0x21, k, !k, 0, 0xFF, k >> 1, 0x10, k],
        ));
    }
    for i in 0..30u64 {
        let k = i as u8;
        frames.push((
            i * 100_000 + 2_000,
            0x300,
            [0x30, k, 0, 0, 0, 0, 0xA5, k.wrapping_add(7)],
        ));
    }
    frames.sort_by_key(|f| f.0);
    let mut log = String::new();
    for (t, id, data) in frames {
        let t = start_us + t;
        let hex: String = data.iter().map(|b| format!("{b:02X}")).collect();
        writeln!(
            log,
            "({:010}.{:06}) can0 {id:03X}#{hex}",
            t / 1_000_000,
            t % 1_000_000
        )
        .unwrap();
    }
    log
}

fn duration_s(frames: &[Frame]) -> f64 {
    (frames.last().unwrap().t_us - frames.first().unwrap().t_us) as f64 / 1e6
}

#[test]
fn canplayer_replays_a_candump_log_onto_vcan0_in_real_time() {
    let log = drive_log();
    let input = Path::new(env!("CARGO_TARGET_TMPDIR")).join("vcan-drive.log");
    fs::write(&input, &log).unwrap();
    let sent = parse_log(&log);
    assert_eq!(sent.len(), 630);

    let result = VcanRun::new("canplayer-replay", "canplayer-replay.sh")
        .input("drive.log", &input)
        .run();
    let got = parse_log(&result.file("capture.log"));

    // Same frames (ID, data) in the same order, all on vcan0.
    let key = |f: &Frame| (f.id, f.extended, f.data.clone());
    if let Some(i) = (0..sent.len().min(got.len())).find(|&i| key(&sent[i]) != key(&got[i])) {
        panic!(
            "frame {i} differs: sent {:?}, captured {:?} ({} sent, {} captured)",
            sent[i],
            got[i],
            sent.len(),
            got.len()
        );
    }
    assert_eq!(
        got.len(),
        sent.len(),
        "captured {} frames, the log has {}",
        got.len(),
        sent.len()
    );
    assert!(
        got.iter().all(|f| f.iface == "vcan0"),
        "a frame not on vcan0"
    );

    // canplayer kept the log's timing: the capture spans the log's duration.
    let (want, have) = (duration_s(&sent), duration_s(&got));
    assert!(
        (have - want).abs() <= 0.2 * want,
        "the capture spans {have:.3} s, the log {want:.3} s (more than 20 % apart)"
    );
    // And no frame drifted far from its schedule (reported, loosely checked).
    let (s0, g0) = (sent[0].t_us as i64, got[0].t_us as i64);
    let worst_ms = sent
        .iter()
        .zip(&got)
        .map(|(s, g)| ((g.t_us as i64 - g0) - (s.t_us as i64 - s0)).abs() as f64 / 1e3)
        .fold(0.0, f64::max);
    println!(
        "capture {have:.3} s for a {want:.3} s log; worst frame off schedule by {worst_ms:.1} ms"
    );
    assert!(
        worst_ms <= 0.2 * want * 1e3,
        "a frame was {worst_ms:.1} ms off its schedule"
    );
}

#[test]
fn cangen_sends_1000_frames_and_candump_sees_them_all() {
    let result = VcanRun::new("cangen-count", "cangen-count.sh").run();
    let got = parse_log(&result.file("capture.log"));
    assert_eq!(
        got.len(),
        1000,
        "candump captured {} frames of cangen's 1000; script log:\n{}",
        got.len(),
        result.script_log()
    );
    assert!(
        got.iter()
            .all(|f| f.iface == "vcan0" && !f.extended && f.id <= 0x7FF && f.data.len() <= 8)
    );
}

#[test]
fn the_daemon_binary_and_its_libraries_run_in_the_guest() {
    let result = VcanRun::new("daemon-binary", "daemon-binary.sh")
        .bin("inertiad", Path::new(env!("CARGO_BIN_EXE_inertiad")))
        .run();
    assert_eq!(
        result.file("inertiad-status").trim(),
        "0",
        "script log:\n{}",
        result.script_log()
    );
}

// ---------------------------------------------------------------------------
// The daemon on vcan: `inertiad run` with real sockets, fed by canplayer,
// captured by candump, judged here against `inertiad replay` of the same log.

/// The bundled drive (scenario D, 200 s, 100/100/10 Hz on `can0`).
const D_DRIVE: &str = "tests/data/drives/d_three_adults_210kg.log";
/// `SUSP_Displacement`, `IMU_Accel`, `VEH_Status`, `SEAT_Belts` in
/// `dbc/reference_vehicle.dbc`.
const SUSP_ID: u32 = 0x200;
const IMU_ID: u32 = 0x210;
const VEH_ID: u32 = 0x300;
const BELTS_ID: u32 = 0x320;
const INPUT_IDS: [u32; 4] = [SUSP_ID, IMU_ID, VEH_ID, BELTS_ID];
/// `VIPE_Mass` .. `VIPE_SeatSigma` in `dbc/inertiad.dbc`, in sending order.
const VIPE_IDS: [u32; 7] = [0x6A0, 0x6A1, 0x6A2, 0x6A3, 0x6A4, 0x6A6, 0x6A7];
/// Frames an update.
const PER_UPDATE: usize = VIPE_IDS.len();
/// Event markers of `vcan_event` in `tests/vm/guest-lib.sh`.
const EVENT_ID: u32 = 0x1FFF_FFFE;
/// `estimator.update_period_s` of the reference configuration.
const PERIOD_US: u64 = 100_000;
/// `estimator.state.hold_time_s`.
const HOLD_S: f64 = 2.0;

/// How far a live estimate may be from replay's at the same update.
#[derive(Debug, Clone, Copy)]
struct Tolerance {
    mass_kg: f64,
    cog_m: f64,
    inertia_kgm2: f64,
    /// States equal too (but next to a change in replay's); else the values
    /// are compared where both are VALID.
    states: bool,
}

/// Live against `inertiad replay` of the log canplayer played. The frames
/// are the same, their stamps are not: the kernel stamps them when canplayer
/// sends them, a few milliseconds off the log's schedule (its 1 ms sleep
/// loop, the emulated CPU), and more when the VM stalls. The drives start
/// with a lead-in frame that keeps every update instant 5 ms from a
/// suspension frame ([`with_lead_in`]), and with frames within 5 ms of
/// schedule the estimates are replay's to the DBC's resolution (0.05 kg,
/// 0.5 mm, 0.5 kg·m²). A frame canplayer sends later than that crosses an
/// instant, or snaps to the next tick of the estimator's filters (which
/// count ticks from the first sample): measured up to 4.6 kg, 1.4 mm,
/// 1.5 kg·m², and 3.5 kg after the flood's garbage; before the lead-in,
/// 6.4 kg with another VM competing for the two cores. Hence this
/// tolerance: 0.5 % of the mass, about 1.4 of its 1-sigma of 7 kg. It
/// measures canplayer's timing as much as the daemon: the daemon's own part
/// is checked to the DBC's resolution against the captured frames
/// ([`SAME_STAMPS`]).
const TOLERANCE: Tolerance = Tolerance {
    mass_kg: 10.0,
    cog_m: 0.005,
    inertia_kgm2: 10.0,
    states: false,
};

/// Live against `inertiad replay` of the captured frames, stamped as the
/// daemon saw them: the same frames, the same stamps, but to the µs only
/// (candump's resolution; the daemon reads ns), and the tick snapping makes
/// the estimate depend on that too: ±1 µs of noise on the bundled drive's
/// stamps moves replay's mass by up to 0.8 kg, the COG by 1.1 mm, the pitch
/// inertia by 1.4 kg·m². Measured: mostly 0.05 kg, 0.5 mm, 0.5 kg·m² (half
/// the DBC's resolution), at worst 0.5 kg, 0.5 mm, 0.6 kg·m².
const SAME_STAMPS: Tolerance = Tolerance {
    mass_kg: 1.5,
    cog_m: 0.002,
    inertia_kgm2: 3.0,
    states: true,
};

/// An update goes out when a frame stamped at or after its instant arrives,
/// or 20 ms after it on a silent bus. A stalled VM (its one CPU busy with
/// cangen and candump, or its host busy) delays them too: 113 ms once, as
/// the flood started; more than this is a failure.
const MAX_LATE_US: u64 = 250_000;
/// ... but on a quiet bus most go out with the frame at their instant.
const MAX_MEDIAN_LATE_US: u64 = 10_000;

fn tmp_dir(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("vcan-inputs")
        .join(name);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// A harness run of the daemon: the binary, the guest configuration and
/// the two DBCs, inputs from `dir`.
fn daemon_run(name: &str, script: &str, dir: &Path) -> VcanRun {
    VcanRun::new(name, script)
        .bin("inertiad", Path::new(env!("CARGO_BIN_EXE_inertiad")))
        .input("inertiad.toml", &vm_guest_config(dir, &[]))
        .input(
            "reference_vehicle.dbc",
            &root().join("dbc/reference_vehicle.dbc"),
        )
        .input("inertiad.dbc", &root().join("dbc/inertiad.dbc"))
}

/// The bundled drive's lines with their time from its start, s.
fn d_drive() -> &'static [(f64, u32, String)] {
    static LINES: std::sync::OnceLock<Vec<(f64, u32, String)>> = std::sync::OnceLock::new();
    LINES.get_or_init(|| {
        let text = fs::read_to_string(root().join(D_DRIVE)).unwrap();
        let frames = parse_log(&text);
        let t0 = frames[0].t_us;
        frames
            .iter()
            .zip(text.lines())
            .map(|(f, line)| ((f.t_us - t0) as f64 * 1e-6, f.id, format!("{line}\n")))
            .collect()
    })
}

/// A `VEH_Status` frame half a suspension cycle (5 ms) before a log's
/// first frame (a copy of the log's first one), as the log's new first line.
///
/// The daemon's updates fall every 100 ms from its first frame. The drive's
/// suspension frames come every 10 ms from its first frame, so without
/// this every update instant coincides with a suspension frame: in replay,
/// stamped exactly on the instant, it waits for the next update; live,
/// stamped a millisecond early or late by canplayer, it joins this update
/// or not, update by update, and the estimate is sensitive to that last
/// 10 ms sample (measured: up to 4.5 kg; with the suspension frames put
/// back on the log's schedule, nothing). Starting both on this frame puts
/// every instant 5 ms from a suspension frame, beyond canplayer's jitter.
fn with_lead_in(text: &str) -> String {
    let first = parse_log(text.lines().next().expect("an empty log"))[0].t_us;
    let status = text
        .lines()
        .find(|l| l.contains(" 300#"))
        .expect("no VEH_Status frame in the log");
    let frame = status.split_whitespace().nth(2).unwrap();
    let t = first - 5_000;
    format!(
        "({}.{:06}) can0 {frame}\n{text}",
        t / 1_000_000,
        t % 1_000_000
    )
}

/// `[from_s, to_s)` of the bundled drive, less the frames `drop(t, id)`
/// names, after a lead-in frame ([`with_lead_in`]), written to `path`;
/// returns its frames.
fn write_drive(path: &Path, from_s: f64, to_s: f64, drop: impl Fn(f64, u32) -> bool) -> Vec<Frame> {
    let text = drive_text(from_s, to_s, drop);
    fs::write(path, &text).unwrap();
    parse_log(&text)
}

/// `[from_s, to_s)` of the bundled drive, less the frames `drop(t, id)`
/// names, after a lead-in frame ([`with_lead_in`]): a candump log.
fn drive_text(from_s: f64, to_s: f64, drop: impl Fn(f64, u32) -> bool) -> String {
    let text: String = d_drive()
        .iter()
        .filter(|(t, id, _)| (from_s..to_s).contains(t) && !drop(*t, *id))
        .map(|(_, _, line)| line.as_str())
        .collect();
    with_lead_in(&text)
}

/// `inertiad replay --json` of a log with the reference configuration.
fn replay(log: &Path) -> Vec<Estimate> {
    replay_with("config/inertiad.toml", log)
}

/// `inertiad replay --json` of a log with a configuration of `config/`.
fn replay_with(config: &str, log: &Path) -> Vec<Estimate> {
    replay_args(&root().join(config), &[], log)
}

/// `inertiad replay --config CONFIG ARGS... --json` of a log.
fn replay_args(config: &Path, args: &[&str], log: &Path) -> Vec<Estimate> {
    let out = Command::new(env!("CARGO_BIN_EXE_inertiad"))
        .arg("replay")
        .arg("--config")
        .arg(config)
        .args(args)
        .args(["--json", "-q"])
        .arg(log)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "inertiad replay {}: {}",
        log.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("replay JSON {l:?}: {e}")))
        .collect()
}

/// Replay's estimates by update number: estimate `k` is due `k` periods
/// after the log's first frame (`t0_s`).
fn by_update(estimates: &[Estimate], t0_s: f64) -> HashMap<u64, Estimate> {
    estimates
        .iter()
        .map(|e| {
            let k = ((e.t_s.unwrap() - t0_s) / (PERIOD_US as f64 * 1e-6)).round() as u64;
            (k, e.clone())
        })
        .collect()
}

/// `inertiad replay --json` of captured frames, with their capture stamps
/// (written to `dir/name`), by update number from the first.
fn replay_captured(dir: &Path, name: &str, frames: &[&Frame]) -> HashMap<u64, Estimate> {
    replay_captured_with("config/inertiad.toml", dir, name, frames)
}

/// As [`replay_captured`], with a configuration of `config/`; FD frames
/// are written as FD frames with their flags.
fn replay_captured_with(
    config: &str,
    dir: &Path,
    name: &str,
    frames: &[&Frame],
) -> HashMap<u64, Estimate> {
    let path = write_captured(dir, name, frames);
    by_update(&replay_with(config, &path), secs(frames[0].t_us))
}

/// Captured frames as a candump log `dir/name`, with their capture stamps;
/// FD frames as FD frames with their flags.
fn write_captured(dir: &Path, name: &str, frames: &[&Frame]) -> PathBuf {
    let text: String = frames
        .iter()
        .map(|f| {
            let data: String = f.data.iter().map(|b| format!("{b:02X}")).collect();
            let sep =
                f.fd.map_or_else(|| "#".to_owned(), |flags| format!("##{flags:X}"));
            format!(
                "({}.{:06}) can0 {:03X}{sep}{data}\n",
                f.t_us / 1_000_000,
                f.t_us % 1_000_000,
                f.id
            )
        })
        .collect();
    let path = dir.join(name);
    fs::write(&path, text).unwrap();
    path
}

/// One update as the bus saw it: the seven `VIPE_*` frames, decoded with
/// `dbc/inertiad.dbc`.
#[derive(Debug, Clone, Copy)]
struct Broadcast {
    /// Capture stamp of its `VIPE_Mass` frame, µs.
    t_us: u64,
    state: EstimateState,
    alive: u8,
    mass: f64,
    payload: f64,
    cog: [f64; 3],
    inertia: [f64; 3],
}

impl Broadcast {
    /// Worst deviations from an estimate: (kg, m, kg·m²).
    fn deviation(&self, e: &Estimate) -> (f64, f64, f64) {
        let cog = [e.cog_x_m, e.cog_y_m, e.cog_z_m];
        let inertia = [e.inertia_xx_kgm2, e.inertia_yy_kgm2, e.inertia_zz_kgm2];
        let worst =
            |a: &[f64; 3], b: &[f64; 3]| (0..3).map(|i| (a[i] - b[i]).abs()).fold(0.0, f64::max);
        (
            (self.mass - e.vehicle_mass_kg).abs(),
            worst(&self.cog, &cog),
            worst(&self.inertia, &inertia),
        )
    }

    fn within(&self, e: &Estimate, tol: Tolerance) -> bool {
        let (m, c, i) = self.deviation(e);
        m <= tol.mass_kg && c <= tol.cog_m && i <= tol.inertia_kgm2
    }
}

fn output_db() -> Database {
    let text = fs::read_to_string(root().join("dbc/inertiad.dbc")).unwrap();
    Database::from_dbc_str(&text, "inertiad.dbc").unwrap()
}

fn input_db() -> Database {
    let text = fs::read_to_string(root().join("dbc/reference_vehicle.dbc")).unwrap();
    Database::from_dbc_str(&text, "reference_vehicle.dbc").unwrap()
}

/// The daemon's broadcasts on its update grid, from the first input frame
/// on: [`all_broadcasts`] without the start-up broadcasts before it (those
/// less than half a period after the first input frame: the daemon may send
/// one while that frame waits to be read), and with the alive counter
/// counted from the grid's first update, as replay counts it (the start-up
/// broadcasts advance it by one each).
fn broadcasts(frames: &[Frame]) -> Vec<Broadcast> {
    broadcasts_cut(frames, 0)
}

/// [`broadcasts`] of a capture with `outages` (see [`all_broadcasts_cut`]).
fn broadcasts_cut(frames: &[Frame], outages: usize) -> Vec<Broadcast> {
    let all = all_broadcasts_cut(frames, outages);
    let Some(first_input) = first_input_us(frames) else {
        return all;
    };
    let (start_up, grid): (Vec<Broadcast>, Vec<Broadcast>) = all
        .into_iter()
        .partition(|b| b.t_us < first_input + PERIOD_US / 2);
    let offset = start_up.last().map_or(0, |b| (b.alive + 1) % 16);
    grid.into_iter()
        .map(|mut b| {
            b.alive = (b.alive + 16 - offset) % 16;
            b
        })
        .collect()
}

/// When the first input frame, classic or FD, is on the bus.
fn first_input_us(frames: &[Frame]) -> Option<u64> {
    frames
        .iter()
        .find(|f| {
            !f.extended
                && !f.remote
                && (INPUT_IDS.contains(&f.id) || FD_INPUTS.iter().any(|i| i.0 == f.id))
        })
        .map(|f| f.t_us)
}

/// The daemon's broadcasts before its first input frame (see [`broadcasts`]).
fn start_up_broadcasts(frames: &[Frame]) -> Vec<Broadcast> {
    let first_input = first_input_us(frames).unwrap_or(u64::MAX);
    all_broadcasts(frames)
        .into_iter()
        .filter(|b| b.t_us < first_input.saturating_add(PERIOD_US / 2))
        .collect()
}

/// Every broadcast of the daemon in a capture: every `VIPE_Mass` frame must
/// be followed by the other six, in DBC order, within 90 ms (they are sent
/// in one go, but a loaded single-CPU guest may preempt the daemon in
/// between, or its host stall the VM).
fn all_broadcasts(frames: &[Frame]) -> Vec<Broadcast> {
    all_broadcasts_cut(frames, 0)
}

/// [`all_broadcasts`] of a capture in which the interface went away
/// `outages` times: each may cut the update being sent (its first frames
/// on the bus, the rest dropped with the link), which is left out.
fn all_broadcasts_cut(frames: &[Frame], outages: usize) -> Vec<Broadcast> {
    let classic = output_db();
    let fd = {
        let text = fs::read_to_string(root().join("dbc/inertiad_fd.dbc")).unwrap();
        Database::from_dbc_str(&text, "inertiad_fd.dbc").unwrap()
    };
    let vipe: Vec<&Frame> = frames
        .iter()
        .filter(|f| !f.extended && VIPE_IDS.contains(&f.id))
        .collect();
    // The updates as they start on the bus, each at its VIPE_Mass frame.
    let mut runs: Vec<Vec<&Frame>> = Vec::new();
    for f in vipe {
        match runs.last_mut() {
            Some(run) if f.id != VIPE_IDS[0] => run.push(f),
            _ => runs.push(vec![f]),
        }
    }
    // An update's frames go out one by one: a capture stopped between two
    // of them ends with a part of an update, which is left out, as are the
    // updates an outage cut.
    let n_runs = runs.len();
    let mut cut = 0;
    let mut whole = Vec::new();
    for (k, run) in runs.into_iter().enumerate() {
        let ids: Vec<u32> = run.iter().map(|f| f.id).collect();
        if ids == VIPE_IDS {
            whole.push(run);
            continue;
        }
        assert!(
            VIPE_IDS.starts_with(&ids),
            "an update's frames at {} µs: {ids:X?}",
            run[0].t_us
        );
        if k + 1 < n_runs {
            cut += 1;
        }
    }
    assert!(
        cut <= outages,
        "{cut} updates cut short in a capture with {outages} outages"
    );
    let mut out = Vec::new();
    for group in whole {
        let ids: Vec<u32> = group.iter().map(|f| f.id).collect();
        assert_eq!(ids, VIPE_IDS, "an update's frames at {} µs", group[0].t_us);
        let span = group[PER_UPDATE - 1].t_us - group[0].t_us;
        assert!(
            span <= 90_000,
            "the frames of the update at {} µs span {span} µs",
            group[0].t_us
        );
        let mut values = HashMap::new();
        // The FD output DBC has the classic one's signals after a longer
        // E2E header.
        let db = if group[0].fd.is_some() { &fd } else { &classic };
        for f in &group {
            let m = db.message(f.id, false).unwrap();
            for (name, v) in m.decode(&f.data).unwrap() {
                values.insert(name.to_string(), v);
            }
        }
        let v = |name: &str| values[name];
        out.push(Broadcast {
            t_us: group[0].t_us,
            state: EstimateState::from_code(v("EstimateState") as u8)
                .unwrap_or_else(|| panic!("EstimateState {}", v("EstimateState"))),
            // Modulo 16 on CAN FD too (its counter is 8 bits).
            alive: (v("AliveCounter") as u64 % 16) as u8,
            mass: v("VehicleMass"),
            payload: v("PayloadMass"),
            cog: [v("CogX"), v("CogY"), v("CogZ")],
            inertia: [v("InertiaXX"), v("InertiaYY"), v("InertiaZZ")],
        });
    }
    out
}

/// Input frames (the daemon's IDs, standard data frames) of a capture.
fn input_frames(frames: &[Frame]) -> Vec<&Frame> {
    frames
        .iter()
        .filter(|f| !f.extended && !f.remote && INPUT_IDS.contains(&f.id))
        .collect()
}

/// `(name, stamp µs)` of the event markers in a capture.
fn events(frames: &[Frame]) -> Vec<(String, u64)> {
    frames
        .iter()
        .filter(|f| f.extended && f.id == EVENT_ID)
        .map(|f| (String::from_utf8_lossy(&f.data).into_owned(), f.t_us))
        .collect()
}

fn event(events: &[(String, u64)], name: &str) -> u64 {
    events
        .iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no event {name} in the capture: {events:?}"))
        .1
}

/// The update number of a broadcast and how late it went out: updates are
/// due every period from the daemon's first frame (`epoch_us`, its kernel
/// stamp, the same in the capture), and go out at or a little after their
/// instant. The `AliveCounter` tells which one when a stall delays a
/// broadcast past the next instant: the gateway counts every update from 0
/// (update 1), sent or superseded.
fn grid(b: &Broadcast, epoch_us: u64) -> (u64, u64) {
    let since = b
        .t_us
        .checked_sub(epoch_us)
        .expect("a broadcast before the first frame");
    let mut k = since / PERIOD_US;
    while k > 0 && (k - 1) % 16 != u64::from(b.alive) {
        k -= 1;
    }
    assert!(
        k > 0,
        "a broadcast {since} µs after the first frame, alive {}",
        b.alive
    );
    (k, since - k * PERIOD_US)
}

/// The broadcasts on the update grid: one per update, in order, none more
/// than [`MAX_LATE_US`] after its instant.
struct Grid {
    /// Update number of each broadcast.
    ks: Vec<u64>,
    /// Updates not broadcast between the first and the last: a newer
    /// update was due before their frames went out (the daemon then sends
    /// the newer one only, and counts the older frames as `tx_superseded`).
    missing: u64,
    worst_late_us: u64,
    median_late_us: u64,
}

fn check_grid(bs: &[Broadcast], epoch_us: u64) -> Grid {
    let mut ks: Vec<u64> = Vec::new();
    let mut late = Vec::new();
    let mut missing = 0;
    for b in bs {
        let (k, l) = grid(b, epoch_us);
        assert!(
            l <= MAX_LATE_US,
            "update {k} went out {} ms after its instant",
            l / 1000
        );
        if let Some(&prev) = ks.last() {
            assert!(k > prev, "update {k} after update {prev}");
            missing += k - prev - 1;
        }
        ks.push(k);
        late.push(l);
    }
    late.sort_unstable();
    Grid {
        ks,
        missing,
        worst_late_us: *late.last().unwrap(),
        median_late_us: late[late.len() / 2],
    }
}

/// The last `statistics` event of a daemon log, `key=value` fields.
fn statistics(log: &str) -> HashMap<String, String> {
    let line = log
        .lines()
        .rev()
        .find(|l| l.contains(" statistics "))
        .unwrap_or_else(|| panic!("no statistics event in the daemon's log:\n{log}"));
    line.split(" statistics ")
        .nth(1)
        .unwrap()
        .split_whitespace()
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

fn stat(stats: &HashMap<String, String>, key: &str) -> u64 {
    stats
        .get(key)
        .unwrap_or_else(|| panic!("no {key} in the statistics: {stats:?}"))
        .parse()
        .unwrap()
}

/// `key=value` lines (the guest scripts' measurements).
fn key_values(text: &str) -> HashMap<String, f64> {
    text.lines()
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| {
            let v = v
                .trim()
                .parse()
                .unwrap_or_else(|_| panic!("{k}={v}: not a number"));
            (k.to_string(), v)
        })
        .collect()
}

/// Stamps (µs) of the daemon log lines that contain all of `words`.
fn log_times(log: &str, words: &[&str]) -> Vec<u64> {
    log.lines()
        .filter(|l| words.iter().all(|w| l.contains(w)))
        .filter_map(inertiad_testkit::log_stamp_us)
        .collect()
}

fn secs(us: u64) -> f64 {
    us as f64 * 1e-6
}

fn signed_secs(a: u64, b: u64) -> f64 {
    (a as f64 - b as f64) * 1e-6
}

/// How far canplayer put captured frames from the log's schedule: the worst
/// |(captured − first captured) − (logged − first logged)|, ms.
fn off_schedule_ms(captured: &[&Frame], logged: &[Frame]) -> f64 {
    captured
        .iter()
        .zip(logged)
        .map(|(c, l)| signed_secs(c.t_us - captured[0].t_us, l.t_us - logged[0].t_us) * 1e3)
        .fold(0.0f64, |a, x| a.max(x.abs()))
}

/// The drive's frames among captured ones (garbage on the same IDs
/// interleaved): matched in order by ID and data.
fn drive_frames_in<'a>(captured: &[&'a Frame], sent: &[Frame]) -> Vec<&'a Frame> {
    let mut out = Vec::new();
    for &f in captured {
        if out.len() < sent.len() && (f.id, &f.data) == (sent[out.len()].id, &sent[out.len()].data)
        {
            out.push(f);
        }
    }
    assert_eq!(out.len(), sent.len(), "the drive's frames in the capture");
    out
}

/// Broadcasts from `from_us` (inclusive) to `to_us` (exclusive).
fn between(bs: &[Broadcast], from_us: u64, to_us: u64) -> Vec<Broadcast> {
    bs.iter()
        .filter(|b| b.t_us >= from_us && b.t_us < to_us)
        .copied()
        .collect()
}

/// Live against replay, update by update: the values of the updates VALID
/// in both within `tol`, and, if `tol.states`, the states equal except
/// where replay's changes at the update before or after (a few µs of stamp
/// move a frame across an update's instant). Returns how many updates were
/// compared and the worst deviations of the VALID ones (kg, m, kg·m²).
/// The first update replay calls VALID; every broadcast from it up to
/// `due` must be VALID too (the daemon converges when replay does).
fn assert_valid_from_replays_convergence(
    reference: &HashMap<u64, Estimate>,
    bs: &[Broadcast],
    epoch_us: u64,
    due: u64,
) -> u64 {
    let valid_from = (1..)
        .find(|k| {
            reference
                .get(k)
                .is_some_and(|e| e.state == EstimateState::Valid)
        })
        .unwrap();
    for b in bs {
        let (k, _) = grid(b, epoch_us);
        if (valid_from..=due).contains(&k) {
            assert_eq!(
                b.state,
                EstimateState::Valid,
                "update {k} after convergence"
            );
        }
    }
    valid_from
}

fn compare_with_replay(
    what: &str,
    bs: &[Broadcast],
    epoch_us: u64,
    reference: &HashMap<u64, Estimate>,
    from_k: u64,
    tol: Tolerance,
) -> (usize, (f64, f64, f64)) {
    let mut compared = 0;
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for b in bs {
        let (k, _) = grid(b, epoch_us);
        let Some(r) = reference.get(&k).filter(|_| k >= from_k) else {
            continue;
        };
        compared += 1;
        if b.state != r.state && !tol.states {
            continue;
        }
        if b.state != r.state {
            let near = [k.wrapping_sub(1), k + 1]
                .iter()
                .any(|j| reference.get(j).is_some_and(|e| e.state == b.state));
            assert!(
                near,
                "{what}: update {k} ({:.1} s) is {} live, {} in replay",
                k as f64 * 0.1,
                b.state,
                r.state
            );
            continue;
        }
        if r.state == EstimateState::Valid {
            let (m, c, i) = b.deviation(r);
            worst = (worst.0.max(m), worst.1.max(c), worst.2.max(i));
            assert!(
                b.within(r, tol),
                "{what}: update {k} ({:.1} s): live mass {:.1} kg, COG {:?} m, inertia {:?} kg·m²; \
                 replay {:.2} kg, [{:.4}, {:.4}, {:.4}] m, [{:.1}, {:.1}, {:.1}] kg·m² \
                 (tolerance {tol:?})",
                k as f64 * 0.1,
                b.mass,
                b.cog,
                b.inertia,
                r.vehicle_mass_kg,
                r.cog_x_m,
                r.cog_y_m,
                r.cog_z_m,
                r.inertia_xx_kgm2,
                r.inertia_yy_kgm2,
                r.inertia_zz_kgm2
            );
        }
    }
    (compared, worst)
}

/// The daemon against replay, its gaps and its restart, in one boot: canplayer replays scenario D
/// onto vcan0 in real time while `inertiad run` reads and sends on vcan0;
/// SIGTERM; a restart on the same state directory, with gaps in the drive.
#[test]
fn daemon_on_vcan_matches_replay_degrades_on_gaps_and_restores() {
    let dir = tmp_dir("daemon-replay");
    // Run 1: the first 30 s of the drive, clean.
    let drive_a = dir.join("drive-a.log");
    let sent_a = write_drive(&drive_a, 0.0, 30.0, |_, _| false);
    // Run 2: 30 .. 53 s; no suspension frames 37 .. 38 s, none at all
    // 45 .. 46 s (the sensors' ECU silent, as if canplayer stopped).
    let drive_b = dir.join("drive-b.log");
    let sent_b = write_drive(&drive_b, 30.0, 53.0, |t, id| {
        ((37.0..38.0).contains(&t) && id == SUSP_ID) || (45.0..46.0).contains(&t)
    });
    let result = daemon_run("daemon-replay", "daemon-replay.sh", &dir)
        .input("drive-a.log", &drive_a)
        .input("drive-b.log", &drive_b)
        .arg("--script-timeout")
        .arg("150")
        .run();

    // ---- Run 1 (test 1): the same estimates as replay, on the 100 ms grid.
    let log1 = result.file("daemon1.log");
    assert_eq!(
        result.file("status1").trim(),
        "0",
        "run 1 exit status; log:\n{log1}"
    );
    let cap1 = parse_log(&result.file("capture1.log"));
    let got = input_frames(&cap1);
    assert_eq!(got.len(), sent_a.len(), "canplayer's frames on the bus");
    assert!(
        got.iter()
            .zip(&sent_a)
            .all(|(g, s)| (g.id, &g.data) == (s.id, &s.data)),
        "the captured input frames differ from the drive"
    );
    let epoch = got[0].t_us;
    let last_input = got.last().unwrap().t_us;
    let bs1 = broadcasts(&cap1);
    let g1 = check_grid(&bs1, epoch);
    assert!(
        g1.median_late_us <= MAX_MEDIAN_LATE_US,
        "broadcasts {} µs late (median) on a quiet bus",
        g1.median_late_us
    );
    let ks = &g1.ks;
    assert_eq!(
        ks[0], 1,
        "the first update is one period after the first frame"
    );
    // Every update while the frames came, then the silent bus's DEGRADED ones.
    let due = (last_input - epoch) / PERIOD_US;
    assert!(
        *ks.last().unwrap() > due,
        "broadcasts stopped at update {}, the drive lasts {due}",
        ks.last().unwrap()
    );
    for b in bs1.iter().filter(|b| grid(b, epoch).0 > due + 1) {
        assert_eq!(b.state, EstimateState::Degraded, "after the drive's end");
    }
    let reference = by_update(&replay(&drive_a), secs(sent_a[0].t_us));
    let (compared, worst) = compare_with_replay("run 1", &bs1, epoch, &reference, 1, TOLERANCE);
    assert!(
        compared as u64 + g1.missing >= 295,
        "only {compared} updates compared"
    );
    // The same frames with the stamps the daemon saw.
    let same = replay_captured(&dir, "captured1.log", &got);
    let (_, worst_same) =
        compare_with_replay("run 1 (same stamps)", &bs1, epoch, &same, 1, SAME_STAMPS);
    // VALID from 5 s on (replay's convergence), and the final estimate.
    let valid_from = assert_valid_from_replays_convergence(&reference, &bs1, epoch, due);
    let final_live = bs1.iter().rfind(|b| grid(b, epoch).0 == due).unwrap();
    let final_ref = &reference[&due];
    assert!(
        final_live.within(final_ref, TOLERANCE),
        "final estimate: {final_live:?} vs {final_ref:?}"
    );
    let stats1 = statistics(&log1);
    assert_eq!(stat(&stats1, "frames"), sent_a.len() as u64, "frames read");
    // Each message's first two frames wait for its E2E state machine to
    // leave INIT (docs/e2e.md); the lead-in's copy of the first status frame
    // ([`with_lead_in`]) makes the original a repetition; the rest are
    // decoded.
    assert_eq!(stat(&stats1, "e2e_repeated"), 1, "the lead-in's repetition");
    assert_eq!(
        stat(&stats1, "decoded") + stat(&stats1, "e2e_not_valid") + 1,
        sent_a.len() as u64,
        "frames decoded"
    );
    assert_eq!(stat(&stats1, "e2e_crc"), 0, "E2E CRC errors");
    assert_eq!(
        stat(&stats1, "unknown_id"),
        0,
        "its own broadcasts were read"
    );
    for key in [
        "wrong_length",
        "remote",
        "decode_errors",
        "counter_frozen",
        "kernel_drops",
        "tx_dropped",
    ] {
        assert_eq!(stat(&stats1, key), 0, "{key}");
    }
    assert_eq!(
        stat(&stats1, "tx_sent"),
        // The start-up broadcasts before the first frame are sent too.
        PER_UPDATE as u64 * all_broadcasts(&cap1).len() as u64,
        "frames sent = captured"
    );
    assert_eq!(
        stat(&stats1, "tx_superseded"),
        PER_UPDATE as u64 * g1.missing,
        "updates not broadcast: superseded by the next one"
    );
    let vehicle = |e: &Estimate| e.vehicle_mass_kg;
    let intervals: Vec<f64> = bs1
        .windows(2)
        .map(|w| secs(w[1].t_us - w[0].t_us))
        .collect();
    let (imin, imax) = intervals
        .iter()
        .fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
    println!(
        "run 1: frames up to {:.1} ms off the log's schedule; {} updates x 7 frames ({} superseded), \
         interval {imin:.3}..{imax:.3} s, late median {:.1} ms, worst {:.1} ms; \
         {compared} compared with replay, worst |d| {:.2} kg, {:.1} mm, {:.1} kg·m² \
         (with the captured stamps {:.2} kg, {:.1} mm, {:.1} kg·m²); VALID from {:.1} s; \
         final {:.1} kg (replay {:.2} kg)",
        off_schedule_ms(&got, &sent_a),
        bs1.len(),
        g1.missing,
        g1.median_late_us as f64 / 1e3,
        g1.worst_late_us as f64 / 1e3,
        worst.0,
        worst.1 * 1e3,
        worst.2,
        worst_same.0,
        worst_same.1 * 1e3,
        worst_same.2,
        valid_from as f64 * 0.1,
        final_live.mass,
        vehicle(final_ref),
    );

    // ---- SIGTERM (test 5): exit 0, the last VALID estimate persisted.
    let saved: StateFile = serde_json::from_str(&result.file("estimate1.json")).unwrap();
    assert_eq!(saved.estimate.state, EstimateState::Valid);
    let last_valid = bs1
        .iter()
        .rfind(|b| b.state == EstimateState::Valid)
        .unwrap();
    assert!(
        (last_valid.mass - saved.estimate.vehicle_mass_kg).abs() <= 0.05 + 1e-9,
        "persisted {} kg, last VALID broadcast {} kg",
        saved.estimate.vehicle_mass_kg,
        last_valid.mass
    );

    // ---- Run 2: restored at start (test 5), gaps (test 4).
    let log2 = result.file("daemon2.log");
    assert_eq!(
        result.file("status2").trim(),
        "0",
        "run 2 exit status; log:\n{log2}"
    );
    assert!(
        log2.contains("restored the last good estimate"),
        "run 2 log:\n{log2}"
    );
    let cap2 = parse_log(&result.file("capture2.log"));
    let got2 = input_frames(&cap2);
    assert_eq!(
        got2.len(),
        sent_b.len(),
        "canplayer's frames on the bus (run 2)"
    );
    let epoch2 = got2[0].t_us;
    let bs2 = broadcasts(&cap2);
    let g2 = check_grid(&bs2, epoch2);
    let stats2 = statistics(&log2);
    assert_eq!(
        stat(&stats2, "frames"),
        sent_b.len() as u64,
        "frames read (run 2)"
    );
    assert_eq!(
        stat(&stats2, "tx_superseded"),
        PER_UPDATE as u64 * g2.missing,
        "superseded (run 2)"
    );
    assert_eq!(stat(&stats2, "kernel_drops"), 0);
    let restored = saved.estimate.vehicle_mass_kg;
    let settle_end = epoch2 + 3_000_000;
    let early = between(&bs2, 0, settle_end);
    assert!(
        early.len() >= 25,
        "{} broadcasts in the first 3 s",
        early.len()
    );
    for b in &early {
        assert_eq!(
            b.state,
            EstimateState::Converging,
            "while settling after the restart"
        );
        assert!(
            (b.mass - restored).abs() <= 0.05 + 1e-9,
            "a broadcast while settling carries {} kg, the restored estimate {restored} kg",
            b.mass
        );
        assert!(
            (b.payload - saved.estimate.payload_mass_kg).abs() <= 0.05 + 1e-9,
            "restored payload"
        );
    }
    println!(
        "restart: first broadcast {} {:.1} kg (persisted {restored:.3} kg), {} CONVERGING broadcasts with it",
        bs2[0].state,
        bs2[0].mass,
        early.len()
    );

    // The two gaps: where the suspension frames stop for more than 0.5 s.
    let susp: Vec<u64> = got2
        .iter()
        .filter(|f| f.id == SUSP_ID)
        .map(|f| f.t_us)
        .collect();
    let gaps: Vec<(u64, u64)> = susp
        .windows(2)
        .filter(|w| w[1] - w[0] > 500_000)
        .map(|w| (w[0], w[1]))
        .collect();
    assert_eq!(gaps.len(), 2, "suspension gaps in the capture: {gaps:?}");
    for (n, &(last, resumed)) in gaps.iter().enumerate() {
        let name = ["suspension frames stop", "all sensor frames stop"][n];
        let before = between(&bs2, epoch2, last);
        assert_eq!(
            before.last().unwrap().state,
            EstimateState::Valid,
            "{name}: VALID before the gap"
        );
        let degraded = bs2
            .iter()
            .find(|b| b.t_us > last && b.state == EstimateState::Degraded)
            .unwrap_or_else(|| panic!("{name}: never DEGRADED"));
        let latency = secs(degraded.t_us - last);
        // 10 cycle times (0.1 s), plus up to one update period until the
        // next broadcast shows it, plus the 20 ms grace of a silent bus.
        assert!(
            latency <= 0.22,
            "{name}: DEGRADED {latency:.3} s after the last frame"
        );
        for b in between(&bs2, degraded.t_us, resumed) {
            assert_eq!(
                b.state,
                EstimateState::Degraded,
                "{name}: while the frames are missing"
            );
        }
        let during = between(&bs2, degraded.t_us, resumed).len();
        let valid_again = bs2
            .iter()
            .find(|b| b.t_us > resumed && b.state == EstimateState::Valid)
            .unwrap_or_else(|| panic!("{name}: never VALID again"));
        let recovery = secs(valid_again.t_us - resumed);
        // The estimator's hold time, plus the transient the gap leaves in
        // the filters (replay of the same log shows the same, about 5 s).
        assert!(
            recovery <= 3.0 * HOLD_S + 0.5,
            "{name}: VALID again {recovery:.2} s after the frames resumed"
        );
        let first_after = bs2.iter().find(|b| b.t_us > resumed).unwrap();
        println!(
            "{name} ({:.2} s): DEGRADED {:.3} s after the last frame, {during} DEGRADED broadcasts in the gap, \
             first after it {} {:.1} kg, VALID again {recovery:.2} s after the frames resumed",
            secs(resumed - last),
            latency,
            first_after.state,
            first_after.mass
        );
    }
    let reference2 = by_update(&replay(&drive_b), secs(sent_b[0].t_us));
    let (compared2, worst2) =
        compare_with_replay("run 2", &bs2, epoch2, &reference2, 60, TOLERANCE);
    println!(
        "run 2 (frames up to {:.1} ms off the log's schedule) after the restored start: \
         {compared2} updates compared with replay of the same log, \
         worst |d| {:.2} kg, {:.1} mm, {:.1} kg·m²",
        off_schedule_ms(&got2, &sent_b),
        worst2.0,
        worst2.1 * 1e3,
        worst2.2
    );
    let saved2: StateFile = serde_json::from_str(&result.file("estimate2.json")).unwrap();
    assert_eq!(saved2.estimate.state, EstimateState::Valid);
    let cpu = key_values(&result.file("cpu1.txt"));
    println!(
        "daemon in the VM over run 1 (TCG): {:.2} % of the CPU ({} ticks in {:.1} s), VmRSS {} kB, VmHWM {} kB",
        cpu["daemon_ticks"] / cpu["seconds"],
        cpu["daemon_ticks"],
        cpu["seconds"],
        cpu["rss_kb"],
        cpu["hwm_kb"]
    );
}

/// The 20 DIDs a tester polls: the estimate and its state, its sigmas, the
/// seats and the input statistics (docs/diagnostics.md); one
/// ReadDataByIdentifier request of 41 bytes, answered with 147.
const POLLED_DIDS: [u16; 20] = [
    0x0100, 0x0101, 0x0102, 0x0103, 0x0104, 0x0105, 0x0106, 0x0107, 0x0108, 0x0111, 0x0112, 0x0113,
    0x0114, 0x0115, 0x0116, 0x0117, 0x0118, 0x0120, 0x0121, 0x0130,
];
/// P2server_max of config/inertiad.toml, µs.
const P2_US: u64 = 50_000;
/// What a measured answer may not use of P2: the tester's own scheduling
/// and the frames' way back to it, µs.
const P2_MARGIN_US: u64 = 10_000;

/// The daemon's UDS server does not touch the estimate: canplayer plays the
/// first 30 s of the bundled drive (as run 1 of
/// `daemon_on_vcan_matches_replay_degrades_on_gaps_and_restores`) and,
/// between its frames, a tester's request for 20 DIDs every 100 ms (the
/// played log keeps that schedule; a process started per poll, isotpsend,
/// managed 7.9 to 9.6 Hz under emulation), while isotprecv takes the answers
/// and sends their flow control (`tests/vm/scripts/uds-poll.sh`). The broadcasts are
/// compared with `inertiad replay` of the drive and of the captured frames
/// with the tolerances of that test without a tester ([`TOLERANCE`],
/// [`SAME_STAMPS`]); every poll is answered, its first frame within P2
/// (50 ms) less a 10 ms margin of its request's last frame, on the kernel's
/// stamps of one candump.
#[test]
fn daemon_on_vcan_broadcasts_replays_estimates_while_a_tester_polls_20_dids_at_10_hz() {
    let dir = tmp_dir("uds-poll");
    let drive = dir.join("drive.log");
    let sent = write_drive(&drive, 0.0, 30.0, |_, _| false);
    // The diagnostics on vcan0 too.
    let config = fs::read_to_string(vm_guest_config(&dir, &[]))
        .unwrap()
        .replace("interface = \"can0\"", "interface = \"vcan0\"");
    let config_path = dir.join("inertiad-uds.toml");
    fs::write(&config_path, config).unwrap();
    // The tester's request every 100 ms from 0.55 s (between two update
    // instants) to 0.3 s before the drive's end: its first frame, then its
    // consecutive frames 2 ms apart, as a tester sends them after the
    // server's flow control (STmin 0; the kernel sends that on the first
    // frame's arrival).
    let request: Vec<u8> = std::iter::once(0x22)
        .chain(POLLED_DIDS.iter().flat_map(|d| d.to_be_bytes()))
        .collect();
    assert_eq!(request.len(), 41);
    let mut pdu = vec![vec![0x10, 41]];
    pdu[0].extend_from_slice(&request[..6]);
    for (i, chunk) in request[6..].chunks(7).enumerate() {
        pdu.push(
            std::iter::once(0x20 | (i as u8 + 1))
                .chain(chunk.iter().copied())
                .collect(),
        );
    }
    let (start, end) = (sent[0].t_us, sent.last().unwrap().t_us);
    let mut lines: Vec<(u64, String)> = fs::read_to_string(&drive)
        .unwrap()
        .lines()
        .zip(&sent)
        .map(|(l, f)| (f.t_us, format!("{l}\n")))
        .collect();
    let mut polls_sent = 0;
    let mut t = start + 550_000;
    while t + 300_000 < end {
        for (i, frame) in pdu.iter().enumerate() {
            let at = t + 2_000 * i as u64;
            let data: String = frame.iter().map(|b| format!("{b:02X}")).collect();
            let line = format!(
                "({}.{:06}) can0 7B0#{data}\n",
                at / 1_000_000,
                at % 1_000_000
            );
            lines.push((at, line));
        }
        polls_sent += 1;
        t += PERIOD_US;
    }
    lines.sort_by_key(|(t, _)| *t);
    let polled = dir.join("drive-polled.log");
    fs::write(
        &polled,
        lines.into_iter().map(|(_, l)| l).collect::<String>(),
    )
    .unwrap();
    let tool = |t: &str| {
        let out = Command::new("sh")
            .args(["-c", &format!("command -v {t}")])
            .output()
            .unwrap();
        let path = String::from_utf8(out.stdout).unwrap().trim().to_owned();
        assert!(
            !path.is_empty(),
            "{t} not found: apt-get install can-utils coreutils"
        );
        PathBuf::from(path)
    };
    let result = VcanRun::new("uds-poll", "uds-poll.sh")
        .bin("inertiad", Path::new(env!("CARGO_BIN_EXE_inertiad")))
        .bin("isotprecv", &tool("isotprecv"))
        .input("inertiad.toml", &config_path)
        .input(
            "reference_vehicle.dbc",
            &root().join("dbc/reference_vehicle.dbc"),
        )
        .input("inertiad.dbc", &root().join("dbc/inertiad.dbc"))
        .input("drive.log", &polled)
        .arg("--module")
        .arg("can-isotp")
        .arg("--script-timeout")
        .arg("120")
        .run();
    let log = result.file("daemon.log");
    assert_eq!(
        result.file("status").trim(),
        "0",
        "exit status; log:\n{log}"
    );
    let cap = parse_log(&result.file("capture.log"));
    let got = input_frames(&cap);
    assert_eq!(got.len(), sent.len(), "canplayer's frames on the bus");
    let epoch = got[0].t_us;
    let bs = broadcasts(&cap);
    let g = check_grid(&bs, epoch);

    // The polls: each request's first frame (41 bytes: `10 29 22 01 00
    // ...`) and its last consecutive frame on 0x7B0; each answer's first
    // frame on 0x7B8 (147 bytes: `10 93 62 01 00 ...`).
    let pci = |f: &Frame| f.data.first().map_or(0xF, |b| b >> 4);
    let polls = cap
        .iter()
        .filter(|f| f.id == 0x7B0 && f.data.get(..3) == Some(&[0x10, 41, 0x22][..]))
        .count();
    assert_eq!(polls, polls_sent, "the requests on the bus");
    let mut request_end: Option<u64> = None;
    let (mut answered, mut worst_us, mut times) = (0usize, 0u64, Vec::new());
    for f in &cap {
        match (f.id, pci(f)) {
            (0x7B0, 1 | 2) => request_end = Some(f.t_us),
            (0x7B8, 0 | 1) => {
                assert_eq!(
                    f.data.get(..5),
                    Some(&[0x10, 147, 0x62, 0x01, 0x00][..]),
                    "an answer at {} µs",
                    f.t_us
                );
                let t0 = request_end
                    .take()
                    .unwrap_or_else(|| panic!("an answer at {} µs to no request", f.t_us));
                worst_us = worst_us.max(f.t_us - t0);
                times.push(f.t_us - t0);
                answered += 1;
            }
            _ => {}
        }
    }
    assert_eq!(answered, polls, "answers on 0x7B8");
    // Each answer whole: its first frame's 6 bytes and 21 consecutive
    // frames of 7 (147 = 6 + 20 x 7 + 1).
    let consecutive = cap.iter().filter(|f| f.id == 0x7B8 && pci(f) == 2).count();
    assert_eq!(consecutive, 21 * polls, "consecutive frames on 0x7B8");
    // What isotprecv printed, less the lines its buffer held when it was
    // stopped (4 KiB: 9 lines of 147 bytes).
    let responses = result.file("responses.txt");
    let whole = responses
        .lines()
        .filter(|l| l.split_whitespace().count() == 147)
        .count();
    assert!(
        whole + 10 >= polls,
        "isotprecv printed {whole} answers of {polls}"
    );
    // The polls' rate over the drive.
    let firsts: Vec<u64> = cap
        .iter()
        .filter(|f| f.id == 0x7B0 && f.data.get(..3) == Some(&[0x10, 41, 0x22][..]))
        .map(|f| f.t_us)
        .collect();
    let rate = (firsts.len() - 1) as f64 / secs(firsts.last().unwrap() - firsts[0]);
    times.sort_unstable();
    let median_us = times[times.len() / 2];
    assert!(
        worst_us <= P2_US - P2_MARGIN_US,
        "slowest answer {:.2} ms: beyond P2 {} ms less {} ms",
        worst_us as f64 / 1e3,
        P2_US / 1000,
        P2_MARGIN_US / 1000
    );
    // 10 Hz as canplayer kept the log's schedule (its frames a few ms off
    // it), 20 DIDs each time.
    assert!((rate - 10.0).abs() <= 0.05, "{polls} polls at {rate:.3} Hz");

    // The estimates: as in the run without a tester.
    let reference = by_update(&replay(&drive), secs(sent[0].t_us));
    let (compared, worst) = compare_with_replay("polled", &bs, epoch, &reference, 1, TOLERANCE);
    assert!(
        compared as u64 + g.missing >= 295,
        "only {compared} updates compared"
    );
    let same = replay_captured(&dir, "captured.log", &got);
    let (compared_same, worst_same) =
        compare_with_replay("polled (same stamps)", &bs, epoch, &same, 1, SAME_STAMPS);
    let stats = statistics(&log);
    assert_eq!(stat(&stats, "frames"), sent.len() as u64, "frames read");
    assert_eq!(stat(&stats, "unknown_id"), 0, "frames of other IDs read");
    for key in ["kernel_drops", "tx_dropped"] {
        assert_eq!(stat(&stats, key), 0, "{key}");
    }
    println!(
        "polled: {polls} polls of 20 DIDs at {rate:.2} Hz, all answered, first frame median {:.2} ms, \
         slowest {:.2} ms after the request; {} updates ({} superseded), late median {:.1} ms; \
         {compared} compared with replay, worst |d| {:.2} kg, {:.1} mm, {:.1} kg·m²; \
         {compared_same} with the captured stamps, worst {:.2} kg, {:.1} mm, {:.1} kg·m²",
        median_us as f64 / 1e3,
        worst_us as f64 / 1e3,
        bs.len(),
        g.missing,
        g.median_late_us as f64 / 1e3,
        worst.0,
        worst.1 * 1e3,
        worst.2,
        worst_same.0,
        worst_same.1 * 1e3,
        worst_same.2,
    );
}

/// A small deterministic generator (xorshift64*) for made-up traffic.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

fn log_line(t_us: u64, frame: &str) -> String {
    let t = 1_700_000_000_000_000 + t_us;
    format!("({}.{:06}) can0 {frame}\n", t / 1_000_000, t % 1_000_000)
}

/// `rate` frames a second for `seconds` on standard IDs that are neither
/// the daemon's inputs nor its broadcasts (random length and data), with
/// every 50th a remote frame on one of the input IDs; as a candump log.
/// Returns the number of remote frames.
fn write_unknown_traffic(path: &Path, seconds: f64, rate: f64, seed: u64) -> usize {
    let mut rng = Rng(seed);
    let mut text = String::new();
    let mut remote = 0;
    let n = (seconds * rate) as u64;
    for i in 0..n {
        let t_us = (i as f64 * 1e6 / rate) as u64;
        if i % 50 == 49 {
            let id = INPUT_IDS[rng.below(3) as usize];
            text.push_str(&log_line(t_us, &format!("{id:03X}#R")));
            remote += 1;
            continue;
        }
        let id = loop {
            let id = rng.below(0x800) as u32;
            if !INPUT_IDS.contains(&id) && !VIPE_IDS.contains(&id) {
                break id;
            }
        };
        let len = rng.below(9) as usize;
        let data: String = (0..len)
            .map(|_| format!("{:02X}", rng.below(256)))
            .collect();
        text.push_str(&log_line(t_us, &format!("{id:03X}#{data}")));
    }
    fs::write(path, text).unwrap();
    remote
}

/// Frames of the input IDs, of their message's length, whose E2E CRC is
/// wrong (the configuration's Profile 2 data IDs).
fn wrong_crc(frames: &[&Frame]) -> u64 {
    use inertiad_can::e2e::{CheckStatus, CounterState};
    let config = inertiad::config::Config::reference();
    let map = inertiad::gateway::mapping::InputMap::new(&config, input_db()).unwrap();
    frames
        .iter()
        .filter(|f| {
            let Some(frame) = inertiad::frame::CanFrame::classic(f.id, false, &f.data) else {
                return false;
            };
            let Some((_, profile, len)) = map.protection(&frame) else {
                return false;
            };
            f.data.len() >= len
                && profile.check(Some(&f.data[..len]), &mut CounterState::default())
                    == CheckStatus::WrongCrc
        })
        .count() as u64
}

/// What the gateway's alive-counter check counts over these frames, in
/// order: (frozen, jumps). Frames too short for their message are counted
/// as wrong lengths before the check, and skipped here.
fn alive_counts(frames: &[&Frame]) -> (u64, u64) {
    let db = input_db();
    let (mut frozen, mut jumps) = (0, 0);
    for (id, signal) in [(SUSP_ID, "SuspAliveCounter"), (IMU_ID, "ImuAliveCounter")] {
        let m = db.message(id, false).unwrap();
        let mut last: Option<u64> = None;
        for f in frames.iter().filter(|f| f.id == id) {
            let Ok(values) = m.decode(&f.data) else {
                continue;
            };
            let v = values.iter().find(|(n, _)| *n == signal).unwrap().1 as u64;
            match last {
                Some(l) if l == v => frozen += 1,
                Some(l) if v != (l + 1) % 16 => jumps += 1,
                _ => {}
            }
            last = Some(v);
        }
    }
    (frozen, jumps)
}

/// A flood of random and bad frames: the drive replayed while cangen floods vcan0 with
/// random extended frames and canplayer with random standard frames on other
/// IDs (and remote frames on the input IDs) for the whole drive, and, for
/// 5 s, random payloads on the suspension and IMU IDs.
///
/// What is asserted, and why:
/// - no crash (exit 0 at SIGTERM), broadcasts on the 100 ms grid throughout;
/// - the kernel filters keep the unknown and remote frames out (`unknown_id`
///   and `remote` stay 0), and every frame on the input IDs is counted:
///   `frames` = those in the capture, `wrong_length` = the short ones; the
///   inputs are E2E protected (docs/e2e.md), so the alive-counter rule
///   counts nothing, `e2e_crc` = the captured frames whose CRC is wrong, and
///   `decoded` = the rest less what the E2E state machines held back; no
///   kernel drops;
/// - before the garbage, the estimates are replay's (VALID, in tolerance):
///   unknown traffic does not disturb them;
/// - while garbage comes on the input IDs, the estimate may be anything but
///   must leave VALID within 2 s (frozen counters, implausible specific
///   force, an unsteady mass); the VALID estimates published before it does
///   are reported, not asserted: random payloads whose alive counter happens
///   to advance are accepted as good frames (a counter that jumps is only
///   counted, docs/design.md section 4), so nothing in the frames tells them apart;
/// - after the garbage stops, VALID again within 8 s, and from then on
///   replay's estimates within tolerance.
#[test]
fn daemon_on_vcan_survives_a_flood_of_random_and_bad_frames() {
    let dir = tmp_dir("daemon-flood");
    let drive = dir.join("drive.log");
    let sent = write_drive(&drive, 0.0, 30.0, |_, _| false);
    let unknown = dir.join("unknown.log");
    let remote_sent = write_unknown_traffic(&unknown, 30.0, 1000.0, 0x5EED);
    let result = daemon_run("daemon-flood", "daemon-flood.sh", &dir)
        .input("drive.log", &drive)
        .input("unknown.log", &unknown)
        .arg("--script-timeout")
        .arg("120")
        .run();
    let log = result.file("daemon.log");
    assert_eq!(
        result.file("status").trim(),
        "0",
        "exit status; log:\n{log}"
    );
    let drops = result.file("candump-drops");
    assert!(drops.trim().is_empty(), "candump dropped frames:\n{drops}");
    let captured: u64 = result.file("capture-count").trim().parse().unwrap();
    let cap = parse_log(&result.file("capture.log"));
    let ev = events(&cap);
    let (garbage, clean) = (event(&ev, "GARBAGE"), event(&ev, "CLEAN"));
    let inputs = input_frames(&cap);
    let epoch = inputs[0].t_us;
    let span = secs(inputs.last().unwrap().t_us - epoch);
    let remote = cap
        .iter()
        .filter(|f| f.remote && INPUT_IDS.contains(&f.id))
        .count();
    assert_eq!(
        remote, remote_sent,
        "remote frames on the input IDs in the capture"
    );
    let short = inputs.iter().filter(|f| f.data.len() < 8).count() as u64;
    let (frozen, jumps) = alive_counts(&inputs);
    let garbage_frames = inputs.len() - sent.len();

    let stats = statistics(&log);
    assert_eq!(
        stat(&stats, "frames"),
        inputs.len() as u64,
        "frames read = input-ID frames on the bus"
    );
    assert_eq!(
        stat(&stats, "unknown_id"),
        0,
        "unknown frames got past the kernel filters"
    );
    assert_eq!(
        stat(&stats, "remote"),
        0,
        "remote frames got past the kernel filters"
    );
    assert_eq!(
        stat(&stats, "wrong_length"),
        short,
        "short frames on the input IDs"
    );
    // Every input is E2E protected: the counters are the E2E check's, and a
    // garbage frame whose CRC is wrong is counted as such and not used
    // (docs/e2e.md); the alive-counter rule of unprotected inputs counts
    // nothing.
    assert_eq!(stat(&stats, "counter_frozen"), 0, "frozen alive counters");
    assert_eq!(stat(&stats, "counter_jumps"), 0, "alive counter jumps");
    let _ = (frozen, jumps);
    assert_eq!(
        stat(&stats, "e2e_crc"),
        wrong_crc(&inputs),
        "wrong E2E CRCs"
    );
    assert_eq!(stat(&stats, "decode_errors"), 0);
    let rejected = stat(&stats, "e2e_crc")
        + stat(&stats, "e2e_repeated")
        + stat(&stats, "e2e_wrong_sequence")
        + stat(&stats, "e2e_not_valid");
    assert_eq!(
        stat(&stats, "decoded"),
        inputs.len() as u64 - short - rejected,
        "decoded = read - short - rejected by E2E"
    );
    assert!(
        stat(&stats, "e2e_invalid") >= 1,
        "the garbage made a state machine INVALID"
    );
    assert_eq!(
        stat(&stats, "kernel_drops"),
        0,
        "kernel receive queue overflows"
    );
    assert_eq!(stat(&stats, "tx_dropped"), 0);

    let bs = broadcasts(&cap);
    let g = check_grid(&bs, epoch);
    assert_eq!(
        stat(&stats, "tx_superseded"),
        PER_UPDATE as u64 * g.missing,
        "updates superseded"
    );
    let reference = by_update(&replay(&drive), secs(sent[0].t_us));
    // Throughout, garbage included: what replay makes of the same frames
    // with the same stamps.
    let same = replay_captured(&dir, "captured.log", &inputs);
    let (compared_same, worst_same) =
        compare_with_replay("flood (same stamps)", &bs, epoch, &same, 1, SAME_STAMPS);

    // Before the garbage: replay's estimates of the clean drive.
    let before = between(&bs, 0, garbage);
    let (compared, worst) = compare_with_replay(
        "before the garbage",
        &before,
        epoch,
        &reference,
        1,
        TOLERANCE,
    );
    assert!(
        compared >= 100,
        "only {compared} updates before the garbage"
    );
    assert_eq!(
        before.last().unwrap().state,
        EstimateState::Valid,
        "VALID when the garbage starts"
    );

    // During: out of VALID within 2 s.
    let during = between(&bs, garbage, clean);
    let left = during
        .iter()
        .find(|b| b.state != EstimateState::Valid)
        .unwrap_or_else(|| panic!("VALID throughout the garbage"));
    let left_after = secs(left.t_us - garbage);
    assert!(
        left_after <= 2.0,
        "still VALID {left_after:.2} s into the garbage"
    );
    let mut worst_valid = (0.0f64, 0.0f64, 0.0f64);
    for b in during.iter().filter(|b| b.t_us < left.t_us) {
        if let Some(r) = reference.get(&grid(b, epoch).0) {
            let (m, c, i) = b.deviation(r);
            worst_valid = (
                worst_valid.0.max(m),
                worst_valid.1.max(c),
                worst_valid.2.max(i),
            );
        }
    }
    let mut states: Vec<EstimateState> = during.iter().map(|b| b.state).collect();
    states.dedup();

    // After: VALID again, replay's estimates.
    let valid_again = bs
        .iter()
        .find(|b| b.t_us > clean && b.state == EstimateState::Valid)
        .unwrap_or_else(|| panic!("never VALID again after the garbage"));
    let recovery = secs(valid_again.t_us - clean);
    assert!(
        recovery <= 8.0,
        "VALID again {recovery:.2} s after the garbage stopped"
    );
    let k_again = grid(valid_again, epoch).0;
    let (compared_after, worst_after) = compare_with_replay(
        "after the garbage",
        &between(&bs, valid_again.t_us, u64::MAX),
        epoch,
        &reference,
        k_again,
        TOLERANCE,
    );
    assert!(
        compared_after >= 20,
        "only {compared_after} updates compared after the garbage"
    );
    println!(
        "flood: {captured} frames captured in {span:.1} s ({:.0} frames/s), the drive's up to {:.1} ms \
         off the log's schedule, {} on the input IDs of which \
         {garbage_frames} garbage ({short} short, {frozen} frozen, {jumps} counter jumps), {remote} remote; \
         broadcasts worst {:.1} ms late",
        captured as f64 / span,
        off_schedule_ms(&drive_frames_in(&inputs, &sent), &sent),
        inputs.len(),
        g.worst_late_us as f64 / 1e3
    );
    println!(
        "before the garbage: {compared} updates as replay, worst |d| {:.2} kg, {:.1} mm, {:.1} kg·m²; \
         the whole run as replay of the captured frames ({compared_same} updates): worst |d| {:.2} kg, {:.1} mm, {:.1} kg·m²",
        worst.0,
        worst.1 * 1e3,
        worst.2,
        worst_same.0,
        worst_same.1 * 1e3,
        worst_same.2
    );
    println!(
        "garbage ({:.1} s): left VALID after {left_after:.2} s (to {}); the VALID ones before that off by up to \
         {:.1} kg, {:.1} mm, {:.1} kg·m²; states {states:?}",
        secs(clean - garbage),
        left.state,
        worst_valid.0,
        worst_valid.1 * 1e3,
        worst_valid.2
    );
    println!(
        "after: VALID again {recovery:.2} s after the garbage stopped; {compared_after} updates as replay, \
         worst |d| {:.2} kg, {:.1} mm, {:.1} kg·m²",
        worst_after.0,
        worst_after.1 * 1e3,
        worst_after.2
    );
}

/// Link loss: `ip link set vcan0 down`/`up` and `ip link del
/// vcan0`/re-adding it, mid-run (twice: for about 1 s, then about 2 s).
///
/// What the daemon can show, and what is asserted:
/// - while the link is down or gone nothing can be sent: no broadcast in the
///   capture between the event markers (DOWN..UP, DEL..ADD);
/// - it recovers within 1 s of the interface's return: the first broadcast
///   after it is at most 1 s after the marker sent right after the `ip`
///   command (the marker's own cansend can even come after the broadcast);
/// - before the first sensor frame (0.5 s after start-up) it broadcasts
///   INIT every update period;
/// - until the sensors' frames come back, its broadcasts are DEGRADED (the
///   inputs are stale), and within 1 s of their return it leaves DEGRADED
///   for CONVERGING, never straight to VALID: VALID again only after
///   `settle_time_s + hold_time_s` (5 s) of fresh frames (docs/design.md
///   3.8), and within 8 s;
/// - the down interface keeps its sockets, the removed one has them reopened.
#[test]
fn daemon_on_vcan_recovers_when_the_interface_returns() {
    let dir = tmp_dir("daemon-link");
    // The drive in pieces, one per stretch with the interface there (the
    // log's own gaps about match the outages; the daemon uses kernel stamps).
    // The last piece is 7.5 s long: VALID needs 5 s of fresh frames.
    let segs = [(0.0, 8.0), (9.5, 16.0), (17.5, 25.0), (27.5, 35.0)];
    let mut run = daemon_run("daemon-link", "daemon-link.sh", &dir)
        .arg("--script-timeout")
        .arg("120");
    for (i, &(from, to)) in segs.iter().enumerate() {
        let name = format!("seg{}.log", i + 1);
        let path = dir.join(&name);
        write_drive(&path, from, to, |_, _| false);
        run = run.input(&name, &path);
    }
    let result = run.run();
    let log = result.file("daemon.log");
    assert_eq!(
        result.file("status").trim(),
        "0",
        "exit status; log:\n{log}"
    );
    let cap = parse_log(&result.file("capture.log"));
    let ev = events(&cap);
    let inputs = input_frames(&cap);
    let epoch = inputs[0].t_us;
    // Three outages below, each of which may cut an update.
    let bs = broadcasts_cut(&cap, 3);
    let rel = |t: u64| signed_secs(t, epoch);
    let start_up = start_up_broadcasts(&cap);
    // The script waits 0.5 s between start-up and the first frame.
    assert!(
        start_up.len() >= 3,
        "{} start-up broadcasts before the first frame",
        start_up.len()
    );
    assert!(
        start_up.iter().all(|b| b.state == EstimateState::Init),
        "INIT before any input"
    );
    for w in start_up.windows(2) {
        let dt = secs(w[1].t_us - w[0].t_us);
        assert!(
            (0.05..=0.15).contains(&dt),
            "start-up broadcasts {dt:.3} s apart"
        );
    }
    println!(
        "start-up: {} INIT broadcasts before the first frame, the last {:.3} s before it",
        start_up.len(),
        signed_secs(epoch, start_up.last().unwrap().t_us)
    );

    // Markers, and the script's sleep between the one sent just before the
    // `ip` command that takes the interface away and the command that
    // brings it back (OUTAGE_S, LONG_OUTAGE_S in daemon-link.sh).
    // How long an `ip` command may take to act after its marker.
    let ip_command_s = 0.3;
    let outages = [
        ("DOWN", "UP", 1.0, "down/up"),
        ("DEL", "ADD", 1.0, "deleted/re-added"),
        ("DEL2", "ADD2", 2.0, "deleted/re-added for longer"),
    ];
    for (n, &(gone, back, sleep_s, what)) in outages.iter().enumerate() {
        let (t_gone, t_back) = (event(&ev, gone), event(&ev, back));
        let t_next = outages.get(n + 1).map_or(u64::MAX, |o| event(&ev, o.0));
        let t_asleep = t_gone + (ip_command_s * 1e6) as u64;
        let t_return = t_gone + (sleep_s * 1e6) as u64;
        // VALID when the sensors stopped (canplayer's piece ended just before).
        let last_frame = inputs.iter().rfind(|f| f.t_us < t_gone).unwrap().t_us;
        let last_before = bs.iter().rfind(|b| b.t_us <= last_frame).unwrap();
        assert_eq!(
            last_before.state,
            EstimateState::Valid,
            "{what}: VALID before"
        );
        // Nothing can be sent while the link is down or gone.
        let outage = secs(t_back - t_gone);
        if let Some(b) = between(&bs, t_asleep, t_return).first() {
            panic!(
                "{what}: a broadcast {:.3} s into a {outage:.2} s outage",
                secs(b.t_us - t_gone)
            );
        }
        // The first one after the `ip` command that brings it back (which
        // may precede the marker sent after that command).
        let first = bs
            .iter()
            .find(|b| b.t_us >= t_return)
            .unwrap_or_else(|| panic!("{what}: no broadcast after the outage"));
        let recovery = signed_secs(first.t_us, t_back);
        assert!(
            recovery <= 1.0,
            "{what}: first broadcast {recovery:.3} s after the interface returned (outage {outage:.2} s)"
        );
        // Stale inputs until the sensors' frames are back: DEGRADED.
        let resumed = inputs.iter().find(|f| f.t_us > t_back).unwrap().t_us;
        let quiet = between(&bs, t_return, resumed);
        for b in &quiet {
            assert_eq!(
                b.state,
                EstimateState::Degraded,
                "{what}: before the sensors resumed"
            );
        }
        let left = bs
            .iter()
            .find(|b| b.t_us > resumed && b.state != EstimateState::Degraded)
            .unwrap();
        let left_after = secs(left.t_us - resumed);
        assert!(
            left_after <= 1.0,
            "{what}: DEGRADED until {left_after:.2} s after the sensors resumed"
        );
        assert_eq!(
            left.state,
            EstimateState::Converging,
            "{what}: from DEGRADED to CONVERGING on the fresh frames, not VALID"
        );
        let valid = bs
            .iter()
            .find(|b| b.t_us > resumed && b.state == EstimateState::Valid)
            .unwrap_or_else(|| panic!("{what}: never VALID again"));
        let valid_after = secs(valid.t_us - resumed);
        // 5 s of fresh frames on the daemon's kernel stamps; the capture's
        // stamp of the first one may differ from the daemon's by a few ms.
        assert!(
            (5.0 - 0.05..=8.0).contains(&valid_after),
            "{what}: VALID again {valid_after:.2} s after the sensors resumed"
        );
        let opened: Vec<String> = ["Input(0)", "Output"]
            .iter()
            .filter_map(|link| {
                let t = log_times(&log, &["opened", &format!("link={link}")])
                    .into_iter()
                    .find(|&t| t > t_gone && t < t_next)?;
                Some(format!("{link} {:+.3} s", signed_secs(t, t_back)))
            })
            .collect();
        println!(
            "{what} at {:.2} s for {outage:.2} s: first broadcast {recovery:+.3} s after the return \
             ({} {:.1} kg), {} DEGRADED broadcasts before the sensors resumed ({:+.2} s), then {} \
             {left_after:.2} s after them, VALID {valid_after:.2} s after them; reopened: {}",
            rel(t_gone),
            first.state,
            first.mass,
            quiet.len(),
            signed_secs(resumed, t_back),
            left.state,
            if opened.is_empty() {
                "none (socket kept)".to_string()
            } else {
                opened.join(", ")
            }
        );
    }
    assert!(
        log.contains("interface down; socket kept until it is up again"),
        "log:\n{log}"
    );
    assert!(
        log.contains("output interface down; dropping broadcasts"),
        "log:\n{log}"
    );
    let stats = statistics(&log);
    // Each removal loses both sockets, and both are reopened.
    assert_eq!(stat(&stats, "link_lost"), 4, "sockets lost");
    assert_eq!(stat(&stats, "reopened"), 4, "sockets reopened");
    assert!(stat(&stats, "link_down") >= 2, "interface-down reports");
    assert_eq!(stat(&stats, "kernel_drops"), 0);
    println!(
        "link: {} input frames on the bus, {} read; {} broadcasts, {} sent, {} dropped while down or gone",
        inputs.len(),
        stat(&stats, "frames"),
        bs.len(),
        stat(&stats, "tx_sent"),
        stat(&stats, "tx_dropped")
    );
}

/// Frames a second of the full-load test: a classic CAN bus at 500 kbit/s
/// carries about 4,000 8-byte frames a second, at 1 Mbit/s about 8,000.
const FULL_LOAD_FPS: f64 = 8000.0;
/// How long the load lasts, s.
const FULL_LOAD_S: f64 = 20.0;

/// The first `seconds` of the drive merged with frames on other standard
/// IDs (neither the daemon's inputs nor its broadcasts; random lengths and
/// data, evenly spaced) up to `rate` frames a second in all, as candump log
/// lines with the drive's time base. Returns the drive's frames.
fn write_full_load(path: &Path, seconds: f64, rate: f64, seed: u64) -> Vec<Frame> {
    let drive: Vec<&(f64, u32, String)> =
        d_drive().iter().filter(|(t, _, _)| *t < seconds).collect();
    let n_other = (seconds * rate) as usize - drive.len();
    let mut rng = Rng(seed);
    let mut lines: Vec<(u64, String)> = drive
        .iter()
        .map(|(t, _, line)| ((t * 1e6).round() as u64, line.clone()))
        .collect();
    for i in 0..n_other {
        let t_us = ((i as f64 + 0.5) * seconds * 1e6 / n_other as f64) as u64;
        let id = loop {
            let id = rng.below(0x800) as u32;
            if !INPUT_IDS.contains(&id) && !VIPE_IDS.contains(&id) {
                break id;
            }
        };
        let len = rng.below(9) as usize;
        let data: String = (0..len)
            .map(|_| format!("{:02X}", rng.below(256)))
            .collect();
        lines.push((t_us, log_line(t_us, &format!("{id:03X}#{data}"))));
    }
    lines.sort_by_key(|(t, _)| *t);
    let text: String = lines.into_iter().map(|(_, l)| l).collect();
    fs::write(path, with_lead_in(&text)).unwrap();
    let frames: String = drive.iter().map(|(_, _, l)| l.as_str()).collect();
    parse_log(&with_lead_in(&frames))
}

/// Full bus load, a benchmark figure (docs/performance.md, "Daemon under
/// full bus load"): about 8,000 frames/s for 20 s on vcan0, the drive's 210
/// frames/s among them. Reported: the daemon's CPU share (utime+stime over
/// the interval), VmRSS/VmHWM, kernel drops (SO_RXQ_OVFL, the daemon's
/// statistics) and candump's DROPCOUNT. Asserted: the load was there, no
/// frame the daemon reads was dropped, its broadcasts kept the grid, and
/// they are what replay makes of the captured frames (same stamps). The
/// CPU share is not a pass/fail figure: under TCG every instruction is
/// emulated, so it is pessimistic by an order of magnitude (see
/// `daemon_loop_cpu_at_full_bus_load_on_the_memory_bus` for the host's).
#[test]
fn daemon_on_vcan_under_full_bus_load() {
    let dir = tmp_dir("daemon-load");
    let load = dir.join("load.log");
    let drive = write_full_load(&load, FULL_LOAD_S, FULL_LOAD_FPS, 0xB05);
    let drive_log = dir.join("drive.log");
    write_drive(&drive_log, 0.0, FULL_LOAD_S, |_, _| false);
    // The load is the test's premise, not the daemon's doing: when the host
    // is busy (other VMs of this suite on two cores), canplayer in the
    // emulated guest may not reach it. Then the run says nothing about the
    // daemon, and it is made once more.
    let mut attempts = 0;
    let (result, m) = loop {
        attempts += 1;
        let result = daemon_run("daemon-load", "daemon-load.sh", &dir)
            .input("load.log", &load)
            .arg("--script-timeout")
            .arg("120")
            .run();
        let m = key_values(&result.file("load.txt"));
        let rate = m.get("captured_lines").copied().unwrap_or(0.0)
            / m.get("seconds").copied().unwrap_or(f64::INFINITY);
        if rate >= 0.9 * FULL_LOAD_FPS || attempts == 2 {
            break (result, m);
        }
        println!("only {rate:.0} frames/s on the bus: the host is busy; once more");
    };
    let log = result.file("daemon.log");
    assert_eq!(
        result.file("status").trim(),
        "0",
        "exit status; log:\n{log}"
    );
    let drops = result.file("candump-drops");
    assert!(
        drops.trim().is_empty(),
        "candump dropped frames, the capture is incomplete:\n{drops}"
    );
    let cap = parse_log(&result.file("capture.log"));
    let inputs = input_frames(&cap);
    assert_eq!(inputs.len(), drive.len(), "the drive's frames on the bus");
    let epoch = inputs[0].t_us;
    let span = secs(inputs.last().unwrap().t_us - epoch);
    // Markers and the daemon's broadcasts are in the capture too.
    let rate = m["captured_lines"] / m["seconds"];
    assert!(
        rate >= 0.9 * FULL_LOAD_FPS,
        "only {rate:.0} frames/s on the bus (canplayer could not keep up: {:.1} s for {FULL_LOAD_S} s)",
        m["seconds"]
    );
    let stats = statistics(&log);
    assert_eq!(
        stat(&stats, "frames"),
        drive.len() as u64,
        "frames the daemon read"
    );
    assert_eq!(
        stat(&stats, "kernel_drops"),
        0,
        "kernel drops (SO_RXQ_OVFL)"
    );
    assert_eq!(stat(&stats, "unknown_id"), 0);
    let bs = broadcasts(&cap);
    let g = check_grid(&bs, epoch);
    assert_eq!(stat(&stats, "tx_superseded"), PER_UPDATE as u64 * g.missing);
    let reference = by_update(&replay(&drive_log), secs(drive[0].t_us));
    // What replay makes of the same frames with the same stamps.
    let same = replay_captured(&dir, "captured.log", &inputs);
    let (compared_same, worst_same) = compare_with_replay(
        "under full load (same stamps)",
        &bs,
        epoch,
        &same,
        1,
        SAME_STAMPS,
    );
    // Compared with replay of the drive, reported only: canplayer, candump and the daemon
    // share one emulated CPU, nearly saturated, so canplayer sends in bursts
    // and falls behind by milliseconds (when the host stalls the VM, by a
    // hundred): the frames are stamped further from the drive's schedule than
    // on a quiet bus, and the filters see other sample times.
    let (mut compared, mut other_state) = (0, 0);
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for b in &bs {
        let Some(r) = reference.get(&grid(b, epoch).0) else {
            continue;
        };
        compared += 1;
        if b.state != r.state {
            other_state += 1;
        } else if r.state == EstimateState::Valid {
            let (m, c, i) = b.deviation(r);
            worst = (worst.0.max(m), worst.1.max(c), worst.2.max(i));
        }
    }
    let schedule_ms = off_schedule_ms(&inputs, &drive);
    // The emulated CPU against the host's: the same replay, timed on both.
    let host_replay = (0..3)
        .map(|_| {
            let t = std::time::Instant::now();
            let out = Command::new(env!("CARGO_BIN_EXE_inertiad"))
                .arg("replay")
                .arg("--config")
                .arg(root().join("config/inertiad.toml"))
                .args(["-q", "-o"])
                .arg(dir.join("host-replay.log"))
                .arg(&load)
                .output()
                .unwrap();
            assert!(out.status.success());
            t.elapsed().as_secs_f64()
        })
        .fold(f64::MAX, f64::min);
    let slowdown = m["replay_seconds"] / host_replay;
    let tick = 1.0 / m["clk_tck"];
    let share = |ticks: f64| 100.0 * ticks * tick / m["seconds"];
    println!(
        "full load in the VM (TCG): {rate:.0} frames/s for {:.1} s ({} of them the daemon's, over {span:.1} s); \
         daemon {:.2} % of the CPU ({} ticks), VmRSS {} kB at start, {} kB at the end, VmHWM {} kB; \
         kernel drops {}, candump DROPCOUNT lines {}; canplayer {:.1} %, candump {:.1} %, guest idle {:.1} %; \
         input frames up to {schedule_ms:.0} ms off the drive's schedule; broadcasts worst {:.1} ms late, {} superseded; \
         against replay of the drive: {compared} updates, {other_state} in another state, the VALID ones off by up to \
         {:.2} kg, {:.1} mm, {:.1} kg·m²; of the captured frames: {compared_same} updates, worst \
         {:.2} kg, {:.1} mm, {:.1} kg·m²; \
         replay of the load: {:.2} s in the VM, {:.3} s on the host: the emulated CPU {slowdown:.0}x slower, \
         so the daemon's share would be about {:.2} % natively",
        m["seconds"],
        drive.len(),
        share(m["daemon_ticks"]),
        m["daemon_ticks"],
        m["rss_start_kb"],
        m["rss_kb"],
        m["hwm_kb"],
        stat(&stats, "kernel_drops"),
        m["candump_dropcount_lines"],
        share(m["canplayer_ticks"]),
        share(m["candump_ticks"]),
        100.0 * m["guest_idle_ticks"] / m["guest_total_ticks"],
        g.worst_late_us as f64 / 1e3,
        g.missing,
        worst.0,
        worst.1 * 1e3,
        worst.2,
        worst_same.0,
        worst_same.1 * 1e3,
        worst_same.2,
        m["replay_seconds"],
        host_replay,
        share(m["daemon_ticks"]) / slowdown
    );
}

/// CPU time of the calling thread, s.
fn thread_cpu_s() -> f64 {
    let ts = nix::time::clock_gettime(nix::time::ClockId::CLOCK_THREAD_CPUTIME_ID)
        .expect("clock_gettime");
    ts.tv_sec() as f64 + ts.tv_nsec() as f64 * 1e-9
}

/// The host's figure beside the VM's (docs/performance.md): the daemon loop
/// (`run_daemon`, the same code as `inertiad run`) over the in-memory bus,
/// fed 8,000 frames/s for 20 s of tokio's paused clock, on one thread whose
/// CPU time is measured: the drive among other traffic (the bus filters the
/// other IDs out, as the kernel does), and the worst case, every frame on
/// the daemon's input IDs (the drive's frames, time-compressed). The figure
/// includes feeding the bus; the same feeding with no daemon is measured
/// too and reported beside it.
///
/// `cargo test --release --test vcan daemon_loop_cpu -- --ignored --nocapture`
#[test]
#[ignore = "benchmark; run with --ignored --nocapture"]
fn daemon_loop_cpu_at_full_bus_load_on_the_memory_bus() {
    use inertiad::frame::CanFrame;
    use inertiad::shell::daemon::bus::MemoryBus;
    use inertiad::shell::daemon::clock::TokioClock;
    use inertiad::shell::daemon::notify::RecordingNotifier;
    use inertiad::shell::daemon::{self, Options};

    const T0: u64 = 1_700_000_000_000_000_000;
    let to_frame = |f: &Frame| CanFrame::classic(f.id, false, &f.data).unwrap();
    let dir = tmp_dir("daemon-loop-cpu");
    // The realistic mix, as in the VM.
    let mixed_log = dir.join("mixed.log");
    write_full_load(&mixed_log, FULL_LOAD_S, FULL_LOAD_FPS, 0xB05);
    let mixed = parse_log(&fs::read_to_string(&mixed_log).unwrap());
    let mixed: Vec<(u64, CanFrame)> = mixed
        .iter()
        .map(|f| ((f.t_us - mixed[0].t_us) * 1000, to_frame(f)))
        .collect();
    // The worst case: the drive's frames in order, 8,000 a second.
    let n = (FULL_LOAD_S * FULL_LOAD_FPS) as usize;
    let drive_frames: Vec<CanFrame> = d_drive()
        .iter()
        .map(|(_, _, line)| to_frame(&parse_log(line)[0]))
        .collect();
    let inputs_only: Vec<(u64, CanFrame)> = (0..n)
        .map(|i| {
            (
                (i as f64 * 1e9 / FULL_LOAD_FPS) as u64,
                drive_frames[i % drive_frames.len()],
            )
        })
        .collect();

    let mut config = fs::read_to_string(vm_guest_config(&dir, &[])).unwrap();
    config = config
        .replace(
            "\"reference_vehicle.dbc\"",
            &format!("\"{}\"", root().join("dbc/reference_vehicle.dbc").display()),
        )
        .replace(
            "\"inertiad.dbc\"",
            &format!("\"{}\"", root().join("dbc/inertiad.dbc").display()),
        )
        .replace(
            "state_directory = \"state\"",
            &format!("state_directory = \"{}\"", dir.join("state").display()),
        );
    let config_path = dir.join("memory-bus.toml");
    fs::write(&config_path, config).unwrap();

    // (CPU s, frames read, frames sent) of one run; no daemon: feeding only.
    let run = |frames: &[(u64, CanFrame)], with_daemon: bool| -> (f64, u64, u64) {
        let _ = fs::remove_dir_all(dir.join("state"));
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .start_paused(true)
            .build()
            .unwrap();
        let cpu0 = thread_cpu_s();
        let (read, sent) = rt.block_on(async {
            let bus = MemoryBus::with_interfaces(&["vcan0"]);
            let clock = TokioClock::starting_at(T0);
            let (control, rx) = tokio::sync::mpsc::channel(8);
            let task = with_daemon.then(|| {
                let (loaded, gateway) = daemon::load(&config_path).unwrap();
                tokio::spawn(daemon::run_daemon(
                    loaded,
                    gateway,
                    bus.clone(),
                    clock,
                    RecordingNotifier::default(),
                    rx,
                    Options::new(config_path.clone()),
                ))
            });
            tokio::task::yield_now().await;
            for &(t, f) in frames {
                tokio::time::sleep_until(clock.instant_of(T0 + t)).await;
                bus.push("vcan0", T0 + t, f);
            }
            tokio::time::sleep(std::time::Duration::from_millis(200)).await;
            match task {
                Some(task) => {
                    control
                        .send(inertiad::shell::daemon::signals::Control::Shutdown)
                        .await
                        .unwrap();
                    let report = task.await.unwrap();
                    (report.counters.frames, report.health.tx_sent)
                }
                None => (0, 0),
            }
        });
        (thread_cpu_s() - cpu0, read, sent)
    };
    println!(
        "daemon loop over the memory bus, {FULL_LOAD_FPS} frames/s for {FULL_LOAD_S} s of paused time, one thread:"
    );
    for (name, frames) in [
        ("drive among other traffic", &mixed),
        ("every frame an input", &inputs_only),
    ] {
        // Best of three: the machine is shared.
        let best = |with_daemon: bool| {
            (0..3)
                .map(|_| run(frames, with_daemon))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .unwrap()
        };
        let (feed, _, _) = best(false);
        let (total, read, sent) = best(true);
        assert!(sent > 0 && read > 0);
        println!(
            "  {name}: {:.3} s CPU = {:.2} % of one core ({read} frames read, {sent} sent); \
             feeding the bus alone {:.3} s = {:.2} %; the daemon's share {:.2} % ({:.2} µs per frame read)",
            total,
            100.0 * total / FULL_LOAD_S,
            feed,
            100.0 * feed / FULL_LOAD_S,
            100.0 * (total - feed) / FULL_LOAD_S,
            (total - feed) * 1e6 / read as f64
        );
    }
}

/// `inertiad monitor --json vcan0` beside the daemon on vcan0: one line per
/// broadcast cycle carrying exactly the values of that cycle's frames as
/// captured by candump (decoded here with the codec), the rate the daemon
/// sends at, no alive-counter gaps; on the silent bus after the daemon
/// stops, heartbeat lines with the age growing; the link going down is
/// reported and survived.
#[test]
fn monitor_on_vcan_shows_what_the_daemon_broadcasts() {
    let dir = tmp_dir("monitor");
    let drive = dir.join("drive.log");
    write_drive(&drive, 0.0, 20.0, |_, _| false);
    let result = daemon_run("daemon-monitor", "daemon-monitor.sh", &dir)
        .input("drive.log", &drive)
        .run();
    assert_eq!(
        result.file("status").trim(),
        "0",
        "the daemon's exit status"
    );
    // The monitor sees them all, start-up broadcasts included.
    let sent = all_broadcasts(&parse_log(&result.file("capture.log")));
    assert!(sent.len() > 150, "{} broadcasts in 20 s", sent.len());
    let lines: Vec<serde_json::Value> = result
        .file("monitor.jsonl")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let frames = |v: &serde_json::Value, m: &str| v["messages"][m]["frames"].as_u64().unwrap_or(0);

    // Every broadcast k (1-based) is a line whose seven messages have k
    // frames each, with that broadcast's values.
    for (k, b) in sent.iter().enumerate() {
        let k = k as u64 + 1;
        let line = lines
            .iter()
            .find(|v| {
                [
                    "VIPE_Mass",
                    "VIPE_Cog",
                    "VIPE_Inertia",
                    "VIPE_Occupancy",
                    "VIPE_Uncertainty",
                    "VIPE_UncertaintyInertia",
                    "VIPE_SeatSigma",
                ]
                .iter()
                .all(|m| frames(v, m) == k)
            })
            .unwrap_or_else(|| panic!("no monitor line for broadcast {k} of {}", sent.len()));
        let value = |name: &str| line["values"][name].as_f64().unwrap();
        assert_eq!(value("VehicleMass"), b.mass, "broadcast {k}");
        assert_eq!(value("PayloadMass"), b.payload, "broadcast {k}");
        assert_eq!(
            [value("CogX"), value("CogY"), value("CogZ")],
            b.cog,
            "broadcast {k}"
        );
        assert_eq!(
            [value("InertiaXX"), value("InertiaYY"), value("InertiaZZ")],
            b.inertia,
            "broadcast {k}"
        );
        assert_eq!(value("AliveCounter"), f64::from(b.alive), "broadcast {k}");
        assert_eq!(line["state"], b.state.name(), "broadcast {k}");
        assert!(line["sigma"]["VehicleMass"].as_f64().unwrap() > 0.0);
    }
    // The line of the last broadcast (heartbeats with its counts follow).
    let last = lines
        .iter()
        .find(|v| frames(v, "VIPE_Mass") == sent.len() as u64)
        .unwrap();
    let mass = &last["messages"]["VIPE_Mass"];
    assert_eq!(mass["counter_gaps"], 0, "{mass}");
    // The daemon sends every 100 ms: 10 frames/s over the last 5 s.
    let rate = mass["rate_hz"].as_f64().unwrap();
    assert!((rate - 10.0).abs() < 0.5, "rate {rate}");
    // VALID on the drive; the last updates, after canplayer ended, are
    // DEGRADED (stale inputs), as the capture says too (checked above).
    assert!(lines.iter().any(|v| v["state"] == "VALID"));
    assert!(last["seats"]["MassDriver"].as_f64().unwrap() > 0.0);

    // After the daemon stopped: heartbeats, the age growing past 2 s.
    let ages: Vec<f64> = lines
        .iter()
        .filter(|v| frames(v, "VIPE_Mass") == sent.len() as u64)
        .map(|v| v["messages"]["VIPE_Mass"]["age_s"].as_f64().unwrap())
        .collect();
    assert!(
        ages.len() >= 4,
        "heartbeats after the last broadcast: {ages:?}"
    );
    assert!(ages.windows(2).all(|w| w[1] >= w[0]), "{ages:?}");
    assert!(*ages.last().unwrap() > 2.0, "{ages:?}");
    let err = result.file("monitor.err");
    assert!(
        err.contains("vcan0 is down"),
        "the link going down is reported: {err}"
    );
}

/// The FD inputs of `dbc/reference_vehicle_fd.dbc`: `SUSP_DisplacementFD`
/// (12 bytes, BRS), `IMU_AccelFD` (16 bytes, BRS), `VEH_StatusFD` and
/// `SEAT_BeltsFD` (8 bytes, no BRS), with the flags nibble each is sent with.
const FD_INPUTS: [(u32, usize, u8); 4] =
    [(0x220, 12, 1), (0x230, 16, 1), (0x310, 8, 0), (0x330, 8, 0)];
/// `CANFD_FDF` in a candump flags nibble.
const CANFD_FDF: u8 = 0x4;

/// `config/inertiad-fd.toml` for the guest, as [`vm_guest_config`] does for
/// the classic one.
fn guest_fd_config(dir: &Path) -> PathBuf {
    let mut text = fs::read_to_string(root().join("config/inertiad-fd.toml")).unwrap();
    for (from, to) in [
        (
            "\"../dbc/reference_vehicle_fd.dbc\"",
            "\"reference_vehicle_fd.dbc\"",
        ),
        ("\"../dbc/inertiad_fd.dbc\"", "\"inertiad_fd.dbc\""),
        (
            "input_interfaces = [\"can0\"]",
            "input_interfaces = [\"vcan0\"]",
        ),
        (
            "output_interface = \"can0\"",
            "output_interface = \"vcan0\"",
        ),
        ("\"/var/lib/inertiad\"", "\"state\""),
    ] {
        assert!(
            text.contains(from),
            "config/inertiad-fd.toml has no `{from}`"
        );
        text = text.replace(from, to);
    }
    let path = dir.join("inertiad.toml");
    fs::write(&path, text).unwrap();
    path
}

/// The first `seconds` of configuration D simulated with the FD
/// configuration (`dir/fd-full.log`), as candump lines, and the first
/// frame's stamp (µs).
fn fd_drive_lines(dir: &Path, seconds: u64) -> (String, u64) {
    let full = dir.join("fd-full.log");
    let sim = Command::new(env!("CARGO_BIN_EXE_inertiad"))
        .arg("simulate")
        .arg("--config")
        .arg(root().join("config/inertiad-fd.toml"))
        .arg("--scenario")
        .arg(root().join("tests/scenarios/d_three_adults_210kg.toml"))
        .arg("-o")
        .arg(&full)
        .output()
        .unwrap();
    assert!(
        sim.status.success(),
        "simulate: {}",
        String::from_utf8_lossy(&sim.stderr)
    );
    let text = fs::read_to_string(&full).unwrap();
    let all = parse_log(&text);
    let t0 = all[0].t_us;
    let cut = text
        .lines()
        .zip(&all)
        .filter(|(_, f)| f.t_us - t0 < seconds * 1_000_000)
        .map(|(l, _)| format!("{l}\n"))
        .collect();
    (cut, t0)
}

/// CAN FD end to end on real SocketCAN: canplayer plays scenario D's first
/// 20 s as FD frames (simulated through `config/inertiad-fd.toml`, with a
/// lead-in `VEH_StatusFD` frame 5 ms ahead as [`with_lead_in`] explains)
/// onto vcan0 at MTU 72, the daemon reads them and broadcasts `VIPE_*` as
/// FD frames, candump captures both. Checked: the MTU; every FD input
/// frame on the bus with its length and flags as the log has them (the
/// kernel and can-utils keep BRS, and add FDF); every broadcast frame
/// a 16-byte FD frame with BRS (`dbc/inertiad_fd.dbc`), on the 100 ms grid;
/// candump's lines read by inertiad's log reader with their flags; the
/// estimates those of `inertiad replay` of the captured frames within
/// [`SAME_STAMPS`] and of the log within [`TOLERANCE`], VALID from replay's
/// convergence; every frame read and decoded (the daemon's statistics).
#[test]
fn daemon_on_vcan_reads_fd_inputs_and_broadcasts_fd_frames() {
    let dir = tmp_dir("daemon-fd");
    let (cut, t0) = fd_drive_lines(&dir, 20);
    // The lead-in: a copy of the first VEH_StatusFD frame 5 ms ahead.
    let status = cut.lines().find(|l| l.contains(" 310##")).unwrap();
    let t = t0 - 5_000;
    let drive_text = format!(
        "({}.{:06}) can0 {}\n{cut}",
        t / 1_000_000,
        t % 1_000_000,
        status.split_whitespace().nth(2).unwrap()
    );
    let drive = dir.join("drive-fd.log");
    fs::write(&drive, &drive_text).unwrap();
    let sent = parse_log(&drive_text);
    for f in &sent {
        let (_, len, flags) = FD_INPUTS.iter().find(|i| i.0 == f.id).unwrap();
        assert_eq!(
            (f.data.len(), f.fd),
            (*len, Some(*flags)),
            "simulated {f:?}"
        );
    }

    // For the classic-only run: the drive's first ten VEH_StatusFD frames
    // (8 bytes, E2E Profile 5 in their first three) as classic frames, for
    // cansend.
    let classic_status: String = parse_log(&cut)
        .iter()
        .filter(|f| f.id == 0x310)
        .take(10)
        .map(|f| {
            let hex: String = f.data.iter().map(|b| format!("{b:02X}")).collect();
            format!("310#{hex}\n")
        })
        .collect();
    let classic_status_path = dir.join("status-classic.txt");
    fs::write(&classic_status_path, classic_status).unwrap();

    let result = VcanRun::new("daemon-fd", "daemon-fd.sh")
        .bin("inertiad", Path::new(env!("CARGO_BIN_EXE_inertiad")))
        .input("inertiad.toml", &guest_fd_config(&dir))
        .input("status-classic.txt", &classic_status_path)
        .input(
            "reference_vehicle_fd.dbc",
            &root().join("dbc/reference_vehicle_fd.dbc"),
        )
        .input("inertiad_fd.dbc", &root().join("dbc/inertiad_fd.dbc"))
        .input("drive-fd.log", &drive)
        .arg("--script-timeout")
        .arg("90")
        .run();

    let link = result.file("link.txt");
    assert!(
        link.contains(" mtu 72 ") && link.contains("sysfs mtu 72\n"),
        "vcan0 is not at MTU 72 (CANFD_MTU): {link}"
    );
    let log = result.file("daemon.log");
    assert_eq!(
        result.file("status").trim(),
        "0",
        "exit status; log:\n{log}"
    );
    let cap = parse_log(&result.file("capture.log"));
    let got: Vec<&Frame> = cap
        .iter()
        .filter(|f| !f.extended && FD_INPUTS.iter().any(|i| i.0 == f.id))
        .collect();
    assert_eq!(got.len(), sent.len(), "canplayer's frames on the bus");
    // The kernel (since Linux 5.14) marks every FD frame it delivers with
    // CANFD_FDF (0x4) and candump prints the flags as they come: `##5` for
    // BRS, `##4` without; inertiad's reader takes FDF as what `##` says.
    for (g, s) in got.iter().zip(&sent) {
        let fdf = s.fd.map(|flags| flags | CANFD_FDF);
        assert_eq!(
            (g.id, g.fd, &g.data),
            (s.id, fdf, &s.data),
            "captured frame"
        );
    }
    let vipe: Vec<&Frame> = cap
        .iter()
        .filter(|f| !f.extended && VIPE_IDS.contains(&f.id))
        .collect();
    assert!(!vipe.is_empty(), "no broadcasts");
    for f in &vipe {
        assert_eq!(
            (f.fd, f.data.len()),
            (Some(CANFD_FDF | 1), 16),
            "a VIPE frame that is not a 16-byte FD frame with BRS: {f:?}"
        );
    }
    // inertiad's log reader on candump's own lines (`##5`, `##4`): every
    // line a record, each FD frame with BRS as sent (FDF taken as `##`).
    let raw = result.file("capture.log");
    let mut reader = inertiad::candump::LogReader::new(raw.as_bytes());
    let (mut brs, mut plain) = (0usize, 0usize);
    for rec in reader.by_ref() {
        let frame = rec.expect("inertiad reads candump's line").frame;
        match frame.kind {
            FrameKind::Fd {
                brs: true,
                esi: false,
            } => brs += 1,
            FrameKind::Fd {
                brs: false,
                esi: false,
            } => plain += 1,
            _ => {}
        }
    }
    assert_eq!(reader.stats().errors, 0);
    // VEH_StatusFD and SEAT_BeltsFD go without bit rate switch.
    let status_frames = got
        .iter()
        .filter(|f| f.id == 0x310 || f.id == 0x330)
        .count();
    assert_eq!(
        (brs, plain),
        (got.len() - status_frames + vipe.len(), status_frames),
        "FD frames with and without BRS in candump's capture, as inertiad reads it"
    );
    // The FD output DBC has inertiad.dbc's signals (after a longer header).
    let bs = broadcasts(&cap);
    let epoch = got[0].t_us;
    let due = (got.last().unwrap().t_us - epoch) / PERIOD_US;
    let g = check_grid(&bs, epoch);
    assert_eq!(
        g.ks[0], 1,
        "the first update is one period after the first frame"
    );
    assert!(
        *g.ks.last().unwrap() >= due,
        "broadcasts stopped at update {}, the drive lasts {due}",
        g.ks.last().unwrap()
    );
    let reference = by_update(
        &replay_with("config/inertiad-fd.toml", &drive),
        secs(sent[0].t_us),
    );
    let (compared, worst) = compare_with_replay("FD", &bs, epoch, &reference, 1, TOLERANCE);
    assert!(
        compared as u64 + g.missing >= due - 1,
        "only {compared} of {due} updates compared"
    );
    let same = replay_captured_with("config/inertiad-fd.toml", &dir, "captured.log", &got);
    let (_, worst_same) =
        compare_with_replay("FD (same stamps)", &bs, epoch, &same, 1, SAME_STAMPS);
    let valid_from = assert_valid_from_replays_convergence(&reference, &bs, epoch, due);
    let stats = statistics(&log);
    assert_eq!(stat(&stats, "frames"), sent.len() as u64, "frames read");
    // Each message's first two frames wait for its E2E state machine to
    // leave INIT (docs/e2e.md); the lead-in's copy of the first status frame
    // ([`with_lead_in`]) makes the original a repetition; the rest are
    // decoded.
    assert_eq!(stat(&stats, "e2e_repeated"), 1, "the lead-in's repetition");
    assert_eq!(
        stat(&stats, "decoded") + stat(&stats, "e2e_not_valid") + 1,
        sent.len() as u64,
        "frames decoded"
    );
    assert_eq!(stat(&stats, "e2e_crc"), 0, "E2E CRC errors");
    for key in [
        "unknown_id",
        "wrong_length",
        "decode_errors",
        "kernel_drops",
        "tx_dropped",
    ] {
        assert_eq!(stat(&stats, key), 0, "{key}");
    }
    assert_eq!(
        stat(&stats, "tx_sent"),
        // The start-up broadcasts before the first frame are sent too.
        PER_UPDATE as u64 * all_broadcasts(&cap).len() as u64,
        "frames sent = captured"
    );
    // On a classic-only interface (MTU 16) the kernel refuses every FD
    // frame (EINVAL): each broadcast frame dropped and counted, logged once
    // (at most one line per 10 s; this run lasts about 2 s), the daemon
    // running on and stopping cleanly.
    assert_eq!(result.file("mtu2").trim(), "16");
    let log2 = result.file("daemon2.log");
    assert_eq!(
        result.file("status2").trim(),
        "0",
        "exit status; log:\n{log2}"
    );
    let stats2 = statistics(&log2);
    // The first two wait for the E2E state machine to leave INIT.
    assert_eq!(
        stat(&stats2, "decoded"),
        8,
        "classic VEH_StatusFD frames decoded"
    );
    assert_eq!(stat(&stats2, "tx_sent"), 0, "FD frames sent on MTU 16");
    let dropped = stat(&stats2, "tx_dropped");
    // Every update's seven frames, from the first status frame until the
    // stop: at least the 10 updates the frames 100 ms apart span (the
    // broadcasts go on timer-driven after them).
    assert!(
        dropped >= 70 && dropped.is_multiple_of(7),
        "tx_dropped {dropped}"
    );
    let warnings = log2.matches("cannot send; frame dropped").count() as u64;
    assert_eq!(warnings, 1, "one warning for the {dropped} refused frames");
    assert!(log2.contains("Invalid argument"), "EINVAL: {log2}");
    println!("on MTU 16: {dropped} FD frames refused, {warnings} warnings logged");
    println!(
        "FD: {} input frames ({:.1} ms off the log's schedule), {} updates x 7 FD frames \
         ({} superseded), late median {:.1} ms, worst {:.1} ms; {compared} compared with \
         replay, worst |d| {:.2} kg, {:.1} mm, {:.1} kg·m² (captured stamps {:.2} kg, \
         {:.1} mm, {:.1} kg·m²); VALID from {:.1} s",
        got.len(),
        off_schedule_ms(&got, &sent),
        bs.len(),
        g.missing,
        g.median_late_us as f64 / 1e3,
        g.worst_late_us as f64 / 1e3,
        worst.0,
        worst.1 * 1e3,
        worst.2,
        worst_same.0,
        worst_same.1 * 1e3,
        worst_same.2,
        valid_from as f64 * 0.1,
    );
}

// ---------------------------------------------------------------------------
// SecOC on vcan (docs/e2e.md, "SecOC on the inputs"): the seat-belt input
// secured in Toyota's layout, the key a systemd credential.

/// The SecOC test's key (never a real one).
const SECOC_KEY: [u8; 16] = *b"vcan-secoc-key-1";

/// The guest configuration with the seat-belt message secured in Toyota's
/// layout (its 8-byte frame: 4 authentic bytes, 4 of freshness and
/// authenticator) and Toyota's synchronisation message on 0x0F, the DBCs
/// beside it so that the host's replay reads it too.
fn secured_guest_config(dir: &Path) -> PathBuf {
    let path = vm_guest_config(dir, &[]);
    let text = fs::read_to_string(&path).unwrap()
        + "\n[can.seat_belts.secoc]\nlayout = \"toyota\"\n\n[can.secoc_sync]\n";
    fs::write(&path, text).unwrap();
    for dbc in ["reference_vehicle.dbc", "inertiad.dbc"] {
        fs::copy(root().join("dbc").join(dbc), dir.join(dbc)).unwrap();
    }
    path
}

/// A candump log with its `SEAT_Belts` frames secured in trip `trip` from
/// reset counter `reset`, as the body controller sends them after a start
/// in step with the daemon (or after a synchronisation message): the
/// `k`-th frame has Toyota's reset counter `reset + k / 256` and message
/// counter `k mod 256` (docs/e2e.md). Each frame is decoded with
/// the reference DBC, encoded again with the secured configuration (its
/// E2E CRC then covers the 4 authentic bytes) and given its trailer by the
/// codec's `SecOc::protect`, whose PDUs tests/e2e_cantools.rs checks
/// against cantools' `apply_authenticator`. Returns the log and its number
/// of belt frames.
fn secure_belts(text: &str, config: &Path, trip: u16, reset: u32) -> (String, u64) {
    use inertiad::config::Config;
    use inertiad::frame::CanFrame;
    use inertiad::gateway::mapping::InputMap;
    use inertiad_can::e2e::secoc::{SecOc, SecOcConfig, ToyotaFreshness};
    let secured = Config::from_toml_str(&fs::read_to_string(config).unwrap(), "secured").unwrap();
    let mut plain = InputMap::new(&Config::reference(), input_db()).unwrap();
    let mut map = InputMap::new(&secured, input_db()).unwrap();
    let secoc = SecOc::new(SecOcConfig::toyota(BELTS_ID as u16), &SECOC_KEY).unwrap();
    let mut k = 0u64;
    let out = text
        .lines()
        .map(|line| {
            let f = &parse_log(line)[0];
            if f.id != BELTS_ID {
                return format!("{line}\n");
            }
            let frame = CanFrame::classic(f.id, false, &f.data).unwrap();
            // The drive's E2E counter (Profile 2: the low nibble of byte 1),
            // which the map's decoding leaves to the E2E check.
            let reading = inertiad::estimator::input::SensorReading {
                alive_counter: Some(u64::from(f.data[1] & 0x0F)),
                ..plain.decode(&frame).unwrap()
            };
            let (frame, _) = map.encode(&reading).unwrap().unwrap();
            let mut data = frame.data().to_vec();
            let payload = data[..4].to_vec();
            let fv = ToyotaFreshness {
                trip,
                reset: reset + (k / 256) as u32,
                message: (k % 256) as u8,
            };
            secoc.protect(&payload, fv.value(), &mut data).unwrap();
            k += 1;
            let hex: String = data.iter().map(|b| format!("{b:02X}")).collect();
            let (stamp_iface, _) = line.rsplit_once(' ').unwrap();
            format!("{stamp_iface} {BELTS_ID:03X}#{hex}\n")
        })
        .collect();
    (out, k)
}

/// `[from_s, to_s)` of the bundled drive after its lead-in frame, its belt
/// frames secured in trip `trip` ([`secure_belts`]), written to `path`:
/// its frames and number of belt frames.
fn write_secured_drive(
    path: &Path,
    config: &Path,
    from_s: f64,
    to_s: f64,
    trip: u16,
) -> (Vec<Frame>, u64) {
    let (text, belts) = secure_belts(&drive_text(from_s, to_s, |_, _| false), config, trip, 0);
    fs::write(path, &text).unwrap();
    (parse_log(&text), belts)
}

/// As [`write_secured_drive`] in trip `trip`, then, at `sync_s`, Toyota's
/// synchronisation message with reset counter 1 (the codec's
/// `ToyotaSync`, checked against opendbc's `build_sync_mac` in
/// tests/e2e_cantools.rs) and the drive on to `to_s` with its belt frames
/// from reset counter 1 and message counter 0, as the sender goes on after
/// a reset: its frames, and the belt frames before and after the message.
fn write_secured_drive_with_sync(
    path: &Path,
    config: &Path,
    (from_s, sync_s, to_s): (f64, f64, f64),
    trip: u16,
) -> (Vec<Frame>, u64, u64) {
    use inertiad_can::e2e::secoc::{SyncCounters, ToyotaSync};
    let (before, belts_before) =
        secure_belts(&drive_text(from_s, sync_s, |_, _| false), config, trip, 0);
    let after: String = d_drive()
        .iter()
        .filter(|(t, _, _)| (sync_s..to_s).contains(t))
        .map(|(_, _, line)| line.as_str())
        .collect();
    let (after, belts_after) = secure_belts(&after, config, trip, 1);
    let first_after = parse_log(after.lines().next().unwrap())[0].t_us;
    let frame = ToyotaSync::new(0x0F, &SECOC_KEY)
        .frame(SyncCounters { trip, reset: 1 })
        .unwrap();
    let hex: String = frame.iter().map(|b| format!("{b:02X}")).collect();
    let t = first_after - 1_000;
    let sync = format!("({}.{:06}) can0 00F#{hex}\n", t / 1_000_000, t % 1_000_000);
    let text = before + &sync + &after;
    fs::write(path, &text).unwrap();
    (parse_log(&text), belts_before, belts_after)
}

/// A gzip file the script wrote to `$VCAN_OUT` (busybox gzip in the guest,
/// the host's gzip here).
fn gunzip(result: &VcanResult, name: &str) -> String {
    let path = result.dir.join("files").join(name);
    let out = Command::new("gzip")
        .arg("-dc")
        .arg(&path)
        .output()
        .unwrap_or_else(|e| panic!("gzip -dc {}: {e}", path.display()));
    assert!(out.status.success(), "gzip -dc {}", path.display());
    String::from_utf8(out.stdout).unwrap()
}

/// How many of its sigmas a broadcast is from an estimate, at worst over
/// the mass, the payload, the COG and the inertia (each deviation less half
/// the DBC's resolution, 0.05 kg, 0.5 mm, 0.5 kg·m², which the broadcast
/// rounds to).
fn sigmas_off(b: &Broadcast, e: &Estimate) -> f64 {
    let s = &e.sigma;
    let pairs = [
        (b.mass, e.vehicle_mass_kg, s.vehicle_mass, 0.025),
        (b.payload, e.payload_mass_kg, s.payload_mass, 0.025),
        (b.cog[0], e.cog_x_m, s.cog_x, 0.000_25),
        (b.cog[1], e.cog_y_m, s.cog_y, 0.000_25),
        (b.cog[2], e.cog_z_m, s.cog_z, 0.000_25),
        (b.inertia[0], e.inertia_xx_kgm2, s.inertia_xx, 0.25),
        (b.inertia[1], e.inertia_yy_kgm2, s.inertia_yy, 0.25),
        (b.inertia[2], e.inertia_zz_kgm2, s.inertia_zz, 0.25),
    ];
    pairs
        .iter()
        .map(|&(live, reference, sigma, half)| (((live - reference).abs() - half).max(0.0)) / sigma)
        .fold(0.0, f64::max)
}

/// The trip counter of a `secoc-trip.json`.
fn trip_counter(text: &str) -> u64 {
    let v: serde_json::Value = serde_json::from_str(text).unwrap();
    v["trip_counter"]
        .as_u64()
        .unwrap_or_else(|| panic!("{text}"))
}

/// SecOC on a live bus, in one boot: the seat-belt input secured in
/// Toyota's layout, the key the systemd credential `inertiad-secoc-key`
/// (`$CREDENTIALS_DIRECTORY`), the daemon reading and sending on vcan0.
///
/// - **Run 1** (a fresh state directory: trip 1): 75 s of drive D, its belt
///   frames secured in trip 1, while cangen floods the belts' ID with
///   random 8-byte frames for 60 s (200 a second, 25 times the belts' own
///   rate). Not one forged frame accepted: `secoc_verified` is the drive's
///   belt frames, `secoc_failed` every other frame on the ID. The
///   broadcasts are DEGRADED while the flood lasts (docs/e2e.md: more than
///   2 of the last 8 secured frames failed), their values within 3 sigma
///   of `inertiad replay` of the clean drive at every update it calls
///   VALID, and as replay of the captured frames (the flood included, with
///   the key) state by state; VALID again within 8 s of the flood's end.
///   Then candump's recording of the drive's first 6 s played again: its
///   belt frames' freshness is old, each one fails.
/// - **Run 2**: the daemon restarted on the same state directory, so trip
///   2; the drive goes on (75–93 s) with the sender's belt frames in trip 2,
///   as after a new start: every one verifies (a daemon that had not kept
///   its trip counter would be in trip 1 and refuse them all). At 93 s
///   Toyota's synchronisation message (`[can.secoc_sync]`, 0x0F) says reset
///   counter 1 and the sender goes on from message counter 0 there
///   (93–99 s): its frames verify too (without the message they would all
///   be refused, crates/gateway/tests/secoc.rs), so the message passed the
///   kernel filters and was verified. The estimate VALID at the end and as
///   replay's of the drive from 6 s on; then the run 1 recording again,
///   every belt frame of it refused in the new trip.
#[test]
fn daemon_on_vcan_with_secoc_accepts_no_forged_or_replayed_frame() {
    let dir = tmp_dir("daemon-secoc");
    let config = secured_guest_config(&dir);
    let key = dir.join("secoc-key");
    let key_hex: String = SECOC_KEY.iter().map(|b| format!("{b:02x}")).collect();
    fs::write(&key, key_hex + "\n").unwrap();
    let drive1 = dir.join("drive-1.log");
    let (sent1, belts1) = write_secured_drive(&drive1, &config, 0.0, 75.0, 1);
    let drive2 = dir.join("drive-2.log");
    let (sent2, belts2, belts2_synced) =
        write_secured_drive_with_sync(&drive2, &config, (75.0, 93.0, 99.0), 2);
    // The input frames of run 2's drive (the sync message is not one).
    let sent2_inputs: Vec<Frame> = sent2
        .iter()
        .filter(|f| INPUT_IDS.contains(&f.id))
        .cloned()
        .collect();
    let result = VcanRun::new("daemon-secoc", "daemon-secoc.sh")
        .bin("inertiad", Path::new(env!("CARGO_BIN_EXE_inertiad")))
        .input("inertiad.toml", &config)
        .input("reference_vehicle.dbc", &dir.join("reference_vehicle.dbc"))
        .input("inertiad.dbc", &dir.join("inertiad.dbc"))
        .input("secoc-key", &key)
        .input("drive-1.log", &drive1)
        .input("drive-2.log", &drive2)
        .arg("--script-timeout")
        .arg("200")
        .run();
    let key_arg = key.to_str().unwrap();
    let replay_trip = |trip: &str, log: &Path| {
        replay_args(
            &config,
            &["--secoc-key", key_arg, "--secoc-trip", trip],
            log,
        )
    };

    // ---- Run 1: the flood, then the recording of the drive's start.
    let log1 = result.file("daemon1.log");
    assert_eq!(
        result.file("status1").trim(),
        "0",
        "run 1 exit; log:\n{log1}"
    );
    assert_eq!(
        trip_counter(&result.file("trip1.json")),
        1,
        "the first start's trip"
    );
    let drops = result.file("drops1");
    assert!(drops.trim().is_empty(), "candump dropped frames:\n{drops}");
    assert!(
        !log1.contains(
            &SECOC_KEY
                .iter()
                .map(|b| format!("{b:02x}"))
                .collect::<String>()
        )
    );
    let cap1 = parse_log(&gunzip(&result, "capture1.log.gz"));
    let ev1 = events(&cap1);
    let (flood, clean, replayed) = (
        event(&ev1, "FLOOD"),
        event(&ev1, "CLEAN"),
        event(&ev1, "REPLAY"),
    );
    let inputs1 = input_frames(&cap1);
    let (live1, again1): (Vec<&Frame>, Vec<&Frame>) =
        inputs1.iter().partition(|f| f.t_us < replayed);
    let drive_frames = drive_frames_in(&live1, &sent1);
    let recorded: Vec<&Frame> = live1.iter().copied().filter(|f| f.t_us < flood).collect();
    assert_eq!(again1.len(), recorded.len(), "the recording played again");
    let recorded_belts = recorded.iter().filter(|f| f.id == BELTS_ID).count() as u64;
    let on_belts_id = live1.iter().filter(|f| f.id == BELTS_ID).count() as u64;
    let forged = on_belts_id - belts1;
    let stats1 = statistics(&log1);
    assert_eq!(stat(&stats1, "frames"), inputs1.len() as u64, "frames read");
    assert_eq!(
        stat(&stats1, "secoc_verified"),
        belts1,
        "verified: the drive's {belts1} belt frames, not one of the {forged} forged or the \
         {recorded_belts} replayed"
    );
    assert_eq!(
        stat(&stats1, "secoc_failed"),
        forged + recorded_belts,
        "failed: every forged and replayed frame"
    );
    assert!(forged >= 3_000, "only {forged} forged frames in 60 s");
    for key in ["unknown_id", "wrong_length", "kernel_drops", "tx_dropped"] {
        assert_eq!(stat(&stats1, key), 0, "{key}");
    }
    let epoch = inputs1[0].t_us;
    let bs1 = broadcasts(&cap1);
    let g1 = check_grid(&bs1, epoch);
    let clean_ref = by_update(&replay_trip("1", &drive1), secs(sent1[0].t_us));
    // Before the flood: replay's estimates of the clean drive.
    let (before, worst_before) = compare_with_replay(
        "before the flood",
        &between(&bs1, 0, flood),
        epoch,
        &clean_ref,
        1,
        TOLERANCE,
    );
    // The whole run, flood and replayed recording included: what replay
    // with the key makes of the same frames with the same stamps.
    let captured = write_captured(&dir, "captured1.log", &inputs1);
    let same = by_update(&replay_trip("1", &captured), secs(inputs1[0].t_us));
    let (compared_same, worst_same) =
        compare_with_replay("run 1 (same stamps)", &bs1, epoch, &same, 1, SAME_STAMPS);
    // During the flood: DEGRADED (SecOC failing, as replay says), and the
    // values within 3 sigma of the clean drive's.
    let during = between(&bs1, flood + 1_000_000, clean);
    assert!(
        during.len() >= 550,
        "{} broadcasts in the flood",
        during.len()
    );
    for b in &during {
        assert_eq!(
            b.state,
            EstimateState::Degraded,
            "in the flood at {} µs",
            b.t_us
        );
        let k = grid(b, epoch).0;
        if let Some(r) = same.get(&k).filter(|r| r.state == EstimateState::Degraded) {
            assert_eq!(
                r.reason,
                Some(inertiad::estimator::estimate::StateReason::SecOcFailed),
                "replay's reason at update {k}"
            );
        }
    }
    let mut worst_sigmas = 0.0f64;
    let mut in_sigma = 0;
    for b in between(&bs1, flood, replayed) {
        let k = grid(&b, epoch).0;
        let Some(r) = clean_ref
            .get(&k)
            .filter(|r| r.state == EstimateState::Valid)
        else {
            continue;
        };
        let n = sigmas_off(&b, r);
        assert!(
            n <= 3.0,
            "update {k} ({:.1} s) is {n:.2} sigma from the clean drive's: {b:?} vs {r:?}",
            k as f64 * 0.1
        );
        worst_sigmas = worst_sigmas.max(n);
        in_sigma += 1;
    }
    assert!(
        in_sigma >= 600,
        "only {in_sigma} updates compared in the flood"
    );
    let valid_again = bs1
        .iter()
        .find(|b| b.t_us > clean && b.state == EstimateState::Valid)
        .unwrap_or_else(|| panic!("never VALID again after the flood"));
    let recovery = secs(valid_again.t_us - clean);
    assert!(
        recovery <= 8.0,
        "VALID again {recovery:.2} s after the flood"
    );
    assert!(
        valid_again.t_us < replayed,
        "VALID again before the drive's end"
    );
    println!(
        "secoc run 1: {} input frames, the drive's up to {:.1} ms off its schedule; {forged} forged \
         belt frames in {:.1} s, 0 accepted; {belts1} genuine verified; {recorded_belts} replayed \
         (of {} recorded frames) refused; {} updates ({} superseded, worst {:.1} ms late); before \
         the flood {before} as replay, worst |d| {:.2} kg, {:.1} mm, {:.1} kg·m²; the whole run \
         as replay of the captured frames ({compared_same} updates) worst |d| {:.2} kg, {:.1} mm, \
         {:.1} kg·m²; in the flood {in_sigma} updates within {worst_sigmas:.2} sigma of the clean \
         drive's; VALID again {recovery:.2} s after it",
        inputs1.len(),
        off_schedule_ms(&drive_frames, &sent1),
        secs(clean - flood),
        recorded.len(),
        bs1.len(),
        g1.missing,
        g1.worst_late_us as f64 / 1e3,
        worst_before.0,
        worst_before.1 * 1e3,
        worst_before.2,
        worst_same.0,
        worst_same.1 * 1e3,
        worst_same.2,
    );

    // ---- Run 2: restarted, trip 2; the recording again at the end.
    let log2 = result.file("daemon2.log");
    assert_eq!(
        result.file("status2").trim(),
        "0",
        "run 2 exit; log:\n{log2}"
    );
    assert_eq!(
        trip_counter(&result.file("trip2.json")),
        2,
        "kept and counted on"
    );
    let cap2 = parse_log(&gunzip(&result, "capture2.log.gz"));
    let replayed2 = event(&events(&cap2), "REPLAY");
    let inputs2 = input_frames(&cap2);
    let (live2, again2): (Vec<&Frame>, Vec<&Frame>) =
        inputs2.iter().partition(|f| f.t_us < replayed2);
    drive_frames_in(&live2, &sent2_inputs);
    assert_eq!(live2.len(), sent2_inputs.len(), "run 2's drive on the bus");
    assert_eq!(
        cap2.iter().filter(|f| f.id == 0x0F && !f.extended).count(),
        1,
        "the synchronisation message on the bus"
    );
    assert_eq!(again2.len(), recorded.len(), "the recording again");
    let stats2 = statistics(&log2);
    assert_eq!(
        stat(&stats2, "secoc_verified"),
        belts2 + belts2_synced,
        "the restarted daemon verifies the next trip's {belts2} belt frames, and after the \
         synchronisation message the {belts2_synced} of the sender's new reset counter"
    );
    assert_eq!(
        (
            stat(&stats2, "secoc_sync"),
            stat(&stats2, "secoc_sync_refused")
        ),
        (1, 0),
        "the synchronisation message verified (through the kernel filters)"
    );
    assert_eq!(
        stat(&stats2, "secoc_failed"),
        recorded_belts,
        "and refuses the recording's {recorded_belts}"
    );
    let epoch2 = inputs2[0].t_us;
    let bs2 = broadcasts(&cap2);
    check_grid(&bs2, epoch2);
    let drive2_bs = between(&bs2, 0, replayed2);
    let ref2 = by_update(&replay_trip("2", &drive2), secs(sent2[0].t_us));
    let (compared2, worst2) =
        compare_with_replay("run 2", &drive2_bs, epoch2, &ref2, 60, TOLERANCE);
    assert!(
        compared2 >= 100,
        "only {compared2} updates of run 2 compared"
    );
    assert_eq!(
        drive2_bs.last().unwrap().state,
        EstimateState::Valid,
        "VALID at the end of run 2's drive"
    );
    println!(
        "secoc run 2 (trip 2): {belts2} belt frames verified, after the synchronisation message \
         (reset 1) {belts2_synced} more; the {recorded_belts} of the recording refused; {compared2} updates from 6 s as replay, worst |d| {:.2} kg, {:.1} mm, \
         {:.1} kg·m²",
        worst2.0,
        worst2.1 * 1e3,
        worst2.2
    );
}

/// SecOC on the broadcasts from the daemon (`[can.output_secoc]` in the FD
/// configuration, the key a systemd credential): canplayer plays 5 s of
/// scenario D's FD frames twice, the daemon restarted between the runs on
/// the same state directory. Checked: `secoc-trip.json` says 1, then 2;
/// every `VIPE_*` frame candump captured is a 16-byte FD frame whose
/// bytes 12-15 Python's `cryptography` AES-CMAC verifies with the
/// documented layout (docs/e2e.md) in that run's trip, the k-th update of
/// a run carrying freshness trip·2^32 + k; 0 mismatches in either run,
/// and none of run 1's frames verifies in trip 2 (a restart never repeats
/// a freshness value).
#[test]
fn daemon_on_vcan_signs_its_fd_broadcasts_with_the_persisted_trip() {
    const KEY_HEX: &str = "2b7e151628aed2a6abf7158809cf4f3c";
    let dir = tmp_dir("daemon-fd-secoc");
    let (cut, _) = fd_drive_lines(&dir, 5);
    let drive = dir.join("drive-fd.log");
    fs::write(&drive, &cut).unwrap();
    let config = guest_fd_config(&dir);
    let mut text = fs::read_to_string(&config).unwrap();
    text.push_str("\n[can.output_secoc]\n");
    fs::write(&config, text).unwrap();
    let key = dir.join("secoc-key");
    fs::write(&key, KEY_HEX).unwrap();

    let result = VcanRun::new("daemon-fd-secoc", "daemon-fd-secoc.sh")
        .bin("inertiad", Path::new(env!("CARGO_BIN_EXE_inertiad")))
        .input("inertiad.toml", &config)
        .input("secoc-key", &key)
        .input(
            "reference_vehicle_fd.dbc",
            &root().join("dbc/reference_vehicle_fd.dbc"),
        )
        .input("inertiad_fd.dbc", &root().join("dbc/inertiad_fd.dbc"))
        .input("drive-fd.log", &drive)
        .arg("--script-timeout")
        .arg("90")
        .run();

    let script = r#"
import sys
from cryptography.hazmat.primitives.cmac import CMAC
from cryptography.hazmat.primitives.ciphers import algorithms
key = bytes.fromhex(sys.argv[1])
for run, trip in [(1, 1), (2, 2), (1, 2)]:
    frames = mismatches = 0
    for k, line in enumerate(open(sys.argv[1 + run])):
        ident, data = line.split()
        ident, data = int(ident, 16), bytes.fromhex(data)
        fv = (trip << 32) | (k // 7)
        c = CMAC(algorithms.AES(key))
        c.update(ident.to_bytes(2, 'big') + data[:12] + fv.to_bytes(6, 'big'))
        frames += 1
        if len(data) != 16 or data[12] != fv & 0xFF or data[13:16] != c.finalize()[:3]:
            mismatches += 1
    print(frames, mismatches)
"#;
    let mut lists = Vec::new();
    for run in 1..=2 {
        let log = result.file(&format!("daemon{run}.log"));
        assert_eq!(
            result.file(&format!("status{run}")).trim(),
            "0",
            "run {run}: exit status; log:\n{log}"
        );
        let trip: serde_json::Value =
            serde_json::from_str(&result.file(&format!("trip{run}.json"))).unwrap();
        assert_eq!(trip["trip_counter"], run, "run {run}: {trip}");
        let cap = parse_log(&result.file(&format!("capture{run}.log")));
        let vipe: String = cap
            .iter()
            .filter(|f| !f.extended && VIPE_IDS.contains(&f.id))
            .map(|f| {
                let hex: String = f.data.iter().map(|b| format!("{b:02X}")).collect();
                format!("{:X} {hex}\n", f.id)
            })
            .collect();
        // Whole updates from the first one on (the capture starts first).
        let first = cap.iter().find(|f| VIPE_IDS.contains(&f.id)).unwrap();
        assert_eq!(
            first.id, VIPE_IDS[0],
            "run {run}: the first broadcast frame"
        );
        let path = dir.join(format!("vipe{run}.txt"));
        fs::write(&path, vipe).unwrap();
        lists.push(path);
    }
    let said = inertiad_testkit::python_script(
        script,
        &[
            KEY_HEX,
            lists[0].to_str().unwrap(),
            lists[1].to_str().unwrap(),
        ],
        "cryptography",
    );
    let counts: Vec<(u64, u64)> = said
        .lines()
        .map(|l| {
            let (a, b) = l.split_once(' ').unwrap();
            (a.parse().unwrap(), b.parse().unwrap())
        })
        .collect();
    println!(
        "SecOC broadcasts (frames, mismatches): trip 1 {:?}, trip 2 {:?}, run 1 in trip 2 {:?}",
        counts[0], counts[1], counts[2]
    );
    // 5 s at 10 Hz, 7 frames an update: about 350 a run.
    for (run, &(frames, mismatches)) in counts[..2].iter().enumerate() {
        assert!(
            frames >= 300 && frames % 7 == 0,
            "run {}: {frames} frames",
            run + 1
        );
        assert_eq!(mismatches, 0, "run {}", run + 1);
    }
    assert_eq!(counts[2].1, counts[2].0, "run 1's frames verify in trip 2");
}
