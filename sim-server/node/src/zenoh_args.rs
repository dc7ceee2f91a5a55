//! The Zenoh flags every lookout program shares ([`ZenohArgs`]) and their conversion to a
//! `zenoh::Config`: a JSON5 file (`--config`) if given, else the local default, then each flag
//! on top. Any Zenoh setting the flags do not cover (TLS, user/password, access control, ...)
//! comes from the file unchanged.
//!
//! Zenoh's low-latency transport (`transport: { unicast: { lowlatency: true, qos: { enabled:
//! false } } }` in a `--config` file) cut vector-step round trips by 15-20% on loopback here,
//! but only works when the worker *and* every learner set it, and it refuses messages over
//! 64 KiB; so it is off by default.

use std::path::PathBuf;

use serde_json::{json, Value};
use zenoh::Config;

/// The Zenoh lease lookout programs announce, milliseconds: peers notice a hung process after
/// about 0.75 x this; a crashed one within milliseconds over TCP (the connection closes), after
/// about this much over QUIC (nothing tells the peer).
pub const DEFAULT_LEASE_MS: u64 = 1000;

/// Link protocols whose endpoints get a warning at start: Zenoh 1.10's `tls/` link reads and
/// writes one rustls stream from two threads (eclipse-zenoh/zenoh#2557) and drops links under
/// load; `quic/` takes the same certificates (docs/operations.md, section 4, "Why not tls/").
pub const RACY_LINK_PROTOCOLS: &[&str] = &["tls"];

/// The leases `--lease-ms` accepts, milliseconds: from 100 ms (Zenoh sends keep-alives at a
/// quarter of the lease; 0 would make that a busy loop) up to one hour.
pub const LEASE_MS_RANGE: std::ops::RangeInclusive<u64> = 100..=3_600_000;

/// The Zenoh session role.
#[derive(clap::ValueEnum, Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Talk to other peers directly (one host, or a LAN).
    Peer,
    /// Go through a router (`--connect tcp/<router>:7447`).
    Client,
    /// Be a router others connect to.
    Router,
}

impl Mode {
    fn as_str(self) -> &'static str {
        match self {
            Mode::Peer => "peer",
            Mode::Client => "client",
            Mode::Router => "router",
        }
    }
}

/// Where and how to join the Zenoh network.
///
/// Without `--config`, the default keeps everything on this machine: peer mode, multicast
/// scouting on the loopback interface only (`lo`), listening on `tcp/127.0.0.1:<any port>`,
/// so workers and learners on one host find each other and no traffic leaves it.
#[derive(clap::Args, Debug, Clone, PartialEq, Eq)]
pub struct ZenohArgs {
    /// Zenoh mode [default: peer, or the --config file's].
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Endpoint to connect to, e.g. `tcp/10.0.0.5:7447` (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoint to listen on, e.g. `tcp/0.0.0.0:7447` (repeatable).
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// A Zenoh JSON5 configuration file (TLS, user/password, access control, ...); the other
    /// flags are applied on top of it.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Switch multicast scouting off: peers then meet only through --connect/--listen.
    #[arg(long)]
    pub no_multicast_scouting: bool,
    /// Zenoh lease announced by this process, milliseconds (100 to 3600000).
    #[arg(long, value_name = "MS", default_value_t = DEFAULT_LEASE_MS, allow_negative_numbers = true,
          value_parser = clap::value_parser!(u64).range(LEASE_MS_RANGE))]
    pub lease_ms: u64,
}

impl Default for ZenohArgs {
    fn default() -> Self {
        ZenohArgs {
            mode: None,
            connect: Vec::new(),
            listen: Vec::new(),
            config: None,
            no_multicast_scouting: false,
            lease_ms: DEFAULT_LEASE_MS,
        }
    }
}

/// A Zenoh configuration that could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ZenohConfigError {
    /// The `--config` file could not be read or parsed.
    #[error("cannot load the Zenoh configuration {}: {cause}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// Zenoh's error.
        cause: String,
    },
    /// Zenoh refused a value (an endpoint that does not parse, for instance).
    #[error("Zenoh refused `{key}` = {value}: {cause}")]
    Value {
        /// The configuration key.
        key: &'static str,
        /// The value, as JSON.
        value: String,
        /// Zenoh's error.
        cause: String,
    },
}

fn set(config: &mut Config, key: &'static str, value: Value) -> Result<(), ZenohConfigError> {
    let value = value.to_string();
    config
        .insert_json5(key, &value)
        .map_err(|err| ZenohConfigError::Value {
            key,
            value,
            cause: err.to_string(),
        })
}

/// Peer mode, multicast scouting on `lo` only, listening on `tcp/127.0.0.1:0`.
fn local_default() -> Result<Config, ZenohConfigError> {
    let mut config = Config::default();
    set(&mut config, "mode", json!("peer"))?;
    set(&mut config, "scouting/multicast/enabled", json!(true))?;
    set(&mut config, "scouting/multicast/interface", json!("lo"))?;
    set(&mut config, "listen/endpoints", json!(["tcp/127.0.0.1:0"]))?;
    Ok(config)
}

impl TryFrom<&ZenohArgs> for Config {
    type Error = ZenohConfigError;

    fn try_from(args: &ZenohArgs) -> Result<Config, ZenohConfigError> {
        let mut config = match &args.config {
            Some(path) => Config::from_file(path).map_err(|err| ZenohConfigError::File {
                path: path.clone(),
                cause: err.to_string(),
            })?,
            None => local_default()?,
        };
        if let Some(mode) = args.mode {
            set(&mut config, "mode", json!(mode.as_str()))?;
        }
        if !args.connect.is_empty() {
            set(&mut config, "connect/endpoints", json!(args.connect))?;
        }
        if !args.listen.is_empty() {
            set(&mut config, "listen/endpoints", json!(args.listen))?;
        }
        if args.no_multicast_scouting {
            set(&mut config, "scouting/multicast/enabled", json!(false))?;
        }
        set(&mut config, "transport/link/tx/lease", json!(args.lease_ms))?;
        let racy = racy_endpoints(&config);
        if !racy.is_empty() {
            tracing::warn!(
                endpoints = %racy.join(", "),
                "Zenoh 1.10's tls/ link drops links under load (eclipse-zenoh/zenoh#2557): use quic/ \
                 endpoints, which take the same certificates (docs/operations.md, section 4)"
            );
        }
        Ok(config)
    }
}

/// The listen and connect endpoints of `config` (a list, or one list per mode) whose protocol
/// is one of [`RACY_LINK_PROTOCOLS`].
pub fn racy_endpoints(config: &Config) -> Vec<String> {
    ["listen/endpoints", "connect/endpoints"]
        .iter()
        .filter_map(|key| config.get_json(key).ok())
        .filter_map(|text| serde_json::from_str::<Value>(&text).ok())
        .flat_map(|value| match value {
            Value::Object(per_mode) => per_mode.into_iter().map(|(_, list)| list).collect(),
            list => vec![list],
        })
        .filter_map(|list| list.as_array().cloned())
        .flatten()
        .filter_map(|endpoint| endpoint.as_str().map(str::to_owned))
        .filter(|endpoint| {
            let protocol = endpoint.split('/').next().unwrap_or_default();
            RACY_LINK_PROTOCOLS.contains(&protocol)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn get(config: &Config, key: &str) -> String {
        config.get_json(key).unwrap()
    }

    #[test]
    fn the_default_stays_on_this_machine() {
        let config = Config::try_from(&ZenohArgs::default()).unwrap();
        assert_eq!(get(&config, "mode"), "\"peer\"");
        assert_eq!(get(&config, "scouting/multicast/interface"), "\"lo\"");
        assert_eq!(get(&config, "listen/endpoints"), "[\"tcp/127.0.0.1:0\"]");
        assert_eq!(get(&config, "transport/link/tx/lease"), "1000");
    }

    /// `proto/constants/shared.json`, the table the Python learner's tests check too.
    fn shared_constants() -> Value {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../proto/constants/shared.json");
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    #[test]
    fn the_local_default_and_the_lease_match_the_shared_table() {
        let shared = shared_constants();
        let config = Config::try_from(&ZenohArgs::default()).unwrap();
        let table = shared["zenoh_local_default"].as_object().unwrap();
        assert_eq!(table.len(), 4, "every key of the local default is listed");
        for (key, value) in table {
            let got: Value = serde_json::from_str(&get(&config, key)).unwrap();
            assert_eq!(&got, value, "{key}");
        }
        assert_eq!(shared["default_lease_ms"], json!(DEFAULT_LEASE_MS));
        assert_eq!(shared["racy_link_protocols"], json!(RACY_LINK_PROTOCOLS));
    }

    #[test]
    fn tls_endpoints_are_named_for_the_start_up_warning_and_quic_ones_are_not() {
        let args = ZenohArgs {
            listen: vec!["quic/0.0.0.0:7447".into(), "tls/0.0.0.0:7448".into()],
            connect: vec!["tls/10.0.0.2:7447".into(), "tcp/10.0.0.3:7447".into()],
            ..ZenohArgs::default()
        };
        let config = Config::try_from(&args).unwrap();
        assert_eq!(racy_endpoints(&config), ["tls/0.0.0.0:7448", "tls/10.0.0.2:7447"]);
        assert!(racy_endpoints(&Config::try_from(&ZenohArgs::default()).unwrap()).is_empty());
    }

    #[test]
    fn flags_win_over_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("zenoh.json5");
        std::fs::write(
            &path,
            r#"{ mode: "client", connect: { endpoints: ["tcp/10.0.0.1:7447"] } }"#,
        )
        .unwrap();
        let args = ZenohArgs {
            config: Some(path),
            mode: Some(Mode::Router),
            listen: vec!["tcp/127.0.0.1:7450".into()],
            no_multicast_scouting: true,
            ..ZenohArgs::default()
        };
        let config = Config::try_from(&args).unwrap();
        assert_eq!(get(&config, "mode"), "\"router\"");
        assert_eq!(get(&config, "connect/endpoints"), "[\"tcp/10.0.0.1:7447\"]");
        assert_eq!(get(&config, "listen/endpoints"), "[\"tcp/127.0.0.1:7450\"]");
        assert_eq!(get(&config, "scouting/multicast/enabled"), "false");
    }

    #[test]
    fn leases_out_of_range_are_refused_naming_the_flag() {
        use clap::Parser;

        #[derive(Parser, Debug)]
        struct Flags {
            #[command(flatten)]
            zenoh: ZenohArgs,
        }
        for lease in ["0", "99", "3600001", "-1", "1e3"] {
            let err = Flags::try_parse_from(["p", "--lease-ms", lease]).unwrap_err().to_string();
            assert!(err.contains("--lease-ms"), "{lease}: {err}");
        }
        for lease in [100, DEFAULT_LEASE_MS, 60_000, 3_600_000] {
            let flags = Flags::try_parse_from(["p", "--lease-ms", &lease.to_string()]).unwrap();
            assert_eq!(flags.zenoh.lease_ms, lease);
        }
    }

    #[test]
    fn errors_name_the_file_or_the_value() {
        let missing = ZenohArgs {
            config: Some("/nonexistent/zenoh.json5".into()),
            ..ZenohArgs::default()
        };
        let err = Config::try_from(&missing).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/zenoh.json5"), "{err}");
        let bad = ZenohArgs {
            connect: vec!["not an endpoint".into()],
            ..ZenohArgs::default()
        };
        let err = Config::try_from(&bad).unwrap_err();
        assert!(err.to_string().contains("connect/endpoints"), "{err}");
    }
}
