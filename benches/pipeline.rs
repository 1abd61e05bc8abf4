//! Per-stage and end-to-end timings of the pipeline (`cargo bench`).
//!
//! - `stage/*` and `frame_480x360/measure`: one Xiris frame's 480×360 ROI, one core;
//! - `end_to_end/xiris_png_*`: 1280×1024 8-bit PNG frames from disk, decode included,
//!   through `measure_recording` (rayon on every core), throughput in frames/s;
//! - `end_to_end/nit_png16_*`: 128×128 16-bit PNG frames, the same way;
//! - `*_w1_only`: the same with `[layer] previous_bead_side = "none"` (no step 8b).
//!
//! Frames come from the synthetic generator, rendered into a temporary folder first.

use std::hint::black_box;
use std::time::Duration;

use beadscope::config::Config;
use beadscope::io::source::{FolderSource, FrameTiming};
use beadscope::recording::{measure_recording, MeasureOptions, WidthRow};
use beadscope::synth::{write_recording, SynthCamera, SynthParams, SynthScene};
use beadscope::vision::filter::MeasurementFilter;
use beadscope::vision::{canny, gaussian, gray, hough, line_filter, subpixel, threshold, width, Pipeline};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

fn recording(camera: SynthCamera, frames: usize) -> (tempfile::TempDir, Config) {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut p = SynthParams::new(camera);
    p.frames = frames;
    p.saturation_rate = 0.0;
    let out = write_recording(&SynthScene::new(p), dir.path()).expect("synth");
    let config = Config::load(&out.config_path).expect("config");
    (dir, config)
}

fn stages(c: &mut Criterion) {
    let (dir, cfg) = recording(SynthCamera::Xiris, 1);
    let frame = image::open(dir.path().join("frames/frame_000000.png")).expect("frame");
    let p = Pipeline::new(&cfg.pipeline_params(), frame.width(), frame.height()).expect("pipeline");
    let mut g = c.benchmark_group("stage");
    g.measurement_time(Duration::from_secs(3)).warm_up_time(Duration::from_secs(1));
    let gray = gray::to_gray(&frame, &p.roi, &cfg.gray).expect("gray");
    let smoothed = gaussian::gaussian_blur(&gray.plane, &cfg.gaussian);
    let mask = threshold::adaptive_threshold(
        &smoothed,
        p.c0_roi,
        p.travel_direction_rad,
        cfg.measure.polarity,
        &cfg.threshold,
    )
    .mask;
    let edges = canny::canny(&mask, &cfg.canny);
    let lines = hough::hough_lines(&edges, &p.hough_window);
    let filtered = line_filter::filter_lines(&lines, p.theta_c_rad, &cfg.lines);
    let pair = width::nearest_edge_pair(&filtered.accepted, &edges, p.c0_roi, p.theta_c_rad, &cfg.width).expect("pair");
    g.bench_function("1_gray", |b| b.iter(|| gray::to_gray(black_box(&frame), &p.roi, &cfg.gray)));
    g.bench_function("3_gaussian", |b| b.iter(|| gaussian::gaussian_blur(black_box(&gray.plane), &cfg.gaussian)));
    g.bench_function("4_threshold", |b| {
        b.iter(|| {
            threshold::adaptive_threshold(
                black_box(&smoothed),
                p.c0_roi,
                p.travel_direction_rad,
                cfg.measure.polarity,
                &cfg.threshold,
            )
        })
    });
    g.bench_function("5_canny", |b| b.iter(|| canny::canny(black_box(&mask), &cfg.canny)));
    g.bench_function("5_canny_imageproc_on_gray", |b| {
        let img = image::GrayImage::from_raw(
            smoothed.width as u32,
            smoothed.height as u32,
            smoothed.data.iter().map(|&v| v as u8).collect(),
        )
        .expect("gray");
        b.iter(|| imageproc::edges::canny(black_box(&img), 50.0, 150.0))
    });
    g.bench_function("6_hough", |b| b.iter(|| hough::hough_lines(black_box(&edges), &p.hough_window)));
    g.bench_function("7_line_filter", |b| {
        b.iter(|| line_filter::filter_lines(black_box(&lines), p.theta_c_rad, &cfg.lines))
    });
    g.bench_function("8_edge_pair", |b| {
        b.iter(|| width::nearest_edge_pair(black_box(&filtered.accepted), &edges, p.c0_roi, p.theta_c_rad, &cfg.width))
    });
    let inflation = p.noise_inflation();
    g.bench_function("9_subpixel_both_edges", |b| {
        b.iter(|| {
            let mpp = p.camera.mm_per_px();
            // As the pipeline does: each edge looks outside itself within a share of the width.
            let reach = cfg.subpixel.reach_share * (pair.line2.rho_px - pair.line1.rho_px).abs();
            let origin = beadscope::base::grid::PointPx::new(cfg.roi.x as f64, cfg.roi.y as f64);
            (
                subpixel::refine_edge(
                    black_box(&smoothed),
                    &pair.line1,
                    p.c0_roi,
                    cfg.measure.polarity,
                    mpp,
                    reach,
                    origin,
                    inflation,
                    &cfg.subpixel,
                ),
                subpixel::refine_edge(
                    black_box(&smoothed),
                    &pair.line2,
                    p.c0_roi,
                    cfg.measure.polarity,
                    mpp,
                    reach,
                    origin,
                    inflation,
                    &cfg.subpixel,
                ),
            )
        })
    });
    g.finish();

    let mut g = c.benchmark_group("frame_480x360");
    g.measurement_time(Duration::from_secs(5));
    g.bench_function("measure_decoded_one_core", |b| b.iter(|| p.measure(black_box(&frame))));
    // Without step 8b (`previous_bead_side = "none"`): what the W2 alternatives cost.
    let mut w1_cfg = p.params().clone();
    w1_cfg.previous_bead_side = beadscope::vision::previous_bead::PreviousBeadSide::None;
    let p_w1 = Pipeline::new(&w1_cfg, frame.width(), frame.height()).expect("pipeline");
    g.bench_function("measure_decoded_one_core_w1_only", |b| b.iter(|| p_w1.measure(black_box(&frame))));
    g.finish();
}

fn end_to_end(c: &mut Criterion) {
    let mut g = c.benchmark_group("end_to_end");
    g.sample_size(10).measurement_time(Duration::from_secs(10)).warm_up_time(Duration::from_secs(2));
    for (name, camera, frames) in
        [("xiris_png_1280x1024", SynthCamera::Xiris, 64usize), ("nit_png16_128x128", SynthCamera::Nit, 2000)]
    {
        let (dir, cfg_auto) = recording(camera, frames);
        let mut cfg_w1 = cfg_auto.clone();
        cfg_w1.layer.previous_bead_side = beadscope::vision::previous_bead::PreviousBeadSide::None;
        let frames_dir = dir.path().join("frames");
        g.throughput(Throughput::Elements(frames as u64));
        for (threads, cfg, suffix) in [(1usize, &cfg_auto, ""), (2, &cfg_auto, ""), (2, &cfg_w1, "_w1_only")] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
            let id = BenchmarkId::new(name, format!("{threads}_threads{suffix}"));
            g.bench_with_input(id, &threads, |b, _| {
                b.iter(|| {
                    pool.install(|| {
                        let mut source = FolderSource::open(&frames_dir, FrameTiming::Fps(55.0)).expect("source");
                        let (w, h) = beadscope::io::source::FrameSource::frame_size(&source);
                        let p = Pipeline::new(&cfg.pipeline_params(), w, h).expect("pipeline");
                        let mut filter = MeasurementFilter::new(cfg.filter.clone());
                        let mut rows: Vec<WidthRow> = Vec::with_capacity(frames);
                        measure_recording(
                            &mut source,
                            &p,
                            &mut filter,
                            &mut rows,
                            &MeasureOptions::default(),
                            None,
                            &mut |_| {},
                        )
                        .expect("run");
                        assert_eq!(rows.len(), frames);
                        rows
                    })
                })
            });
        }
    }
    g.finish();
}

criterion_group!(benches, stages, end_to_end);
criterion_main!(benches);
