//! `beadscope measure`.

use std::io::IsTerminal;

use anyhow::Context;
use beadscope::config::Config;
use beadscope::filter::MeasurementFilter;
use beadscope::measure::{measure_recording, MeasureOptions, RunSummary, WidthRow};
use beadscope::pipeline::Pipeline;
use beadscope::sink::csv::AtomicCsvSink;
use beadscope::sink::overlay::OverlayWriter;
use beadscope::sink::RowSink;
use beadscope::source::{FolderSource, FrameSource, FrameTiming};

use super::MeasureArgs;

/// Runs a measurement and prints its summary.
pub fn run(args: &MeasureArgs) -> anyhow::Result<RunSummary> {
    if let Some(fps) = args.fps {
        anyhow::ensure!(fps > 0.0 && fps.is_finite(), "--fps {fps}: must be a positive number of frames per second");
    }
    if args.overlay == Some(0) {
        anyhow::bail!("--overlay 0: N must be at least 1 (every Nth frame)");
    }
    let config = Config::load(&args.config)?;
    let timing = match args.fps {
        Some(fps) => FrameTiming::Fps(fps),
        None => FrameTiming::TimestampsOr(55.0),
    };
    let mut source = FolderSource::open(&args.frames_dir, timing)?;
    let (w, h) = source.frame_size();
    let pipeline = Pipeline::new(&config, w, h).with_context(|| {
        format!("config {} does not fit the frames in {}", args.config.display(), args.frames_dir.display())
    })?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create output folder {}", args.out.display()))?;
    let overlay = match args.overlay {
        Some(n) => Some(OverlayWriter::new(&args.out.join("overlay"), n)?),
        None => None,
    };
    let csv_path = args.out.join("width.csv");
    let mut sink = Box::new(AtomicCsvSink::create(&csv_path)?);
    let mut filter = MeasurementFilter::new(config.filter.clone());

    let total = source.len_hint().unwrap_or(0) as u64;
    let bar = if !args.quiet && std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(total);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} {pos}/{len} frames [{bar:40}] {per_sec} eta {eta}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
                .progress_chars("=> "),
        );
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    let options = MeasureOptions { batch_size: 0, overlay: overlay.as_ref() };
    let summary = measure_recording(&mut source, &pipeline, &mut filter, sink.as_mut(), &options, &mut |done| {
        bar.set_position(done as u64)
    })?;
    bar.finish_and_clear();
    RowSink::<WidthRow>::finish(sink)?;
    if !args.quiet {
        print_summary(&summary, &csv_path);
    }
    Ok(summary)
}

fn print_summary(s: &RunSummary, csv_path: &std::path::Path) {
    let share = 100.0 * s.valid as f64 / s.frames.max(1) as f64;
    println!("{} frames, {} valid ({share:.1} %)", s.frames, s.valid);
    for (name, half) in ["first half ", "second half"].iter().zip(&s.halves) {
        match (half.mean_mm, half.std_mm) {
            (Some(m), Some(sd)) => {
                println!("  {name}: filtered width {m:.3} ± {sd:.3} mm over {} valid frames", half.valid)
            }
            (Some(m), None) => println!("  {name}: filtered width {m:.3} mm over {} valid frame", half.valid),
            _ => println!("  {name}: no valid frames"),
        }
    }
    if !s.reasons.is_empty() {
        let list: Vec<String> = s.reasons.iter().map(|(k, v)| format!("{k} {v}")).collect();
        println!("  not valid: {}", list.join(", "));
    }
    println!("wrote {}", csv_path.display());
}
