//! Links the MuJoCo shared library from the PyPI wheel (unpacked by `just setup`) and bakes
//! an rpath, so the binary finds `libmujoco.so` without `LD_LIBRARY_PATH`.
use std::path::PathBuf;

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-env-changed=WSRL_ASSETS");
    println!("cargo::rerun-if-changed=build.rs");
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    let lib_dir = std::env::var("MUJOCO_DYNAMIC_LINK_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| manifest.join(".deps/mujoco/lib"));
    if !lib_dir.join("libmujoco.so").exists() {
        println!(
            "cargo::warning=MuJoCo not found at {}: run `just setup` first",
            lib_dir.display()
        );
    }
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", lib_dir.display());
    let assets = std::env::var("WSRL_ASSETS")
        .map(PathBuf::from)
        .unwrap_or_else(|_| manifest.join(".deps/assets"));
    println!("cargo::rustc-env=WSRL_DEFAULT_ASSETS={}", assets.display());
    println!("cargo::rustc-env=WSRL_MUJOCO_LIB_DIR={}", lib_dir.display());
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(&manifest)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    // The commit must follow the checkout: rerun when HEAD moves, when the branch it names
    // moves (a commit), or when refs are packed. Without these, the build commit stayed at the
    // first build's (manifests said e58889d for a binary built at 51d1804).
    let mut watched = vec!["HEAD".to_string(), "packed-refs".to_string()];
    watched.extend(git(&["symbolic-ref", "-q", "HEAD"]));
    for w in watched {
        // Only files that exist: a missing one would rerun this script at every build.
        if let Some(path) = git(&["rev-parse", "--git-path", &w]).map(|p| manifest.join(p))
            && path.is_file()
        {
            println!("cargo::rerun-if-changed={}", path.display());
        }
    }
    let commit = git(&["rev-parse", "HEAD"]).unwrap_or_else(|| "unknown".into());
    println!("cargo::rustc-env=WSRL_BUILD_COMMIT={commit}");
    // The committed code that sets the speed (the sources and the locked dependencies), as
    // git's tree and blob ids: commits of docs or results leave it, and the rates timed on a
    // machine (grid/calibrate.rs), as they are.
    let code = ["HEAD:src", "HEAD:Cargo.lock", "HEAD:Cargo.toml"]
        .map(|p| git(&["rev-parse", p]).unwrap_or_else(|| "unknown".into()))
        .join("+");
    println!("cargo::rustc-env=WSRL_BUILD_CODE={code}");
    let rustc = std::process::Command::new(std::env::var("RUSTC").unwrap_or("rustc".into()))
        .arg("--version")
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo::rustc-env=WSRL_RUSTC_VERSION={rustc}");
}
