//! `shepherd`: the node set's launcher and tools, and its in-process simulation.

use clap::Parser;

fn main() {
    // Like other Unix tools, stop quietly when the reader of our output goes away
    // (`shepherd eval BAG | head`) instead of failing to print.
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = shepherd::cli::Cli::parse();
    let level = if cli.quiet {
        log::LevelFilter::Error
    } else {
        match cli.verbose {
            0 => log::LevelFilter::Warn,
            1 => log::LevelFilter::Info,
            _ => log::LevelFilter::Debug,
        }
    };
    // The DDS stack's warnings (distribution names, unmatched GUIDs) are noise for users.
    env_logger::Builder::new().filter_level(level).filter_module("ros2_client", log::LevelFilter::Error).filter_module("rustdds", log::LevelFilter::Error).format_timestamp(None).init();
    if let Err(e) = shepherd::run(cli) {
        let e: &(dyn std::error::Error + 'static) = e.as_ref();
        eprintln!("error: {}", node_runtime::error_chain(e));
        std::process::exit(1);
    }
}
