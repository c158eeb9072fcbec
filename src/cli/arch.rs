//! `wsrl arch list`: the catalogue, every architecture with its names, form and actor
//! parameter count on each robot; `wsrl arch show`: one architecture's actor and critic on a
//! robot, variable by variable in the original's creation order, with parameter counts.
use clap::{Args, Subcommand};

use super::EXIT_BAD_INPUT;
use std::path::PathBuf;

use crate::arch::{Arch, ArchForm};
use crate::ddpg::DdpgConfig;
use crate::ddpg::describe::{ArchDescription, describe};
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
    /// The catalogue: ids, paper and fork names, shapes, actor parameters on each robot.
    List(ArchListArgs),
    /// Layers, variables (name, shape) and parameter counts of an actor and its critic.
    Show(ArchShowArgs),
}

/// Arguments of `wsrl arch list`.
#[derive(Debug, Args)]
pub struct ArchListArgs {
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Also list the architectures these spec files declare (`[architecture.<id>]`).
    #[arg(long, value_name = "SPEC")]
    pub spec: Vec<PathBuf>,
}

/// One architecture of `wsrl arch list`.
#[derive(Debug, serde::Serialize)]
pub struct CatalogueRow {
    /// Id.
    pub id: &'static str,
    /// Paper name.
    pub paper_name: &'static str,
    /// Fork name (empty for declared ones).
    pub fork_name: &'static str,
    /// Its layers: commander, controllers, controller hidden layers, bottleneck.
    pub form: Option<ArchForm>,
    /// Actor parameters per robot (`None` where it does not fit), at the default widths.
    pub actor_params: Vec<(Robot, Option<usize>)>,
}

/// Every architecture known here (the catalogue's, then any declared) as `wsrl arch list`
/// shows it.
pub fn catalogue() -> Vec<CatalogueRow> {
    let cfg = DdpgConfig::default();
    Arch::known()
        .into_iter()
        .map(|a| {
            let d = a.def();
            CatalogueRow {
                id: d.id,
                paper_name: d.paper_name,
                fork_name: d.fork_name,
                form: d.form.clone(),
                actor_params: Robot::ALL
                    .iter()
                    .map(|&r| (r, describe(a, r, &cfg).ok().map(|x| x.actor.params)))
                    .collect(),
            }
        })
        .collect()
}

/// Arguments of `wsrl arch show`.
#[derive(Debug, Args)]
pub struct ArchShowArgs {
    /// The robot (`Ant-v2` or `Ant`).
    #[arg(long)]
    pub env: Robot,
    /// The architecture (id, fork name or paper name, or an id the `--spec` files declare).
    #[arg(long)]
    pub arch: String,
    /// Spec files whose declared architectures `--arch` may name.
    #[arg(long, value_name = "SPEC")]
    pub spec: Vec<PathBuf>,
    /// Build without layer norm.
    #[arg(long)]
    pub no_layer_norm: bool,
    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
}

/// Reads `specs`, declaring their architectures; the first error, printed.
fn declare_from(specs: &[PathBuf]) -> Result<(), i32> {
    for f in specs {
        // Resolving at the default profile declares the file's architectures.
        if let Err(e) = crate::spec::resolve_file(f, None) {
            eprintln!("error: {e}");
            return Err(EXIT_BAD_INPUT);
        }
    }
    Ok(())
}

/// Runs an `arch` subcommand and returns the exit code.
pub fn run(cmd: ArchCmd) -> i32 {
    match cmd.what {
        ArchWhat::List(l) => {
            if let Err(code) = declare_from(&l.spec) {
                return code;
            }
            let rows = catalogue();
            print_as(l.json, &rows, || render_catalogue(&rows))
        }
        ArchWhat::Show(args) => {
            if let Err(code) = declare_from(&args.spec) {
                return code;
            }
            let arch: Arch = match args.arch.parse() {
                Ok(a) => a,
                Err(e) => {
                    eprintln!("error: --arch: {e}");
                    return EXIT_BAD_INPUT;
                }
            };
            let cfg = DdpgConfig {
                layer_norm: !args.no_layer_norm,
                ..DdpgConfig::default()
            };
            match describe(arch, args.env, &cfg) {
                Ok(d) => print_as(args.json, &d, || render(&d)),
                Err(e) => {
                    eprintln!("error: {e}");
                    EXIT_BAD_INPUT
                }
            }
        }
    }
}

/// Prints `value` as JSON or as `text()`; the exit code.
fn print_as<T: serde::Serialize>(json: bool, value: &T, text: impl FnOnce() -> String) -> i32 {
    if !json {
        print!("{}", text());
        return 0;
    }
    match serde_json::to_string_pretty(value) {
        Ok(s) => {
            println!("{s}");
            0
        }
        Err(e) => {
            eprintln!("error: {e}");
            1
        }
    }
}

/// The human-readable form of [`catalogue`].
pub fn render_catalogue(rows: &[CatalogueRow]) -> String {
    use std::fmt::Write;
    let mut s = format!("{:<36} {:<32}", "id", "fork name");
    for r in Robot::ALL {
        let _ = write!(s, " {:>12}", r.short_name());
    }
    s.push_str("  (actor parameters)\n");
    for row in rows {
        let _ = write!(s, "{:<36} {:<32}", row.id, row.fork_name);
        for (_, p) in &row.actor_params {
            let _ = write!(s, " {:>12}", p.map_or("-".to_string(), |p| p.to_string()));
        }
        s.push('\n');
    }
    s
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
        let arch: Arch = a.arch.parse().unwrap();
        assert_eq!(
            (a.env, arch, a.json),
            (Robot::ANT, Arch::COMMANDER2_CONTROLLER2, false)
        );
        let d = describe(arch, a.env, &DdpgConfig::default()).unwrap();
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
    fn the_list_holds_every_architecture_and_its_counts() {
        let rows = catalogue();
        // Other tests of this process may have declared architectures; they come after.
        assert!(rows.len() >= Arch::ALL.len());
        for (row, arch) in rows.iter().zip(Arch::ALL) {
            assert_eq!(row.id, arch.id());
        }
        let text = render_catalogue(&rows);
        let ant_c2c2 = text
            .lines()
            .find(|l| l.starts_with("commander2-controller2 "))
            .unwrap();
        assert!(ant_c2c2.contains("32546"), "{text}");
        let mirrored = rows.iter().find(|r| r.id == "mirrored-deep").unwrap();
        assert_eq!(
            mirrored.actor_params,
            [
                (Robot::WALKER2D, None),
                (Robot::HALF_CHEETAH, None),
                (Robot::ANT, None),
                (Robot::HUMANOID, Some(53450))
            ]
        );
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
