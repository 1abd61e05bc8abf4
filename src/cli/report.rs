//! `beadscope report`.

use beadscope::report::{write_report, ReportData};

use super::ReportArgs;

/// Reads the folder, draws the plots, writes the page and says where.
pub fn run(args: &ReportArgs) -> anyhow::Result<()> {
    let data = ReportData::load(&args.out_dir, args.path.as_deref(), args.spec.as_deref())?;
    let out = write_report(&data)?;
    if args.quiet {
        return Ok(());
    }
    for (svg, png) in &out.plots {
        println!("plot {} and {}", svg.display(), png.display());
    }
    println!("wrote {}", out.html.display());
    Ok(())
}
