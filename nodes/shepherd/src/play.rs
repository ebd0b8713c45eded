//! `shepherd play BAG`: the command line of `bag_io::play` (like `ros2 bag play`).

use anyhow::Result;
use bag_io::play::{play, PlayOptions};

use crate::cli::PlayArgs;

/// `shepherd play`.
pub fn run(a: PlayArgs) -> Result<()> {
    let opts = PlayOptions {
        rate: a.rate,
        clock_hz: a.clock,
        topics: a.topics,
        start_offset_s: a.start_offset,
        duration_s: a.duration,
        looping: a.loop_,
        wait_for_subscribers_s: a.wait_for_subscribers,
    };
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let report = rt.block_on(play(&a.bag, &opts))?;
    eprintln!("played {} messages on {} topics in {:.1} s{}", report.published, report.topics, report.wall_s, if report.interrupted { " (interrupted)" } else { "" });
    Ok(())
}
