//! Signals as control messages for the daemon loop.
//!
//! Owns: [`Control`] and [`listen`], which turns SIGTERM and SIGINT into
//! [`Control::Shutdown`] and SIGHUP into [`Control::Reload`] on the channel
//! the loop reads. Tests send on the same channel.

use tokio::signal::unix::{SignalKind, signal};
use tokio::sync::mpsc;

/// What the loop is asked to do from outside.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Re-read the configuration (SIGHUP); keep the running one if the new
    /// one is bad.
    Reload,
    /// Persist and stop (SIGTERM, SIGINT).
    Shutdown,
}

/// Install the handlers and forward signals to `tx` from a spawned task.
pub fn listen(tx: mpsc::Sender<Control>) -> std::io::Result<()> {
    let mut term = signal(SignalKind::terminate())?;
    let mut int = signal(SignalKind::interrupt())?;
    let mut hup = signal(SignalKind::hangup())?;
    tokio::spawn(async move {
        loop {
            let control = tokio::select! {
                _ = term.recv() => Control::Shutdown,
                _ = int.recv() => Control::Shutdown,
                _ = hup.recv() => Control::Reload,
            };
            tracing::debug!(?control, "signal");
            if tx.send(control).await.is_err() {
                return;
            }
        }
    });
    Ok(())
}
