use clap::Parser;

fn main() {
    let cli = dem_cli::cli::Cli::parse();
    let quiet = cli.quiet;
    match dem_cli::cli::run(cli) {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            // A failed check is a result, already printed; the rest is an error.
            if !(quiet && matches!(e, dem_cli::CliError::ChecksFailed { .. })) {
                eprintln!("error: {e}");
            }
            std::process::exit(e.exit_code());
        }
    }
}
