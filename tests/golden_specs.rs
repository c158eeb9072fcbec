//! Golden snapshot of every cell's identity: the spec hash of every cell of every file in
//! `experiments/`, at every profile the file can be resolved at (the built-in paper, quick
//! and smoke, and any the file adds). A hash may only change on purpose: when it does, the
//! snapshot diff shows which cells, and `cargo insta review` accepts it.
//!
//! A changed hash means every run of that cell in every store is orphaned (it will be run
//! again), so the reason belongs in the commit message.

use std::path::{Path, PathBuf};

use wsrl::spec::resolve_file;

fn spec_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .expect("experiments/ is readable")
        .map(|e| e.expect("entry").path())
        .collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            out.extend(spec_files(&p));
        } else if p.extension().is_some_and(|e| e == "toml") {
            out.push(p);
        }
    }
    out
}

fn seeds(s: &[u32]) -> String {
    let contiguous = s.windows(2).all(|w| w[1] == w[0] + 1);
    match (s.first(), s.last()) {
        (Some(a), Some(b)) if contiguous && s.len() > 1 => format!("{a}..{}", b + 1),
        _ => format!("{s:?}"),
    }
}

#[test]
fn every_cell_hash_of_every_experiment_at_every_profile() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = spec_files(&root.join("experiments"));
    assert!(!files.is_empty(), "experiments/ has spec files");
    let mut text = String::new();
    let mut cells = 0;
    for f in &files {
        let rel = f.strip_prefix(root).expect("under the crate").display();
        let default = resolve_file(f, None).unwrap_or_else(|e| panic!("{rel}: {e}"));
        for profile in &default.profiles {
            let exp = resolve_file(f, Some(profile)).unwrap_or_else(|e| panic!("{rel}: {e}"));
            text.push_str(&format!("{rel} --profile {profile}\n"));
            for c in &exp.cells {
                text.push_str(&format!(
                    "  {} {:<15} {:<35} epochs={:<5} seeds={}\n",
                    c.hash,
                    c.spec.env.id(),
                    c.spec.arch.id(),
                    c.epochs,
                    seeds(&c.seeds)
                ));
                cells += 1;
            }
        }
    }
    assert!(cells > 0);
    insta::with_settings!({
        snapshot_path => "../golden",
        prepend_module_to_snapshot => false,
        description => "spec hash of every cell of experiments/*.toml at every profile",
        omit_expression => true,
    }, {
        insta::assert_snapshot!("spec_hashes", text);
    });
}
