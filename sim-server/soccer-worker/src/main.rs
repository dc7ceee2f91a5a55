//! `lookout-worker`: serves lookout simulation env slots over Zenoh until SIGINT/SIGTERM
//! (no subcommand), or runs a tool (`bench`, `baselines`, `loadgen`). `--help` lists the
//! flags; the command line itself lives in `lookout_sim::cli`.

use anyhow::{anyhow, Context, Result};
use clap::Parser;
use lookout_sim::cli::{Args, Command, ServeArgs};
use lookout_sim::worker;

fn main() -> Result<()> {
    let args = Args::parse();
    args.log.init()?;
    match args.command {
        None => serve(&args.serve),
        Some(Command::Bench(bench)) => Ok(bench.run()?),
        Some(Command::Baselines(baselines)) => Ok(baselines.run()?),
        Some(Command::Loadgen(loadgen)) => Ok(loadgen.run()?),
    }
}

#[tokio::main]
async fn serve(args: &ServeArgs) -> Result<()> {
    let settings = args.settings()?;
    let config = zenoh::Config::try_from(&args.zenoh)?;
    let session = zenoh::open(config)
        .await
        .map_err(|err| anyhow!("{err}"))
        .context("cannot open the Zenoh session (check --mode, --connect, --listen and --config)")?;
    worker::run(session, settings, worker::shutdown_signal()).await?;
    Ok(())
}
