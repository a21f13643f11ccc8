//! `inertiad run`: the live daemon around the sans-IO [`Gateway`].
//!
//! Owns: the sockets' lifecycle (open, filters, `ENETDOWN` kept, `ENODEV`
//! reopened with backoff), the timers that drive the gateway when the bus is
//! silent, the transmit queue (bounded `ENOBUFS` retries that never hold up
//! reception), persistence of the last good estimate, configuration reload,
//! systemd notifications and the periodic statistics log. The estimate
//! itself, the frame checks and the broadcast schedule are the gateway's.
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
#[cfg(any(test, feature = "internals"))]
pub mod memory_bus;
pub mod notify;
pub mod persist;
pub mod signals;
pub mod socketcan;
pub mod supervision;

use super::ShellError;
use super::load::{self, DEFAULT_CONFIG_PATH};
use crate::codec::Database;
use crate::config::Config;
use crate::estimator::estimate::{Estimate, EstimateState, StateReason};
use crate::frame::CanFrame;
use crate::gateway::{Counters, Gateway, Output};
use bus::{CanBus, Fault, Link, Received, Role};
use clock::{Clock, TimeBase};
use notify::{Notice, Notifier};
use persist::Restore;
use signals::Control;
use std::collections::VecDeque;
use std::io;
use std::path::{Path, PathBuf};
use std::time::Duration;
use supervision::{Backoff, ErrorClass, Health};
use tokio::sync::mpsc;
use tokio::time::Instant;
use tracing::{debug, error, info, warn};

/// How long after an update's instant the timer runs it when no frame has
/// done so: frames stamped before the instant but read up to this late are
/// still counted in it.
pub const LATE_FRAME_GRACE: Duration = Duration::from_millis(20);
/// Retries of a frame whose send found the queue full (`ENOBUFS`).
pub const SEND_RETRIES: u32 = 3;
/// Delay between those retries.
pub const SEND_RETRY_DELAY: Duration = Duration::from_millis(5);

/// At most one "cannot send" line per this interval; the others are counted
/// in `tx_dropped` and in the next line's `refused_since_last_warning`.
const SEND_WARNING_INTERVAL: Duration = Duration::from_secs(10);
/// Delay between attempts to open a socket on a kernel without CAN support
/// (`EAFNOSUPPORT`): loading the modules is the only fix, so there is no
/// point in the reopen backoff's sub-second retries.
pub const NO_CAN_RETRY: Duration = Duration::from_secs(30);
/// Period of the statistics log.
pub const STATS_PERIOD: Duration = Duration::from_secs(60);

/// A configuration loaded and checked for the daemon: the file, its DBCs.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The validated configuration.
    pub config: Config,
    /// The input DBC.
    pub input_db: Database,
    /// The output DBC.
    pub output_db: Database,
    /// Where it came from, for messages.
    pub source: String,
}

/// Load and check a configuration file, its DBCs and the gateway they make
/// (what start-up and reload both do; any failure is a configuration error).
pub fn load(path: &Path) -> Result<(Loaded, Gateway), ShellError> {
    let lc = load::config_from(path)?;
    let (input_db, output_db) = load::dbcs(&lc)?;
    let loaded = Loaded {
        config: lc.config,
        input_db,
        output_db,
        source: path.display().to_string(),
    };
    let gateway = loaded.gateway()?;
    Ok((loaded, gateway))
}

impl Loaded {
    /// A fresh gateway for this configuration, seeded as `replay` seeds it.
    pub fn gateway(&self) -> Result<Gateway, ShellError> {
        load::gateway(
            &self.config,
            &self.source,
            self.input_db.clone(),
            self.output_db.clone(),
        )
    }
}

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
pub fn run(config: Option<&Path>) -> Result<(), ShellError> {
    let path = config.map_or_else(|| PathBuf::from(DEFAULT_CONFIG_PATH), Path::to_path_buf);
    let _tracing = init_tracing();
    let (loaded, gateway) = load(&path)?;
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
        info!(
            frames = report.counters.frames,
            sent = report.health.tx_sent,
            persisted = report.health.persisted,
            persist_failures = report.health.persist_failures,
            state = report.last.map(|e| e.state.name()),
            last_valid_mass = report.last_good.map(|e| e.vehicle_mass_kg),
            restored = report.restored.is_some(),
            "stopped"
        );
        report
            .config_error
            .map_or(Ok(()), |e| Err(ShellError::Config(e)))
    })
}

/// The daemon's logging: journald with fields when systemd connected our
/// output to the journal (`JOURNAL_STREAM`), else text on stderr; level from
/// `INERTIAD_LOG` (default `info`).
fn init_tracing() -> tracing::subscriber::DefaultGuard {
    use tracing_subscriber::EnvFilter;
    use tracing_subscriber::prelude::*;
    let filter = EnvFilter::try_from_env("INERTIAD_LOG").unwrap_or_else(|_| EnvFilter::new("info"));
    // tracing-journald files INFO as notice (5) and DEBUG as info (6) by
    // default; journald's readers expect info and debug, so that
    // `journalctl -p notice` shows what needs attention, not the statistics.
    let priorities = tracing_journald::PriorityMappings {
        info: tracing_journald::Priority::Informational,
        debug: tracing_journald::Priority::Debug,
        ..tracing_journald::PriorityMappings::new()
    };
    let journald = std::env::var_os("JOURNAL_STREAM")
        .and_then(|_| tracing_journald::layer().ok())
        .map(|l| {
            l.with_syslog_identifier("inertiad".to_owned())
                .with_priority_mappings(priorities)
        });
    let registry = tracing_subscriber::registry().with(filter);
    match journald {
        Some(layer) => tracing::subscriber::set_default(registry.with(layer)),
        None => tracing::subscriber::set_default(
            registry.with(
                tracing_subscriber::fmt::layer()
                    .with_ansi(io::IsTerminal::is_terminal(&io::stderr()))
                    .with_writer(io::stderr),
            ),
        ),
    }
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

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum LinkState {
    Open,
    Down,
    Closed { retry_at: Instant },
}

#[derive(Debug, Clone)]
struct Slot {
    link: Link,
    interface: String,
    state: LinkState,
    backoff: Backoff,
    last_dropped: Option<u32>,
    last_error: Option<String>,
    opened_once: bool,
}

#[derive(Debug, Clone, Copy)]
struct Pending {
    frame: CanFrame,
    attempts: u32,
}

struct Daemon<B, C, N> {
    bus: B,
    clock: C,
    notifier: N,
    options: Options,
    loaded: Loaded,
    gateway: Gateway,
    hash: u64,
    input_ids: Vec<(u32, bool)>,
    slots: Vec<Slot>,
    pending: VecDeque<Pending>,
    retry_at: Option<Instant>,
    /// When a refused broadcast was last logged, and how many were refused
    /// since without a line (one line per [`SEND_WARNING_INTERVAL`]: an FD
    /// frame on a classic interface is refused 50 times a second).
    send_warned: Option<(Instant, u64)>,
    health: Health,
    retired: Counters,
    time: TimeBase,
    last: Option<Estimate>,
    last_state: Option<(EstimateState, Option<StateReason>)>,
    last_good: Option<Estimate>,
    restored: Option<Estimate>,
    dirty: bool,
    /// The next VALID estimate is persisted at once, not at the period: none
    /// has been since start or reload, or the load may have changed since
    /// (a load change, doors, inputs resumed).
    persist_on_valid: bool,
    /// The estimator's load changes when last looked at.
    seen_load_changes: u64,
    next_persist: Instant,
    /// Before the first frame: when the next start-up broadcast is due.
    next_idle: Instant,
    next_stats: Instant,
    next_watchdog: Option<Instant>,
    status: String,
    /// An interface name the kernel refused at start-up.
    config_error: Option<String>,
}

fn persist_period(config: &Config) -> Duration {
    Duration::try_from_secs_f64(config.daemon.persist_period_s)
        .unwrap_or(Duration::from_secs(60))
        .max(Duration::from_secs(1))
}

/// The gateway's update period, for the start-up broadcasts.
fn update_period(config: &Config) -> Duration {
    Duration::try_from_secs_f64(config.estimator.update_period_s)
        .unwrap_or(Duration::from_millis(100))
}

fn slots_for(config: &Config) -> Vec<Slot> {
    let now = Instant::now();
    let slot = |link, interface: &str| Slot {
        link,
        interface: interface.to_owned(),
        state: LinkState::Closed { retry_at: now },
        backoff: Backoff::default(),
        last_dropped: None,
        last_error: None,
        opened_once: false,
    };
    let mut slots: Vec<Slot> = config
        .can
        .input_interfaces
        .iter()
        .enumerate()
        .map(|(i, name)| slot(Link::Input(i), name))
        .collect();
    slots.push(slot(Link::Output, &config.can.output_interface));
    slots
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
            next_persist: now + persist_period(&loaded.config),
            next_idle: now + update_period(&loaded.config),
            next_stats: now + options.stats_period,
            next_watchdog: options.watchdog.map(|_| now),
            bus,
            clock,
            notifier,
            options,
            loaded,
            gateway,
            pending: VecDeque::new(),
            retry_at: None,
            send_warned: None,
            health: Health::default(),
            retired: Counters::default(),
            time: TimeBase::default(),
            last: None,
            last_state: None,
            last_good: None,
            restored: None,
            dirty: false,
            persist_on_valid: true,
            seen_load_changes: 0,
            status: String::new(),
            config_error: None,
        }
    }

    fn state_dir(&self) -> PathBuf {
        PathBuf::from(&self.loaded.config.daemon.state_directory)
    }

    fn start(&mut self) {
        info!(
            config = %self.loaded.source,
            vehicle = %self.loaded.config.vehicle.name,
            vehicle_hash = %persist::tag(self.hash),
            seed = self.loaded.config.estimator.seed,
            "starting"
        );
        self.restore_from_file();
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

    /// Restore the gateway from the state file of the current configuration.
    fn restore_from_file(&mut self) {
        let dir = self.state_dir();
        match persist::load(&dir, self.hash) {
            Restore::Missing => {
                info!(state_directory = %dir.display(), "no state file; starting from nothing");
            }
            Restore::Found(e, ledger) => match self.gateway.restore(&e) {
                Ok(()) => {
                    if let Some(l) = ledger {
                        self.gateway.restore_ledger(l);
                    }
                    info!(
                        vehicle_mass = e.vehicle_mass_kg,
                        cog_x = e.cog_x_m,
                        cog_z = e.cog_z_m,
                        "restored the last good estimate"
                    );
                    self.restored = Some(*e);
                }
                Err(why) => {
                    warn!(
                        path = %persist::path_in(&dir).display(),
                        error = %why,
                        "state file ignored: implausible for this configuration"
                    );
                }
            },
            Restore::Corrupt(why) => {
                warn!(error = %why, "state file ignored: corrupt");
            }
            Restore::Foreign { found, expected } => {
                warn!(
                    path = %persist::path_in(&dir).display(),
                    found = %found,
                    expected = %expected,
                    "state file ignored: it belongs to another vehicle configuration"
                );
            }
        }
    }

    #[expect(
        clippy::cast_possible_truncation,
        reason = "a backoff of at most seconds, in milliseconds"
    )]
    fn try_open(&mut self, i: usize) {
        let ids = self.input_ids.clone();
        let slot = &mut self.slots[i];
        let role = match slot.link {
            Link::Input(_) => Role::Input { ids: &ids },
            Link::Output => Role::Output,
        };
        match self.bus.open(slot.link, &slot.interface, role) {
            Ok(()) => {
                if slot.opened_once {
                    self.health.reopened += 1;
                }
                slot.opened_once = true;
                slot.state = LinkState::Open;
                slot.backoff = Backoff::default();
                slot.last_dropped = None;
                slot.last_error = None;
                info!(interface = %slot.interface, link = ?slot.link, "opened");
            }
            Err(e) => {
                self.health.open_failures += 1;
                let message = e.to_string();
                let repeated = slot.last_error.as_deref() == Some(message.as_str());
                let delay = match e.raw_os_error() {
                    // No retry makes the kernel accept a name it refused
                    // (the configuration's check mirrors the kernel's, so
                    // this is a name it checks differently): at start-up it
                    // is a configuration error.
                    Some(libc::EINVAL) if !slot.opened_once => {
                        let key = match slot.link {
                            Link::Input(i) => format!("can.input_interfaces[{i}]"),
                            Link::Output => "can.output_interface".to_owned(),
                        };
                        self.config_error = Some(format!(
                            "{}: {key}: the kernel refuses the interface name `{}`: {e}",
                            self.loaded.source, slot.interface
                        ));
                        return;
                    }
                    // A kernel without CAN: only loading the modules fixes
                    // it, so say which, and retry slowly.
                    Some(libc::EAFNOSUPPORT) => {
                        if !repeated {
                            error!(interface = %slot.interface, link = ?slot.link, error = %e, retry_in_s = NO_CAN_RETRY.as_secs(), "the kernel has no CAN support: load the kernel modules can and can_raw (and vcan for virtual interfaces), e.g. `modprobe -a can can_raw vcan`; retrying slowly");
                        }
                        NO_CAN_RETRY
                    }
                    _ => {
                        let delay = slot.backoff.next_delay();
                        if repeated {
                            debug!(interface = %slot.interface, error = %e, retry_in_ms = delay.as_millis() as u64, "still cannot open");
                        } else {
                            warn!(interface = %slot.interface, link = ?slot.link, error = %e, retry_in_ms = delay.as_millis() as u64, "cannot open; retrying");
                        }
                        delay
                    }
                };
                slot.last_error = Some(message);
                slot.state = LinkState::Closed {
                    retry_at: Instant::now() + delay,
                };
            }
        }
    }

    /// Close a link that failed and schedule its reopening.
    #[expect(
        clippy::cast_possible_truncation,
        reason = "a backoff of at most seconds, in milliseconds"
    )]
    fn lose(&mut self, i: usize, e: &io::Error) {
        if matches!(self.slots[i].link, Link::Input(_)) {
            self.gateway.interrupt_inputs();
        }
        let slot = &mut self.slots[i];
        self.bus.close(slot.link);
        self.health.link_lost += 1;
        let delay = slot.backoff.next_delay();
        warn!(interface = %slot.interface, link = ?slot.link, error = %e, retry_in_ms = delay.as_millis() as u64, "socket lost; reopening by name");
        slot.last_error = Some(e.to_string());
        slot.state = LinkState::Closed {
            retry_at: Instant::now() + delay,
        };
        self.update_status();
    }

    fn slot_of(&self, link: Link) -> Option<usize> {
        self.slots.iter().position(|s| s.link == link)
    }

    fn update_status(&mut self) {
        let mut parts = Vec::new();
        for s in &self.slots {
            let verb = match (s.link, s.state) {
                (Link::Input(_), LinkState::Open) => "reading",
                (Link::Output, LinkState::Open) => "sending on",
                (_, LinkState::Down) => "interface down:",
                (_, LinkState::Closed { .. }) => "waiting for",
            };
            parts.push(format!("{verb} {}", s.interface));
        }
        let status = parts.join(", ");
        if status != self.status {
            self.status.clone_from(&status);
            self.notifier.notify(Notice::Status(status));
        }
    }

    fn on_receive(&mut self, link: Link, result: io::Result<Received>) {
        let Some(i) = self.slot_of(link) else {
            return;
        };
        match result {
            Ok(rx) => self.on_frame(i, rx),
            Err(e) => match Fault::of(&e) {
                Fault::Down => {
                    self.health.link_down += 1;
                    self.gateway.interrupt_inputs();
                    let slot = &mut self.slots[i];
                    if slot.state == LinkState::Open {
                        slot.state = LinkState::Down;
                        warn!(interface = %slot.interface, link = ?slot.link, "interface down; socket kept until it is up again");
                        self.update_status();
                    }
                }
                Fault::Gone | Fault::Busy | Fault::Other => self.lose(i, &e),
            },
        }
    }

    fn on_frame(&mut self, i: usize, rx: Received) {
        let slot = &mut self.slots[i];
        if slot.state == LinkState::Down {
            slot.state = LinkState::Open;
            info!(interface = %slot.interface, link = ?slot.link, "interface up again");
            self.update_status();
        }
        let slot = &mut self.slots[i];
        if let Some(d) = rx.dropped {
            let delta = d.wrapping_sub(slot.last_dropped.unwrap_or(0));
            if delta > 0 {
                self.health.kernel_drops += u64::from(delta);
                debug!(interface = %slot.interface, dropped = delta, "kernel receive queue overflowed");
            }
            slot.last_dropped = Some(d);
        }
        let t_ns = match rx.t_ns {
            Some(t) => t,
            None => {
                self.health.unstamped += 1;
                self.clock.now_ns()
            }
        };
        let t_ns = self.time.map(t_ns);
        if let Some(class) = ErrorClass::of(&rx.frame) {
            self.health.count_error(class);
            let interface = &self.slots[i].interface;
            match class {
                ErrorClass::BusOff => warn!(interface = %interface, "bus-off"),
                ErrorClass::ErrorPassive => warn!(interface = %interface, "error-passive"),
                ErrorClass::ControllerOverflow => {
                    warn!(interface = %interface, "controller overflow: frames lost");
                }
                ErrorClass::Restarted => info!(interface = %interface, "controller restarted"),
                ErrorClass::ErrorWarning
                | ErrorClass::ErrorActive
                | ErrorClass::TxTimeout
                | ErrorClass::Other => {
                    debug!(interface = %interface, ?class, class_bits = rx.frame.id, "error frame");
                }
            }
        }
        self.gateway.handle_frame(t_ns, &rx.frame);
        self.drain_gateway();
        self.flush_tx();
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
        if let Some(latest) = batch.iter().map(|f| f.t_ns).max() {
            let superseded = self.pending.len() + batch.iter().filter(|f| f.t_ns != latest).count();
            self.health.tx_superseded += superseded as u64;
            self.pending.clear();
            self.retry_at = None;
            self.pending
                .extend(batch.iter().filter(|f| f.t_ns == latest).map(|f| Pending {
                    frame: f.value,
                    attempts: 0,
                }));
        }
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
        let load_changes = self.gateway.estimator().load_changes;
        if load_changes != self.seen_load_changes
            || matches!(
                e.reason,
                Some(StateReason::LoadChange | StateReason::DoorOpen | StateReason::InputResumed)
            )
        {
            self.seen_load_changes = load_changes;
            self.persist_on_valid = true;
        }
        if e.state == EstimateState::Valid {
            self.last_good = Some(e.clone());
            self.dirty = true;
            if self.persist_on_valid {
                // The first VALID of a new load: a kill before the next
                // period must not lose it.
                self.persist_on_valid = false;
                self.persist();
                self.next_persist = Instant::now() + persist_period(&self.loaded.config);
            }
        }
        if let Some(tap) = &self.options.estimates {
            let _ = tap.send(e.clone());
        }
        self.last = Some(e);
    }

    /// Send what can be sent now. `ENOBUFS` leaves the frame at the head
    /// for a retry after [`SEND_RETRY_DELAY`] (the loop keeps receiving
    /// meanwhile); after [`SEND_RETRIES`] retries it is dropped and counted.
    fn flush_tx(&mut self) {
        let Some(out) = self.slot_of(Link::Output) else {
            return;
        };
        if self.retry_at.is_some_and(|t| t > Instant::now()) {
            return;
        }
        self.retry_at = None;
        while let Some(head) = self.pending.front_mut() {
            if matches!(self.slots[out].state, LinkState::Closed { .. }) {
                self.health.tx_dropped += self.pending.len() as u64;
                self.pending.clear();
                return;
            }
            match self.bus.try_send(&head.frame) {
                Ok(()) => {
                    self.health.tx_sent += 1;
                    self.pending.pop_front();
                    let slot = &mut self.slots[out];
                    if slot.state == LinkState::Down {
                        slot.state = LinkState::Open;
                        info!(interface = %slot.interface, link = ?slot.link, "interface up again");
                        self.update_status();
                    }
                }
                Err(e) => match Fault::of(&e) {
                    Fault::Busy if head.attempts < SEND_RETRIES => {
                        head.attempts += 1;
                        self.health.tx_retries += 1;
                        self.retry_at = Some(Instant::now() + SEND_RETRY_DELAY);
                        return;
                    }
                    Fault::Busy => {
                        self.health.tx_dropped += 1;
                        debug!(id = head.frame.id, "transmit queue full; frame dropped");
                        self.pending.pop_front();
                    }
                    Fault::Down => {
                        self.health.tx_dropped += 1;
                        self.pending.pop_front();
                        let slot = &mut self.slots[out];
                        if slot.state == LinkState::Open {
                            slot.state = LinkState::Down;
                            self.health.link_down += 1;
                            warn!(interface = %slot.interface, "output interface down; dropping broadcasts until it is up");
                            self.update_status();
                        }
                    }
                    Fault::Gone => {
                        self.health.tx_dropped += 1;
                        self.pending.pop_front();
                        self.lose(out, &e);
                    }
                    Fault::Other => {
                        self.health.tx_dropped += 1;
                        let now = Instant::now();
                        match &mut self.send_warned {
                            Some((at, quiet)) if now < *at + SEND_WARNING_INTERVAL => *quiet += 1,
                            _ => {
                                let since = self.send_warned.map_or(0, |(_, q)| q);
                                warn!(
                                    id = head.frame.id,
                                    error = %e,
                                    refused_since_last_warning = since,
                                    "cannot send; frame dropped"
                                );
                                self.send_warned = Some((now, 0));
                            }
                        }
                        self.pending.pop_front();
                    }
                },
            }
        }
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
        let mut deadline = self.next_persist.min(self.next_stats);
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
        consider(self.retry_at.filter(|_| !self.pending.is_empty()));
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
        for i in 0..self.slots.len() {
            if let LinkState::Closed { retry_at } = self.slots[i].state
                && retry_at <= mono
            {
                self.try_open(i);
                self.update_status();
            }
        }
        self.flush_tx();
        if mono >= self.next_persist {
            self.persist();
            self.next_persist = mono + persist_period(&self.loaded.config);
        }
        if mono >= self.next_stats {
            self.log_stats();
            self.next_stats = mono + self.options.stats_period;
        }
        if let (Some(at), Some(interval)) = (self.next_watchdog, self.options.watchdog)
            && mono >= at
        {
            self.notifier.notify(Notice::Watchdog);
            self.next_watchdog = Some(mono + interval / 2);
        }
    }

    fn counters(&self) -> Counters {
        self.retired + self.gateway.counters()
    }

    fn log_stats(&self) {
        let c = self.counters();
        let h = &self.health;
        info!(
            frames = c.frames,
            decoded = c.decoded,
            unknown_id = c.unknown_id,
            wrong_length = c.wrong_length,
            remote = c.remote,
            decode_errors = c.decode_errors,
            counter_frozen = c.counter_frozen,
            counter_jumps = c.counter_jumps,
            error_frames = c.error_frames,
            bus_off = h.bus_off,
            error_passive = h.error_passive,
            error_warning = h.error_warning,
            kernel_drops = h.kernel_drops,
            tx_sent = h.tx_sent,
            tx_retries = h.tx_retries,
            tx_dropped = h.tx_dropped,
            tx_superseded = h.tx_superseded,
            link_down = h.link_down,
            link_lost = h.link_lost,
            reopened = h.reopened,
            persisted = h.persisted,
            persist_failures = h.persist_failures,
            state = %self.last.as_ref().map_or("NONE", |e| e.state.name()),
            "statistics"
        );
    }

    /// Write the last good estimate if there is a new one.
    fn persist(&mut self) {
        if !self.dirty {
            return;
        }
        let Some(e) = self.last_good.clone() else {
            return;
        };
        let dir = self.state_dir();
        let ledger = self.gateway.estimator().ledger();
        match persist::save(
            &dir,
            self.hash,
            &self.loaded.config.vehicle.name,
            &e,
            ledger,
        ) {
            Ok(path) => {
                self.health.persisted += 1;
                self.dirty = false;
                debug!(path = %path.display(), vehicle_mass = e.vehicle_mass_kg, "persisted");
            }
            Err(err) => {
                self.health.persist_failures += 1;
                warn!(state_directory = %dir.display(), error = %err, "cannot write the state file");
            }
        }
    }

    fn reload(&mut self) {
        self.notifier.notify(Notice::Reloading);
        let path = self.options.config_path.clone();
        match load(&path) {
            Err(e) => {
                self.health.reloads_rejected += 1;
                error!(config = %path.display(), error = %e, "reload rejected; keeping the running configuration");
            }
            Ok((new, _))
                if new.config == self.loaded.config
                    && new.input_db == self.loaded.input_db
                    && new.output_db == self.loaded.output_db =>
            {
                info!(config = %path.display(), "configuration unchanged");
            }
            Ok((new, mut gateway)) => {
                self.persist();
                let hash = new.config.vehicle_hash();
                let relink = new.config.can.input_interfaces
                    != self.loaded.config.can.input_interfaces
                    || new.config.can.output_interface != self.loaded.config.can.output_interface
                    || gateway.input_ids() != self.input_ids;
                self.retired = self.counters();
                let same_vehicle = hash == self.hash;
                let carry = self.last_good.clone().or_else(|| self.restored.clone());
                self.hash = hash;
                self.input_ids = gateway.input_ids();
                self.next_persist = Instant::now() + persist_period(&new.config);
                self.persist_on_valid = true;
                self.seen_load_changes = 0;
                self.next_idle = Instant::now() + update_period(&new.config);
                self.loaded = new;
                match carry {
                    Some(e) if same_vehicle => {
                        if let Err(why) = gateway.restore(&e) {
                            // The new file's limits may be narrower.
                            warn!(error = %why, "last estimate not carried over: implausible for the new configuration");
                            self.restored = None;
                        }
                        self.gateway = gateway;
                    }
                    _ => {
                        self.gateway = gateway;
                        self.last_good = None;
                        self.restored = None;
                        self.dirty = false;
                        self.restore_from_file();
                    }
                }
                self.pending.clear();
                self.retry_at = None;
                if relink {
                    for s in &self.slots {
                        self.bus.close(s.link);
                    }
                    self.slots = slots_for(&self.loaded.config);
                    for i in 0..self.slots.len() {
                        self.try_open(i);
                    }
                    self.update_status();
                }
                self.health.reloads += 1;
                info!(
                    config = %path.display(),
                    vehicle = %self.loaded.config.vehicle.name,
                    vehicle_hash = %persist::tag(self.hash),
                    relinked = relink,
                    "configuration reloaded"
                );
            }
        }
        self.notifier.notify(Notice::Ready);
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
