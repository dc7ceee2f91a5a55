//! What every lookout program on the Zenoh network shares (`lookout-worker`, the example
//! workers, `lookout-deploy`), so that none of them reaches into another for it:
//!
//! - [`ZenohArgs`] (`zenoh_args`): the Zenoh flags and `TryFrom<&ZenohArgs> for zenoh::Config`
//!   (the local default, `--config` files, `--connect`, `--listen`, `--mode`, the lease).
//! - [`LogArgs`] (`logging`): `--log-level`, `--log-json` and the `tracing` subscriber.
//! - [`shutdown_signal`] (`shutdown`): the SIGINT/SIGTERM future a daemon stops on.
//! - [`seconds`] (`values`): the parser of a duration flag in seconds.
#![deny(missing_docs)]

mod logging;
mod shutdown;
mod values;
mod zenoh_args;

pub use self::{
    logging::{LogArgs, LogError},
    shutdown::shutdown_signal,
    values::seconds,
    zenoh_args::{Mode, ZenohArgs, ZenohConfigError, DEFAULT_LEASE_MS, LEASE_MS_RANGE},
};
