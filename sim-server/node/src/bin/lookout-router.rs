//! `lookout-router`: a plain Zenoh router (what `zenohd` does, without plugins or the admin
//! REST API), built from the same Zenoh library as the workers so it costs no extra compile.
//! Learners and workers in client mode connect to it (`--connect tcp/<router>:7447`); it
//! routes until SIGINT/SIGTERM. Takes the Zenoh flags every lookout program takes (a
//! `--config` file for TLS, logins and ACLs); the mode is always `router`.

use anyhow::{anyhow, Result};
use clap::Parser;
use lookout_node::{LogArgs, Mode, ZenohArgs};

/// `lookout-router`: a Zenoh router for lookout's learners and workers.
#[derive(Parser, Debug)]
#[command(name = "lookout-router", version)]
struct Args {
    /// Zenoh network (`--mode` is ignored: always router).
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Logging.
    #[command(flatten)]
    log: LogArgs,
}

#[tokio::main]
async fn main() -> Result<()> {
    let mut args = Args::parse();
    args.log.init()?;
    args.zenoh.mode = Some(Mode::Router);
    let session = zenoh::open(zenoh::Config::try_from(&args.zenoh)?)
        .await
        .map_err(|err| anyhow!("cannot open the Zenoh router session: {err}"))?;
    tracing::info!(zid = %session.zid(), "router ready");
    let signal = lookout_node::shutdown_signal().await;
    tracing::info!(signal, "shutting down");
    session.close().await.map_err(|err| anyhow!("{err}"))?;
    Ok(())
}
