//! Golden bytes: every sample equals `proto/golden/<name>.bin`. With `LOOKOUT_BLESS=1` the
//! files are (re)written instead; then update `proto/golden/README.md` if values changed.

use std::path::PathBuf;

use crate::samples;

fn golden_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("golden")
}

fn blessing() -> bool {
    std::env::var_os("LOOKOUT_BLESS").is_some_and(|v| v == "1")
}

#[test]
fn samples_match_the_golden_files() {
    let dir = golden_dir();
    let mut stale = Vec::new();
    for sample in samples::golden() {
        let path = dir.join(format!("{}.bin", sample.name));
        if blessing() {
            std::fs::write(&path, &sample.bytes)
                .unwrap_or_else(|e| panic!("writing {}: {e}", path.display()));
            continue;
        }
        let golden = std::fs::read(&path).unwrap_or_else(|e| {
            panic!(
                "reading {} ({e}); run with LOOKOUT_BLESS=1 to create it",
                path.display()
            )
        });
        if golden != sample.bytes {
            stale.push(sample.name);
        }
    }
    assert!(
        stale.is_empty(),
        "encoding changed for {stale:?}: if intended, bump PROTOCOL_VERSION, rerun with LOOKOUT_BLESS=1 \
         and update proto/golden/README.md (and learner/tests/test_codec.py)"
    );
}

#[test]
fn golden_files_decode_to_their_samples() {
    for sample in samples::golden() {
        let path = golden_dir().join(format!("{}.bin", sample.name));
        let Ok(golden) = std::fs::read(&path) else {
            continue;
        };
        assert!(
            (sample.decodes_to_itself)(&golden),
            "{} does not decode to its sample",
            path.display()
        );
    }
}

#[test]
fn golden_dir_holds_exactly_the_samples() {
    let mut expected: Vec<String> = samples::golden().iter().map(|s| format!("{}.bin", s.name)).collect();
    expected.sort();
    let mut found: Vec<String> = std::fs::read_dir(golden_dir())
        .expect("proto/golden exists")
        .map(|entry| {
            entry
                .expect("readable dir entry")
                .file_name()
                .to_string_lossy()
                .into_owned()
        })
        .filter(|name| name.ends_with(".bin"))
        .collect();
    found.sort();
    if !blessing() {
        assert_eq!(found, expected, "proto/golden/*.bin and the samples disagree");
    }
}

#[test]
fn readme_lists_every_file_with_its_size() {
    let readme = std::fs::read_to_string(golden_dir().join("README.md")).expect("proto/golden/README.md");
    for sample in samples::golden() {
        let file = format!("`{}.bin`", sample.name);
        let size = format!("| {} |", sample.bytes.len());
        assert!(
            readme
                .lines()
                .any(|line| line.contains(&file) && line.contains(&size)),
            "README.md has no table row for {file} with size {}",
            sample.bytes.len()
        );
    }
}
