//! With `[subpixel] edge = "toe"` the edge lands on the bead's toe across the family of edge
//! profiles `synth` renders:
//! brightness across the bead from the flat dome to a half-round cap (`--edge-rounding` 0,
//! 0.5, 1), edge blur σ 0.5, 1.5 and 3 px, image lag 0 and 30 %. Constant 6.5 mm beads, no
//! flashes, short recordings.
//!
//! Targets: at the Xiris' 0.0554 mm/px |median signed width error| ≤ 0.15 px; on the NIT's
//! 128×128 frames at 0.445 mm/px median |width error| ≤ 0.1 mm. The tests hold them where
//! they are met (docs/accuracy.md, "Edge profiles"), and a looser bound, stated, on the
//! softest rounded profiles, where they are not yet.

use beadscope::synth::evaluate::compare;

use super::util::{config_with, measure_cmd, read_truth, read_width, synth};

/// Frames of each Xiris recording (a few seconds each in release).
const XIRIS_FRAMES: &str = "8";
/// Frames of each NIT recording.
const NIT_FRAMES: &str = "60";

/// The report of one recording of `camera` with the edge profile `rounding`, `blur`, `lag`,
/// measured with the toe model.
fn measure(
    camera: &str,
    frames: &str,
    rounding: &str,
    blur: &str,
    lag: &str,
) -> beadscope::synth::evaluate::AccuracyReport {
    measure_with(camera, frames, (rounding, blur, lag), "toe")
}

/// [`measure`] with the edge model `edge` (`[subpixel] edge`).
fn measure_with(
    camera: &str,
    frames: &str,
    (rounding, blur, lag): (&str, &str, &str),
    edge: &str,
) -> beadscope::synth::evaluate::AccuracyReport {
    let tmp = tempfile::tempdir().unwrap();
    synth(
        tmp.path(),
        &[
            "--camera",
            camera,
            "--frames",
            frames,
            "--step-width-mm",
            "6.5",
            "--saturation-rate",
            "0",
            "--edge-rounding",
            rounding,
            "--edge-blur-px",
            blur,
            "--image-lag",
            lag,
        ],
    );
    // The bead's pattern pinned to W1: `auto` takes a rounded bead's inner falloff for the
    // weak step to an earlier bead (docs/accuracy.md, "Edge profiles"), which is not what
    // these tests measure.
    let config = config_with(
        &tmp.path().join("config.toml"),
        "edge.toml",
        &format!("[subpixel]\nedge = \"{edge}\"\n\n[layer]\nprevious_bead_side = \"none\"\n"),
    );
    let out = tmp.path().join("out");
    measure_cmd(&tmp.path().join("frames"), &config, &out).arg("-q").assert().success();
    let rows = read_width(&out.join("width.csv"));
    let truth = read_truth(&tmp.path().join("truth.csv"));
    compare(&rows, &truth)
}

/// One Xiris recording per profile: |median signed width error| ≤ `tolerance_px`, at least
/// 90 % of measurable frames valid (the median is of valid frames).
fn xiris_within(profiles: &[(&str, &str, &str)], tolerance_px: f64) {
    for &(rounding, blur, lag) in profiles {
        let r = measure("xiris", XIRIS_FRAMES, rounding, blur, lag);
        let label = format!("rounding {rounding}, blur {blur} px, lag {lag}: {r:?}");
        assert!(r.valid_share() >= 0.9, "{label}");
        assert!(r.median_error_px.abs() <= tolerance_px, "{label}");
    }
}

/// The target, 0.15 px, on the flat dome at every blur and lag.
#[test]
fn xiris_flat_edges_sit_on_the_toe() {
    xiris_within(
        &[
            ("0", "0.5", "0"),
            ("0", "0.5", "0.3"),
            ("0", "1.5", "0"),
            ("0", "1.5", "0.3"),
            ("0", "3", "0"),
            ("0", "3", "0.3"),
        ],
        0.15,
    );
}

/// The target, 0.15 px, on the half-rounded bead at blur 0.5 and 1.5 px.
#[test]
fn xiris_rounded_edges_sit_on_the_toe() {
    xiris_within(&[("0.5", "0.5", "0"), ("0.5", "0.5", "0.3"), ("0.5", "1.5", "0"), ("0.5", "1.5", "0.3")], 0.15);
}

/// Where the target is not met yet, with the toe model: the half-rounded bead at blur 3 px
/// within 0.4 px, the half-round cap at blur 1.5 px within 0.6 px (docs/accuracy.md, "Edge
/// profiles", has the gradient edges' figures beside them).
#[test]
fn xiris_soft_rounded_edges_are_near_the_toe() {
    xiris_within(&[("0.5", "3", "0")], 0.4);
    xiris_within(&[("1", "1.5", "0")], 0.6);
}

/// The gradient maximum (the default) on the half-round cap at blur 0.5 px: the threshold's
/// edge lies about 8 px inside the toe, beyond the first search, which climbs the derivative to
/// its maximum (docs/algorithm.md, step 9), and step 9c, which reads no step up at the toe
/// there, fits the blur and moves each edge from the gradient maximum onto the toe ("A cap
/// without a step up"). Every frame valid, within 1.2 px, |median signed error| ≤ 0.5 px
/// (measured −0.88 to +0.42 px when written; the target, 0.15 px, is not met). With the climb
/// alone the frames read about 3.5 px narrow; before it, some 9 to 15 px.
#[test]
fn xiris_cap_gradient_edges_reach_their_toes() {
    for lag in ["0", "0.3"] {
        let r = measure_with("xiris", XIRIS_FRAMES, ("1", "0.5", lag), "gradient");
        let label = format!("lag {lag}: {r:?}");
        assert_eq!(r.valid_measurable, r.measurable, "{label}");
        assert!(r.max_abs_error_px <= 1.2, "{label}");
        assert!(r.median_error_px.abs() <= 0.5, "{label}");
    }
}

/// NIT-like frames (0.445 mm/px, the camera's own blur 0.6 px): median |width error|
/// ≤ 0.1 mm for the flat and the half-rounded bead, with and without lag.
#[test]
fn nit_edges_are_within_a_tenth_of_a_millimetre() {
    let mm_per_px = 0.445;
    for rounding in ["0", "0.5"] {
        for lag in ["0", "0.3"] {
            let r = measure("nit", NIT_FRAMES, rounding, "0.6", lag);
            let label = format!("rounding {rounding}, lag {lag}: {r:?}");
            assert!(r.valid_share() >= 0.9, "{label}");
            assert!(r.median_abs_error_px * mm_per_px <= 0.1, "{label}");
        }
    }
}

/// The gradient maximum (the default) on NIT-like frames of a rounded bead. Step 9c reads the
/// outside level beyond 2σ outside the edge, from up to `slope_outside_share` (0.8) of half
/// the pair's width: on a bead 15 px wide blurred by 1.5 px the shorter 0.6 left no sample
/// there on most frames (71 to 78 % valid, the edges uncorrected), and on the half-round cap
/// blurred by 0.6 px, whose rise read as a step's gives a σ near 1.7 px, none either (1.8 px
/// narrow). The half-rounded bead at blur 1.5 px: at least 95 % valid, median |error|
/// ≤ 0.3 px (looser than the target's 0.225 px, which these 60 frames do not meet: 0.23 to
/// 0.25 px when written); the cap at blur 0.6 px: at least 90 % valid, |median signed error|
/// ≤ 1 px (about 0.7 px narrow when written: on a profile this short the offset is held
/// within σ/2, docs/algorithm.md, step 9c). With the share at 0.6: 72 to 75 % valid, and the
/// cap 1.65 to 1.77 px narrow.
#[test]
fn nit_rounded_gradient_edges_read_their_outside_level() {
    for lag in ["0", "0.3"] {
        let r = measure_with("nit", NIT_FRAMES, ("0.5", "1.5", lag), "gradient");
        let label = format!("half-rounded, lag {lag}: {r:?}");
        assert!(r.valid_share() >= 0.95, "{label}");
        assert!(r.median_abs_error_px <= 0.3, "{label}");
        let r = measure_with("nit", NIT_FRAMES, ("1", "0.6", lag), "gradient");
        let label = format!("cap, lag {lag}: {r:?}");
        assert!(r.valid_share() >= 0.9, "{label}");
        assert!(r.median_error_px.abs() <= 1.0, "{label}");
    }
}

/// The uncertainty is honest: pooled over a soft edge with image lag (60 Xiris frames, gradient
/// edges with `model_term = "fit"`), the NIT recording with the defaults (200 frames; the slope
/// correction moves its domed bead's edges onto the toes, so the fixed model term holds), and
/// a half-rounded bead with the toe model (30 Xiris frames), 90 to 98 % of the valid measurable
/// frames have |width error| ≤ 2u;
/// each case on its own at least 85 % (60 frames and fewer are a coarse sample of 95 %).
#[test]
fn errors_lie_within_twice_the_uncertainty() {
    let fit = "[subpixel]\nmodel_term = \"fit\"\n";
    let cases: [(&[&str], &str); 3] = [
        (&["--camera", "xiris", "--frames", "60", "--seed", "3", "--edge-blur-px", "3", "--image-lag", "0.3"], fit),
        (&["--camera", "nit", "--frames", "200", "--seed", "3"], ""),
        (
            &[
                "--camera",
                "xiris",
                "--frames",
                "30",
                "--seed",
                "3",
                "--step-width-mm",
                "6.5",
                "--saturation-rate",
                "0",
                "--edge-rounding",
                "0.5",
                "--edge-blur-px",
                "1.5",
            ],
            "[subpixel]\nedge = \"toe\"\n\n[layer]\nprevious_bead_side = \"none\"\n",
        ),
    ];
    let (mut covered, mut counted) = (0.0, 0.0);
    for (args, toml) in cases {
        let tmp = tempfile::tempdir().unwrap();
        let mut all: Vec<&str> = args.to_vec();
        if !args.contains(&"--step-width-mm") {
            all.extend(["--step-width-mm", "7.5"]);
        }
        synth(tmp.path(), &all);
        let config = config_with(&tmp.path().join("config.toml"), "case.toml", toml);
        let out = tmp.path().join("out");
        measure_cmd(&tmp.path().join("frames"), &config, &out).arg("-q").assert().success();
        let r = compare(&read_width(&out.join("width.csv")), &read_truth(&tmp.path().join("truth.csv")));
        eprintln!("{args:?}: coverage {:.3} of {} frames", r.coverage_2u, r.valid_measurable);
        assert!(r.coverage_2u >= 0.85, "{args:?}: {r:?}");
        covered += r.coverage_2u * r.valid_measurable as f64;
        counted += r.valid_measurable as f64;
    }
    let pooled = covered / counted;
    assert!((0.90..=0.98).contains(&pooled), "pooled coverage {pooled:.3}");
}
