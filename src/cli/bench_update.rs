//! `wsrl bench update`: time one DDPG update and compare its multiply-add rate with a plain
//! sgemm measured in the same run.
use clap::Args;

use super::EXIT_BAD_INPUT;
use crate::arch::Arch;
use crate::bench::update::{bench_update, compare_backends};
use crate::ddpg::DdpgConfig;
use crate::env::Robot;
use crate::spec::Algorithm;

/// Arguments of `wsrl bench update`.
#[derive(Debug, Args)]
pub struct BenchUpdateArgs {
    /// The robot.
    #[arg(long, default_value = "Ant-v2")]
    pub env: Robot,
    /// The actor architecture.
    #[arg(long, default_value = "baseline")]
    pub arch: Arch,
    /// Minibatch size.
    #[arg(long, default_value_t = 128)]
    pub batch: usize,
    /// Timing rounds (updates then plain sgemm in each; medians are reported).
    #[arg(long, default_value_t = 5)]
    pub rounds: usize,
    /// Seconds per half-round.
    #[arg(long, default_value_t = 0.5)]
    pub secs: f64,
    /// Also time our product against matrixmultiply and nalgebra on the update's layer shapes.
    #[arg(long)]
    pub compare_backends: bool,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs `wsrl bench update` and returns the exit code.
pub fn run(args: BenchUpdateArgs) -> i32 {
    if args.batch == 0 || args.secs.is_nan() || args.secs <= 0.0 {
        eprintln!("error: --batch and --secs must be positive");
        return EXIT_BAD_INPUT;
    }
    let algorithm = Algorithm::Ddpg(DdpgConfig {
        batch_size: args.batch,
        ..DdpgConfig::default()
    });
    let b = match bench_update(args.arch, args.env, &algorithm, args.rounds, args.secs) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_INPUT;
        }
    };
    let backends = args.compare_backends.then(|| {
        compare_backends(
            args.batch,
            args.env.obs_dim(),
            args.env.act_dim(),
            args.secs / 5.0,
        )
    });
    if args.json {
        let v = serde_json::json!({ "update": b, "backends": backends });
        match serde_json::to_string_pretty(&v) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("error: {e}");
                return 1;
            }
        }
        return 0;
    }
    println!(
        "{} {} batch {} (actor {} / critic {} parameters)",
        b.env, b.arch, b.batch, b.actor_params, b.critic_params
    );
    println!(
        "  one update        {:>9.1} us median ({:.1} us best of {} rounds), {:.0} updates/s",
        b.update_us, b.update_us_min, b.rounds, b.updates_per_s
    );
    println!(
        "  multiply-adds     {:>9} per update -> {:.2} GMAC/s",
        b.macs_per_update, b.update_gmacs
    );
    println!(
        "  plain sgemm       {0}x{0}x{0} -> {1:.2} GMAC/s",
        b.plain_n, b.plain_gmacs
    );
    println!(
        "  efficiency        {:>8.1}% of the plain sgemm rate",
        100.0 * b.efficiency
    );
    if let Some(rows) = backends {
        println!(
            "\n  {:<14} {:<44} {:>15} {:>15} {:>10}",
            "m x k x n", "role", "wsrl gemm", "matrixmultiply", "nalgebra"
        );
        for r in rows {
            println!(
                "  {:<14} {:<44} {:>8.2} GMAC/s {:>15.2} {:>10.2}",
                r.shape, r.role, r.gemm_gmacs, r.matrixmultiply_gmacs, r.nalgebra_gmacs
            );
        }
    }
    0
}
