//! The daemon's statistics: what it counts and the journal lines that
//! report it.
//!
//! Owns: the gateway's counters summed over reloads, the shell's
//! ([`Health`](super::supervision::Health)) from error frames and kernel
//! drops, the periodic `statistics` line ([`STATS_PERIOD`]) and the
//! `stopped` line.

use super::bus::CanBus;
use super::clock::Clock;
use super::notify::Notifier;
use super::supervision::ErrorClass;
use super::{Daemon, LOG_TARGET, Report};
use crate::frame::CanFrame;
use crate::gateway::Counters;
use std::time::Duration;
use tokio::time::Instant;
use tracing::{debug, info, warn};

/// Period of the statistics log.
pub const STATS_PERIOD: Duration = Duration::from_secs(60);

impl<B: CanBus, C: Clock, N: Notifier> Daemon<B, C, N> {
    /// The gateway's counters since start-up: those of the gateways reloads
    /// replaced, and the running one's.
    pub(super) fn counters(&self) -> Counters {
        self.retired + self.gateway.counters()
    }

    /// Count the frames the kernel dropped on link `i` since its last
    /// report (`dropped` is its running counter, `SO_RXQ_OVFL`).
    pub(super) fn count_kernel_drops(&mut self, i: usize, dropped: Option<u32>) {
        let slot = &mut self.slots[i];
        if let Some(d) = dropped {
            let delta = d.wrapping_sub(slot.last_dropped.unwrap_or(0));
            if delta > 0 {
                self.health.kernel_drops += u64::from(delta);
                debug!(target: LOG_TARGET, interface = %slot.interface, dropped = delta, "kernel receive queue overflowed");
            }
            slot.last_dropped = Some(d);
        }
    }

    /// Count an error frame read on link `i` by its class, and log it (the
    /// classes that need attention as warnings).
    pub(super) fn count_error_frame(&mut self, i: usize, frame: &CanFrame) {
        if let Some(class) = ErrorClass::of(frame) {
            self.health.count_error(class);
            let interface = &self.slots[i].interface;
            match class {
                ErrorClass::BusOff => warn!(target: LOG_TARGET, interface = %interface, "bus-off"),
                ErrorClass::ErrorPassive => {
                    warn!(target: LOG_TARGET, interface = %interface, "error-passive");
                }
                ErrorClass::ControllerOverflow => {
                    warn!(target: LOG_TARGET, interface = %interface, "controller overflow: frames lost");
                }
                ErrorClass::Restarted => {
                    info!(target: LOG_TARGET, interface = %interface, "controller restarted");
                }
                ErrorClass::ErrorWarning
                | ErrorClass::ErrorActive
                | ErrorClass::TxTimeout
                | ErrorClass::Other => {
                    debug!(target: LOG_TARGET, interface = %interface, ?class, class_bits = frame.id, "error frame");
                }
            }
        }
    }

    /// The statistics line, when its period is up.
    pub(super) fn log_stats_if_due(&mut self, mono: Instant) {
        if mono >= self.next_stats {
            self.log_stats();
            self.next_stats = mono + self.options.stats_period;
        }
    }

    pub(super) fn log_stats(&self) {
        let c = self.counters();
        let h = &self.health;
        info!(
            target: LOG_TARGET,
            frames = c.frames,
            decoded = c.decoded,
            unknown_id = c.unknown_id,
            wrong_length = c.wrong_length,
            remote = c.remote,
            decode_errors = c.decode_errors,
            counter_frozen = c.counter_frozen,
            counter_jumps = c.counter_jumps,
            e2e_crc = c.e2e_crc,
            e2e_repeated = c.e2e_repeated,
            e2e_wrong_sequence = c.e2e_wrong_sequence,
            e2e_timeout = c.e2e_timeout,
            e2e_not_valid = c.e2e_not_valid,
            e2e_invalid = c.e2e_invalid,
            secoc_verified = c.secoc_verified,
            secoc_failed = c.secoc_failed(),
            secoc_sync = c.secoc_sync,
            secoc_sync_refused = c.secoc_sync_failed + c.secoc_sync_stale,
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
}

/// The line `inertiad run` logs once the daemon has stopped.
pub(super) fn log_stopped(report: &Report) {
    info!(
        target: LOG_TARGET,
        frames = report.counters.frames,
        sent = report.health.tx_sent,
        persisted = report.health.persisted,
        persist_failures = report.health.persist_failures,
        state = report.last.as_ref().map(|e| e.state.name()),
        last_valid_mass = report.last_good.as_ref().map(|e| e.vehicle_mass_kg),
        restored = report.restored.is_some(),
        "stopped"
    );
}
