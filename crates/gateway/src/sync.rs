//! Toyota's SecOC synchronisation message on the inputs (docs/e2e.md,
//! `[can.secoc_sync]`): the sender's trip and reset counters, authenticated
//! with the key of the inputs secured in Toyota's layout. A verified message
//! whose counters are newer than the last ones starts those inputs'
//! freshness at them (message counter 0), as Toyota's senders restart their
//! message counters when the reset counter moves; older counters (a
//! replayed message) change nothing.

use crate::{Counters, GatewayError, SecOcKeys};
use inertiad_can::e2e::secoc::{SyncCounters, ToyotaSync};
use inertiad_can::frame::{CanFrame, FrameKind};
use inertiad_config::SecOcSyncConfig;

/// The receiver of the synchronisation message.
#[derive(Debug, Clone)]
pub(crate) struct SyncReceiver {
    config: SecOcSyncConfig,
    /// Its verifier, once the key is given.
    sync: Option<ToyotaSync>,
    /// The newest counters accepted (at first the trip's start).
    latest: SyncCounters,
}

impl SyncReceiver {
    pub(crate) fn new(config: &SecOcSyncConfig) -> Self {
        Self {
            config: config.clone(),
            sync: None,
            latest: SyncCounters::default(),
        }
    }

    /// Its identifier (standard).
    pub(crate) fn id(&self) -> u32 {
        self.config.id
    }

    /// Whether `frame` is the synchronisation message.
    pub(crate) fn matches(&self, frame: &CanFrame) -> bool {
        frame.id == self.config.id && !frame.extended && frame.kind != FrameKind::Remote
    }

    /// The key, and the counters a newer message must pass:
    /// `keys.sync_floor`, else the trip's start (`keys.trip`, reset 0).
    pub(crate) fn set_key(&mut self, keys: &SecOcKeys) -> Result<(), GatewayError> {
        let key = keys
            .get(&self.config.key)
            .ok_or_else(|| GatewayError::MissingSecOcKey {
                key: "can.secoc_sync.key".to_owned(),
                name: self.config.key.clone(),
            })?;
        self.sync = Some(ToyotaSync::new(self.config.data_id(), key));
        self.latest = keys.sync_floor.unwrap_or(SyncCounters {
            trip: keys.trip,
            reset: 0,
        });
        Ok(())
    }

    /// The newest counters taken (at first the floor), once keyed.
    pub(crate) fn latest(&self) -> Option<SyncCounters> {
        self.sync.as_ref().map(|_| self.latest)
    }

    /// Keep the newest counters of `old` (a reloaded predecessor).
    pub(crate) fn carry(&mut self, old: &Self) {
        if old.config == self.config {
            self.latest = self.latest.max(old.latest);
        }
    }

    /// Verify a synchronisation message and count it; the counters when
    /// they are newer than the last ones.
    pub(crate) fn receive(&mut self, frame: &CanFrame, c: &mut Counters) -> Option<SyncCounters> {
        let Some(sync) = &self.sync else {
            c.secoc_sync_failed += 1;
            return None;
        };
        match sync.verify(frame.data()) {
            Ok(counters) if counters > self.latest => {
                c.secoc_sync += 1;
                self.latest = counters;
                Some(counters)
            }
            Ok(counters) if counters == self.latest => {
                // The same counters again: the sender repeats them.
                c.secoc_sync += 1;
                None
            }
            Ok(_) => {
                c.secoc_sync_stale += 1;
                None
            }
            // A wrong authenticator or a short frame.
            Err(_) => {
                c.secoc_sync_failed += 1;
                None
            }
        }
    }
}
