//! The live daemon's loop over the in-memory bus, under tokio's paused clock
//! (time is virtual, so every instant below is exact and the tests take
//! milliseconds): broadcast schedule, supervision, reconnection, ENOBUFS,
//! persistence, reload, shutdown; and the same estimates as `replay`.
//!
//! Frames are those of the reference vehicle standing with a payload:
//! `SUSP_Displacement` and `IMU_Accel` every 10 ms, `VEH_Status` every
//! 100 ms, all from `T0`. Updates are due every 100 ms from the first frame.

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

use inertiad::candump::{IfName, LogWriter};
use inertiad::codec::Database;
use inertiad::config::{Config, REFERENCE_TOML};
use inertiad::estimator::estimate::{Estimate, EstimateState, SeatMasses, StateReason};
use inertiad::estimator::vehicle_model::VehicleModel;
use inertiad::frame::{CanFrame, FrameKind};
use inertiad::gateway::SecOcKeys;
use inertiad::gateway::mapping::InputMap;
use inertiad::shell::daemon::bus::{Link, MemoryBus, Received};
use inertiad::shell::daemon::clock::TokioClock;
use inertiad::shell::daemon::notify::{Notice, RecordingNotifier};
use inertiad::shell::daemon::persist::{self, Restore, StateFile};
use inertiad::shell::daemon::signals::Control;
use inertiad::shell::daemon::{self, Options, Report};
use inertiad::shell::replay::{Event, replay_into};
use inertiad_testkit::repo;
use std::path::{Path, PathBuf};
use std::time::Duration;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;

/// Start of the input time base: 2023-11-14T22:13:20Z, in ns.
const T0: u64 = 1_700_000_000_000_000_000;
const MS: u64 = 1_000_000;
const S: u64 = 1_000_000_000;

/// `VIPE_Mass`, `VIPE_Cog`, `VIPE_Inertia`, `VIPE_Occupancy`,
/// `VIPE_Uncertainty`, `VIPE_UncertaintyInertia`, `VIPE_SeatSigma` in
/// `dbc/inertiad.dbc`, the order they are sent in.
const VIPE_IDS: [u32; 7] = [0x6A0, 0x6A1, 0x6A2, 0x6A3, 0x6A4, 0x6A6, 0x6A7];
/// Frames an update.
const PER_UPDATE: usize = VIPE_IDS.len();

/// The reference configuration with absolute DBC paths, `state_dir`, and
/// the given interfaces; `extra` replaces text (from, to).
fn config_text(state_dir: &Path, inputs: &[&str], output: &str, extra: &[(&str, &str)]) -> String {
    let mut t = REFERENCE_TOML
        .replace(
            "input_dbc = \"../dbc/reference_vehicle.dbc\"",
            &format!(
                "input_dbc = \"{}\"",
                repo("dbc/reference_vehicle.dbc").display()
            ),
        )
        .replace(
            "output_dbc = \"../dbc/inertiad.dbc\"",
            &format!("output_dbc = \"{}\"", repo("dbc/inertiad.dbc").display()),
        )
        .replace(
            "state_directory = \"/var/lib/inertiad\"",
            &format!("state_directory = \"{}\"", state_dir.display()),
        )
        .replace(
            "input_interfaces = [\"can0\"]",
            &format!(
                "input_interfaces = [{}]",
                inputs
                    .iter()
                    .map(|i| format!("\"{i}\""))
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        )
        .replace(
            "output_interface = \"can0\"",
            &format!("output_interface = \"{output}\""),
        );
    for (from, to) in extra {
        assert!(t.contains(from), "the reference config has `{from}`");
        t = t.replace(from, to);
    }
    t
}

/// Frames of the reference vehicle standing still, built with the input DBC
/// and protected by its E2E profiles (the counter is each message's alive
/// counter).
struct Drive {
    db: Database,
    map: InputMap,
    susp_counter: u64,
    imu_counter: u64,
    status_counter: u64,
    /// Added to every displacement (a load), mm.
    extra_mm: f64,
}

impl Drive {
    fn new() -> Self {
        let text = std::fs::read_to_string(repo("dbc/reference_vehicle.dbc")).unwrap();
        let db = Database::from_dbc_str(&text, "reference_vehicle.dbc").unwrap();
        Self {
            map: InputMap::new(&Config::reference(), db.clone()).unwrap(),
            db,
            susp_counter: 0,
            imu_counter: 0,
            status_counter: 0,
            extra_mm: 0.0,
        }
    }

    fn encode(&self, message: &str, values: &[(&str, f64)]) -> CanFrame {
        let m = self.db.message_by_name(message).unwrap();
        let mut all = vec![0.0; m.signals().len()];
        for (name, v) in values {
            all[m.signal_index(name).unwrap()] = *v;
        }
        let frame = m.encode_frame(&all).unwrap().0;
        let Some((_, profile, len)) = self.map.protection(&frame) else {
            return frame;
        };
        let counter = values
            .iter()
            .find(|(n, _)| n.ends_with("AliveCounter"))
            .map_or(0, |(_, c)| *c as u8);
        let mut data = frame.data().to_vec();
        profile.protect(&mut data[..len], counter).unwrap();
        CanFrame::new(frame.id, frame.extended, &data, frame.kind).unwrap()
    }

    fn suspension(&mut self, disp_mm: [f64; 4], frozen: bool) -> CanFrame {
        if !frozen {
            self.susp_counter = (self.susp_counter + 1) % 16;
        }
        self.encode(
            "SUSP_Displacement",
            &[
                ("SuspDispFL", disp_mm[0]),
                ("SuspDispFR", disp_mm[1]),
                ("SuspDispRL", disp_mm[2]),
                ("SuspDispRR", disp_mm[3]),
                ("SuspAliveCounter", self.susp_counter as f64),
            ],
        )
    }

    fn imu(&mut self) -> CanFrame {
        self.imu_counter = (self.imu_counter + 1) % 16;
        self.encode(
            "IMU_Accel",
            &[
                ("AccelLong", 0.0),
                ("AccelLat", 0.0),
                ("AccelVert", 9.807),
                ("ImuAliveCounter", self.imu_counter as f64),
            ],
        )
    }

    fn status(&mut self) -> CanFrame {
        self.status_counter = (self.status_counter + 1) % 16;
        self.encode(
            "VEH_Status",
            &[
                ("VehSpeed", 0.0),
                ("DoorOpen", 0.0),
                ("StatusAliveCounter", self.status_counter as f64),
            ],
        )
    }

    /// `[from, to)` in ns after `T0`, one 10 ms tick at a time; `susp`
    /// decides per tick whether a suspension frame is sent and whether its
    /// counter is frozen.
    fn ticks(
        &mut self,
        from: u64,
        to: u64,
        mut susp: impl FnMut(u64) -> Option<bool>,
    ) -> Vec<(u64, CanFrame)> {
        let mut out = Vec::new();
        let mut t = from;
        while t < to {
            // A little body bounce, so the filters have something to do.
            let k = (t / (10 * MS)) as f64;
            let bounce = 0.3 * libm::sin(k * 0.37);
            let disp = [12.0 + bounce, 11.0 - bounce, 18.0 + bounce, 17.5 - bounce]
                .map(|d| d + self.extra_mm);
            if let Some(frozen) = susp(t) {
                out.push((T0 + t, self.suspension(disp, frozen)));
            }
            out.push((T0 + t + MS, self.imu()));
            if t.is_multiple_of(100 * MS) {
                out.push((T0 + t + 2 * MS, self.status()));
            }
            t += 10 * MS;
        }
        out
    }

    fn steady(&mut self, from: u64, to: u64) -> Vec<(u64, CanFrame)> {
        self.ticks(from, to, |_| Some(false))
    }
}

/// A daemon on a memory bus, spawned under the paused clock.
struct Harness {
    bus: MemoryBus,
    clock: TokioClock,
    notifier: RecordingNotifier,
    control: mpsc::Sender<Control>,
    estimates: mpsc::UnboundedReceiver<Estimate>,
    task: JoinHandle<Report>,
    config_path: PathBuf,
}

impl Harness {
    /// Start with `config` written to `dir/inertiad.toml`, and wait for
    /// READY (sockets open); the clock reads `T0` then.
    async fn start(dir: &Path, config: &str, bus: MemoryBus) -> Self {
        Self::start_with_keys(dir, config, bus, SecOcKeys::default()).await
    }

    /// As [`Harness::start`], with the secured inputs' keys (what `run`
    /// reads from the credentials).
    async fn start_with_keys(dir: &Path, config: &str, bus: MemoryBus, keys: SecOcKeys) -> Self {
        Self::start_with(dir, config, bus, |o| o.secoc_keys = keys).await
    }

    /// As [`Harness::start`], with `edit` setting the options `run` sets.
    async fn start_with(
        dir: &Path,
        config: &str,
        bus: MemoryBus,
        edit: impl FnOnce(&mut Options),
    ) -> Self {
        let config_path = dir.join("inertiad.toml");
        std::fs::write(&config_path, config).unwrap();
        let (loaded, gateway) = daemon::load(&config_path).unwrap();
        let clock = TokioClock::starting_at(T0);
        let notifier = RecordingNotifier::default();
        let (control, rx) = mpsc::channel(8);
        let (tap, estimates) = mpsc::unbounded_channel();
        let mut options = Options::new(config_path.clone());
        options.estimates = Some(tap);
        edit(&mut options);
        let task = tokio::spawn(daemon::run_daemon(
            loaded,
            gateway,
            bus.clone(),
            clock,
            notifier.clone(),
            rx,
            options,
        ));
        while !notifier.notices().contains(&Notice::Ready) {
            tokio::task::yield_now().await;
        }
        Self {
            bus,
            clock,
            notifier,
            control,
            estimates,
            task,
            config_path,
        }
    }

    /// Deliver each frame on `interface` at its stamp.
    async fn play(&self, interface: &str, frames: &[(u64, CanFrame)]) {
        for &(t, f) in frames {
            tokio::time::sleep_until(self.clock.instant_of(t)).await;
            self.bus.push(interface, t, f);
        }
    }

    /// Let virtual time run to `T0 + t`.
    async fn until(&self, t: u64) {
        tokio::time::sleep_until(self.clock.instant_of(T0 + t)).await;
    }

    fn drain(&mut self) -> Vec<Estimate> {
        let mut out = Vec::new();
        while let Ok(e) = self.estimates.try_recv() {
            out.push(e);
        }
        out
    }

    async fn stop(self) -> (Report, Vec<Notice>) {
        // Let the daemon take what was pushed at this instant first.
        for _ in 0..16 {
            tokio::task::yield_now().await;
        }
        self.control.send(Control::Shutdown).await.unwrap();
        let report = self.task.await.unwrap();
        (report, self.notifier.notices())
    }
}

/// Estimate time as ns after T0 (integer ms precision).
fn t_of(e: &Estimate) -> u64 {
    ((e.t_s.unwrap() - T0 as f64 * 1e-9) * 1e3).round() as u64 * MS
}

fn state(e: &Estimate) -> (EstimateState, Option<StateReason>) {
    (e.state, e.reason)
}

#[tokio::test(start_paused = true)]
async fn broadcasts_seven_frames_every_period_and_never_reads_its_own() {
    let dir = tempfile::tempdir().unwrap();
    // Input and output on the same interface: the kernel filters must keep
    // the daemon's broadcasts (looped back by the bus) out of its input.
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let h = Harness::start(
        dir.path(),
        &config_text(dir.path(), &["can0"], "can0", &[]),
        bus,
    )
    .await;
    let frames = Drive::new().steady(0, 3 * S);
    h.play("can0", &frames).await;
    // 1 s of silence after the last frame (at 2.992 s).
    h.until(4 * S).await;
    let sent = h.bus.sent();
    let (report, notices) = h.stop().await;

    // Updates at 0.1 s .. 3.9 s: 39 of them, 7 frames each, in DBC order.
    assert_eq!(sent.len(), 39 * PER_UPDATE);
    let start = sent[0].at;
    for (k, chunk) in sent.chunks(PER_UPDATE).enumerate() {
        let ids: Vec<u32> = chunk.iter().map(|s| s.frame.id).collect();
        assert_eq!(ids, VIPE_IDS, "update {k}");
        assert!(chunk.iter().all(|s| s.at == chunk[0].at));
        let at = chunk[0].at - start;
        // While frames flow (every 10 ms, the first on the due instant),
        // an update goes out with the frame at its instant; on a silent bus
        // the timer sends it 20 ms late.
        let expected_ms = if k < 29 {
            100 * k as u64
        } else {
            100 * k as u64 + 20
        };
        assert_eq!(at, Duration::from_millis(expected_ms), "update {k}");
    }
    assert_eq!(report.counters.frames, frames.len() as u64);
    assert_eq!(report.counters.unknown_id, 0);
    // All but the first two frames of each message, which wait for its E2E
    // state machine to leave INIT.
    assert_eq!(report.counters.e2e_not_valid, 6);
    assert_eq!(report.counters.decoded, frames.len() as u64 - 6);
    assert_eq!(report.health.tx_sent, 39 * PER_UPDATE as u64);
    assert_eq!(report.health.tx_dropped, 0);
    // The silent second ends DEGRADED: suspension stale.
    assert_eq!(
        state(&report.last.unwrap()),
        (EstimateState::Degraded, Some(StateReason::SuspensionStale))
    );
    assert_eq!(
        notices.first(),
        Some(&Notice::Status("reading can0, sending on can0".into()))
    );
    assert_eq!(notices.get(1), Some(&Notice::Ready));
    assert_eq!(notices.last(), Some(&Notice::Stopping));
}

/// `EstimateState` and `AliveCounter` of each `VIPE_Mass` frame sent, with
/// its time after `T0` in ms (decoded with `dbc/inertiad.dbc`).
fn sent_states(h: &Harness) -> Vec<(u64, EstimateState, u8)> {
    let text = std::fs::read_to_string(repo("dbc/inertiad.dbc")).unwrap();
    let db = Database::from_dbc_str(&text, "inertiad.dbc").unwrap();
    let m = db.message(VIPE_IDS[0], false).unwrap();
    let t0 = h.clock.instant_of(T0);
    h.bus
        .sent()
        .iter()
        .filter(|s| s.frame.id == VIPE_IDS[0])
        .map(|s| {
            let v = m.decode(s.frame.data()).unwrap();
            let get = |n: &str| v.iter().find(|(k, _)| *k == n).unwrap().1;
            (
                (s.at - t0).as_millis() as u64,
                EstimateState::from_code(get("EstimateState") as u8).unwrap(),
                get("AliveCounter") as u8,
            )
        })
        .collect()
}

/// Before its first input frame the daemon broadcasts every update period
/// from start-up (INIT, waiting for inputs), so a receiver can tell it is
/// up; the first frame (at 1.05 s) then fixes the update grid as in
/// replay: updates at 1.15 s, 1.25 s, .., each estimate replay's of the
/// same frames. The ten start-up broadcasts advance the alive counter, so
/// the first update on the grid carries 10 where replay's carries 0.
#[tokio::test(start_paused = true)]
async fn broadcasts_from_start_up_before_any_input_then_aligns_to_the_first_frame() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_text(dir.path(), &["can0"], "can0", &[]);
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let mut h = Harness::start(dir.path(), &config, bus).await;
    h.until(1010 * MS).await;
    let idle = sent_states(&h);
    let expected: Vec<(u64, EstimateState, u8)> = (1..=10)
        .map(|k| (100 * k, EstimateState::Init, (k - 1) as u8))
        .collect();
    assert_eq!(idle, expected, "every 100 ms from start-up, INIT");
    let es = h.drain();
    assert_eq!(es.len(), 10);
    assert!(
        es.iter()
            .all(|e| state(e) == (EstimateState::Init, Some(StateReason::WaitingForInputs)))
    );
    // Nothing measured: the mass is uncertain by the plausible payloads,
    // uniform over −60 .. 900 kg: σ = 960 kg / √12 = 277.13 kg.
    for e in &es {
        assert_eq!(e.vehicle_mass_kg, 1680.0);
        assert!(
            (e.sigma.vehicle_mass - 277.13).abs() < 0.01,
            "{:?}",
            e.sigma
        );
    }

    let frames = Drive::new().steady(1050 * MS, 4 * S);
    h.play("can0", &frames).await;
    h.until(4 * S).await;
    let live: Vec<Estimate> = h.drain();
    let states = sent_states(&h);
    let (report, _) = h.stop().await;
    assert_eq!(report.counters.frames, frames.len() as u64);
    // Updates at 1.15 .. 3.95 s: 29 of them, on the first frame's grid.
    let times: Vec<u64> = live.iter().map(t_of).collect();
    let grid: Vec<u64> = (0..29).map(|k| 1150 * MS + k * 100 * MS).collect();
    assert_eq!(times, grid);
    assert_eq!(states[10].0, 1150, "no start-up broadcast after the frame");
    assert_eq!(states[10].2, 10, "the alive counter goes on");

    let config_path = dir.path().join("inertiad.toml");
    let (_, gateway) = daemon::load(&config_path).unwrap();
    let mut replayed = Vec::new();
    replay_into(
        gateway,
        &candump(&frames)[..],
        Path::new("drive.log"),
        |e| {
            if let Event::Estimate(e) = e {
                replayed.push(e);
            }
            Ok(())
        },
    )
    .unwrap();
    // Replay's log ends with its last frame (3.992 s): updates to 3.95 s.
    assert_eq!(replayed, live);
}

/// With a restored estimate the start-up broadcasts carry it, CONVERGING
/// (`restored`).
#[tokio::test(start_paused = true)]
async fn start_up_broadcasts_carry_a_restored_estimate() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_text(dir.path(), &["can0"], "can0", &[]);
    let hash = Config::from_toml_str(&config, "test")
        .unwrap()
        .vehicle_hash();
    let saved = Drive::new().some_estimate();
    persist::save(dir.path(), hash, "test", &saved, None).unwrap();
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let mut h = Harness::start(dir.path(), &config, bus).await;
    h.until(350 * MS).await;
    let es = h.drain();
    assert_eq!(es.len(), 3, "at 0.1, 0.2, 0.3 s");
    for e in &es {
        assert_eq!(
            state(e),
            (EstimateState::Converging, Some(StateReason::Restored))
        );
        assert_eq!(e.vehicle_mass_kg, 1800.0);
    }
    h.stop().await;
}

/// The input and output interface removed at 6 s and back at 7 s, and no
/// input frame until 10 s: once the output is open again the daemon
/// broadcasts DEGRADED every update period until the frames come back, then
/// CONVERGING on them, and VALID only 5 s (settle + hold) after they did.
#[tokio::test(start_paused = true)]
async fn keeps_broadcasting_state_while_inputs_are_missing_after_the_interface_returns() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_text(dir.path(), &["can0"], "can0", &[]);
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let mut h = Harness::start(dir.path(), &config, bus).await;
    let mut drive = Drive::new();
    h.play("can0", &drive.steady(0, 6 * S)).await;
    h.until(6 * S).await;
    h.bus.remove_interface("can0");
    h.until(7 * S).await;
    h.bus.add_interface("can0");
    h.until(10 * S).await;
    let missing = sent_states(&h);
    h.play("can0", &drive.steady(10 * S, 16 * S)).await;
    let es = h.drain();
    let states = sent_states(&h);
    h.stop().await;

    let reopened = missing
        .iter()
        .find(|(ms, _, _)| *ms > 6000)
        .map(|(ms, _, _)| *ms)
        .expect("broadcasts after the interface came back");
    assert!(reopened <= 8000, "first broadcast again at {reopened} ms");
    let during: Vec<_> = missing.iter().filter(|(ms, _, _)| *ms > 6000).collect();
    // One per 100 ms from the first back to 10 s.
    assert_eq!(during.len() as u64, (10_000 - reopened) / 100 + 1);
    assert!(during.iter().all(|(_, s, _)| *s == EstimateState::Degraded));
    for w in during.windows(2) {
        assert_eq!(w[1].0 - w[0].0, 100, "{w:?}");
    }
    assert!(states.len() > missing.len(), "broadcasts after 10 s");
    let at = |ms: u64| es.iter().find(|e| t_of(e) == ms * MS).map(state).unwrap();
    assert_eq!(
        at(9900),
        (EstimateState::Degraded, Some(StateReason::SuspensionStale))
    );
    assert_eq!(
        at(10_100),
        (EstimateState::Converging, Some(StateReason::InputResumed))
    );
    let first_valid = es
        .iter()
        .filter(|e| t_of(e) > 10 * S && e.state == EstimateState::Valid)
        .map(t_of)
        .next()
        .expect("VALID again");
    assert!(
        (15 * S..=15_100 * MS).contains(&first_valid),
        "first VALID at {first_valid} ns"
    );
}

#[tokio::test(start_paused = true)]
async fn stale_suspension_degrades_within_ten_cycles_and_recovers() {
    let dir = tempfile::tempdir().unwrap();
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let mut h = Harness::start(
        dir.path(),
        &config_text(dir.path(), &["can0"], "can0", &[]),
        bus,
    )
    .await;
    // Suspension frames stop from 7.00 s to 7.50 s (the last one at 6.99 s).
    let frames = Drive::new().ticks(0, 14 * S, |t| {
        (!(7 * S..7500 * MS).contains(&t)).then_some(false)
    });
    h.play("can0", &frames).await;
    let es = h.drain();
    let at = |ms: u64| es.iter().find(|e| t_of(e) == ms * MS).map(state).unwrap();
    assert_eq!(at(7000).0, EstimateState::Valid);
    // 7.1 s: 110 ms since the last frame, more than 10 cycles of 10 ms.
    assert_eq!(
        at(7100),
        (EstimateState::Degraded, Some(StateReason::SuspensionStale))
    );
    assert_eq!(
        at(7500),
        (EstimateState::Degraded, Some(StateReason::SuspensionStale))
    );
    // Frames are back from 7.5 s: CONVERGING on them from the next update,
    // and VALID again only after settle_time_s + hold_time_s (3 s + 2 s) of
    // fresh samples, as at a cold start: at the first update 5 s after
    // 7.50 s (12.5 s, or 12.6 s where the seconds of the ns stamps round
    // 5 s down by an ulp, as they do here).
    assert_eq!(
        at(7600),
        (EstimateState::Converging, Some(StateReason::InputResumed))
    );
    let first_valid = es
        .iter()
        .filter(|e| t_of(e) > 7500 * MS && e.state == EstimateState::Valid)
        .map(t_of)
        .next();
    let first_valid = first_valid.expect("VALID again");
    assert!(
        (12_500 * MS..=12_600 * MS).contains(&first_valid),
        "first VALID at {first_valid} ns"
    );
    h.stop().await;
}

#[tokio::test(start_paused = true)]
async fn frozen_alive_counter_marks_the_suspension_invalid_until_it_advances() {
    let dir = tempfile::tempdir().unwrap();
    let bus = MemoryBus::with_interfaces(&["can0"]);
    // The alive-counter rule of an unprotected message (with E2E the counter
    // is the E2E check's: tests/e2e_inputs.rs).
    let mut h = Harness::start(
        dir.path(),
        &config_text(
            dir.path(),
            &["can0"],
            "can0",
            &[("e2e = true", "e2e = false")],
        ),
        bus,
    )
    .await;
    // The counter stands still for the 50 frames of 7.00 s .. 7.49 s.
    let frames = Drive::new().ticks(0, 9 * S, |t| Some((7 * S..7500 * MS).contains(&t)));
    h.play("can0", &frames).await;
    let es = h.drain();
    let at = |ms: u64| es.iter().find(|e| t_of(e) == ms * MS).map(state).unwrap();
    assert_eq!(at(7000).0, EstimateState::Valid);
    for ms in (7100..=7500).step_by(100) {
        assert_eq!(
            at(ms),
            (
                EstimateState::Degraded,
                Some(StateReason::SuspensionInvalid)
            ),
            "at {ms} ms"
        );
    }
    assert_ne!(at(7600).0, EstimateState::Degraded);
    let (report, _) = h.stop().await;
    assert_eq!(report.counters.counter_frozen, 50);
    // The counter goes on from where it stood: no jump.
    assert_eq!(report.counters.counter_jumps, 0);
}

#[tokio::test(start_paused = true)]
async fn removed_interface_is_reopened_with_backoff() {
    let dir = tempfile::tempdir().unwrap();
    let bus = MemoryBus::with_interfaces(&["can0", "can1"]);
    let mut h = Harness::start(
        dir.path(),
        &config_text(dir.path(), &["can0"], "can1", &[]),
        bus,
    )
    .await;
    let mut drive = Drive::new();
    h.play("can0", &drive.steady(0, 6 * S)).await;
    // Unplugged at 6.0 s, back at 7.0 s; frames from 7.6 s.
    h.until(6 * S).await;
    h.bus.remove_interface("can0");
    h.until(7 * S).await;
    h.bus.add_interface("can0");
    h.play("can0", &drive.steady(7600 * MS, 9 * S)).await;
    let opens: Vec<_> = h
        .bus
        .opens()
        .into_iter()
        .filter(|o| o.link == Link::Input(0))
        .map(|o| ((o.at - h.clock.instant_of(T0)).as_millis() as u64, o.ok))
        .collect();
    // Backoff 100, 200, 400, 800 ms from the loss at 6.0 s.
    assert_eq!(
        opens,
        [
            (0, true),
            (6100, false),
            (6300, false),
            (6700, false),
            (7500, true)
        ]
    );
    let es = h.drain();
    let at = |ms: u64| es.iter().find(|e| t_of(e) == ms * MS).map(state).unwrap();
    assert_eq!(at(6000).0, EstimateState::Valid);
    assert_eq!(
        at(7000),
        (EstimateState::Degraded, Some(StateReason::SuspensionStale))
    );
    assert_eq!(
        at(7500),
        (EstimateState::Degraded, Some(StateReason::SuspensionStale))
    );
    assert_ne!(at(8900).0, EstimateState::Degraded);
    let (report, _) = h.stop().await;
    assert_eq!(report.health.link_lost, 1);
    assert_eq!(report.health.open_failures, 3);
    assert_eq!(report.health.reopened, 1);
    // Broadcasts went on (on can1) while can0 was away: updates 0.1 .. 8.9 s.
    assert_eq!(report.health.tx_sent, 89 * PER_UPDATE as u64);
}

/// A kernel without CAN (`EAFNOSUPPORT` on every socket): the daemon stays
/// up, broadcasting nothing, and tries each link every 30 s instead of the
/// reopen backoff's 100 to 800 ms (which would be 125 tries in 100 s);
/// once the modules are loaded the next try opens.
#[tokio::test(start_paused = true)]
async fn a_kernel_without_can_keeps_the_daemon_up_and_retries_every_30_s() {
    let dir = tempfile::tempdir().unwrap();
    let bus = MemoryBus::with_interfaces(&["can0", "can1"]);
    bus.fail_opens(Some(libc::EAFNOSUPPORT));
    let h = Harness::start(
        dir.path(),
        &config_text(dir.path(), &["can0"], "can1", &[]),
        bus,
    )
    .await;
    h.until(100 * S).await;
    // `modprobe -a can can_raw vcan` at 100 s.
    h.bus.fail_opens(None);
    h.until(125 * S).await;
    let opens = |link| -> Vec<(u64, bool)> {
        h.bus
            .opens()
            .into_iter()
            .filter(|o| o.link == link)
            .map(|o| ((o.at - h.clock.instant_of(T0)).as_millis() as u64, o.ok))
            .collect()
    };
    let expected = [
        (0, false),
        (30_000, false),
        (60_000, false),
        (90_000, false),
        (120_000, true),
    ];
    assert_eq!(opens(Link::Input(0)), expected);
    assert_eq!(opens(Link::Output), expected);
    let (report, notices) = h.stop().await;
    assert!(notices.contains(&Notice::Ready), "the daemon is up");
    assert_eq!(report.health.open_failures, 8);
    assert_eq!(report.config_error, None);
}

/// An interface name the kernel refuses (`EINVAL`) cannot succeed on any
/// retry: at start-up it is a configuration error naming the key, and the
/// daemon stops before READY (`inertiad run` exits 78).
#[tokio::test(start_paused = true)]
async fn an_interface_name_the_kernel_refuses_is_a_configuration_error_at_start_up() {
    let dir = tempfile::tempdir().unwrap();
    let config_path = dir.path().join("inertiad.toml");
    std::fs::write(
        &config_path,
        config_text(dir.path(), &["can0"], "can1", &[]),
    )
    .unwrap();
    let (loaded, gateway) = daemon::load(&config_path).unwrap();
    let bus = MemoryBus::with_interfaces(&["can0", "can1"]);
    bus.fail_opens(Some(libc::EINVAL));
    let notifier = RecordingNotifier::default();
    let (_control, rx) = mpsc::channel(8);
    let report = daemon::run_daemon(
        loaded,
        gateway,
        bus.clone(),
        TokioClock::starting_at(T0),
        notifier.clone(),
        rx,
        Options::new(config_path),
    )
    .await;
    let e = report.config_error.expect("a configuration error");
    assert!(
        e.contains("can.input_interfaces[0]") && e.contains("`can0`"),
        "{e}"
    );
    assert!(!notifier.notices().contains(&Notice::Ready));
    // One try, not a retry loop.
    assert_eq!(bus.opens().len(), 1);
}

#[tokio::test(start_paused = true)]
async fn interface_down_keeps_the_socket() {
    let dir = tempfile::tempdir().unwrap();
    let bus = MemoryBus::with_interfaces(&["can0", "can1"]);
    let mut h = Harness::start(
        dir.path(),
        &config_text(dir.path(), &["can0"], "can1", &[]),
        bus,
    )
    .await;
    let mut drive = Drive::new();
    h.play("can0", &drive.steady(0, 6 * S)).await;
    h.until(6 * S).await;
    h.bus.set_up("can0", false);
    // Frames sent while it is down (6.0 .. 6.5 s) are lost.
    h.play("can0", &drive.steady(6 * S, 6500 * MS)).await;
    h.bus.set_up("can0", true);
    h.play("can0", &drive.steady(6500 * MS, 8 * S)).await;
    let es = h.drain();
    let at = |ms: u64| es.iter().find(|e| t_of(e) == ms * MS).map(state).unwrap();
    assert_eq!(at(6000).0, EstimateState::Valid);
    assert_eq!(
        at(6200),
        (EstimateState::Degraded, Some(StateReason::SuspensionStale))
    );
    assert_ne!(at(6600).0, EstimateState::Degraded);
    let inputs = h
        .bus
        .opens()
        .iter()
        .filter(|o| o.link == Link::Input(0))
        .count();
    assert_eq!(inputs, 1, "never reopened");
    let (report, _) = h.stop().await;
    assert_eq!(report.health.link_down, 1);
    assert_eq!(report.health.link_lost, 0);
    // 6 s and 1.5 s of 210 frames per second were read.
    assert_eq!(report.counters.frames, 1260 + 315);
}

#[tokio::test(start_paused = true)]
async fn enobufs_is_retried_then_dropped_without_holding_up_reception() {
    let dir = tempfile::tempdir().unwrap();
    let bus = MemoryBus::with_interfaces(&["can0", "can1"]);
    let h = Harness::start(
        dir.path(),
        &config_text(dir.path(), &["can0"], "can1", &[]),
        bus,
    )
    .await;
    let mut drive = Drive::new();
    h.play("can0", &drive.steady(0, 1000 * MS)).await;
    // 9 updates (0.1 .. 0.9 s) sent cleanly, 7 frames each.
    assert_eq!(h.bus.sent().len(), 63);
    // The update at 1.0 s: its first frame meets two full queues, then goes.
    h.bus.fail_sends(2, libc::ENOBUFS);
    h.play("can0", &drive.steady(1000 * MS, 1100 * MS)).await;
    let sent = h.bus.sent();
    assert_eq!(sent.len(), 70);
    let t = |i: usize| (sent[i].at - h.clock.instant_of(T0)).as_millis();
    assert_eq!((t(63), t(64), t(69)), (1010, 1010, 1010));
    // The updates at 1.1 .. 1.5 s meet 130 full queues: each frame is tried
    // four times, 5 ms apart, and dropped, 15 ms a frame, so an update's
    // seventh frame is still being retried (twice) when the next update
    // supersedes it: 26 failures an update, all five updates lost.
    h.bus.fail_sends(130, libc::ENOBUFS);
    let frames = drive.steady(1100 * MS, 1600 * MS);
    h.play("can0", &frames).await;
    assert_eq!(h.bus.sent().len(), 70);
    h.play("can0", &drive.steady(1600 * MS, 2 * S)).await;
    // 1.6 .. 1.9 s sent again.
    assert_eq!(h.bus.sent().len(), 98);
    // VIPE_Mass's AliveCounter (the E2E counter, the low nibble of byte 1,
    // dbc/inertiad.dbc) is the update's number modulo 16: 0 .. 9 for the
    // updates at 0.1 .. 1.0 s, then a jump to 15 at 1.6 s, which tells a
    // receiver that the five updates between were lost.
    let alive: Vec<u8> = h
        .bus
        .sent()
        .iter()
        .filter(|s| s.frame.id == VIPE_IDS[0])
        .map(|s| s.frame.data()[1] & 0x0F)
        .collect();
    assert_eq!(alive, [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 15, 0, 1, 2]);
    let (report, _) = h.stop().await;
    // Retries scheduled: the 1.0 s frame's two; per lost update 3 for each
    // of 6 frames and 2 for the seventh (after its two failures, before the
    // next update supersedes it). Dropped: 6 an update; superseded: the
    // seventh.
    assert_eq!(report.health.tx_retries, 2 + 5 * (6 * 3 + 2));
    assert_eq!(report.health.tx_dropped, 5 * 6);
    assert_eq!(report.health.tx_superseded, 5);
    assert_eq!(report.health.tx_sent, 98);
    // Every failed send was either retried or dropped.
    assert_eq!(h_sends(&report), 98 + 2 + 130);
    // Every input frame was read while the sends were being retried.
    assert_eq!(report.counters.frames, 2 * 210);
}

fn h_sends(r: &Report) -> u64 {
    r.health.tx_sent + r.health.tx_retries + r.health.tx_dropped
}

#[tokio::test(start_paused = true)]
async fn last_good_estimate_is_persisted_and_restored() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_text(
        dir.path(),
        &["can0"],
        "can0",
        &[("persist_period_s = 60.0", "persist_period_s = 4.0")],
    );
    let hash = Config::from_toml_str(&config, "test")
        .unwrap()
        .vehicle_hash();
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let h = Harness::start(dir.path(), &config, bus.clone()).await;
    h.play("can0", &Drive::new().steady(0, 12 * S)).await;
    let file = persist::path_in(dir.path());
    // Written at the first VALID (5.0 s), then every 4 s from it (9 s).
    let saved: StateFile = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    assert_eq!(saved.vehicle_hash, persist::tag(hash));
    assert_eq!(saved.estimate.state, EstimateState::Valid);
    assert!(!dir.path().join("estimate.json.tmp").exists());
    let (report, _) = h.stop().await;
    assert_eq!(
        report.health.persisted, 3,
        "at the first VALID, 4 s later and at shutdown"
    );
    let last_good = report.last_good.unwrap();
    let Restore::Found(on_disk, _) = persist::load(dir.path(), hash) else {
        panic!("the state file matches");
    };
    assert_eq!(*on_disk, last_good);

    // A new start restores it: CONVERGING from the saved numbers while the
    // filters settle, instead of INIT from nothing.
    let mut h = Harness::start(dir.path(), &config, bus).await;
    h.play("can0", &Drive::new().steady(0, S)).await;
    let es = h.drain();
    assert_eq!(
        state(&es[0]),
        (EstimateState::Converging, Some(StateReason::Restored))
    );
    assert_eq!(es[0].vehicle_mass_kg, last_good.vehicle_mass_kg);
    let (report, _) = h.stop().await;
    assert_eq!(report.restored, Some(last_good));
}

/// The first VALID estimate is persisted when it comes, not at the end of
/// the first `persist_period_s` (60 s): a daemon killed at 7 s (no
/// shutdown, so no write at exit) is restored from it at the next start.
/// VALID comes 5 s after the first frame (settle 3 s + hold 2 s).
#[tokio::test(start_paused = true)]
async fn first_valid_estimate_is_persisted_at_once_and_survives_a_kill() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_text(dir.path(), &["can0"], "can0", &[]);
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let file = persist::path_in(dir.path());
    let mut h = Harness::start(dir.path(), &config, bus.clone()).await;
    let mut drive = Drive::new();
    h.play("can0", &drive.steady(0, 5 * S)).await;
    assert!(!file.exists(), "nothing VALID before 5 s, nothing written");
    h.play("can0", &drive.steady(5 * S, 7 * S)).await;
    let es = h.drain();
    let first_valid = es
        .iter()
        .find(|e| e.state == EstimateState::Valid)
        .cloned()
        .unwrap();
    // 5 s of convergence after the first frames the E2E state machines let
    // through (20 ms after the first: each message's third frame), so the
    // update after 5.0 s.
    assert_eq!(t_of(&first_valid), 5100 * MS);
    let saved: StateFile = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    assert_eq!(saved.estimate, first_valid, "the first VALID estimate");
    // kill -9: the task is dropped, nothing runs at exit.
    h.task.abort();
    assert!(h.task.await.unwrap_err().is_cancelled());

    let h = Harness::start(dir.path(), &config, bus.clone()).await;
    h.play("can0", &Drive::new().steady(0, S)).await;
    let (report, _) = h.stop().await;
    assert_eq!(report.restored, Some(first_valid));

    // A load change (12 mm more at every corner from 10 s): the first VALID
    // after it is written at once, though the period is a minute.
    std::fs::remove_file(&file).unwrap();
    let mut h = Harness::start(dir.path(), &config, bus).await;
    let mut drive = Drive::new();
    h.play("can0", &drive.steady(0, 10 * S)).await;
    drive.extra_mm = 12.0;
    h.play("can0", &drive.steady(10 * S, 22 * S)).await;
    let es = h.drain();
    let seen = es
        .iter()
        .position(|e| e.reason == Some(StateReason::LoadChange))
        .expect("the step is seen as a load change");
    let after = es[seen..]
        .iter()
        .find(|e| e.state == EstimateState::Valid)
        .cloned()
        .expect("VALID after the load change");
    let saved: StateFile = serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
    // Later VALID estimates are written only at the period (60 s).
    assert_eq!(saved.estimate, after);
    // 12 mm at 30 and 34 N/mm, both sides, over g: (2·30 + 2·34)·12 N / g
    // = 156.6 kg more than before.
    let before = es
        .iter()
        .rfind(|e| t_of(e) < 10 * S && e.state == EstimateState::Valid)
        .unwrap();
    let gained = after.vehicle_mass_kg - before.vehicle_mass_kg;
    assert!((gained - 156.6).abs() < 3.0, "gained {gained:.1} kg");
    h.task.abort();
}

#[tokio::test(start_paused = true)]
async fn foreign_or_corrupt_state_files_are_ignored() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_text(dir.path(), &["can0"], "can0", &[]);
    let hash = Config::from_toml_str(&config, "test")
        .unwrap()
        .vehicle_hash();
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let file = persist::path_in(dir.path());

    // Another vehicle's estimate.
    let other = Config::from_toml_str(
        &config.replace("mass_kg = 1680.0", "mass_kg = 1700.0"),
        "other",
    )
    .unwrap();
    let mut e = Drive::new().some_estimate();
    e.vehicle_mass_kg = 2222.0;
    persist::save(dir.path(), other.vehicle_hash(), "other", &e, None).unwrap();
    assert!(matches!(
        persist::load(dir.path(), hash),
        Restore::Foreign { .. }
    ));
    let mut h = Harness::start(dir.path(), &config, bus.clone()).await;
    h.play("can0", &Drive::new().steady(0, S)).await;
    let es = h.drain();
    assert_eq!(es[0].state, EstimateState::Init);
    assert_ne!(es[0].vehicle_mass_kg, 2222.0);
    let (report, _) = h.stop().await;
    assert_eq!(report.restored, None);

    // Garbage.
    std::fs::write(&file, "{\"format\": 1, \"vehicle\": ").unwrap();
    assert!(matches!(
        persist::load(dir.path(), hash),
        Restore::Corrupt(_)
    ));
    let h = Harness::start(dir.path(), &config, bus).await;
    h.play("can0", &Drive::new().steady(0, S)).await;
    let (report, _) = h.stop().await;
    assert_eq!(report.restored, None);
    assert_eq!(report.counters.frames, 210);
}

/// A well-formed state file of this vehicle whose numbers break the
/// configuration's limits is not restored: 9891 kg and −1000 kg are
/// payloads of 8211 kg and −2680 kg (the range is −60 .. 900 kg over the
/// empty 1680 kg), 1e308 kg too, and a COG 5 m below the ground is outside
/// the vehicle. The daemon starts from nothing (INIT) instead.
#[tokio::test(start_paused = true)]
async fn implausible_state_files_are_ignored() {
    type Spoil = fn(&mut Estimate);
    let dir = tempfile::tempdir().unwrap();
    let config = config_text(dir.path(), &["can0"], "can0", &[]);
    let hash = Config::from_toml_str(&config, "test")
        .unwrap()
        .vehicle_hash();
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let cases: [(&str, Spoil); 4] = [
        ("9891 kg", |e| e.vehicle_mass_kg = 9891.0),
        ("1e308 kg", |e| e.vehicle_mass_kg = 1e308),
        ("-1000 kg", |e| e.vehicle_mass_kg = -1000.0),
        ("COG z -5 m", |e| e.cog_z_m = -5.0),
    ];
    for (name, spoil) in cases {
        let mut e = Drive::new().some_estimate();
        spoil(&mut e);
        persist::save(dir.path(), hash, "test", &e, None).unwrap();
        assert!(
            matches!(persist::load(dir.path(), hash), Restore::Found(..)),
            "{name}: the file itself is well-formed"
        );
        let mut h = Harness::start(dir.path(), &config, bus.clone()).await;
        h.play("can0", &Drive::new().steady(0, S)).await;
        let es = h.drain();
        assert_eq!(
            state(&es[0]),
            (EstimateState::Init, Some(StateReason::Settling)),
            "{name}"
        );
        let (report, _) = h.stop().await;
        assert_eq!(report.restored, None, "{name}");
        assert!(
            es.iter()
                .all(|x| x.vehicle_mass_kg < 2600.0 && x.cog_z_m > 0.0),
            "{name}: nothing of the file is published"
        );
    }
    // The plausible file beside them is restored.
    persist::save(
        dir.path(),
        hash,
        "test",
        &Drive::new().some_estimate(),
        None,
    )
    .unwrap();
    let mut h = Harness::start(dir.path(), &config, bus).await;
    h.play("can0", &Drive::new().steady(0, S)).await;
    let es = h.drain();
    assert_eq!(
        state(&es[0]),
        (EstimateState::Converging, Some(StateReason::Restored))
    );
    assert_eq!(es[0].vehicle_mass_kg, 1800.0);
    h.stop().await;
}

impl Drive {
    /// A plausible estimate to write into state files.
    fn some_estimate(&self) -> Estimate {
        let mut e: Estimate = serde_json::from_value(serde_json::json!({
            "state": "VALID", "vehicle_mass": 1800.0, "payload_mass": 120.0,
            "cog_x": 1.3, "cog_y": 0.0, "cog_z": 0.55,
            "inertia_xx": 700.0, "inertia_yy": 3200.0, "inertia_zz": 3400.0,
            "seats": {"driver": 80.0, "front_passenger": 40.0, "rear_left": 0.0,
                      "rear_center": 0.0, "rear_right": 0.0, "luggage": 0.0},
            "sigma": {"vehicle_mass": 5.0, "payload_mass": 5.0, "cog_x": 0.01,
                      "cog_y": 0.01, "cog_z": 0.02, "inertia_xx": 20.0,
                      "inertia_yy": 50.0, "inertia_zz": 50.0,
                      "seats": {"driver": 10.0, "front_passenger": 10.0, "rear_left": 1.0,
                                "rear_center": 1.0, "rear_right": 1.0, "luggage": 1.0}}
        }))
        .unwrap();
        // The allocation points in the configuration's order, as the
        // estimator writes them (a restored estimate must have these).
        let model = VehicleModel::from_params(&Config::reference().params()).unwrap();
        let names = model.point_names().clone();
        e.seats = SeatMasses::from_values(names.clone(), &[80.0, 40.0, 0.0, 0.0, 0.0, 0.0]);
        e.sigma.seats = SeatMasses::from_values(names, &[10.0, 10.0, 1.0, 1.0, 1.0, 1.0]);
        e
    }
}

/// A state file that was read but is not text is reported as such, with
/// the offset of the first bad byte, not as a file that "cannot be read".
#[test]
fn a_state_file_that_is_not_text_is_reported_as_not_utf8() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(persist::path_in(dir.path()), b"{\"a\xff\xfe\"}").unwrap();
    let Restore::Corrupt(why) = persist::load(dir.path(), 0) else {
        panic!("corrupt");
    };
    // `{"a` is 3 valid bytes of 7.
    assert!(
        why.contains("not UTF-8 text (invalid byte at offset 3 of 7)"),
        "{why}"
    );
    assert!(!why.contains("cannot read"), "{why}");
}

#[tokio::test(start_paused = true)]
async fn sighup_applies_a_good_file_and_keeps_the_running_one_for_a_bad_one() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_text(dir.path(), &["can0"], "can0", &[]);
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let h = Harness::start(dir.path(), &config, bus).await;
    let mut drive = Drive::new();
    h.play("can0", &drive.steady(0, 6 * S)).await;

    // A bad file: rejected, the running configuration goes on (10 Hz).
    std::fs::write(
        &h.config_path,
        config.replace("wheelbase_m = 2.850", "wheelbase_m = -1"),
    )
    .unwrap();
    h.control.send(Control::Reload).await.unwrap();
    let before = h.bus.sent().len();
    h.play("can0", &drive.steady(6 * S, 7 * S)).await;
    assert_eq!(h.bus.sent().len() - before, 10 * PER_UPDATE);

    // A good file with a 200 ms broadcast period: applied.
    std::fs::write(
        &h.config_path,
        config.replace("update_period_s = 0.1", "update_period_s = 0.2"),
    )
    .unwrap();
    h.control.send(Control::Reload).await.unwrap();
    let before = h.bus.sent().len();
    h.play("can0", &drive.steady(7 * S, 9 * S)).await;
    let sent = h.bus.sent();
    // A new grid from the first frame after the reload (7.00 s): 7.2 .. 8.8 s.
    assert_eq!(sent.len() - before, 9 * PER_UPDATE);
    let gap = sent[sent.len() - 1].at - sent[sent.len() - 1 - PER_UPDATE].at;
    assert_eq!(gap, Duration::from_millis(200));
    let (report, notices) = h.stop().await;
    assert_eq!(report.health.reloads_rejected, 1);
    assert_eq!(report.health.reloads, 1);
    // Same vehicle: the new estimator starts from the last good estimate,
    // CONVERGING from it while its filters settle (3 s from 7.0 s).
    assert_eq!(
        state(&report.last.unwrap()),
        (EstimateState::Converging, Some(StateReason::Restored))
    );
    let reloads: Vec<_> = notices
        .iter()
        .filter(|n| matches!(n, Notice::Reloading | Notice::Ready))
        .collect();
    assert_eq!(
        reloads,
        [
            &Notice::Ready,
            &Notice::Reloading,
            &Notice::Ready,
            &Notice::Reloading,
            &Notice::Ready
        ]
    );
}

#[tokio::test(start_paused = true)]
async fn sigterm_persists_notifies_stopping_and_returns() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_text(dir.path(), &["can0"], "can0", &[]);
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let h = Harness::start(dir.path(), &config, bus).await;
    h.play("can0", &Drive::new().steady(0, 8 * S)).await;
    let file = persist::path_in(dir.path());
    let read =
        || -> StateFile { serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap() };
    // Written at the first VALID (5.1 s: the E2E state machines let the
    // frames through from each message's third); the period (60 s) is not
    // due yet.
    assert_eq!(t_of(&read().estimate), 5100 * MS);
    let (report, notices) = h.stop().await;
    assert_eq!(
        Some(read().estimate),
        report.last_good,
        "the last at SIGTERM"
    );
    assert_eq!(report.health.persisted, 2);
    assert_eq!(notices.last(), Some(&Notice::Stopping));
}

#[tokio::test(start_paused = true)]
async fn supervision_counts_error_frames_drops_and_bad_frames_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let h = Harness::start(
        dir.path(),
        &config_text(dir.path(), &["can0"], "can0", &[]),
        bus,
    )
    .await;
    let mut drive = Drive::new();
    h.play("can0", &drive.steady(0, S)).await;
    let t = T0 + S;
    let err = |class: u32, ctrl: u8| {
        CanFrame::new(class, true, &[0, ctrl, 0, 0, 0, 0, 0, 0], FrameKind::Error).unwrap()
    };
    h.bus.push("can0", t, err(0x40, 0)); // bus-off
    h.bus.push("can0", t, err(0x04, 0x20)); // TX error-passive
    h.bus.push("can0", t, err(0x100, 0)); // restarted
    // A short suspension frame, an unknown ID (filtered by the "kernel").
    h.bus.push(
        "can0",
        t,
        CanFrame::classic(0x200, false, &[1, 2, 3, 4]).unwrap(),
    );
    h.bus
        .push("can0", t, CanFrame::classic(0x123, false, &[0; 8]).unwrap());
    // The kernel reports 5, then 12 frames lost in total.
    for dropped in [5, 12] {
        h.bus.push_received(
            "can0",
            Received {
                t_ns: Some(t),
                frame: drive.imu(),
                dropped: Some(dropped),
            },
        );
    }
    // Random junk on the input IDs: any length, any bytes, FD too.
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        x
    };
    for _ in 0..2000 {
        let r = next();
        let id = [0x200, 0x210, 0x300][(r % 3) as usize];
        let len = [0, 1, 7, 8, 12, 64][((r >> 8) % 6) as usize];
        let data: Vec<u8> = (0..len)
            .map(|i| (r >> (i % 56)) as u8 ^ (i as u8))
            .collect();
        let kind = if len > 8 {
            FrameKind::Fd {
                brs: true,
                esi: false,
            }
        } else {
            FrameKind::Classic
        };
        h.bus
            .push("can0", t, CanFrame::new(id, false, &data, kind).unwrap());
    }
    h.play("can0", &drive.steady(1000 * MS, 2 * S)).await;
    let (report, _) = h.stop().await;
    assert_eq!(report.health.bus_off, 1);
    assert_eq!(report.health.error_passive, 1);
    assert_eq!(report.health.restarted, 1);
    assert_eq!(report.counters.error_frames, 3);
    assert!(report.counters.wrong_length >= 1);
    assert_eq!(report.counters.unknown_id, 0);
    assert_eq!(report.health.kernel_drops, 12);
    // Still broadcasting to the end (2 s: updates 0.1 .. 1.9 s).
    assert_eq!(report.health.tx_sent, 19 * PER_UPDATE as u64);
}

/// The candump log of `frames`, as `replay` reads it.
fn candump(frames: &[(u64, CanFrame)]) -> Vec<u8> {
    let mut out = Vec::new();
    {
        let mut w = LogWriter::new(&mut out);
        let can0 = IfName::new("can0").unwrap();
        for (t, f) in frames {
            w.write_frame(*t, &can0, f).unwrap();
        }
        w.flush().unwrap();
    }
    out
}

#[tokio::test(start_paused = true)]
async fn daemon_publishes_what_replay_does_for_the_same_frames() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_text(dir.path(), &["can0"], "can0", &[]);
    // 10 s with a gap in the suspension and a frozen counter, so that
    // DEGRADED and the timer path are part of the comparison.
    let frames = Drive::new().ticks(0, 10 * S, |t| {
        if (4 * S..4300 * MS).contains(&t) {
            None
        } else {
            Some((6 * S..6200 * MS).contains(&t))
        }
    });
    let log = candump(&frames);

    let config_path = dir.path().join("inertiad.toml");
    std::fs::write(&config_path, &config).unwrap();
    let (_, gateway) = daemon::load(&config_path).unwrap();
    let mut replayed = Vec::new();
    replay_into(gateway, &log[..], Path::new("drive.log"), |e| {
        if let Event::Estimate(e) = e {
            replayed.push(serde_json::to_string(&e).unwrap());
        }
        Ok(())
    })
    .unwrap();
    assert_eq!(replayed.len(), 99, "updates at 0.1 .. 9.9 s");

    let bus = MemoryBus::with_interfaces(&["can0"]);
    let mut h = Harness::start(dir.path(), &config, bus).await;
    h.play("can0", &frames).await;
    let live: Vec<String> = h
        .drain()
        .iter()
        .map(|e| serde_json::to_string(e).unwrap())
        .collect();
    h.stop().await;
    assert_eq!(live.len(), replayed.len());
    for (k, (a, b)) in live.iter().zip(&replayed).enumerate() {
        assert_eq!(a, b, "estimate {k}");
    }
}

/// The binary itself: without kernel CAN the sockets cannot open, which is a
/// runtime condition (retried), so it runs until SIGTERM and exits 0; a bad
/// configuration exits 78.
#[test]
fn binary_runs_without_can_and_stops_on_sigterm() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("inertiad.toml");
    std::fs::write(
        &config,
        config_text(dir.path(), &["inertiad-test0"], "inertiad-test0", &[]),
    )
    .unwrap();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_inertiad"))
        .args(["run", "--config"])
        .arg(&config)
        .env("INERTIAD_LOG", "info")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    let pid = nix::unistd::Pid::from_raw(i32::try_from(child.id()).unwrap());
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
    let out = child.wait_with_output().unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{log}");
    assert!(log.contains("cannot open; retrying"), "{log}");
    assert!(log.contains("stopping"), "{log}");
    // Persist failures are counted where the other counters are.
    for message in ["statistics", "stopped"] {
        let line = log
            .lines()
            .find(|l| l.contains(&format!(" {message} ")))
            .unwrap_or_else(|| panic!("a {message} line: {log}"));
        assert!(
            line.contains("persisted=0") && line.contains("persist_failures=0"),
            "{line}"
        );
    }

    std::fs::write(&config, "[vehicle]\nname = 1\n").unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_inertiad"))
        .args(["run", "--config"])
        .arg(&config)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(78));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
}

/// The binary on an interface that exists (`lo`): on a kernel without CAN
/// the socket itself fails (`EAFNOSUPPORT`), and the daemon says once per
/// link which modules are missing and that it retries every 30 s. (On a
/// kernel with CAN, `lo` is not a CAN device and the test checks nothing.)
#[test]
fn binary_on_a_kernel_without_can_names_the_missing_modules() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("inertiad.toml");
    std::fs::write(&config, config_text(dir.path(), &["lo"], "lo", &[])).unwrap();
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_inertiad"))
        .args(["run", "--config"])
        .arg(&config)
        .env("INERTIAD_LOG", "info")
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    let pid = nix::unistd::Pid::from_raw(i32::try_from(child.id()).unwrap());
    nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).unwrap();
    let out = child.wait_with_output().unwrap();
    let log = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{log}");
    if !log.contains("os error 97") {
        eprintln!("this kernel has CAN; nothing to check");
        return;
    }
    let hints: Vec<_> = log
        .lines()
        .filter(|l| l.contains("the kernel has no CAN support"))
        .collect();
    assert_eq!(hints.len(), 2, "once per link: {log}");
    for h in hints {
        assert!(
            h.contains("can and can_raw") && h.contains("vcan") && h.contains("retry_in_s=30"),
            "{h}"
        );
    }
    assert!(!log.contains("cannot open; retrying"), "{log}");
}

/// A 72-signal `VEH_Status` and a 70-signal `VIPE_Mass` (multiplexed extra
/// signals that carry no role): the daemon reads and broadcasts as with the
/// reference DBCs, the same estimates to the bit, no panic.
#[tokio::test(start_paused = true)]
async fn messages_with_many_signals_run_as_the_reference_dbcs() {
    let mut runs = Vec::new();
    for wide in [true, false] {
        let dir = tempfile::tempdir().unwrap();
        let mut extra = Vec::new();
        let (wide_in, wide_out) = (dir.path().join("in.dbc"), dir.path().join("out.dbc"));
        std::fs::write(&wide_in, inertiad_testkit::wide_input_dbc()).unwrap();
        std::fs::write(&wide_out, inertiad_testkit::wide_output_dbc()).unwrap();
        let (in_path, out_path) = (repo("dbc/reference_vehicle.dbc"), repo("dbc/inertiad.dbc"));
        let (from_in, from_out) = (
            format!("input_dbc = \"{}\"", in_path.display()),
            format!("output_dbc = \"{}\"", out_path.display()),
        );
        let (to_in, to_out) = (
            format!("input_dbc = \"{}\"", wide_in.display()),
            format!("output_dbc = \"{}\"", wide_out.display()),
        );
        if wide {
            extra.push((from_in.as_str(), to_in.as_str()));
            extra.push((from_out.as_str(), to_out.as_str()));
        }
        let config = config_text(dir.path(), &["can0"], "can0", &extra);
        let bus = MemoryBus::with_interfaces(&["can0"]);
        let mut h = Harness::start(dir.path(), &config, bus).await;
        h.play("can0", &Drive::new().steady(0, 3 * S)).await;
        let estimates = h.drain();
        let sent = h.bus.sent();
        let (report, _) = h.stop().await;
        assert_eq!(
            report.counters.decode_errors + report.counters.wrong_length,
            0
        );
        assert_eq!(
            sent.len(),
            estimates.len() * PER_UPDATE,
            "seven frames an update"
        );
        runs.push(estimates);
    }
    assert!(!runs[0].is_empty());
    assert_eq!(runs[0], runs[1]);
}

/// The boarding ledger travels in the state file beside the estimate, and
/// a file of an earlier version, without one, still loads.
#[test]
fn the_state_file_keeps_the_boarding_ledger() {
    use inertiad::estimator::seat_evidence::ledger::{Ledger, Record};
    let dir = tempfile::tempdir().unwrap();
    let e = Drive::new().some_estimate();
    let mut ledger = Ledger::unknown(6);
    ledger.records[0] = Some(Record {
        mass_kg: 81.5,
        var_kg2: 3.25,
    });
    persist::save(dir.path(), 7, "test", &e, Some(&ledger)).unwrap();
    let Restore::Found(back, Some(l)) = persist::load(dir.path(), 7) else {
        panic!("the estimate and its ledger are found");
    };
    assert_eq!(*back, e);
    assert_eq!(l, ledger);
    persist::save(dir.path(), 7, "test", &e, None).unwrap();
    let text = std::fs::read_to_string(persist::path_in(dir.path())).unwrap();
    assert!(!text.contains("ledger"), "no ledger, no key: {text}");
    assert!(matches!(
        persist::load(dir.path(), 7),
        Restore::Found(_, None)
    ));
}

/// A log writer into a shared buffer, for the lines a test expects.
#[derive(Clone, Default)]
struct Lines(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

impl std::io::Write for Lines {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Broadcasts the interface refuses for good (EINVAL: an FD frame on a
/// classic interface) are all counted, but logged once per 10 s with the
/// number refused since: 2 s of refusals (100 frames) give one line, and
/// the line 10 s later counts the 549 refused between.
#[tokio::test(start_paused = true)]
async fn refused_broadcasts_are_counted_and_logged_at_most_every_ten_seconds() {
    let lines = Lines::default();
    let writer = lines.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_writer(move || writer.clone())
        .with_ansi(false)
        .finish();
    let _guard = tracing::subscriber::set_default(subscriber);
    let dir = tempfile::tempdir().unwrap();
    let bus = MemoryBus::with_interfaces(&["can0", "can1"]);
    let h = Harness::start(
        dir.path(),
        &config_text(dir.path(), &["can0"], "can1", &[]),
        bus,
    )
    .await;
    h.bus.fail_sends(100_000, libc::EINVAL);
    let mut drive = Drive::new();
    h.play("can0", &drive.steady(0, 2 * S)).await;
    let count = |lines: &Lines| {
        let text = String::from_utf8(lines.0.lock().unwrap().clone()).unwrap();
        text.lines()
            .filter(|l| l.contains("cannot send"))
            .map(str::to_owned)
            .collect::<Vec<_>>()
    };
    assert_eq!(count(&lines).len(), 1, "{:?}", count(&lines));
    h.play("can0", &drive.steady(2 * S, 12 * S)).await;
    let seen = count(&lines);
    assert_eq!(seen.len(), 2, "{seen:?}");
    let (report, _) = h.stop().await;
    assert_eq!(report.health.tx_sent, 0);
    assert_eq!(report.health.tx_dropped, report.health.tx_dropped.max(550));
    assert!(
        seen[1].contains("refused_since_last_warning="),
        "{}",
        seen[1]
    );
}

/// The test's SecOC key (never a real one).
const SECOC_KEY: [u8; 16] = *b"daemon-test-key!";

/// The reference configuration with the seat-belt message secured in
/// Toyota's layout (its 8-byte frame: 4 payload bytes, 4 of SecOC).
fn secured_belts_config(dir: &Path) -> String {
    config_text(dir, &["can0"], "can0", &[]) + "\n[can.seat_belts.secoc]\nlayout = \"toyota\"\n"
}

/// Seat-belt frames every 100 ms from `from` to `to` (ns after T0), E2E
/// protected and secured in trip `trip` from message counter `k0`: what
/// the body controller would send after a start in step with the daemon.
fn secured_belts(config: &str, trip: u16, from: u64, to: u64, k0: u64) -> Vec<(u64, CanFrame)> {
    use inertiad::estimator::input::{Sample, SensorReading, Switches};
    use inertiad::frame::FrameKind as Kind;
    use inertiad_can::e2e::secoc::{SecOc, SecOcConfig, ToyotaFreshness};
    let config = Config::from_toml_str(config, "test").unwrap();
    let text = std::fs::read_to_string(repo("dbc/reference_vehicle.dbc")).unwrap();
    let db = Database::from_dbc_str(&text, "reference_vehicle.dbc").unwrap();
    let mut map = InputMap::new(&config, db).unwrap();
    let secoc = SecOc::new(SecOcConfig::toyota(0x320), &SECOC_KEY).unwrap();
    let mut out = Vec::new();
    let mut t = from;
    let mut k = k0;
    while t < to {
        let (frame, _) = map
            .encode(&SensorReading {
                sample: Sample::SeatBelts(Switches::new(5)),
                alive_counter: Some(k),
            })
            .unwrap()
            .unwrap();
        let mut data = frame.data().to_vec();
        let payload = data[..4].to_vec();
        let fv = ToyotaFreshness {
            trip,
            reset: (k / 256) as u32,
            message: (k % 256) as u8,
        };
        secoc.protect(&payload, fv.value(), &mut data).unwrap();
        out.push((
            T0 + t + 5 * MS,
            CanFrame::new(frame.id, false, &data, Kind::Classic).unwrap(),
        ));
        k += 1;
        t += 100 * MS;
    }
    out
}

fn merged(mut a: Vec<(u64, CanFrame)>, b: Vec<(u64, CanFrame)>) -> Vec<(u64, CanFrame)> {
    a.extend(b);
    a.sort_by_key(|(t, _)| *t);
    a
}

/// With a secured input the trip counter is kept in the state directory
/// (`secoc-trip.json`, a missing file reading as 0) and is one more at each
/// start: a daemon restarted after a first run verifies the senders of the
/// new trip, and rejects every frame of a capture of the first run.
#[tokio::test(start_paused = true)]
async fn a_restarted_daemon_starts_the_next_trip_and_rejects_the_last_ones_frames() {
    let dir = tempfile::tempdir().unwrap();
    let config = secured_belts_config(dir.path());
    let mut keys = SecOcKeys::new(0);
    keys.insert("inertiad-secoc-key", SECOC_KEY);
    assert_eq!(persist::load_trip(dir.path()), Ok(0));
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let h = Harness::start_with_keys(dir.path(), &config, bus.clone(), keys.clone()).await;
    assert_eq!(persist::load_trip(dir.path()), Ok(1));
    let first_trip = secured_belts(&config, 1, 0, 3 * S, 0);
    let n = first_trip.len() as u64;
    h.play(
        "can0",
        &merged(Drive::new().steady(0, 3 * S), first_trip.clone()),
    )
    .await;
    let (report, _) = h.stop().await;
    assert_eq!(report.counters.secoc_failed(), 0, "{:?}", report.counters);

    let h = Harness::start_with_keys(dir.path(), &config, bus.clone(), keys.clone()).await;
    assert_eq!(persist::load_trip(dir.path()), Ok(2));
    // The first run's capture, then the second trip's own frames.
    let capture: Vec<_> = first_trip.iter().map(|(t, f)| (*t, *f)).collect();
    let second_trip = secured_belts(&config, 2, 3 * S, 6 * S, 0);
    let m = second_trip.len() as u64;
    h.play(
        "can0",
        &merged(Drive::new().steady(0, 6 * S), merged(capture, second_trip)),
    )
    .await;
    let (report, _) = h.stop().await;
    let c = report.counters;
    assert_eq!(c.secoc_failed(), n, "the capture's {n} frames: {c:?}");
    assert!(m >= 30);
    assert_eq!(c.secoc_mac + c.secoc_freshness + c.secoc_replayed, n);
    // The key is in no file of the state directory.
    for entry in std::fs::read_dir(dir.path()).unwrap() {
        let bytes = std::fs::read(entry.unwrap().path()).unwrap();
        assert!(!bytes.windows(16).any(|w| w == SECOC_KEY));
    }
    // A trip file of an older version, without the counter, reads as 0.
    std::fs::write(dir.path().join(persist::TRIP_FILE), "{\"format\": 1}").unwrap();
    assert_eq!(persist::load_trip(dir.path()), Ok(0));
}

/// Toyota's synchronisation message (`[can.secoc_sync]`, docs/e2e.md): the
/// daemon takes a newer one's counters, so the sender's frames at them
/// verify, and keeps them in the state directory (`secoc-sync.json`).
/// Restarted (trip 2), the same message again moves nothing (the sender's
/// frames at those counters stay refused: they may have been seen), an
/// older one is refused as stale, and the sender's next reset counter is
/// taken and kept.
#[tokio::test(start_paused = true)]
async fn the_daemon_keeps_the_synchronisation_counters_and_takes_only_newer_ones_after_a_restart() {
    use inertiad_can::e2e::secoc::{SyncCounters, ToyotaSync};
    let dir = tempfile::tempdir().unwrap();
    let config = secured_belts_config(dir.path()) + "\n[can.secoc_sync]\n";
    let mut keys = SecOcKeys::new(0);
    keys.insert("inertiad-secoc-key", SECOC_KEY);
    let sync = |t: u64, trip: u16, reset: u32| {
        let data = ToyotaSync::new(0x0F, &SECOC_KEY)
            .frame(SyncCounters { trip, reset })
            .unwrap();
        (T0 + t, CanFrame::classic(0x0F, false, &data).unwrap())
    };
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let h = Harness::start_with_keys(dir.path(), &config, bus.clone(), keys.clone()).await;
    assert_eq!(persist::load_sync(dir.path()), Ok(None));
    // The car's trip 7, reset 3: its frames from message counter 0.
    let belts = secured_belts(&config, 7, S, 4 * S, 3 * 256);
    let n = belts.len() as u64;
    h.play(
        "can0",
        &merged(
            Drive::new().steady(0, 4 * S),
            merged(vec![sync(S, 7, 3)], belts),
        ),
    )
    .await;
    let (report, _) = h.stop().await;
    let c = report.counters;
    assert_eq!(
        (c.secoc_sync, c.secoc_verified, c.secoc_failed()),
        (1, n, 0),
        "{c:?}"
    );
    assert_eq!(
        persist::load_sync(dir.path()),
        Ok(Some(SyncCounters { trip: 7, reset: 3 }))
    );

    let h = Harness::start_with_keys(dir.path(), &config, bus.clone(), keys.clone()).await;
    assert_eq!(persist::load_trip(dir.path()), Ok(2));
    let same = secured_belts(&config, 7, 5 * S, 6 * S, 3 * 256 + 40);
    let next = secured_belts(&config, 7, 6 * S, 9 * S, 4 * 256);
    let (m, k) = (same.len() as u64, next.len() as u64);
    let frames = merged(
        merged(
            vec![sync(5 * S - MS, 7, 3), sync(6 * S - 2 * MS, 7, 2)],
            same,
        ),
        merged(vec![sync(6 * S - MS, 7, 4)], next),
    );
    h.play("can0", &merged(Drive::new().steady(0, 9 * S), frames))
        .await;
    let (report, _) = h.stop().await;
    let c = report.counters;
    assert_eq!(
        (c.secoc_sync, c.secoc_sync_stale, c.secoc_sync_failed),
        (2, 1, 0),
        "the same message, an older one refused, the next taken: {c:?}"
    );
    assert_eq!((c.secoc_failed(), c.secoc_verified), (m, k), "{c:?}");
    assert_eq!(
        persist::load_sync(dir.path()),
        Ok(Some(SyncCounters { trip: 7, reset: 4 }))
    );
}

/// A secured input without its key is a configuration error at start:
/// the daemon does not start (no READY), naming the input's key.
#[tokio::test(start_paused = true)]
async fn a_secured_input_without_its_key_stops_the_start() {
    let dir = tempfile::tempdir().unwrap();
    let config_path = dir.path().join("inertiad.toml");
    std::fs::write(&config_path, secured_belts_config(dir.path())).unwrap();
    let (loaded, gateway) = daemon::load(&config_path).unwrap();
    let notifier = RecordingNotifier::default();
    let (_control, rx) = mpsc::channel(8);
    let report = daemon::run_daemon(
        loaded,
        gateway,
        MemoryBus::with_interfaces(&["can0"]),
        TokioClock::starting_at(T0),
        notifier.clone(),
        rx,
        Options::new(config_path),
    )
    .await;
    let e = report.config_error.expect("a configuration error");
    assert!(
        e.contains("can.seat_belts.secoc.key") && e.contains("inertiad-secoc-key"),
        "{e}"
    );
    assert!(!notifier.notices().contains(&Notice::Ready));
}

/// A reload keeps the secured inputs' freshness and keys: the senders go on
/// from where they were (message counter 20, beyond the window of a
/// receiver that started afresh), and every frame is verified.
#[tokio::test(start_paused = true)]
async fn a_reload_keeps_the_secured_inputs_freshness() {
    let dir = tempfile::tempdir().unwrap();
    let config = secured_belts_config(dir.path());
    let mut keys = SecOcKeys::new(0);
    keys.insert("inertiad-secoc-key", SECOC_KEY);
    let bus = MemoryBus::with_interfaces(&["can0"]);
    let h = Harness::start_with_keys(dir.path(), &config, bus, keys).await;
    let mut drive = Drive::new();
    h.play(
        "can0",
        &merged(
            drive.steady(0, 2 * S),
            secured_belts(&config, 1, 0, 2 * S, 0),
        ),
    )
    .await;
    std::fs::write(
        &h.config_path,
        config.replace("update_period_s = 0.1", "update_period_s = 0.2"),
    )
    .unwrap();
    h.control.send(Control::Reload).await.unwrap();
    h.play(
        "can0",
        &merged(
            drive.steady(2 * S, 4 * S),
            secured_belts(&config, 1, 2 * S, 4 * S, 20),
        ),
    )
    .await;
    let (report, _) = h.stop().await;
    assert_eq!(report.health.reloads, 1);
    let c = report.counters;
    assert_eq!((c.secoc_failed(), c.secoc_verified), (0, 40), "{c:?}");
}

/// The UDS server's DTCs (`dtcs.bin` in the state directory) follow each
/// input message's protection: 2 s of suspension frames with a wrong CRC
/// fail the suspension's E2E DTC (U1100-82), and 2 s of secured belt frames
/// of another trip (stale freshness) the belts' SecOC DTC (U1103-83); the
/// acceleration's E2E DTC passed throughout, and its SecOC DTC (it has no
/// SecOC) was never tested. The statuses are ISO 14229-1 D.2's, by hand.
#[tokio::test(start_paused = true)]
async fn the_e2e_and_secoc_dtcs_follow_each_inputs_protection() {
    use inertiad::diagnostics::dtc::{Dtc, DtcStore};
    use inertiad::estimator::input::InputRole;
    use inertiad::shell::daemon::diagnostics::DTC_FILE;
    let dir = tempfile::tempdir().unwrap();
    let config = secured_belts_config(dir.path());
    let mut keys = SecOcKeys::new(0);
    keys.insert("inertiad-secoc-key", SECOC_KEY);
    let bus = MemoryBus::with_interfaces(&["can0"]);
    // `run`'s UDS server: its ISO-TP sockets cannot open on the memory bus
    // (it retries), but its DTCs are tested and stored all the same.
    let h = Harness::start_with(dir.path(), &config, bus, |o| {
        o.secoc_keys = keys;
        o.diagnostics = true;
    })
    .await;
    let mut drive = Drive::new();
    let good = merged(
        drive.steady(0, 4 * S),
        secured_belts(&config, 1, 0, 4 * S, 0),
    );
    let bad: Vec<_> = drive
        .steady(4 * S, 6 * S)
        .into_iter()
        .map(|(t, f)| {
            if f.id != 0x200 {
                return (t, f);
            }
            let mut data = f.data().to_vec();
            data[0] ^= 0x5A;
            (t, CanFrame::classic(f.id, false, &data).unwrap())
        })
        .collect();
    let bad = merged(bad, secured_belts(&config, 7, 4 * S, 6 * S, 40));
    h.play("can0", &merged(good, bad)).await;
    let (report, _) = h.stop().await;
    assert!(report.counters.e2e_crc >= 150, "{:?}", report.counters);
    let bytes = std::fs::read(dir.path().join(DTC_FILE)).unwrap();
    let dtcs = DtcStore::from_bytes(&bytes).unwrap();
    // Failed now, this cycle, pending, confirmed, since the clear, warning;
    // completed: 0xAF.
    assert_eq!(dtcs.status(Dtc::e2e(InputRole::Suspension)), 0xAF);
    assert_eq!(dtcs.status(Dtc::secoc(InputRole::SeatBelts)), 0xAF);
    // Completed, never failed: 0x00.
    assert_eq!(dtcs.status(Dtc::e2e(InputRole::Acceleration)), 0x00);
    assert_eq!(dtcs.status(Dtc::e2e(InputRole::VehicleStatus)), 0x00);
    // Never tested since the clear, nor this cycle: 0x50.
    assert_eq!(dtcs.status(Dtc::secoc(InputRole::Acceleration)), 0x50);
}
