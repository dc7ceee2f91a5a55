//! The ROS 2 command-line conventions: `--ros-args` with `-r from:=to` remaps (topics,
//! `__ns`, `__node`, rules prefixed `<node>:` for one node), `-p name:=value` and
//! `--params-file FILE` in the ROS 2 YAML form, ending at `--` or the end of the line.
//!
//! Names resolve as rcl resolves them: `/abs` stays, `~/x` is `<ns>/<node>/x`, `rel` is
//! `<ns>/rel`; a remap rule matches when its `from` resolves to the same name. Parameter
//! values are YAML (`-p head_modes:=[0, 1]`), as `ros2 run` reads them.

use std::collections::BTreeMap;
use std::path::Path;

use serde_yaml::Value;

/// What `--ros-args` said.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// `-r from:=to` rules for names (in order; the first match wins, as in rcl).
    remaps: Vec<(String, String)>,
    /// `__ns:=`, when given.
    pub namespace: Option<String>,
    /// `__node:=`, when given.
    pub node_name: Option<String>,
    /// Parameters from `--params-file` then `-p` (later ones win), flattened `a.b` names.
    pub params: BTreeMap<String, Value>,
}

/// A `--ros-args` mistake, naming the argument.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("--ros-args: {0}")]
pub struct RosArgsError(pub String);

fn err(text: impl Into<String>) -> RosArgsError {
    RosArgsError(text.into())
}

/// Splits `argv` at `--ros-args`: the program's own arguments and the ROS ones (up to `--`,
/// after which arguments are the program's again).
pub fn split_ros_args(argv: Vec<String>) -> (Vec<String>, Vec<String>) {
    let Some(start) = argv.iter().position(|a| a == "--ros-args") else {
        return (argv, Vec::new());
    };
    let mut own = argv[..start].to_vec();
    let rest = &argv[start + 1..];
    let end = rest.iter().position(|a| a == "--").unwrap_or(rest.len());
    own.extend(rest.get(end + 1..).unwrap_or_default().iter().cloned());
    (own, rest[..end].to_vec())
}

impl RosArgs {
    /// Parses the arguments after `--ros-args` for node `node_name` (the default name: rules
    /// prefixed with another node's name are skipped).
    pub fn parse(args: &[String], node_name: &str) -> Result<Self, RosArgsError> {
        let mut out = RosArgs::default();
        let mut files = Vec::new();
        let mut cli_params = Vec::new();
        let mut it = args.iter();
        while let Some(flag) = it.next() {
            let mut value = |what: &str| it.next().cloned().ok_or_else(|| err(format!("{flag} needs {what}")));
            match flag.as_str() {
                "-r" | "--remap" => out.remap(&value("from:=to")?, node_name)?,
                "-p" | "--param" => cli_params.push(value("name:=value")?),
                "--params-file" => files.push(value("a file")?),
                other => return Err(err(format!("unknown argument {other:?} (this node takes -r, -p, --params-file)"))),
            }
        }
        for file in files {
            out.load_params_file(Path::new(&file), node_name)?;
        }
        for rule in cli_params {
            let (name, text) = rule
                .split_once(":=")
                .ok_or_else(|| err(format!("-p {rule:?}: expected name:=value")))?;
            let value = serde_yaml::from_str(text).map_err(|e| err(format!("-p {name}: {e}")))?;
            out.params.insert(name.to_owned(), value);
        }
        Ok(out)
    }

    fn remap(&mut self, rule: &str, node_name: &str) -> Result<(), RosArgsError> {
        let (from, to) = rule
            .split_once(":=")
            .ok_or_else(|| err(format!("-r {rule:?}: expected from:=to")))?;
        // `node:from:=to` applies to that node only.
        let from = match from.split_once(':') {
            Some((node, from)) if node == node_name => from,
            Some(_) => return Ok(()),
            None => from,
        };
        if to.is_empty() {
            return Err(err(format!("-r {rule:?}: empty replacement")));
        }
        match from {
            "__ns" => self.namespace = Some(to.to_owned()),
            "__node" | "__name" => self.node_name = Some(to.to_owned()),
            _ => self.remaps.push((from.to_owned(), to.to_owned())),
        }
        Ok(())
    }

    /// Reads a ROS 2 parameters file: `<node>: ros__parameters: {...}`, where `<node>` is the
    /// node's name, its fully qualified name, `/**` or `*`.
    fn load_params_file(&mut self, path: &Path, node_name: &str) -> Result<(), RosArgsError> {
        let text = std::fs::read_to_string(path).map_err(|e| err(format!("--params-file {}: {e}", path.display())))?;
        let doc: Value = serde_yaml::from_str(&text).map_err(|e| err(format!("--params-file {}: {e}", path.display())))?;
        let Value::Mapping(nodes) = doc else {
            return Err(err(format!("--params-file {}: not a mapping of node names", path.display())));
        };
        for (key, section) in nodes {
            let key = key.as_str().unwrap_or_default();
            let applies = matches!(key, "/**" | "*" | "**") || key.trim_start_matches('/').rsplit('/').next() == Some(node_name);
            if !applies {
                continue;
            }
            let params = section
                .get("ros__parameters")
                .ok_or_else(|| err(format!("--params-file {}: {key} has no ros__parameters", path.display())))?;
            flatten("", params, &mut self.params);
        }
        Ok(())
    }

    /// The name `name` (a topic of node `node_name` in `namespace`) resolves to after the remaps.
    pub fn resolve(&self, name: &str, namespace: &str, node_name: &str) -> String {
        let full = expand(name, namespace, node_name);
        self.remaps
            .iter()
            .find(|(from, _)| expand(from, namespace, node_name) == full)
            .map_or(full, |(_, to)| expand(to, namespace, node_name))
    }
}

fn flatten(prefix: &str, value: &Value, out: &mut BTreeMap<String, Value>) {
    match value {
        Value::Mapping(map) => {
            for (k, v) in map {
                let key = k.as_str().map(str::to_owned).unwrap_or_else(|| format!("{k:?}"));
                let name = if prefix.is_empty() { key } else { format!("{prefix}.{key}") };
                flatten(&name, v, out);
            }
        }
        other => {
            out.insert(prefix.to_owned(), other.clone());
        }
    }
}

/// The fully qualified form of `name` for a node `node_name` in `namespace`.
pub fn expand(name: &str, namespace: &str, node_name: &str) -> String {
    let ns = namespace.trim_end_matches('/');
    if name.starts_with('/') {
        name.to_owned()
    } else if let Some(private) = name.strip_prefix("~/") {
        format!("{ns}/{node_name}/{private}")
    } else if name == "~" {
        format!("{ns}/{node_name}")
    } else {
        format!("{ns}/{name}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(args: &[&str]) -> Vec<String> {
        args.iter().map(|s| (*s).to_owned()).collect()
    }

    #[test]
    fn ros_args_are_split_off_up_to_the_double_dash() {
        let (own, ros) = split_ros_args(strings(&["x", "ros2", "--ros-args", "-r", "a:=b", "--", "--model", "m"]));
        assert_eq!((own, ros), (strings(&["x", "ros2", "--model", "m"]), strings(&["-r", "a:=b"])));
        let (own, ros) = split_ros_args(strings(&["x", "--ros-args", "-p", "a:=1"]));
        assert_eq!((own, ros), (strings(&["x"]), strings(&["-p", "a:=1"])));
    }

    #[test]
    fn remaps_resolve_like_rcl() {
        let args = RosArgs::parse(
            &strings(&["-r", "__ns:=/robot1", "-r", "joint_states:=/hw/joint_states", "-r", "other:x:=y", "-r", "~/goals:=/g"]),
            "lookout_head",
        )
        .unwrap();
        assert_eq!(args.namespace.as_deref(), Some("/robot1"));
        let ns = args.namespace.clone().unwrap();
        assert_eq!(args.resolve("joint_states", &ns, "lookout_head"), "/hw/joint_states", "the rule's from resolves in the namespace too");
        assert_eq!(args.resolve("pose", &ns, "lookout_head"), "/robot1/pose");
        assert_eq!(args.resolve("/robot1/joint_states", "/", "n"), "/robot1/joint_states");
        let args = RosArgs::parse(&strings(&["-r", "joint_states:=/hw/joint_states", "-r", "~/goals:=/g"]), "n").unwrap();
        assert_eq!(args.resolve("joint_states", "/", "n"), "/hw/joint_states");
        assert_eq!(args.resolve("goals", "/", "n"), "/goals");
        assert_eq!(args.resolve("~/goals", "/", "n"), "/g");
        assert_eq!(args.resolve("x", "/", "n"), "/x", "rules of other nodes are skipped");
    }

    #[test]
    fn params_come_from_files_then_the_command_line() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("p.yaml");
        std::fs::write(
            &file,
            "/**:\n  ros__parameters:\n    stale_after_s: 0.3\n    head_modes: [0, 5]\nlookout_head:\n  ros__parameters:\n    limits:\n      max_acceleration_rad_s2: 10.0\nother:\n  ros__parameters:\n    stale_after_s: 9.0\n",
        )
        .unwrap();
        let args = RosArgs::parse(
            &strings(&["--params-file", file.to_str().unwrap(), "-p", "stale_after_s:=0.2"]),
            "lookout_head",
        )
        .unwrap();
        assert_eq!(args.params["stale_after_s"], Value::from(0.2));
        assert_eq!(args.params["limits.max_acceleration_rad_s2"], Value::from(10.0));
        assert_eq!(args.params["head_modes"], serde_yaml::from_str::<Value>("[0, 5]").unwrap());
    }

    #[test]
    fn mistakes_are_named() {
        for (args, says) in [
            (vec!["-r", "nothing"], "from:=to"),
            (vec!["-p"], "-p needs"),
            (vec!["--bogus"], "--bogus"),
            (vec!["-p", "a:=[1,"], "-p a"),
            (vec!["--params-file", "/no/such/file"], "/no/such/file"),
        ] {
            let e = RosArgs::parse(&strings(&args), "n").unwrap_err().to_string();
            assert!(e.contains(says), "{args:?}: {e}");
        }
    }
}
