//! The [`Shutdown`] listener each task of the worker holds (mini-redis' pattern: one
//! `broadcast` sender dropped by `run`, one receiver per task). The signal that starts a
//! shutdown is the binary's (`lookout_node::shutdown_signal`).

use tokio::sync::broadcast;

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
