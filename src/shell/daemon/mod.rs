//! `inertiad run`: the live daemon around the sans-IO [`Gateway`].
//!
//! Owns: the loop and its timers (what drives the gateway when the bus is
//! silent, the start-up broadcasts, the watchdog), the time base of the
//! frames, start-up and stop, and the journal line of each change of the
//! estimate's state. Each of its other jobs has a module of its own:
//! `configuration` (loading, reload), `logging` (the subscriber), `links`
//! (open, `ENETDOWN` kept, `ENODEV` reopened with backoff), `tx` (the
//! transmit queue: bounded `ENOBUFS` retries that never hold up reception),
//! `stats` (counters and their journal lines) and `persistence` (when the
//! last good estimate is written, and the restore; the file is
//! [`persist`]'s). The estimate itself, the frame checks and the broadcast
//! schedule are the gateway's.
//!
//! # The loop
//!
//! One task `select!`s over the control channel (signals), the bus and one
//! timer at the earliest deadline; after every branch it runs the timers
//! that are due, hands the gateway's frames to the transmit queue and sends
//! what it can without waiting. It is generic over [`CanBus`], [`Clock`]
//! and [`Notifier`], so tests run it over [`bus::MemoryBus`] under tokio's
//! paused clock.
//!
//! # Time
//!
//! Frames carry their kernel receive stamps (`CLOCK_REALTIME`), and the
//! gateway's own timeouts use the same clock, through a [`TimeBase`] that
//! absorbs wall-clock steps and keeps time non-decreasing. The gateway runs
//! an update when a frame stamped at or after its instant arrives; when none
//! does, the timer runs it [`LATE_FRAME_GRACE`] after the instant, so that
//! frames stamped before the instant but read a little later still count
//! in it. Hence, for the same frames, the daemon publishes exactly what
//! `inertiad replay` does. The broadcast grid starts with the first frame,
//! as in replay. Before it, the daemon broadcasts on its own timer, every
//! update period from start-up (and from a reload), what the estimator has
//! to say without inputs: INIT (`waiting_for_inputs`), or CONVERGING
//! (`restored`) with a restored estimate, so that a receiver can tell
//! "up, sensors missing" from "not running". These start-up broadcasts
//! advance the alive counter like any other, so the daemon's
//! `AliveCounter` runs ahead of replay's by their number; every estimate
//! from the first frame on is replay's. Once started, the grid runs on
//! through missing inputs (DEGRADED) and lost links (sent again as soon as
//! the output is open).
//! Watchdog, persistence, statistics and reconnection run on tokio's
//! monotonic clock.

pub mod bus;
pub mod clock;
mod configuration;
pub mod diagnostics;
mod isotp;
mod links;
mod logging;
#[cfg(any(test, feature = "internals"))]
pub mod memory_bus;
pub mod notify;
pub mod persist;
mod persistence;
pub mod signals;
pub mod socketcan;
mod stats;
pub mod supervision;
mod tx;

pub use configuration::{Loaded, load};

use super::ShellError;
use super::load::DEFAULT_CONFIG_PATH;
use crate::config::Config;
use crate::estimator::estimate::{Estimate, EstimateState, StateReason};
use crate::gateway::{Counters, Gateway, Output};
use bus::{CanBus, Fault, Link, Received};
use clock::{Clock, TimeBase};
use links::{LinkState, Slot, slots_for};
use notify::{Notice, Notifier};
use persistence::PersistSchedule;
use signals::Control;
use stats::STATS_PERIOD;
use std::io;
use std::path::{Path, PathBuf};
use std::time::Duration;
use supervision::Health;
use tokio::sync::mpsc;
use tokio::time::Instant;
use tracing::{error, info, warn};
use tx::TxQueue;

/// The target of every event the daemon logs, whichever of its modules
/// logs it: one name for `INERTIAD_LOG` directives and the journal's
/// `TARGET` field.
const LOG_TARGET: &str = module_path!();

/// How long after an update's instant the timer runs it when no frame has
/// done so: frames stamped before the instant but read up to this late are
/// still counted in it.
pub const LATE_FRAME_GRACE: Duration = Duration::from_millis(20);

/// How the loop is run.
#[derive(Debug, Clone)]
pub struct Options {
    /// The configuration file, re-read on [`Control::Reload`].
    pub config_path: PathBuf,
    /// systemd's watchdog interval (`WATCHDOG_USEC`); pinged at half of it.
    pub watchdog: Option<Duration>,
    /// Period of the statistics log.
    pub stats_period: Duration,
    /// Every published estimate is also sent here (tests, tools).
    pub estimates: Option<mpsc::UnboundedSender<Estimate>>,
    /// Serve `[diagnostics]` on the kernel's ISO-TP sockets (`run`; the
    /// in-memory tests leave it off).
    pub diagnostics: bool,
    /// The SecurityAccess secret's file (`run --uds-key`), instead of the
    /// systemd credential.
    pub uds_key: Option<PathBuf>,
    /// The secured inputs' keys (`run` reads the credentials); the trip
    /// counter is the state directory's, set at start.
    pub secoc_keys: crate::gateway::SecOcKeys,
}

impl Options {
    /// Defaults for `config_path`: no watchdog, statistics every minute.
    #[must_use]
    pub fn new(config_path: PathBuf) -> Self {
        Self {
            config_path,
            watchdog: None,
            stats_period: STATS_PERIOD,
            estimates: None,
            diagnostics: false,
            uds_key: None,
            secoc_keys: crate::gateway::SecOcKeys::default(),
        }
    }
}

/// What the daemon reports when it stops.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Gateway counters, summed over reloads.
    pub counters: Counters,
    /// The shell's counters.
    pub health: Health,
    /// The last published estimate.
    pub last: Option<Estimate>,
    /// The last VALID estimate (what was persisted).
    pub last_good: Option<Estimate>,
    /// The estimate restored at start, if any.
    pub restored: Option<Estimate>,
    /// Set when the daemon stopped at start-up because the kernel refused an
    /// interface name (`EINVAL`): a configuration error, exit 78.
    pub config_error: Option<String>,
}

/// `inertiad run`: load `config` (default `/etc/inertiad/inertiad.toml`),
/// open the sockets and run until SIGTERM. A bad configuration is an error
/// (exit 78); a missing interface is not (it is retried).
pub fn run(config: Option<&Path>, uds_key: Option<&Path>) -> Result<(), ShellError> {
    let path = config.map_or_else(|| PathBuf::from(DEFAULT_CONFIG_PATH), Path::to_path_buf);
    let _tracing = logging::init_tracing();
    let (loaded, gateway) = load(&path)?;
    let secoc_keys =
        super::load::secoc_keys(&loaded.config, super::load::SecOcKeySource::Credentials)?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .map_err(|e| ShellError::Internal(format!("cannot start the runtime: {e}")))?;
    runtime.block_on(async {
        let (tx, rx) = mpsc::channel(8);
        signals::listen(tx)
            .map_err(|e| ShellError::Internal(format!("cannot install signal handlers: {e}")))?;
        let mut options = Options::new(path);
        options.watchdog = notify::watchdog_interval();
        options.diagnostics = true;
        options.uds_key = uds_key.map(Path::to_path_buf);
        options.secoc_keys = secoc_keys;
        let report = run_daemon(
            loaded,
            gateway,
            socketcan::SocketCanBus::new(),
            clock::SystemClock,
            notify::SystemdNotifier,
            rx,
            options,
        )
        .await;
        stats::log_stopped(&report);
        report
            .config_error
            .map_or(Ok(()), |e| Err(ShellError::Config(e)))
    })
}

/// Run the daemon loop until [`Control::Shutdown`] (or until the control
/// channel closes): start from the state file, open the links, notify
/// READY, then serve. Never fails: every runtime condition is handled.
pub async fn run_daemon<B: CanBus, C: Clock, N: Notifier>(
    loaded: Loaded,
    gateway: Gateway,
    bus: B,
    clock: C,
    notifier: N,
    mut control: mpsc::Receiver<Control>,
    options: Options,
) -> Report {
    let mut d = Daemon::new(loaded, gateway, bus, clock, notifier, options);
    d.start();
    if let Some(e) = d.config_error.take() {
        error!(error = %e, "configuration error; not starting");
        let mut report = d.shutdown();
        report.config_error = Some(e);
        return report;
    }
    // Whether the loop has let the socket readers run since the gateway's
    // timer update fell due.
    let mut yielded = false;
    loop {
        let deadline = d.next_deadline();
        tokio::select! {
            biased;
            c = control.recv() => match c {
                Some(Control::Reload) => d.reload(),
                Some(Control::Shutdown) | None => break,
            },
            // Before the bus: a tester's request is rare and quick, and must
            // be answered within P2 even when frames queue up behind it.
            request = diagnostics_recv(d.diag.as_mut()) => {
                let todo = d.diag.as_mut().map(|g| g.on_request(request)).unwrap_or_default();
                d.carry_out(todo);
            }
            built = diagnostics::rebuild_done(d.rebuilding.as_mut()) => d.rebuilt(built),
            (link, result) = d.bus.recv() => {
                yielded = false;
                d.on_receive(link, result);
            }
            () = tokio::time::sleep_until(deadline) => {
                if d.gateway_timer_due() && !yielded {
                    // A loop stalled while runnable (a busy CPU) finds the
                    // deadline past and the channel empty while frames wait
                    // in the sockets: let the readers run (yield_now defers
                    // us until the runtime has polled its I/O driver) and
                    // take what they bring before the timer's update.
                    yielded = true;
                    tokio::task::yield_now().await;
                    continue;
                }
                yielded = false;
                d.on_gateway_timer();
            }
        }
        d.on_timers();
    }
    d.shutdown()
}

struct Daemon<B, C, N> {
    bus: B,
    clock: C,
    notifier: N,
    options: Options,
    loaded: Loaded,
    gateway: Gateway,
    hash: u64,
    /// The identifiers the input links read (their kernel filters).
    input_ids: Vec<(u32, bool)>,
    slots: Vec<Slot>,
    tx: TxQueue,
    health: Health,
    /// The counters of the gateways reloads replaced.
    retired: Counters,
    time: TimeBase,
    last: Option<Estimate>,
    last_state: Option<(EstimateState, Option<StateReason>)>,
    /// The synchronisation message's counters in the state directory (or
    /// the floor read from it), to write them when the gateway takes newer
    /// ones.
    sync_kept: Option<inertiad_can::e2e::secoc::SyncCounters>,
    last_good: Option<Estimate>,
    restored: Option<Estimate>,
    persistence: PersistSchedule,
    /// Before the first frame: when the next start-up broadcast is due.
    next_idle: Instant,
    next_stats: Instant,
    next_watchdog: Option<Instant>,
    /// The status line systemd shows last sent.
    status: String,
    /// An interface name the kernel refused at start-up.
    config_error: Option<String>,
    /// The UDS server, when `[diagnostics]` is enabled.
    diag: Option<diagnostics::Diagnostics>,
    /// Estimates published, for DID 0x0130.
    published: u64,
    /// A new estimator being built for the UDS server's actions.
    rebuilding: Option<diagnostics::Rebuild>,
    /// The sensor-offset overlay's writes, in the order they were asked
    /// for ([`diagnostics::OverlayWrites`]).
    overlay_writes: std::sync::Arc<diagnostics::OverlayWrites>,
}

/// The next diagnostic request; pending for ever without a server.
async fn diagnostics_recv(
    diag: Option<&mut diagnostics::Diagnostics>,
) -> (crate::diagnostics::Addressing, io::Result<Vec<u8>>) {
    match diag {
        Some(d) => d.recv().await,
        None => std::future::pending().await,
    }
}

/// The gateway's update period, for the start-up broadcasts.
fn update_period(config: &Config) -> Duration {
    Duration::try_from_secs_f64(config.estimator.update_period_s)
        .unwrap_or(Duration::from_millis(100))
}

impl<B: CanBus, C: Clock, N: Notifier> Daemon<B, C, N> {
    fn new(
        loaded: Loaded,
        gateway: Gateway,
        bus: B,
        clock: C,
        notifier: N,
        options: Options,
    ) -> Self {
        let now = Instant::now();
        Self {
            hash: loaded.config.vehicle_hash(),
            input_ids: gateway.input_ids(),
            slots: slots_for(&loaded.config),
            persistence: PersistSchedule::new(now, &loaded.config),
            next_idle: now + update_period(&loaded.config),
            next_stats: now + options.stats_period,
            next_watchdog: options.watchdog.map(|_| now),
            bus,
            clock,
            notifier,
            options,
            loaded,
            gateway,
            tx: TxQueue::default(),
            health: Health::default(),
            retired: Counters::default(),
            time: TimeBase::default(),
            last: None,
            last_state: None,
            sync_kept: None,
            last_good: None,
            restored: None,
            status: String::new(),
            config_error: None,
            diag: None,
            published: 0,
            rebuilding: None,
            overlay_writes: std::sync::Arc::default(),
        }
    }

    fn start(&mut self) {
        info!(
            config = %self.loaded.source,
            vehicle = %self.loaded.config.vehicle.name,
            vehicle_hash = %persist::tag(self.hash),
            seed = self.loaded.config.estimator.seed,
            "starting"
        );
        if let Err(e) = self.start_trip() {
            self.config_error = Some(e);
            return;
        }
        self.restore_from_file();
        self.start_diagnostics();
        self.time.observe(self.clock.now_ns(), Instant::now());
        for i in 0..self.slots.len() {
            self.try_open(i);
            if self.config_error.is_some() {
                return;
            }
        }
        self.update_status();
        self.notifier.notify(Notice::Ready);
    }

    /// With secured inputs: the next trip counter from the state directory
    /// (written before any frame is verified), and the keys with it in the
    /// gateway. The key itself is never logged.
    fn start_trip(&mut self) -> Result<(), String> {
        if !super::load::has_secoc(&self.loaded.config) {
            return Ok(());
        }
        let dir = PathBuf::from(&self.loaded.config.daemon.state_directory);
        let trip = persist::next_trip(&dir)?;
        let mut keys = self.options.secoc_keys.clone();
        keys.trip = trip;
        // A synchronisation message must be newer than the last one taken
        // (written before the frame after it was read).
        if self.loaded.config.can.secoc_sync.is_some() {
            keys.sync_floor = persist::load_sync(&dir)?;
        }
        self.gateway
            .set_secoc_keys(&keys)
            .map_err(|e| format!("{}: {e}", self.loaded.source))?;
        self.sync_kept = self.gateway.secoc_sync_counters();
        self.loaded.secoc = Some(keys);
        info!(
            trip_counter = trip,
            path = %dir.join(persist::TRIP_FILE).display(),
            "SecOC: a new trip"
        );
        Ok(())
    }

    fn on_receive(&mut self, link: Link, result: io::Result<Received>) {
        let Some(i) = self.slot_of(link) else {
            return;
        };
        match result {
            Ok(rx) => self.on_frame(i, rx),
            Err(e) => match Fault::of(&e) {
                Fault::Down => self.down_on_receive(i),
                Fault::Gone | Fault::Busy | Fault::Other => self.lose(i, &e),
            },
        }
    }

    fn on_frame(&mut self, i: usize, rx: Received) {
        self.up_again(i);
        self.count_kernel_drops(i, rx.dropped);
        let t_ns = match rx.t_ns {
            Some(t) => t,
            None => {
                self.health.unstamped += 1;
                self.clock.now_ns()
            }
        };
        let t_ns = self.time.map(t_ns);
        self.count_error_frame(i, &rx.frame);
        self.gateway.handle_frame(t_ns, &rx.frame);
        self.keep_sync();
        if let Some(d) = &mut self.diag {
            d.on_frame(t_ns, &rx.frame);
        }
        self.drain_gateway();
        self.flush_tx();
    }

    /// Write the synchronisation message's counters when the gateway has
    /// taken newer ones, before the next frame is read.
    fn keep_sync(&mut self) {
        let Some(c) = self.gateway.secoc_sync_counters() else {
            return;
        };
        if self.sync_kept == Some(c) {
            return;
        }
        self.sync_kept = Some(c);
        let dir = PathBuf::from(&self.loaded.config.daemon.state_directory);
        match persist::save_sync(&dir, c) {
            Ok(()) => info!(
                trip_counter = c.trip,
                reset_counter = c.reset,
                "SecOC: synchronised"
            ),
            Err(e) => warn!(error = %e, "SecOC: cannot keep the synchronisation counters"),
        }
    }

    /// Move the gateway's output frames to the transmit queue (a newer
    /// update supersedes frames still waiting) and its estimates out.
    fn drain_gateway(&mut self) {
        let mut batch = Vec::new();
        let mut estimates = Vec::new();
        while let Some(out) = self.gateway.poll_output() {
            match out {
                Output::Frame(f) => batch.push(f),
                Output::Estimate(e) => estimates.push(e),
            }
        }
        self.health.tx_superseded += self.tx.supersede(&batch);
        for e in estimates {
            self.on_estimate(e);
        }
    }

    fn on_estimate(&mut self, e: Estimate) {
        let state = (e.state, e.reason);
        if self.last_state != Some(state) {
            // The reason by its name in the JSON and the docs
            // (`suspension_stale`), absent when there is none, so that
            // `journalctl F_REASON=suspension_stale` finds it.
            let reason = e.reason.and_then(|r| serde_json::to_value(r).ok());
            info!(
                state = %e.state,
                reason = reason.as_ref().and_then(serde_json::Value::as_str),
                vehicle_mass = e.vehicle_mass_kg,
                payload_mass = e.payload_mass_kg,
                "estimate state"
            );
            self.last_state = Some(state);
        }
        self.schedule_persist(&e);
        self.published += 1;
        if self.diag.is_some() {
            let counters = self.counters();
            let protection = self.gateway.input_protection();
            let published = self.published;
            if let Some(d) = &mut self.diag {
                d.on_estimate(&e, &protection, &counters, published);
            }
        }
        if let Some(tap) = &self.options.estimates {
            let _ = tap.send(e.clone());
        }
        self.last = Some(e);
    }

    /// The gateway's next update instant, as a tokio instant.
    fn gateway_deadline(&self, now_wall: u64, mono: Instant) -> Option<Instant> {
        let due = self.gateway.poll_timeout()?;
        let grace = u64::try_from(LATE_FRAME_GRACE.as_nanos()).unwrap_or(u64::MAX);
        let wall = self.time.wall_of(due.saturating_add(grace));
        Some(mono + Duration::from_nanos(wall.saturating_sub(now_wall)))
    }

    #[expect(
        clippy::cast_possible_truncation,
        reason = "a clock step in milliseconds, for the log"
    )]
    fn next_deadline(&mut self) -> Instant {
        let now_wall = self.clock.now_ns();
        let mono = Instant::now();
        if let Some(step) = self.time.observe(now_wall, mono) {
            self.health.clock_steps += 1;
            warn!(
                step_ms = (step / 1_000_000) as i64,
                "wall clock stepped; input time continues smoothly"
            );
        }
        let mut deadline = self.persistence.next.min(self.next_stats);
        let mut consider = |t: Option<Instant>| {
            if let Some(t) = t {
                deadline = deadline.min(t);
            }
        };
        consider(self.gateway_deadline(now_wall, mono));
        if !self.gateway.started() {
            consider(Some(self.next_idle));
        }
        consider(self.next_watchdog);
        consider(self.tx.retry_deadline());
        consider(self.diag.as_ref().map(diagnostics::Diagnostics::deadline));
        for s in &self.slots {
            if let LinkState::Closed { retry_at } = s.state {
                consider(Some(retry_at));
            }
        }
        deadline
    }

    /// The gateway's update when no frame has run it by [`LATE_FRAME_GRACE`]
    /// after its instant. Only from the timer branch, which `select!` takes
    /// when the bus has nothing to deliver: after a stall the clock is past
    /// the grace while frames stamped before the instant still wait to be
    /// read, and those belong in the update (as in replay).
    fn on_gateway_timer(&mut self) {
        if self.gateway_timer_due() {
            let grace = u64::try_from(LATE_FRAME_GRACE.as_nanos()).unwrap_or(u64::MAX);
            let t = self.time.map(self.clock.now_ns().saturating_sub(grace));
            self.gateway.handle_timeout(t);
            self.drain_gateway();
        }
    }

    /// Whether an update is [`LATE_FRAME_GRACE`] past its instant.
    fn gateway_timer_due(&self) -> bool {
        let grace = u64::try_from(LATE_FRAME_GRACE.as_nanos()).unwrap_or(u64::MAX);
        self.gateway
            .poll_timeout()
            .is_some_and(|due| self.time.peek(self.clock.now_ns()) >= due.saturating_add(grace))
    }

    /// Whatever fell due on the monotonic clock: start-up broadcasts,
    /// reopening links, retried sends, persistence, statistics, watchdog.
    fn on_timers(&mut self) {
        let mono = Instant::now();
        if !self.gateway.started() && mono >= self.next_idle {
            // Start-up broadcasts until the first frame fixes the grid. On
            // the input time base without moving it on (`peek`): a frame
            // stamped a little before must still count from its own stamp.
            self.gateway
                .handle_idle(self.time.peek(self.clock.now_ns()));
            self.drain_gateway();
            self.next_idle = mono + update_period(&self.loaded.config);
        }
        self.reopen_due(mono);
        if let Some(d) = &mut self.diag {
            let todo = d.on_timer();
            self.carry_out(todo);
        }
        self.flush_tx();
        self.persist_if_due(mono);
        self.log_stats_if_due(mono);
        if let (Some(at), Some(interval)) = (self.next_watchdog, self.options.watchdog)
            && mono >= at
        {
            self.notifier.notify(Notice::Watchdog);
            self.next_watchdog = Some(mono + interval / 2);
        }
    }

    fn shutdown(mut self) -> Report {
        info!("stopping");
        self.persist();
        self.notifier.notify(Notice::Stopping);
        self.log_stats();
        Report {
            counters: self.counters(),
            health: self.health,
            last: self.last,
            last_good: self.last_good,
            restored: self.restored,
            config_error: None,
        }
    }
}
