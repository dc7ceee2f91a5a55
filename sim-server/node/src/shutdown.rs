//! Graceful shutdown: the signal future the binary passes to [`run`](super::run), and the
//! [`Shutdown`] listener each task of the worker holds (mini-redis' pattern: one `broadcast`
//! sender dropped by `run`, one receiver per task).

use std::future::Future;

use tokio::signal::unix::{signal, SignalKind};
use tokio::sync::broadcast;
use tracing::warn;

/// Listens for the worker's shutdown notice.
#[derive(Debug)]
pub(crate) struct Shutdown {
    is_shutdown: bool,
    notify: broadcast::Receiver<()>,
}

impl Shutdown {
    /// A listener on `notify` (a receiver of the worker's shutdown channel).
    pub(crate) fn new(notify: broadcast::Receiver<()>) -> Shutdown {
        Shutdown {
            is_shutdown: false,
            notify,
        }
    }

    /// Waits for the notice; returns at once if it already came.
    pub(crate) async fn recv(&mut self) {
        if self.is_shutdown {
            return;
        }
        // An error means the sender is gone, which is the notice too.
        let _ = self.notify.recv().await;
        self.is_shutdown = true;
    }
}

/// A future that resolves with `"SIGINT"` or `"SIGTERM"` when the process receives that
/// signal. The handlers are installed when this is called (inside a tokio runtime), not when
/// the future is first polled, so a signal that arrives while the worker is still starting is
/// not lost to the default action. A handler that cannot be installed is logged, and that
/// signal then never resolves the future.
pub fn shutdown_signal() -> impl Future<Output = &'static str> {
    let listen = |kind: SignalKind, name: &'static str| {
        let stream = signal(kind);
        async move {
            match stream {
                Ok(mut stream) => {
                    stream.recv().await;
                }
                Err(err) => {
                    warn!(cause = %err, "cannot listen for {name}");
                    std::future::pending::<()>().await;
                }
            }
            name
        }
    };
    let (interrupt, terminate) = (
        listen(SignalKind::interrupt(), "SIGINT"),
        listen(SignalKind::terminate(), "SIGTERM"),
    );
    async move {
        tokio::select! {
            name = interrupt => name,
            name = terminate => name,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn every_listener_hears_the_notice_once_the_sender_is_dropped() {
        let (notify, _) = broadcast::channel(1);
        let mut a = Shutdown::new(notify.subscribe());
        let mut b = Shutdown::new(notify.subscribe());
        drop(notify);
        a.recv().await;
        b.recv().await;
        a.recv().await;
        assert!(a.is_shutdown && b.is_shutdown);
    }
}
