use clap::Parser;

fn main() {
    let cli = wsrl::cli::Cli::parse();
    std::process::exit(wsrl::cli::run(cli));
}
