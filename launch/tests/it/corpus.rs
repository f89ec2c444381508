//! The fuzz corpus replayed (`tests/fuzz/corpus/<target>/`): every input
//! the fuzzer kept, or that was put there by hand, gives the verdict its
//! name says (`accepted-*`, `refused-*`), without a panic, a refusal naming
//! the file. A change that lets an impossible input through, or refuses a
//! good one, shows here.

#![allow(clippy::unwrap_used, clippy::expect_used)]

#[path = "../fuzz/targets.rs"]
mod targets;

use crate::common;
use targets::{TARGETS, Verdict, corpus_dir};

#[test]
fn every_corpus_input_gives_its_verdict() {
    let _g = common::shared();
    let scratch = std::env::temp_dir().join(format!("launch-corpus-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&scratch);
    let mut counts = Vec::new();
    let mut wrong = Vec::new();
    for t in TARGETS {
        let dir = scratch.join(t.name);
        std::fs::create_dir_all(&dir).unwrap();
        let mut files: Vec<_> = std::fs::read_dir(corpus_dir(t.name))
            .map(|rd| rd.filter_map(|e| e.ok()).map(|e| e.path()).collect())
            .unwrap_or_default();
        files.sort();
        for f in &files {
            let input = std::fs::read(f).unwrap();
            let name = f.file_name().unwrap().to_string_lossy().into_owned();
            let got = std::panic::catch_unwind(|| (t.check)(&input, &dir));
            let ok = match &got {
                Ok(Ok(Verdict::Accepted)) => name.starts_with("accepted-"),
                Ok(Ok(Verdict::Refused(_))) => name.starts_with("refused-"),
                _ => false,
            };
            if !ok {
                wrong.push(format!("{}/{name}: {got:?}", t.name));
            }
        }
        counts.push(format!("{} {}", t.name, files.len()));
    }
    let _ = std::fs::remove_dir_all(&scratch);
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    let total: usize = counts.iter().map(|c| c.rsplit(' ').next().unwrap().parse::<usize>().unwrap()).sum();
    assert!(total >= 100, "the corpus has {total} inputs: {}", counts.join(", "));
    eprintln!("corpus: {}", counts.join(", "));
}
