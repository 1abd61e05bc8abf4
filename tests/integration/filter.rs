//! The measurement filter (step 11) on synthetic recordings, measured by the binary against
//! the generator's truth. The error of the filtered output at a frame is
//! `width_filtered_mm − truth width_mm` of that frame (the true width at C0 when the frame
//! was taken), over the measurable frames whose reading reached the filter (valid, outlier
//! or warm-up: the output at a rejected reading is what a user reads there) and that have a
//! filtered value (a bead's warm-up rows take the filter's first output once it starts). Frames the pipeline could not measure hold the last output; the figure
//! over every measurable frame is printed beside, not held to the target.
//!
//! Targets: on wire-feed steps (sharp and ramped, up and down, both cameras, several seeds)
//! the 95th percentile of |filtered error| ≤ 0.3 mm; on a 3-bead layer whose beads start with
//! a wild reading, every bead's `steady_mean_mm` within 0.02 mm of the truth. Each case also
//! replays the binary's raw readings through the filter in the library: with the default
//! `[filter]` the replay must give the binary's column exactly, and with the dissertation's
//! rule (first readings stored whatever they are, one new-normal reading at a time) it gives
//! the figure before step tracking, printed beside (`--nocapture`) for `docs/accuracy.md`.

use std::path::Path;

use beadscope::layer::beads::BeadRow;
use beadscope::recording::WidthRow;
use beadscope::synth::{write_recording, LayerPhase, SynthCamera, SynthParams, SynthScene, TruthRow};
use beadscope::vision::filter::{FilterParams, MeasurementFilter, Verdict};

use super::util::{measure, read_truth, read_width};

/// The filter the dissertation describes: the first three readings stored unconditionally
/// (a warm-up tolerance no reading exceeds), each further outlier stored once SFilter shows a
/// sustained change.
fn dissertation_rule() -> FilterParams {
    FilterParams { warmup: 3, warmup_tolerance_mm: 1e6, track_steps: false, ..Default::default() }
}

/// `width_filtered_mm` of every row, from the rows' raw readings through `params`, the filter
/// restarting at each bead as the recording stage does.
fn replay(rows: &[WidthRow], params: &FilterParams) -> Vec<Option<f64>> {
    replay_verdicts(rows, params).into_iter().map(|(f, _)| f).collect()
}

/// As [`replay`], with whether each row would be valid (stored by the filter, or a warm-up
/// reading left out of the agreeing set that passes the outlier test against the queue). As the
/// recording stage does, the rows from the oldest reading whose verdict may still change
/// ([`MeasurementFilter::undecided`]) take the filter's new output when a later reading takes
/// earlier ones along ([`MeasurementFilter::revised`]: the warm-up's end, a tracked step),
/// and those readings are stored, as are a tracked step's other outliers
/// ([`MeasurementFilter::sustained`]).
fn replay_verdicts(rows: &[WidthRow], params: &FilterParams) -> Vec<(Option<f64>, bool)> {
    let mut f = MeasurementFilter::new(params.clone());
    let mut bead = None;
    let mut out: Vec<(Option<f64>, bool)> = Vec::with_capacity(rows.len());
    // The row indices of the readings whose verdict may still change, oldest first.
    let mut undecided: Vec<usize> = Vec::new();
    for (i, r) in rows.iter().enumerate() {
        if r.bead != 0 && bead != Some(r.bead) {
            f.reset();
            undecided.clear();
            bead = Some(r.bead);
        }
        // A `one_edge` row's width is the filter's output, not a reading it was given.
        let reading = r.width_mm.filter(|_| r.reason != Some(beadscope::vision::Reason::OneEdge));
        let verdict = reading.map(|w| f.push_weighted(w, r.width_u_mm));
        let stored = matches!(verdict, Some(Verdict::Valid | Verdict::NewNormal | Verdict::Started));
        if matches!(verdict, Some(Verdict::Started | Verdict::NewNormal)) {
            if let Some(&first) = undecided.first() {
                for (o, row) in out[first..].iter_mut().zip(&rows[first..]) {
                    if row.reason != Some(beadscope::vision::Reason::OneEdge) {
                        o.0 = f.output();
                    }
                }
            }
            for &age in f.revised().iter().chain(f.sustained()) {
                out[undecided[undecided.len() - age]].1 = true;
            }
            // The warm-up's other candidates (the `queue_size` − 1 readings before this one)
            // are judged against the queue it started.
            if verdict == Some(Verdict::Started) {
                for age in 1..params.queue_size.min(undecided.len() + 1) {
                    let j = undecided[undecided.len() - age];
                    if !f.revised().contains(&age) {
                        out[j].1 = rows[j].width_mm.and_then(|w| f.passes(w)) == Some(true);
                    }
                }
            }
        }
        out.push((f.output(), stored));
        if verdict.is_some() {
            undecided.push(i);
        }
        let keep = f.undecided();
        undecided.drain(..undecided.len().saturating_sub(keep));
    }
    out
}

/// `steady_mean_mm` as beads.csv forms it (the filtered width of the valid frames, leaving
/// out `transient_s` at each end) of bead `b`, from a replay.
fn replayed_steady_mean(rows: &[WidthRow], replayed: &[(Option<f64>, bool)], b: &BeadRow, transient_s: f64) -> f64 {
    let steady: Vec<f64> = rows
        .iter()
        .zip(replayed)
        .filter(|(r, _)| r.bead == b.bead && r.time_s >= b.start_s + transient_s && r.time_s <= b.end_s - transient_s)
        .filter_map(|(_, (f, stored))| f.filter(|_| *stored))
        .collect();
    steady.iter().sum::<f64>() / steady.len().max(1) as f64
}

/// |filtered − truth|, mm, sorted: over the measurable frames whose reading reached the
/// filter (`width_mm` given: valid, outlier, warm-up) and that have a filtered value, or with
/// `all_frames` over every measurable frame with a filtered value (those without a reading
/// hold the last output, whatever the pipeline missed).
fn filtered_errors(filtered: &[Option<f64>], rows: &[WidthRow], truth: &[TruthRow], all_frames: bool) -> Vec<f64> {
    let mut e: Vec<f64> = truth
        .iter()
        .zip(rows)
        .zip(filtered)
        .filter(|((t, r), _)| t.measurable == 1 && t.bead != 0 && (all_frames || r.width_mm.is_some()))
        .filter_map(|((t, _), f)| f.map(|f| (f - t.width_mm).abs()))
        .collect();
    e.sort_by(f64::total_cmp);
    e
}

fn p95(sorted: &[f64]) -> f64 {
    beadscope::base::stats::quantile(sorted, 0.95)
}

/// Renders `params` into `dir` and measures it with the config synth wrote; the rows, the
/// truth and `beads.csv`.
fn render_and_measure(dir: &Path, scene: &SynthScene) -> (Vec<WidthRow>, Vec<TruthRow>, Vec<BeadRow>) {
    write_recording(scene, dir).unwrap();
    measure(dir, &["-q"]).success();
    read_outputs(dir)
}

fn read_outputs(dir: &Path) -> (Vec<WidthRow>, Vec<TruthRow>, Vec<BeadRow>) {
    let rows = read_width(&dir.join("out/width.csv"));
    let truth = read_truth(&dir.join("truth.csv"));
    assert_eq!(rows.len(), truth.len(), "every frame keeps its row");
    let beads = csv::Reader::from_path(dir.join("out/beads.csv")).unwrap().deserialize().map(|b| b.unwrap()).collect();
    (rows, truth, beads)
}

/// The binary's filtered column is the library filter's with the default `[filter]`.
fn assert_replay_matches(rows: &[WidthRow], label: &str) {
    for (r, (f, stored)) in rows.iter().zip(replay_verdicts(rows, &FilterParams::default())) {
        match (r.width_filtered_mm, f) {
            (Some(a), Some(b)) => assert!((a - b).abs() < 1e-9, "{label} frame {}: {a} vs {b}", r.frame),
            (a, b) => assert_eq!(a, b, "{label} frame {}", r.frame),
        }
        if r.width_mm.is_some() && r.reason != Some(beadscope::vision::Reason::OneEdge) {
            assert_eq!(r.valid == 1, stored, "{label} frame {}: valid {} ({:?})", r.frame, r.valid, r.reason);
        }
    }
}

/// Wire-feed steps: sharp and ramped, up and down, on both cameras and several seeds.
/// Filtered p95 |error| ≤ 0.3 mm on every case, where the dissertation's rule lags the
/// sharp Xiris step by more than that.
#[test]
fn the_filtered_width_follows_wire_feed_steps() {
    // (camera, seed, frames, width before, after, ramp mm)
    let cases = [
        (SynthCamera::Xiris, 1, 110, 6.5, 7.5, 0.0),
        (SynthCamera::Xiris, 2, 110, 7.5, 6.2, 2.0),
        (SynthCamera::Nit, 3, 240, 6.5, 7.5, 0.0),
        (SynthCamera::Nit, 4, 240, 6.5, 7.5, 8.0),
        (SynthCamera::Nit, 5, 240, 7.0, 5.8, 1.0),
    ];
    for (camera, seed, frames, w0, w1, ramp) in cases {
        let tmp = tempfile::tempdir().unwrap();
        let mut p = SynthParams::new(camera);
        p.seed = seed;
        p.frames = frames;
        p.width_mm = w0;
        p.step_width_mm = w1;
        p.step_ramp_mm = ramp;
        let (rows, truth, _) = render_and_measure(tmp.path(), &SynthScene::new(p));
        let label = format!("{camera:?} seed {seed}, {w0} → {w1} mm over {ramp} mm");
        assert_replay_matches(&rows, &label);
        let filtered: Vec<Option<f64>> = rows.iter().map(|r| r.width_filtered_mm).collect();
        let after = filtered_errors(&filtered, &rows, &truth, false);
        let before = filtered_errors(&replay(&rows, &dissertation_rule()), &rows, &truth, false);
        let after_all = filtered_errors(&filtered, &rows, &truth, true);
        let mut raw: Vec<f64> = truth
            .iter()
            .zip(&rows)
            .filter(|(t, r)| t.measurable == 1 && r.valid == 1)
            .filter_map(|(t, r)| r.width_mm.map(|w| (w - t.width_mm).abs()))
            .collect();
        raw.sort_by(f64::total_cmp);
        eprintln!(
            "{label}: p95 |filtered error| {:.3} mm (dissertation's rule {:.3} mm; over every measurable frame {:.3} mm), \
             raw valid {:.3} mm, {} of {} frames read",
            p95(&after),
            p95(&before),
            p95(&after_all),
            p95(&raw),
            after.len(),
            truth.iter().filter(|t| t.measurable == 1).count()
        );
        assert!(p95(&after) <= 0.3, "{label}: p95 {}", p95(&after));
        let measurable = truth.iter().filter(|t| t.measurable == 1).count();
        assert!(after.len() * 100 >= measurable * 90, "{label}: {} of {measurable} frames read", after.len());
        if camera == SynthCamera::Xiris && ramp == 0.0 {
            // A sharp step on the fine camera: the dissertation's rule lags it by more than the
            // target, so the case can tell the two apart.
            assert!(p95(&before) > 0.3, "{label}: the case does not tell the two rules apart ({})", p95(&before));
        }
    }
}

/// Frames `frames` of `scene`'s recording in `dir` rendered again with a constant bead
/// `width_mm` wide (wild readings planted in it).
fn render_wider(scene: &SynthScene, width_mm: f64, frames: &[usize], dir: &Path) {
    let wide = SynthScene::new(SynthParams { width_mm, step_width_mm: width_mm, ..scene.params.clone() });
    for &i in frames {
        wide.render(i).save(dir.join("frames").join(scene.file_name(i))).unwrap();
    }
}

/// A layer of `beads` constant 6.5 mm beads of `frames` frames each, at 30 frames/s with 12
/// arc-off frames between and no flashes, written to `dir`.
fn constant_layer(dir: &Path, camera: SynthCamera, beads: usize, frames: usize) -> SynthScene {
    let mut p = SynthParams::new(camera).into_layer(beads, 1);
    p.frames = frames;
    p.fps = 30.0;
    p.gap_frames = 12;
    p.width_mm = 6.5;
    p.step_width_mm = 6.5;
    p.saturation_rate = 0.0;
    let scene = SynthScene::new(p);
    write_recording(&scene, dir).unwrap();
    scene
}

/// A 3-bead layer (`SynthParams::into_layer(3, 1)`, Xiris, constant 6.5 mm beads, 100 frames
/// each at 30 frames/s, 12 arc-off frames between) whose every bead starts with one frame of
/// a 6.88 mm bead: that frame is held by the warm-up and then, left out of the set the filter
/// starts from but within the outlier tolerance of it, valid without joining the queue, and
/// the next readings held with it are valid; no
/// filtered value of the layer is further than 0.05 mm from the truth, and each bead's
/// steady mean is within 0.02 mm of the truth.
#[test]
fn a_wild_first_reading_does_not_bias_a_beads_steady_width() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = constant_layer(tmp.path(), SynthCamera::Xiris, 3, 100);
    // The first frame of each bead shows a wider bead.
    let firsts: Vec<usize> = (0..scene.params.total_frames())
        .filter(|&i| matches!(scene.phase(i), LayerPhase::Bead { local: 0, .. }))
        .collect();
    assert_eq!(firsts.len(), 3);
    render_wider(&scene, 6.88, &firsts, tmp.path());
    measure(tmp.path(), &["-q"]).success();
    let (rows, truth, beads) = read_outputs(tmp.path());
    assert_replay_matches(&rows, "layer");
    for &i in &firsts {
        let w = rows[i].width_mm.unwrap_or_else(|| panic!("frame {i} not measured: {:?}", rows[i].reason));
        assert!((w - 6.88).abs() < 0.05, "frame {i} reads {w} mm, the injected bead is 6.88 mm");
        // Left out of the warm-up's agreeing set, then judged against the queue it started:
        // within `outlier_tolerance_mm` (0.38 of 0.5 mm), so valid, but never in the queue.
        assert_eq!((rows[i].valid, &rows[i].reason), (1, &None), "frame {i}");
        let first = rows[i].width_filtered_mm.unwrap_or_else(|| panic!("frame {i}: no filtered value"));
        assert!((first - 6.5).abs() < 0.05, "frame {i}: the filter starts from {first} mm");
        for r in &rows[i + 1..i + 3] {
            assert_eq!((r.valid, &r.reason), (1, &None), "frame {}: the warm-up's agreeing readings", r.frame);
        }
    }
    let worst = truth
        .iter()
        .zip(&rows)
        .filter(|(t, _)| t.bead != 0)
        .filter_map(|(t, r)| r.width_filtered_mm.map(|f| (f - t.width_mm).abs()))
        .fold(0.0, f64::max);
    let replayed = replay_verdicts(&rows, &dissertation_rule());
    let before: Vec<Option<f64>> = replayed.iter().map(|r| r.0).collect();
    let worst_before = truth
        .iter()
        .zip(&before)
        .filter(|(t, _)| t.bead != 0)
        .filter_map(|(t, f)| f.map(|f| (f - t.width_mm).abs()))
        .fold(0.0, f64::max);
    eprintln!("layer: largest |filtered error| {worst:.3} mm (dissertation's rule {worst_before:.3} mm)");
    assert!(worst <= 0.05, "largest |filtered error| {worst} mm");
    assert_eq!(beads.len(), 3);
    for b in &beads {
        let steady = b.steady_mean_mm.unwrap_or_else(|| panic!("bead {}: no steady mean", b.bead));
        let transient_s = beadscope::layer::beads::LayerParams::default().transient_s;
        eprintln!(
            "layer bead {}: steady mean {steady:.4} mm (dissertation's rule {:.4} mm), all frames {:.4} mm",
            b.bead,
            replayed_steady_mean(&rows, &replayed, b, transient_s),
            b.mean_width_mm.unwrap()
        );
        assert!((steady - 6.5).abs() <= 0.02, "bead {}: steady mean {steady} mm", b.bead);
        assert!((b.mean_width_mm.unwrap() - 6.5).abs() <= 0.02, "bead {}: mean {:?} mm", b.bead, b.mean_width_mm);
    }
}

/// Measures `frames` through the library with `filter` in batches of one frame: the rows of a
/// run stopped after `stop_after` frames (its state through JSON, as a checkpoint keeps it)
/// and resumed, or of the whole run when `None`.
fn run_in_library(frames: &Path, config: &beadscope::config::Config, stop_after: Option<usize>) -> Vec<WidthRow> {
    run_with_beads(frames, config, stop_after).0
}

/// [`run_in_library`], with the run's `beads.csv` rows (from the widths the run kept).
fn run_with_beads(
    frames: &Path,
    config: &beadscope::config::Config,
    stop_after: Option<usize>,
) -> (Vec<WidthRow>, Vec<BeadRow>) {
    use beadscope::io::source::folder::{FolderSource, FrameTiming};
    use beadscope::io::source::FrameSource;
    use beadscope::recording::{measure_resumable, Ended, MeasureOptions, RunControl, RunState};
    use std::sync::atomic::{AtomicBool, Ordering};
    let open = || FolderSource::open(frames, FrameTiming::TimestampsOr(55.0)).unwrap();
    let (w, h) = open().frame_size();
    let pipeline = beadscope::vision::Pipeline::new(&config.pipeline_params(), w, h).unwrap();
    let options = MeasureOptions { batch_size: 1, layer: Some(&config.layer), ..MeasureOptions::default() };
    let mut rows: Vec<WidthRow> = Vec::new();
    let mut start: Option<RunState> = None;
    for leg in 0..2 {
        let stop = AtomicBool::new(false);
        let mut done = 0;
        let mut after = |_: &dyn Fn() -> RunState, _| {
            done += 1;
            if leg == 0 && stop_after == Some(done) {
                stop.store(true, Ordering::SeqCst);
            }
            Ok(())
        };
        let control = RunControl {
            start: start.take(),
            stop: Some(&stop),
            after_batch: Some(&mut after),
            progress: &mut |_| {},
            replay: None,
        };
        let mut filter = MeasurementFilter::new(config.filter.clone());
        match measure_resumable(&mut open(), &pipeline, &mut filter, &mut rows, &options, None, control).unwrap() {
            Ended::Finished(summary) => return (rows, summary.beads),
            Ended::Stopped { frames, state } => {
                assert_eq!(frames, stop_after.unwrap());
                let json = serde_json::to_string(&state).unwrap();
                start = Some(serde_json::from_str(&json).unwrap());
            }
        }
    }
    panic!("the resumed run did not finish")
}

/// A bead's first readings, held by the warm-up, are given as valid once `warmup` of them
/// agree (a wild one as an outlier), all with the filter's first output; a run stopped while
/// the warm-up holds rows resumes them from its state and ends with the same rows; and a
/// warm-up that never ends writes every frame's row, in order, as it stands.
#[test]
fn the_warm_ups_rows_are_held_back_until_their_readings_agree() {
    let tmp = tempfile::tempdir().unwrap();
    let mut p = SynthParams::new(SynthCamera::Nit);
    p.frames = 12;
    p.saturation_rate = 0.0;
    let scene = SynthScene::new(p.clone());
    write_recording(&scene, tmp.path()).unwrap();
    // Frame 0 shows a wider bead.
    render_wider(&scene, p.width_mm + 1.0, &[0], tmp.path());
    let frames = tmp.path().join("frames");
    let config = beadscope::config::Config::load(&tmp.path().join("config.toml")).unwrap();
    let whole = run_in_library(&frames, &config, None);
    assert_eq!(whole.len(), 12);
    assert_eq!(whole[0].reason, Some(beadscope::vision::Reason::Outlier), "{:?}", whole[0]);
    let first = whole[3].width_filtered_mm.expect("the filter starts at frame 3");
    for r in &whole[..3] {
        assert_eq!(r.width_filtered_mm, Some(first), "frame {}: the first output", r.frame);
    }
    for r in &whole[1..] {
        assert_eq!((r.valid, &r.reason), (1, &None), "frame {}", r.frame);
    }
    // Stopped with frames 0, 1 and 2 held: the state carries them.
    for stop_after in [1, 2, 3, 5] {
        assert_eq!(run_in_library(&frames, &config, Some(stop_after)), whole, "stopped after {stop_after}");
    }
    // Readings that never agree: every row written, held readings as `warm_up`.
    let mut scattered = config.clone();
    scattered.filter.warmup_tolerance_mm = 1e-9;
    let rows = run_in_library(&frames, &scattered, None);
    assert_eq!(rows.iter().map(|r| r.frame).collect::<Vec<_>>(), (0..12).collect::<Vec<_>>());
    assert!(rows.iter().all(|r| r.valid == 0 && r.reason == Some(beadscope::vision::Reason::WarmUp)), "{rows:?}");
    assert_eq!(run_in_library(&frames, &scattered, Some(4)), rows);
}

/// A 40-frame Xiris recording in `dir` without flashes whose bead widens by 1 mm at its middle
/// over `ramp_frames` frames of travel (0: a sharp step); its config.
fn xiris_step(dir: &Path, ramp_frames: f64) -> beadscope::config::Config {
    let mut p = SynthParams::new(SynthCamera::Xiris);
    p.frames = 40;
    p.saturation_rate = 0.0;
    p.step_width_mm = p.width_mm + 1.0;
    p.step_ramp_mm = ramp_frames * p.travel_speed_mm_s / p.fps;
    write_recording(&SynthScene::new(p), dir).unwrap();
    beadscope::config::Config::load(&dir.join("config.toml")).unwrap()
}

/// A sharp wire-feed step of 1 mm (Xiris): the readings after it are outliers until
/// `sfilter_size` of them agree; then they are all written valid (`new_normal`) with the new
/// output, and a run stopped anywhere in that run of outliers resumes it from its state.
#[test]
fn a_tracked_steps_outliers_are_held_back_until_the_step_is_confirmed() {
    let tmp = tempfile::tempdir().unwrap();
    let config = xiris_step(tmp.path(), 0.0);
    let frames = tmp.path().join("frames");
    let whole = run_in_library(&frames, &config, None);
    let step = whole
        .iter()
        .position(|r| r.reason == Some(beadscope::vision::Reason::NewNormal))
        .unwrap_or_else(|| panic!("no new normal: {whole:?}"));
    let n2 = config.filter.sfilter_size;
    let after = whole[step + n2 - 1].width_filtered_mm.expect("the new output");
    for r in &whole[step..step + n2] {
        assert_eq!((r.valid, &r.reason), (1, &Some(beadscope::vision::Reason::NewNormal)), "frame {}", r.frame);
        assert_eq!(r.width_filtered_mm, Some(after), "frame {}: the new output", r.frame);
    }
    assert!(whole[step - 1].width_filtered_mm.unwrap() < after - 0.5, "frame {}: the old output", step - 1);
    assert!(whole.iter().filter(|r| r.width_mm.is_some()).all(|r| r.valid == 1), "every reading valid: {whole:?}");
    for stop_after in step - 1..=step + n2 {
        assert_eq!(run_in_library(&frames, &config, Some(stop_after)), whole, "stopped after {stop_after}");
    }
}

/// A wire-feed ramp quick enough for the filter to see as a step (1 mm over seven frames of
/// travel, Xiris): its first outliers lie further than `warmup_tolerance_mm` from the reading
/// that confirms the change and do not start the new queue, but they pass the outlier test
/// against the queue it started and are written valid (`new_normal`) with the change's others.
/// (The pipeline's readings lag so quick a ramp: the first lies 0.4 mm inside the truth.)
#[test]
fn a_ramps_first_outliers_are_written_valid_with_the_change() {
    let tmp = tempfile::tempdir().unwrap();
    let config = xiris_step(tmp.path(), 7.0);
    let rows = run_in_library(&tmp.path().join("frames"), &config, None);
    let changed: Vec<&WidthRow> =
        rows.iter().filter(|r| r.reason == Some(beadscope::vision::Reason::NewNormal)).collect();
    let n2 = config.filter.sfilter_size;
    assert_eq!(changed.len(), n2, "one tracked step: {rows:?}");
    let width = |r: &WidthRow| r.width_mm.unwrap();
    let confirming = width(changed[n2 - 1]);
    assert!(
        (width(changed[0]) - confirming).abs() > config.filter.warmup_tolerance_mm,
        "the ramp's first outlier lies beyond the warm-up tolerance of the confirming reading: {changed:?}"
    );
    let output = changed[n2 - 1].width_filtered_mm.unwrap();
    for r in &changed {
        assert!((width(r) - output).abs() <= config.filter.outlier_tolerance_mm, "frame {}: {} mm", r.frame, width(r));
    }
    assert!(rows.iter().filter(|r| r.width_mm.is_some()).all(|r| r.valid == 1), "every reading valid: {rows:?}");
}

/// A 2-bead layer whose first bead ends on three outliers (its last frames show a bead 1 mm
/// wider, fewer than `sfilter_size`, so no step): the held rows are written once the arc is
/// off, as outliers; every row is there in order, each bead's valid count is its own rows',
/// and a run stopped in the gap or on the outliers resumes to the same rows.
#[test]
fn rows_held_when_a_bead_ends_are_written_as_they_stand_and_counted_for_their_bead() {
    let tmp = tempfile::tempdir().unwrap();
    let scene = constant_layer(tmp.path(), SynthCamera::Nit, 2, 30);
    let last: Vec<usize> = (0..scene.params.total_frames())
        .filter(|&i| matches!(scene.phase(i), LayerPhase::Bead { bead: 1, local } if local >= 27))
        .collect();
    assert_eq!(last.len(), 3);
    render_wider(&scene, scene.params.width_mm + 1.0, &last, tmp.path());
    let frames = tmp.path().join("frames");
    let config = beadscope::config::Config::load(&tmp.path().join("config.toml")).unwrap();
    let whole = run_in_library(&frames, &config, None);
    assert_eq!(whole.iter().map(|r| r.frame).collect::<Vec<_>>(), (0..scene.params.total_frames()).collect::<Vec<_>>());
    for &i in &last {
        assert_eq!((whole[i].valid, &whole[i].reason), (0, &Some(beadscope::vision::Reason::Outlier)), "frame {i}");
    }
    // Each bead's valid frames, as the run counted them, are its own rows'.
    let (_, beads) = run_with_beads(&frames, &config, None);
    assert_eq!(beads.len(), 2);
    for b in &beads {
        let valid = whole.iter().filter(|r| r.bead == b.bead && r.valid == 1).count();
        assert!(valid > 20, "bead {}: {valid} valid", b.bead);
        assert!((b.valid_frac * b.frames as f64 - valid as f64).abs() < 1e-9, "bead {}: {valid} valid, {b:?}", b.bead);
    }
    let gap = whole.iter().position(|r| r.bead == 0).expect("a gap");
    for stop_after in [last[1], last[2] + 1, gap + 1] {
        assert_eq!(run_in_library(&frames, &config, Some(stop_after)), whole, "stopped after {stop_after}");
    }
}

/// A W2 bead beside an earlier bead as bright as itself (NIT, the boundary a weak valley):
/// readings the filter rejects are written as their free edge with the filtered width
/// (`one_edge`, valid), and a run stopped while such rows are held resumes them from its
/// state to the same rows.
#[test]
fn a_weak_boundarys_rejected_readings_keep_their_free_edge_across_a_resume() {
    let tmp = tempfile::tempdir().unwrap();
    let args =
        ["--camera", "nit", "--frames", "120", "--seed", "4", "--earlier-bead", "1.0", "--previous-side", "right"];
    super::util::synth(tmp.path(), &args);
    let config = super::util::config_with(
        &tmp.path().join("config.toml"),
        "right.toml",
        "[layer]\nprevious_bead_side = \"right\"\n",
    );
    let config = beadscope::config::Config::load(&config).unwrap();
    let frames = tmp.path().join("frames");
    let whole = run_in_library(&frames, &config, None);
    let free_edge: Vec<&WidthRow> =
        whole.iter().filter(|r| r.reason == Some(beadscope::vision::Reason::OneEdge)).collect();
    assert!(free_edge.len() >= 3, "{} free-edge rows", free_edge.len());
    for r in &free_edge {
        assert_eq!((r.valid, r.width_mm), (1, r.width_filtered_mm), "frame {}", r.frame);
    }
    // Stopped just before, at and after the first of them.
    let first = free_edge[0].frame;
    for stop_after in [first, first + 1, first + 2, first + 6] {
        assert_eq!(run_in_library(&frames, &config, Some(stop_after)), whole, "stopped after {stop_after}");
    }
}
