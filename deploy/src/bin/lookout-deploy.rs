//! `lookout-deploy`: evaluates an exported policy in the Rust simulation (`eval`) or runs it as
//! the head-behaviour node over Zenoh (`serve`) or ROS 2 (`ros2`). The command line lives in
//! `lookout_deploy::cli`.

use anyhow::{anyhow, Context, Result};
use clap::Parser;
use lookout_deploy::cli::{Args, Command, EvalArgs, Ros2Args, ServeArgs};
use lookout_deploy::node;
use lookout_deploy::ros2::{launch, ros_args::split_ros_args};
use lookout_deploy::{evaluate, evaluate_on_workers, EvalReport, HeadNode};

fn main() -> Result<()> {
    let (own, ros_args) = split_ros_args(std::env::args().collect());
    let args = Args::parse_from(own);
    args.log.init()?;
    match &args.command {
        Command::Eval(eval) => run_eval(eval),
        Command::Serve(serve) => run_serve(serve),
        Command::Ros2(ros2) => run_ros2(ros2, &ros_args),
    }
}

#[tokio::main]
async fn run_ros2(args: &Ros2Args, ros_args: &[String]) -> Result<()> {
    let (policy, spec) = args.model_args().load()?;
    launch::serve(args.launch()?, policy, spec, ros_args, async {
        tracing::info!(signal = lookout_node::shutdown_signal().await, "shutting down");
    })
    .await?;
    Ok(())
}

fn run_eval(args: &EvalArgs) -> Result<()> {
    if args.on_workers {
        return run_eval_on_workers(args);
    }
    let (policy, spec) = args.model.load()?;
    let actions = args.actions.mode();
    let episodes = evaluate(&policy, &spec, args.seed, args.episodes, actions)?;
    if let Some(path) = &args.trace {
        lookout_deploy::trace_game(&policy, &spec, args.seed, actions, path)?;
    }
    let report = EvalReport::new(
        &args.model.model.display().to_string(),
        &spec,
        args.seed,
        actions,
        &episodes,
    );
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.table());
    }
    Ok(())
}

fn run_eval_on_workers(args: &EvalArgs) -> Result<()> {
    let overrides = match &args.model.env_overrides {
        Some(path) => std::fs::read_to_string(path).with_context(|| format!("cannot read --env-overrides {}", path.display()))?,
        None => String::new(),
    };
    let config = zenoh::Config::try_from(&args.zenoh)?;
    let learner_id = format!("deploy-{}", std::process::id());
    let client = lookout_client::Client::connect(config, &args.namespace, &learner_id)?;
    let report = evaluate_on_workers(
        &client,
        &args.model.model,
        args.model.env.as_deref(),
        &overrides,
        args.episodes,
        args.seed,
        args.actions.mode(),
    )?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.table());
    }
    Ok(())
}

#[tokio::main]
async fn run_serve(args: &ServeArgs) -> Result<()> {
    let (settings, stale_after) = args.settings()?;
    let (policy, spec) = args.model.load()?;
    // Refuses a sampled node of a model without an action std, before any network.
    let node = HeadNode::new(policy.instance()?, &spec, stale_after, args.actions.mode())?;
    let config = zenoh::Config::try_from(&args.zenoh)?;
    let session = zenoh::open(config)
        .await
        .map_err(|err| anyhow!("{err}"))
        .context("cannot open the Zenoh session (check --mode, --connect, --listen and --config)")?;
    let shutdown = async {
        let signal = lookout_node::shutdown_signal().await;
        tracing::info!(signal, "shutting down");
    };
    node::serve(session, settings, node, shutdown).await?;
    Ok(())
}
