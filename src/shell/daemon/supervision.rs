//! What the shell supervises beyond the gateway's frame checks: error frames
//! by class, kernel drops, sends, reconnections; the reopen backoff.
//!
//! Owns: [`ErrorClass`] (SocketCAN error frames, `linux/can/error.h`),
//! [`Health`] (the shell's counters, logged periodically with the gateway's
//! [`Counters`]) and [`Backoff`].
//!
//! [`Counters`]: crate::gateway::Counters

use crate::frame::{CanFrame, FrameKind};
use std::time::Duration;

/// Error class bit: TX timeout.
pub const CAN_ERR_TX_TIMEOUT: u32 = 0x0001;
/// Error class bit: controller problems (details in data byte 1).
pub const CAN_ERR_CRTL: u32 = 0x0004;
/// Error class bit: bus off.
pub const CAN_ERR_BUSOFF: u32 = 0x0040;
/// Error class bit: controller restarted.
pub const CAN_ERR_RESTARTED: u32 = 0x0100;
/// Data byte 1 of `CAN_ERR_CRTL`: RX buffer overflow.
pub const CAN_ERR_CRTL_RX_OVERFLOW: u8 = 0x01;
/// Data byte 1 of `CAN_ERR_CRTL`: TX buffer overflow.
pub const CAN_ERR_CRTL_TX_OVERFLOW: u8 = 0x02;
/// Data byte 1 of `CAN_ERR_CRTL`: reached the RX warning level.
pub const CAN_ERR_CRTL_RX_WARNING: u8 = 0x04;
/// Data byte 1 of `CAN_ERR_CRTL`: reached the TX warning level.
pub const CAN_ERR_CRTL_TX_WARNING: u8 = 0x08;
/// Data byte 1 of `CAN_ERR_CRTL`: reached the RX error-passive level.
pub const CAN_ERR_CRTL_RX_PASSIVE: u8 = 0x10;
/// Data byte 1 of `CAN_ERR_CRTL`: reached the TX error-passive level.
pub const CAN_ERR_CRTL_TX_PASSIVE: u8 = 0x20;
/// Data byte 1 of `CAN_ERR_CRTL`: back to error-active.
pub const CAN_ERR_CRTL_ACTIVE: u8 = 0x40;

/// What an error frame says, most severe first.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorClass {
    /// The controller went bus-off.
    BusOff,
    /// The controller is error-passive (RX or TX).
    ErrorPassive,
    /// The controller reached an error-warning level.
    ErrorWarning,
    /// The controller's own buffers overflowed (frames lost in hardware).
    ControllerOverflow,
    /// The controller was restarted (after bus-off).
    Restarted,
    /// The controller is back to error-active.
    ErrorActive,
    /// A transmission timed out.
    TxTimeout,
    /// Any other class.
    Other,
}

impl ErrorClass {
    /// Classify an error frame (`None` for other frames).
    #[must_use]
    pub fn of(frame: &CanFrame) -> Option<Self> {
        if frame.kind != FrameKind::Error {
            return None;
        }
        let class = frame.id;
        let ctrl = frame.data().get(1).copied().unwrap_or(0);
        Some(if class & CAN_ERR_BUSOFF != 0 {
            Self::BusOff
        } else if class & CAN_ERR_CRTL != 0 {
            if ctrl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE) != 0 {
                Self::ErrorPassive
            } else if ctrl & (CAN_ERR_CRTL_RX_OVERFLOW | CAN_ERR_CRTL_TX_OVERFLOW) != 0 {
                Self::ControllerOverflow
            } else if ctrl & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING) != 0 {
                Self::ErrorWarning
            } else if ctrl & CAN_ERR_CRTL_ACTIVE != 0 {
                Self::ErrorActive
            } else {
                Self::Other
            }
        } else if class & CAN_ERR_RESTARTED != 0 {
            Self::Restarted
        } else if class & CAN_ERR_TX_TIMEOUT != 0 {
            Self::TxTimeout
        } else {
            Self::Other
        })
    }
}

/// The shell's counters (the gateway keeps the frame-level ones).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct Health {
    /// Bus-off error frames.
    pub bus_off: u64,
    /// Error-passive error frames.
    pub error_passive: u64,
    /// Error-warning error frames.
    pub error_warning: u64,
    /// Controller overflow error frames.
    pub controller_overflow: u64,
    /// Controller restarts.
    pub restarted: u64,
    /// Other error frames.
    pub other_errors: u64,
    /// Frames the kernel dropped on a full receive queue (`SO_RXQ_OVFL`).
    pub kernel_drops: u64,
    /// Frames received without a kernel timestamp (stamped on arrival).
    pub unstamped: u64,
    /// `ENETDOWN` reports (interface down, socket kept).
    pub link_down: u64,
    /// Sockets lost (`ENODEV`/`ENXIO` or another error) and reopened.
    pub link_lost: u64,
    /// Failed open attempts.
    pub open_failures: u64,
    /// Successful (re)opens after the first.
    pub reopened: u64,
    /// Frames sent.
    pub tx_sent: u64,
    /// Send attempts that found the queue full (`ENOBUFS`) and were retried.
    pub tx_retries: u64,
    /// Frames dropped after their retries ran out, or on a failing link.
    pub tx_dropped: u64,
    /// Frames dropped unsent because a newer update superseded them.
    pub tx_superseded: u64,
    /// Wall-clock steps absorbed.
    pub clock_steps: u64,
    /// State files written.
    pub persisted: u64,
    /// State file writes that failed.
    pub persist_failures: u64,
    /// Configuration reloads applied.
    pub reloads: u64,
    /// Configuration reloads rejected (the running one kept).
    pub reloads_rejected: u64,
}

impl Health {
    /// Count an error frame of class `c`.
    pub fn count_error(&mut self, c: ErrorClass) {
        match c {
            ErrorClass::BusOff => self.bus_off += 1,
            ErrorClass::ErrorPassive => self.error_passive += 1,
            ErrorClass::ErrorWarning => self.error_warning += 1,
            ErrorClass::ControllerOverflow => self.controller_overflow += 1,
            ErrorClass::Restarted => self.restarted += 1,
            ErrorClass::ErrorActive | ErrorClass::TxTimeout | ErrorClass::Other => {
                self.other_errors += 1;
            }
        }
    }
}

/// First delay before reopening a lost interface.
pub const BACKOFF_INITIAL: Duration = Duration::from_millis(100);
/// Longest delay between reopen attempts. An attempt on a missing interface
/// costs one socket and a name lookup, and the daemon should be back within
/// a second of the interface's return (a re-plugged USB adapter, a restarted
/// gateway driver), however long it was away: with this bound the reopen
/// comes at most 0.8 s after the return, the next broadcast at most one
/// update period after that.
pub const BACKOFF_MAX: Duration = Duration::from_millis(800);

/// Exponential backoff: 100 ms, doubling, at most 800 ms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    next: Duration,
}

impl Default for Backoff {
    fn default() -> Self {
        Self {
            next: BACKOFF_INITIAL,
        }
    }
}

impl Backoff {
    /// The delay before the next attempt; doubles the one after.
    pub fn next_delay(&mut self) -> Duration {
        let d = self.next;
        self.next = (self.next * 2).min(BACKOFF_MAX);
        d
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(class: u32, ctrl: u8) -> CanFrame {
        CanFrame::new(class, true, &[0, ctrl, 0, 0, 0, 0, 0, 0], FrameKind::Error).unwrap()
    }

    #[test]
    fn error_frames_are_classified() {
        assert_eq!(ErrorClass::of(&err(0x40, 0)), Some(ErrorClass::BusOff));
        assert_eq!(
            ErrorClass::of(&err(0x04, 0x20)),
            Some(ErrorClass::ErrorPassive)
        );
        assert_eq!(
            ErrorClass::of(&err(0x04, 0x10)),
            Some(ErrorClass::ErrorPassive)
        );
        assert_eq!(
            ErrorClass::of(&err(0x04, 0x08)),
            Some(ErrorClass::ErrorWarning)
        );
        assert_eq!(
            ErrorClass::of(&err(0x04, 0x01)),
            Some(ErrorClass::ControllerOverflow)
        );
        assert_eq!(
            ErrorClass::of(&err(0x04, 0x40)),
            Some(ErrorClass::ErrorActive)
        );
        assert_eq!(ErrorClass::of(&err(0x100, 0)), Some(ErrorClass::Restarted));
        assert_eq!(ErrorClass::of(&err(0x01, 0)), Some(ErrorClass::TxTimeout));
        assert_eq!(ErrorClass::of(&err(0x200, 0)), Some(ErrorClass::Other));
        // Short error frames do not panic.
        let short = CanFrame::new(0x04, true, &[], FrameKind::Error).unwrap();
        assert_eq!(ErrorClass::of(&short), Some(ErrorClass::Other));
        let data = CanFrame::classic(0x40, false, &[]).unwrap();
        assert_eq!(ErrorClass::of(&data), None);
    }

    #[test]
    fn backoff_doubles_to_its_bound() {
        let mut b = Backoff::default();
        let ms: Vec<_> = (0..8).map(|_| b.next_delay().as_millis()).collect();
        assert_eq!(ms, [100, 200, 400, 800, 800, 800, 800, 800]);
    }
}
