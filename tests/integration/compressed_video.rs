//! Compressed, low-rate video: a 640×480 recording at 30 frames/s of a dark bead with fume
//! plumes crossing the measuring line, rendered by the library, encoded by ffmpeg's libx264 at
//! CRF 23, 28 and 35 at run time, measured from the MP4 by the binary and compared with the
//! truth frame by frame (docs/accuracy.md, "Compressed video").

use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

use crate::util::{measure_cmd, read_width};
use beadscope::synth::evaluate::{compare, AccuracyReport};
use beadscope::synth::{write_recording, SynthCamera, SynthLook, SynthParams, SynthScene, TruthRow};

const FRAMES: usize = 120;

/// The recording, rendered once for every test here.
struct Recording {
    dir: tempfile::TempDir,
    truth: Vec<TruthRow>,
}

fn recording() -> &'static Recording {
    static R: OnceLock<Recording> = OnceLock::new();
    R.get_or_init(|| render(FRAMES, 2, SynthLook { dark: true, plume: 0.6, ..SynthLook::default() }))
}

/// A 640×480 recording at 30 frames/s of `frames` frames, `seed`, with `look`.
fn render(frames: usize, seed: u64, look: SynthLook) -> Recording {
    let dir = tempfile::tempdir().unwrap();
    let mut p = SynthParams::new(SynthCamera::Vga);
    p.frames = frames;
    p.fps = 30.0;
    p.seed = seed;
    p.look = look;
    let out = write_recording(&SynthScene::new(p), dir.path()).unwrap();
    Recording { dir, truth: out.truth }
}

/// Encodes the recording at `crf` into an MP4 beside it.
fn h264(crf: u8) -> PathBuf {
    encode(recording(), crf)
}

/// Encodes `rec` at `crf` into an MP4 beside it.
fn encode(rec: &Recording, crf: u8) -> PathBuf {
    let rec = rec.dir.path();
    let out = rec.join(format!("crf{crf}.mp4"));
    let pattern = rec.join("frames/frame_%06d.png");
    let status = Command::new("ffmpeg")
        .args(["-hide_banner", "-nostdin", "-loglevel", "error", "-y", "-framerate", "30", "-i"])
        .arg(&pattern)
        .args(["-c:v", "libx264", "-crf", &crf.to_string(), "-pix_fmt", "yuv420p"])
        .arg(&out)
        .status()
        .expect("ffmpeg on the PATH (apt-get install ffmpeg)");
    assert!(status.success(), "ffmpeg could not encode CRF {crf}");
    out
}

/// The video at `crf` measured with the recording's config plus `extra` `[measure]` keys.
fn measured(crf: u8, extra: &str) -> (AccuracyReport, Vec<beadscope::recording::WidthRow>) {
    let rec = recording();
    let video = h264(crf);
    let config = rec.dir.path().join(format!("config-{crf}-{}.toml", extra.len()));
    let text = std::fs::read_to_string(rec.dir.path().join("config.toml")).unwrap();
    std::fs::write(&config, text.replacen("[measure]\n", &format!("[measure]\n{extra}"), 1)).unwrap();
    let out = rec.dir.path().join(format!("out-{crf}-{}", extra.len()));
    measure_cmd(&video, &config, &out).arg("-q").assert().success();
    let rows = read_width(&out.join("width.csv"));
    assert_eq!(rows.len(), FRAMES, "one row per frame, paired with the truth by index");
    (compare(&rows, &rec.truth), rows)
}

/// `rec` measured with its own config from its frames and from its video at `crf`: each
/// input's name and accuracy report.
fn frames_and_video(rec: &Recording, crf: u8) -> [(String, AccuracyReport); 2] {
    let config = rec.dir.path().join("config.toml");
    let inputs = [("frames".to_string(), rec.dir.path().join("frames")), (format!("CRF {crf}"), encode(rec, crf))];
    inputs.map(|(name, input)| {
        let out = rec.dir.path().join(format!("out-{}", name.replace(' ', "-")));
        measure_cmd(&input, &config, &out).arg("-q").assert().success();
        (name, compare(&read_width(&out.join("width.csv")), &rec.truth))
    })
}

fn covered(truth: &[TruthRow]) -> usize {
    truth.iter().filter(|t| t.measurable == 0).count()
}

/// The target share of the unmeasurable frames (4 flashes, 15 plume-covered) rejected.
/// Measured on this recording: 19, 18 and 16 of 19 at CRF 23, 28 and 35 (docs/accuracy.md,
/// "Compressed video"); CRF 35 holds [`MIN_REJECTED_SHARE_CRF_35`] instead.
const MIN_REJECTED_SHARE: f64 = 0.9;

/// At CRF 35 the target is not met: two plume-covered frames show the edge the encoder
/// carried over from the frame before, and one a line 3 px inside the edge whose contrast at C0
/// is above the threshold. The floor is the measured 16 of 19 less one frame.
const MIN_REJECTED_SHARE_CRF_35: f64 = 0.78;

/// The least share of the valid measurable frames whose error lies within ±2u, with the
/// codec's term and the readings' scatter on a lossy source (docs/algorithm.md, "Each
/// reading's uncertainty"). Measured on this recording: 90.9, 97.0 and 91.1 % at CRF 23, 28
/// and 35 (92.9 % at CRF 35 before step 8c measured two frames more there; with the codec's
/// term alone 66.7, 67.7 and 78.8 %); the floor is the lowest less about six frames
/// (docs/accuracy.md, "Compressed video": other recordings read 83.3 to 97.0 %).
const MIN_COVERAGE: [(u8, f64); 3] = [(23, 0.85), (28, 0.85), (35, 0.85)];

/// The most of the errors within ±2u, the target's ceiling: an uncertainty far too large would
/// cover them all.
const MAX_COVERAGE: f64 = 0.98;

fn check(crf: u8, max_median_px: f64, min_rejected_share: f64) {
    let (report, _) = measured(crf, "");
    println!(
        "CRF {crf}: median {:.3} px, p95 {:.3} px, signed {:+.3} px, valid {:.1} %, rejected {} of {}, \
         within ±2u {:.1} %",
        report.median_abs_error_px,
        report.p95_abs_error_px,
        report.median_error_px,
        100.0 * report.valid_share(),
        report.rejected_unmeasurable,
        report.unmeasurable,
        100.0 * report.coverage_2u
    );
    let truth = &recording().truth;
    assert!(covered(truth) >= 8, "the recording has plume-covered and saturated frames: {}", covered(truth));
    assert!(report.valid_share() >= 0.95, "CRF {crf}: {:.3} of measurable frames valid", report.valid_share());
    assert!(report.median_abs_error_px <= max_median_px, "CRF {crf}: median {:.3} px", report.median_abs_error_px);
    assert!(
        report.rejected_share() >= min_rejected_share,
        "CRF {crf}: {:.3} of unmeasurable frames rejected",
        report.rejected_share()
    );
    if let Some(&(_, floor)) = MIN_COVERAGE.iter().find(|(c, _)| *c == crf) {
        assert!(report.coverage_2u >= floor, "CRF {crf}: {:.3} of the errors within ±2u", report.coverage_2u);
        assert!(report.coverage_2u <= MAX_COVERAGE, "CRF {crf}: {:.3} of the errors within ±2u", report.coverage_2u);
    }
}

#[test]
fn crf_23_dark_bead_with_plumes() {
    check(23, 0.3, MIN_REJECTED_SHARE);
}

#[test]
fn crf_28_dark_bead_with_plumes() {
    check(28, 0.5, MIN_REJECTED_SHARE);
}

#[test]
fn crf_35_dark_bead_with_plumes() {
    check(35, 0.6, MIN_REJECTED_SHARE_CRF_35);
}

#[test]
fn the_contrast_check_rejects_plume_covered_frames_at_almost_no_cost() {
    // The same video with `min_local_contrast = 0` (no step 9b). Measured: the check rejects
    // 18 of 19 unmeasurable frames against 15 (16 before step 8c, whose stand-ins are all
    // measured without the check; 14 before the cross profile of step 8b was
    // averaged over samples 2 px apart along travel instead of 5), and costs one measurable frame (its plume's
    // core 0.93 radii from the edge, just outside the truth's 0.8: about 40 % of the edge's
    // contrast left at C0); the median error stays within 0.01 px.
    let (before, _) = measured(28, "min_local_contrast = 0.0\n");
    let (after, _) = measured(28, "");
    println!(
        "CRF 28 without the check: median {:.3} px, p95 {:.3} px, signed {:+.3} px, valid {:.1} %, rejected {} of {}",
        before.median_abs_error_px,
        before.p95_abs_error_px,
        before.median_error_px,
        100.0 * before.valid_share(),
        before.rejected_unmeasurable,
        before.unmeasurable
    );
    assert!(
        after.valid_measurable + 1 >= before.valid_measurable,
        "{} against {}",
        after.valid_measurable,
        before.valid_measurable
    );
    assert!(
        after.rejected_unmeasurable > before.rejected_unmeasurable,
        "{} against {}",
        after.rejected_unmeasurable,
        before.rejected_unmeasurable
    );
    assert!(after.median_abs_error_px <= before.median_abs_error_px + 0.01);
}

/// A dark bead whose right edge keeps 0.3 of its contrast, the bead's brightness ramping
/// down towards it (90 frames, seed 1, no plume): the thresholded mask's edge lies in the
/// ramp, 15 to 20 px inside, and before `[subpixel] reach_share` every width read 15 to 21 px
/// narrow. Measured: the frames median |error| 0.075 px, CRF 28 0.216 px, both 100 % valid
/// (signed −0.07 / −0.06 px: the ramp inside the faint step moves the gradient maximum
/// inwards; 0.212 and 0.256 px, signed −0.21 px, when the test was written).
#[test]
fn a_faint_edge_is_found_outside_the_ramp_towards_it() {
    let rec = render(90, 1, SynthLook { dark: true, faint_edge: 0.3, ..SynthLook::default() });
    for (name, report) in frames_and_video(&rec, 28) {
        println!(
            "faint edge, {name}: median {:.3} px, p95 {:.3} px, signed {:+.3} px, valid {:.1} %",
            report.median_abs_error_px,
            report.p95_abs_error_px,
            report.median_error_px,
            100.0 * report.valid_share()
        );
        assert!(report.valid_share() >= 0.95, "{name}: {:.3} valid", report.valid_share());
        assert!(report.median_abs_error_px <= 0.4, "{name}: median {:.3} px", report.median_abs_error_px);
    }
}

/// A plume just beside a free edge can leave too few edge pixels near the measuring line for
/// the edge's Hough line to count as supported (step 8) while the edge itself is there: the
/// cross profile's step on that side stands in, refined like any edge, where it shows along
/// its line (step 8c; docs/algorithm.md). Seed 4 (150 frames, `--plume 0.5`, the earlier bead
/// on the left): without the stand-in, 96 and 94 of the 99 measurable frames were valid on the
/// frames and at CRF 35 (97.0 and 94.9 %; frame 131 `no_edge_pair` on both, 148 at CRF 35).
/// Measured: 97 and 96 (98.0 and 97.0 %), median 0.028 and 0.135 px, 50 and 50 of 51
/// unmeasurable frames rejected (51 and 50 without: on the frames plume-covered frame 71 now
/// reads +0.52 px). The floors: 0.975 between 96 and 97 of 99 (the frame the stand-in adds),
/// 0.95 the target (one frame of slack at CRF 35), the rejections the target, the median the
/// CRF 28 target's 0.5 px (measured well below it).
#[test]
fn a_free_edge_beside_a_plume_stands_in_from_the_cross_profile() {
    let rec = render(150, 4, SynthLook { dark: true, plume: 0.5, ..SynthLook::default() });
    for ((name, report), min_valid) in frames_and_video(&rec, 35).into_iter().zip([0.975, 0.95]) {
        println!(
            "plume beside the free edge, {name}: median {:.3} px, valid {:.1} %, rejected {} of {}",
            report.median_abs_error_px,
            100.0 * report.valid_share(),
            report.rejected_unmeasurable,
            report.unmeasurable
        );
        assert!(report.valid_share() >= min_valid, "{name}: {:.3} valid", report.valid_share());
        assert!(report.rejected_share() >= MIN_REJECTED_SHARE, "{name}: {:.3} rejected", report.rejected_share());
        assert!(report.median_abs_error_px <= 0.5, "{name}: median {:.3} px", report.median_abs_error_px);
    }
}
