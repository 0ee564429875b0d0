//! End-to-end tests of `vbhas index` and `vbhas query` (issue 6 items 1, 2
//! and 5) on the Xia style clips and CMU subject 86.

#[allow(dead_code)] // Helpers other end-to-end tests use.
mod util;

use predicates::prelude::*;
use std::path::{Path, PathBuf};
use util::{fixture, scratch, stdout_of, vbhas};

fn xia() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(fixture("style-xia"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "bvh"))
        .collect();
    v.sort();
    v
}

fn add(lib: &Path, files: &[PathBuf]) -> assert_cmd::assert::Assert {
    vbhas()
        .args(["index", "add"])
        .arg(lib)
        .args(files)
        .args(["--label-pattern", "{style}_{content}_{}"])
        .assert()
}

/// `index ls --json`: one JSON object per clip.
fn ls(lib: &Path) -> Vec<serde_json::Value> {
    let out = vbhas()
        .args(["index", "ls", "--json"])
        .arg(lib)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    stdout_of(&out)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

#[test]
fn add_then_query_finds_the_walks() {
    let dir = scratch();
    let lib = dir.path().join("lib.db");
    add(&lib, &xia()).success();
    let clips = ls(&lib);
    assert_eq!(clips.len(), 9);
    let angry = &clips[0];
    assert_eq!(
        angry["labels"],
        serde_json::json!(["content=13", "style=angry"])
    );
    assert_eq!(angry["end"], 140);
    // Adding the same files again is a no-op.
    add(&lib, &xia()[..3]).success();
    assert_eq!(ls(&lib), clips);
    // The neutral walk finds itself, then the three other walks (content 01).
    let out = vbhas()
        .arg("query")
        .arg(&lib)
        .arg(fixture("style-xia/neutral_01_000.bvh"))
        .args(["-k", "4", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let doc: serde_json::Value = serde_json::from_str(&stdout_of(&out)).unwrap();
    assert_eq!(doc["vbhas"], "results");
    assert_eq!(doc["version"], 1);
    let ranked = doc["ranked"].as_array().unwrap();
    assert_eq!(ranked.len(), 4);
    assert!(ranked[0]["path"]
        .as_str()
        .unwrap()
        .ends_with("neutral_01_000.bvh"));
    assert!(ranked[0]["distance"].as_f64().unwrap() < 1e-9);
    for r in ranked {
        assert!(
            r["labels"]
                .as_array()
                .unwrap()
                .contains(&"content=01".into()),
            "{r}"
        );
    }
    // Flat search and a frame range give a table.
    vbhas()
        .arg("query")
        .arg(&lib)
        .arg(fixture("style-xia/neutral_01_000.bvh"))
        .args(["--flat", "--frames", "0:200", "-k", "2"])
        .assert()
        .success()
        .stdout(predicate::str::starts_with("rank\tid\tdistance"))
        .stdout(predicate::str::contains("content=01"));
}

#[test]
fn segments_of_a_capture_become_clips() {
    let dir = scratch();
    let seg = dir.path().join("seg.json");
    let (amc, asf) = (fixture("cmu86/86_09.amc"), fixture("cmu86/86.asf"));
    vbhas()
        .arg("segment")
        .arg(&amc)
        .arg("--asf")
        .arg(&asf)
        .args(["--method", "coarse", "-o"])
        .arg(&seg)
        .assert()
        .success();
    let doc: serde_json::Value = serde_json::from_slice(&std::fs::read(&seg).unwrap()).unwrap();
    let n = doc["segments"].as_array().unwrap().len();
    let lib = dir.path().join("lib.db");
    let add = || {
        vbhas()
            .args(["index", "add"])
            .arg(&lib)
            .arg(&amc)
            .arg("--asf")
            .arg(&asf)
            .arg("--segments")
            .arg(&seg)
            .assert()
    };
    add().success();
    let clips = ls(&lib);
    assert_eq!(clips.len(), n);
    let frames: u64 = clips
        .iter()
        .map(|c| c["end"].as_u64().unwrap() - c["start"].as_u64().unwrap())
        .sum();
    assert_eq!(frames, 4794);
    add().success();
    assert_eq!(ls(&lib).len(), n, "re-adding the segments is a no-op");
    // Segments of one file only.
    vbhas()
        .args(["index", "add"])
        .arg(&lib)
        .arg(&amc)
        .arg(fixture("cmu86/86_01.amc"))
        .arg("--asf")
        .arg(&asf)
        .arg("--segments")
        .arg(&seg)
        .assert()
        .code(2);
}

#[test]
fn label_rm_and_merge() {
    let dir = scratch();
    let files = xia();
    let (a, b, c) = (
        dir.path().join("a.db"),
        dir.path().join("b.db"),
        dir.path().join("c.db"),
    );
    add(&a, &files[..5]).success();
    add(&b, &files[3..]).success();
    vbhas()
        .args(["index", "merge"])
        .arg(&a)
        .arg(&b)
        .arg("-o")
        .arg(&c)
        .assert()
        .success();
    let merged = ls(&c);
    assert_eq!(merged.len(), 9, "the two shared clips once");
    // Merge writes a new file only.
    vbhas()
        .args(["index", "merge"])
        .arg(&a)
        .arg(&b)
        .arg("-o")
        .arg(&c)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("already exists"));
    let id = merged[0]["id"].as_i64().unwrap().to_string();
    vbhas()
        .args(["index", "label"])
        .arg(&c)
        .args([id.as_str(), "run", "--remove", "style=angry"])
        .assert()
        .success();
    assert_eq!(
        ls(&c)[0]["labels"],
        serde_json::json!(["content=13", "run"])
    );
    vbhas()
        .args(["index", "rm"])
        .arg(&c)
        .args([id.as_str(), "999"])
        .assert()
        .code(1);
    assert_eq!(ls(&c).len(), 9, "an unknown id removes nothing");
    vbhas()
        .args(["index", "rm"])
        .arg(&c)
        .arg(&id)
        .assert()
        .success();
    assert_eq!(ls(&c).len(), 8);
}

#[test]
fn a_failed_add_leaves_the_library_as_it_was() {
    let dir = scratch();
    let lib = dir.path().join("lib.db");
    add(&lib, &xia()[..2]).success();
    let before = ls(&lib);
    // One clip whose skeleton cannot be mapped spoils the whole add.
    let mut files = xia()[2..].to_vec();
    files.push(fixture("cmu-misc/sinusoidal.bvh"));
    add(&lib, &files)
        .code(1)
        .stderr(predicate::str::contains("sinusoidal.bvh"))
        .stderr(predicate::str::contains("cannot map skeleton"));
    assert_eq!(ls(&lib), before);
    // A new library is not even created.
    let fresh = dir.path().join("fresh.db");
    add(&fresh, &[fixture("cmu-misc/sinusoidal.bvh")]).code(1);
    assert!(!fresh.exists());
}

#[test]
fn files_that_are_not_ours_are_refused_and_untouched() {
    let dir = scratch();
    let text = dir.path().join("notes.db");
    std::fs::write(&text, "not a database\n").unwrap();
    add(&text, &xia()[..1])
        .code(1)
        .stderr(predicate::str::contains("not a vbhas library"));
    assert_eq!(std::fs::read(&text).unwrap(), b"not a database\n");
    // An SQLite file of another program: build one, then change its id.
    let other = dir.path().join("other.db");
    add(&other, &xia()[..1]).success();
    let lib_bytes = std::fs::read(&other).unwrap();
    let mut bytes = lib_bytes.clone();
    bytes[68..72].copy_from_slice(&0x1234_5678u32.to_be_bytes()); // application_id
    std::fs::write(&other, &bytes).unwrap();
    std::fs::remove_file(dir.path().join("other.db-wal")).ok();
    std::fs::remove_file(dir.path().join("other.db-shm")).ok();
    vbhas()
        .args(["index", "ls"])
        .arg(&other)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("application id 0x12345678"));
    add(&other, &xia()[1..2]).code(1);
    assert_eq!(std::fs::read(&other).unwrap(), bytes);
    // A newer schema version (user_version, header bytes 60..64).
    let mut newer = lib_bytes;
    newer[60..64].copy_from_slice(&2u32.to_be_bytes());
    let path = dir.path().join("newer.db");
    std::fs::write(&path, &newer).unwrap();
    vbhas()
        .arg("query")
        .arg(&path)
        .arg(fixture("style-xia/old_13_000.bvh"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("version 2 is newer"));
    assert_eq!(std::fs::read(&path).unwrap(), newer);
    // A missing library is not created by ls or query.
    let missing = dir.path().join("missing.db");
    vbhas().args(["index", "ls"]).arg(&missing).assert().code(1);
    assert!(!missing.exists());
}

#[test]
fn empty_library_and_too_short_query_fail_clearly() {
    let dir = scratch();
    let lib = dir.path().join("lib.db");
    add(&lib, &xia()[..1]).success();
    let short = dir.path().join("short.bvh");
    vbhas()
        .arg("convert")
        .arg(fixture("style-xia/old_13_000.bvh"))
        .args(["--frames", "0:8", "-o"])
        .arg(&short)
        .assert()
        .success();
    vbhas()
        .arg("query")
        .arg(&lib)
        .arg(&short)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("short.bvh"))
        .stderr(predicate::str::contains(
            "shorter than retrieval at 30 fps needs",
        ));
    vbhas()
        .args(["index", "rm"])
        .arg(&lib)
        .arg("1")
        .assert()
        .success();
    vbhas()
        .arg("query")
        .arg(&lib)
        .arg(fixture("style-xia/old_13_000.bvh"))
        .assert()
        .code(1)
        .stderr(predicate::str::contains("library is empty"));
}

#[test]
fn two_processes_adding_at_once_both_succeed() {
    let dir = scratch();
    let lib = dir.path().join("lib.db");
    let files = xia();
    let spawn = |part: &[PathBuf]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_vbhas"))
            .args(["index", "add"])
            .arg(&lib)
            .args(part)
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    for _ in 0..3 {
        std::fs::remove_file(&lib).ok();
        let a = spawn(&files[..5]);
        let b = spawn(&files[4..]);
        for child in [a, b] {
            let out = child.wait_with_output().unwrap();
            assert!(
                out.status.success(),
                "{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        assert_eq!(ls(&lib).len(), 9);
    }
}

#[test]
fn labels_from_a_csv_table() {
    let dir = scratch();
    let lib = dir.path().join("lib.db");
    let csv = dir.path().join("labels.csv");
    std::fs::write(&csv, "file,label\nangry_13_000.bvh,run,angry\n").unwrap();
    vbhas()
        .args(["index", "add"])
        .arg(&lib)
        .args(&xia()[..2])
        .arg("--labels")
        .arg(&csv)
        .assert()
        .success();
    let clips = ls(&lib);
    assert_eq!(clips[0]["labels"], serde_json::json!(["angry", "run"]));
    assert_eq!(clips[1]["labels"], serde_json::json!([]));
    // A row without a label names the file and line.
    std::fs::write(&csv, "file,label\nangry_13_000.bvh\n").unwrap();
    vbhas()
        .args(["index", "add"])
        .arg(&lib)
        .args(&xia()[2..3])
        .arg("--labels")
        .arg(&csv)
        .assert()
        .code(1)
        .stderr(predicate::str::contains("labels.csv:2"));
    assert_eq!(ls(&lib).len(), 2);
}
