//! A bead recorded on its own beside an earlier, still lit bead (`synth --earlier-bead
//! SHARE`): the earlier bead 40 % to 100 % as bright (over the substrate) as the current bead
//! at C0, at step-over 0.667 w, its light lifting the substrate beyond it, ripples on both
//! beads. The targets, with `previous_bead_side` explicit and `"auto"`: ≥ 95 % of measurable
//! frames valid, median |width error| ≤ 0.5 px; `auto` takes the earlier bead's side on the
//! bead (the recording's first and only one). Short recordings (30 Xiris frames, 40 NIT
//! frames: one frame is 3 % of the valid share) keep each test to a few seconds; docs/measure-earlier-bead.sh measures the same
//! cases over longer recordings for docs/accuracy.md.

use beadscope::layer::beads::BeadRow;
use beadscope::vision::previous_bead::BeadSide;

use super::util::{config_with, measure_cmd, read_truth, read_width, synth};

/// What one measurement of a recording gave against its truth.
struct Outcome {
    valid_share: f64,
    median_abs_px: f64,
    side: Option<BeadSide>,
}

/// Measures the recording in `dir` with `previous_bead_side = mode`.
fn measure(dir: &std::path::Path, mode: &str) -> Outcome {
    let config = config_with(
        &dir.join("config.toml"),
        &format!("{mode}.toml"),
        &format!("[layer]\nprevious_bead_side = \"{mode}\"\n"),
    );
    let out = dir.join(format!("out_{mode}"));
    measure_cmd(&dir.join("frames"), &config, &out).arg("-q").assert().success();
    let truth = read_truth(&dir.join("truth.csv"));
    let width = read_width(&out.join("width.csv"));
    assert_eq!(truth.len(), width.len());
    let measurable: Vec<_> = truth.iter().zip(&width).filter(|(t, _)| t.measurable == 1).collect();
    let mut errors: Vec<f64> = measurable
        .iter()
        .filter(|(_, w)| w.valid == 1)
        .filter_map(|(t, w)| w.width_px.map(|px| (px - t.width_px).abs()))
        .collect();
    errors.sort_by(f64::total_cmp);
    let beads: Vec<BeadRow> =
        csv::Reader::from_path(out.join("beads.csv")).unwrap().deserialize().map(|b| b.unwrap()).collect();
    assert_eq!(beads.len(), 1, "one bead");
    Outcome {
        valid_share: errors.len() as f64 / measurable.len().max(1) as f64,
        median_abs_px: errors.get(errors.len() / 2).copied().unwrap_or(f64::INFINITY),
        side: beads[0].previous_bead_side,
    }
}

/// Renders the case and checks both modes against the targets.
fn check(camera: &str, frames: &str, share: &str, side: BeadSide) {
    let dir = tempfile::tempdir().unwrap();
    synth(
        dir.path(),
        &[
            "--camera",
            camera,
            "--frames",
            frames,
            "--earlier-bead",
            share,
            "--previous-side",
            side.code(),
            "--seed",
            "5",
        ],
    );
    let truth = read_truth(&dir.path().join("truth.csv"));
    assert!(truth.iter().all(|t| t.previous_side == side.code()), "the truth has the earlier bead on {side:?}");
    for mode in [side.code(), "auto"] {
        let o = measure(dir.path(), mode);
        let label = format!(
            "{camera}, earlier bead {share} on the {}, {mode}: valid {:.1} %, median |error| {:.3} px",
            side.code(),
            100.0 * o.valid_share,
            o.median_abs_px
        );
        eprintln!("{label}");
        assert!(o.valid_share >= 0.95, "{label} (target ≥ 95 % valid)");
        assert!(o.median_abs_px <= 0.5, "{label} (target ≤ 0.5 px)");
        assert_eq!(o.side, Some(side), "{label}: the side in beads.csv");
    }
}

/// 40 %: the boundary to the earlier bead is a strong falling step.
#[test]
fn earlier_bead_at_40_percent_both_sides() {
    check("xiris", "30", "0.4", BeadSide::Left);
    check("xiris", "30", "0.4", BeadSide::Right);
}

/// 60 %: as on the recording that motivated the case (earlier bead on the right).
#[test]
fn earlier_bead_at_60_percent_both_sides() {
    check("xiris", "30", "0.6", BeadSide::Left);
    check("xiris", "30", "0.6", BeadSide::Right);
}

/// 80 %: the boundary is a weak falling step (about a tenth of the bead's contrast); the
/// first strong step outwards is the earlier bead's far edge.
#[test]
fn earlier_bead_at_80_percent_both_sides() {
    check("xiris", "30", "0.8", BeadSide::Left);
    check("xiris", "30", "0.8", BeadSide::Right);
}

/// 100 %: the earlier bead is brighter than the current bead's toe, the boundary a weak
/// rising step.
#[test]
fn earlier_bead_at_100_percent_both_sides() {
    check("xiris", "30", "1.0", BeadSide::Left);
    check("xiris", "30", "1.0", BeadSide::Right);
}

/// The NIT camera (128×128, 0.445 mm/px: the bead 15 px wide), earlier bead at 60 % on the
/// right.
#[test]
fn nit_earlier_bead_at_60_percent() {
    check("nit", "40", "0.6", BeadSide::Right);
}

/// The NIT camera with the earlier bead as bright as the current bead: the boundary is a
/// valley (the dome's fall towards the toe, then a rise of about 1 % of the contrast to the
/// earlier bead), and where a frame's rule takes the dome's fall or the earlier bead's far
/// edge instead, the recording takes the profile's other boundary whose reading the filter
/// keeps, and where none is kept, the free edge with the filtered width (`one_edge`: the
/// boundary is weak by nature on this bead). Measured 97.4 % valid on both sides (one frame
/// of 38 lost); 94.7 and 89.5 % without the free edge, 92.1 and 81.6 % without the other
/// boundaries either.
#[test]
fn nit_earlier_bead_at_100_percent_both_sides() {
    check("nit", "40", "1.0", BeadSide::Left);
    check("nit", "40", "1.0", BeadSide::Right);
}

/// A recording with no earlier bead, and the default one whose cool earlier bead reads
/// below the threshold (a quarter of the contrast): `auto` keeps their single bead W1.
#[test]
fn auto_keeps_a_lone_bead_w1() {
    for args in [&["--no-neighbour"][..], &[][..]] {
        let dir = tempfile::tempdir().unwrap();
        synth(dir.path(), &[&["--camera", "xiris", "--frames", "30", "--seed", "5"][..], args].concat());
        let o = measure(dir.path(), "auto");
        assert_eq!(o.side, None, "{args:?}");
        assert!(o.valid_share >= 0.95 && o.median_abs_px <= 0.5, "{args:?}: {:.3} px", o.median_abs_px);
    }
}

/// A bead whose brightness rounds off towards its toes (`--edge-rounding`, soft edges) falls
/// steadily from its crest to its toes; `auto` must not take that falloff for the weak step to
/// an earlier bead (it read such beads 19 to 57 px narrow as W2). The width itself is the edge
/// model's business (tests/integration/edges.rs): here only the side and a loose width check
/// (within 3 px: the gradient maximum lies up to 1.6 px inside a half-rounded toe at σ = 3 px).
#[test]
fn auto_keeps_a_rounded_bead_w1() {
    for (rounding, blur) in [("0.5", "3"), ("1", "0.5"), ("1", "3")] {
        let dir = tempfile::tempdir().unwrap();
        synth(
            dir.path(),
            &[
                "--camera",
                "xiris",
                "--frames",
                "12",
                "--seed",
                "3",
                "--step-width-mm",
                "6.5",
                "--edge-rounding",
                rounding,
                "--edge-blur-px",
                blur,
            ],
        );
        let o = measure(dir.path(), "auto");
        assert_eq!(o.side, None, "rounding {rounding}, blur {blur} px");
        if rounding == "0.5" {
            assert!(o.median_abs_px <= 3.0, "rounding {rounding}, blur {blur}: {:.3} px", o.median_abs_px);
        }
    }
}

/// Step 9c's profile outside a rising boundary (the earlier bead brighter than the toe) runs
/// only `outside_share` (0.6) of half the pair's width, not `slope_outside_share` (0.8):
/// beyond that boundary lies the earlier bead's dome. NIT at 100 % on the right (seed 3, 120
/// frames, the docs' recording): |signed median| ≤ 0.2 px and at least 90 % within ±2u
/// (measured +0.160 px and 96.3 %; with the boundary read to 0.8, `outside_share = 0.8`,
/// +0.230 px and 87.2 %).
#[test]
fn a_rising_boundary_keeps_the_shorter_outside() {
    let dir = tempfile::tempdir().unwrap();
    let args =
        ["--camera", "nit", "--frames", "120", "--seed", "3", "--earlier-bead", "1.0", "--previous-side", "right"];
    synth(dir.path(), &args);
    let config =
        config_with(&dir.path().join("config.toml"), "right.toml", "[layer]\nprevious_bead_side = \"right\"\n");
    let out = dir.path().join("out");
    measure_cmd(&dir.path().join("frames"), &config, &out).arg("-q").assert().success();
    let r = beadscope::synth::evaluate::compare(
        &read_width(&out.join("width.csv")),
        &read_truth(&dir.path().join("truth.csv")),
    );
    assert!(r.median_error_px.abs() <= 0.2, "{r:?}");
    assert!(r.coverage_2u >= 0.9, "{r:?}");
}
