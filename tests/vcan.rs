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

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The ID of the marker frames that `vcan_capture_start`/`_stop` in
/// `tests/vm/guest-lib.sh` put around every capture (extended, data "SYNC"
/// and "END").
const MARKER_ID: u32 = 0x1FFF_FFFF;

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
            script: repo().join("tests/vm/scripts").join(script),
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

    #[allow(dead_code)] // for later tests: --iface vcan1, --script-timeout 120, ...
    fn arg(mut self, arg: &str) -> Self {
        self.extra_args.push(arg.to_string());
        self
    }

    /// Runs the harness; panics with its reason, the script's log and where
    /// the VM's console log is when anything fails.
    fn run(self) -> VcanResult {
        let tmp = Path::new(env!("CARGO_TARGET_TMPDIR"));
        let dir = tmp.join("vcan").join(&self.name);
        let harness = repo().join("tests/vm/vcan-run.py");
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

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// One frame of a candump log line.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Frame {
    t_us: u64,
    iface: String,
    id: u32,
    extended: bool,
    data: Vec<u8>,
}

/// Parses `candump -l`/`-L` lines of classic data frames (all these tests
/// send), dropping the capture markers.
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
        if data.starts_with('#') || data.starts_with(['R', 'r']) {
            bad("only classic data frames expected");
        }
        let extended = match id.len() {
            3 => false,
            8 => true,
            _ => bad("ID width"),
        };
        let id = u32::from_str_radix(id, 16).unwrap_or_else(|_| bad("ID"));
        if data.len() % 2 != 0 || data.len() > 16 {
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
