//! `wsrl arch show`: an architecture's actor and critic on a robot, variable by variable in
//! the original's creation order, with parameter counts.
use clap::{Args, Subcommand};

use super::EXIT_BAD_INPUT;
use crate::arch::{Arch, ArchDescription, describe};
use crate::ddpg::DdpgConfig;
use crate::env::Robot;

/// `wsrl arch ...`
#[derive(Debug, Args)]
pub struct ArchCmd {
    /// What to do.
    #[command(subcommand)]
    pub what: ArchWhat,
}

/// The `arch` subcommands.
#[derive(Debug, Subcommand)]
pub enum ArchWhat {
    /// Layers, variables (name, shape) and parameter counts of an actor and its critic.
    Show(ArchShowArgs),
}

/// Arguments of `wsrl arch show`.
#[derive(Debug, Args)]
pub struct ArchShowArgs {
    /// The robot (`Ant-v2` or `Ant`).
    #[arg(long)]
    pub env: Robot,
    /// The architecture (id, fork name or paper name).
    #[arg(long)]
    pub arch: Arch,
    /// Build without layer norm.
    #[arg(long)]
    pub no_layer_norm: bool,
    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// Runs an `arch` subcommand and returns the exit code.
pub fn run(cmd: ArchCmd) -> i32 {
    let ArchWhat::Show(args) = cmd.what;
    let cfg = DdpgConfig {
        layer_norm: !args.no_layer_norm,
        ..DdpgConfig::default()
    };
    let d = match describe(args.arch, args.env, &cfg) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_INPUT;
        }
    };
    if args.json {
        match serde_json::to_string_pretty(&d) {
            Ok(s) => println!("{s}"),
            Err(e) => {
                eprintln!("error: {e}");
                return 1;
            }
        }
    } else {
        print!("{}", render(&d));
    }
    0
}

/// The human-readable form of [`describe`]'s result.
pub fn render(d: &ArchDescription) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} on {} ({}; fork '{}')",
        d.arch, d.env, d.paper_name, d.fork_name
    );
    let _ = writeln!(
        s,
        "obs {} -> actions {}, layer norm {}",
        d.obs_dim,
        d.act_dim,
        if d.layer_norm { "on" } else { "off" }
    );
    let _ = writeln!(s, "\nactor layers (forward order):");
    let _ = writeln!(
        s,
        "  {:<22} {:<14} {:>6} {:>6}  limbs",
        "layer", "op", "in", "out"
    );
    for l in &d.layers {
        let shared = if l.applied_to > 1 {
            format!("{} (shared)", l.applied_to)
        } else {
            "1".into()
        };
        let _ = writeln!(
            s,
            "  {:<22} {:<14} {:>6} {:>6}  {shared}",
            l.name, l.op, l.input, l.output
        );
    }
    for (title, net) in [("actor", &d.actor), ("critic", &d.critic)] {
        let _ = writeln!(s, "\n{title} variables ({} parameters):", net.params);
        for v in &net.vars {
            let shape = format!("{:?}", v.shape);
            let _ = writeln!(s, "  {:<30} {:<12} {:>7}", v.name, shape, v.len);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn show_parses_and_renders() {
        let cli = crate::cli::Cli::try_parse_from([
            "wsrl", "arch", "show", "--env", "Ant", "--arch", "balanced",
        ])
        .unwrap();
        let crate::cli::Command::Arch(ArchCmd {
            what: ArchWhat::Show(a),
        }) = cli.command
        else {
            panic!()
        };
        assert_eq!(
            (a.env, a.arch, a.json),
            (Robot::Ant, Arch::Commander2Controller2, false)
        );
        let d = describe(a.arch, a.env, &DdpgConfig::default()).unwrap();
        let text = render(&d);
        assert!(
            text.contains("actor variables (32546 parameters)"),
            "{text}"
        );
        assert!(text.contains("critic variables (12161 parameters)"));
        assert!(text.contains("leg/hidden_0") && text.contains("4 (shared)"));
        assert!(text.contains("[111, 128]"));
    }

    #[test]
    fn mirrored_on_ant_is_bad_input() {
        let cli = crate::cli::Cli::try_parse_from([
            "wsrl",
            "arch",
            "show",
            "--env",
            "Ant-v2",
            "--arch",
            "mirrored-deep",
        ])
        .unwrap();
        let crate::cli::Command::Arch(cmd) = cli.command else {
            panic!()
        };
        assert_eq!(run(cmd), EXIT_BAD_INPUT);
    }
}
