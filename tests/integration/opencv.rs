//! Canny and Hough against OpenCV on the committed fixtures of `fixtures/opencv/`
//! (written by `fixtures/opencv/generate.py` with the OpenCV of `OPENCV_VERSION`).
//!
//! Tolerance: Canny edge maps must be identical pixel for pixel; Hough must return the same
//! lines with the same votes, ρ and θ within 1e-5 (they are printed from f32).

use std::path::Path;

use beadscope::base::grid::Mask;
use beadscope::vision::canny::{canny, CannyParams};
use beadscope::vision::hough::{hough_lines, HoughWindow};

use super::util::root;

#[derive(serde::Deserialize)]
struct Case {
    kind: String,
    input: String,
    output: String,
    low: Option<f64>,
    high: Option<f64>,
    l2: Option<u8>,
    rho: Option<f64>,
    theta_rad: Option<f64>,
    threshold: Option<u32>,
    min_theta_rad: Option<f64>,
    max_theta_rad: Option<f64>,
}

fn dir() -> std::path::PathBuf {
    root().join("fixtures/opencv")
}

fn cases(kind: &str) -> Vec<Case> {
    let path = dir().join("cases.csv");
    let mut r = csv::Reader::from_path(&path).unwrap_or_else(|e| panic!("missing fixture {}: {e}", path.display()));
    let all: Vec<Case> = r.deserialize().map(|c| c.expect("case row")).collect();
    let picked: Vec<Case> = all.into_iter().filter(|c| c.kind == kind).collect();
    assert!(!picked.is_empty(), "no {kind} cases in {}", path.display());
    picked
}

fn load(path: &Path) -> Mask {
    let img = image::open(path).unwrap_or_else(|e| panic!("missing fixture {}: {e}", path.display())).to_luma8();
    Mask::from_vec(img.width() as usize, img.height() as usize, img.into_raw()).expect("size")
}

#[test]
fn canny_matches_opencv_pixel_for_pixel() {
    for case in cases("canny") {
        let src = load(&dir().join(&case.input));
        let want = load(&dir().join(&case.output));
        let params = CannyParams {
            low_threshold: case.low.unwrap(),
            high_threshold: case.high.unwrap(),
            l2_gradient: case.l2 == Some(1),
        };
        let got = canny(&src, &params);
        let differ = got.data.iter().zip(&want.data).filter(|(a, b)| a != b).count();
        let edges = want.data.iter().filter(|&&v| v != 0).count();
        assert_eq!(
            differ,
            0,
            "{}: {differ} of {} pixels differ ({edges} OpenCV edge pixels)",
            case.output,
            want.data.len()
        );
        assert!(edges > 0 || case.input == "random.png", "{}: no edges at all: a weak fixture", case.output);
    }
}

#[test]
fn hough_matches_opencv_lines_and_votes() {
    for case in cases("hough") {
        let edges = load(&dir().join(&case.input));
        let window = HoughWindow {
            rho_step_px: case.rho.unwrap(),
            theta_step_rad: case.theta_rad.unwrap(),
            theta_min_rad: case.min_theta_rad.unwrap(),
            theta_max_rad: case.max_theta_rad.unwrap(),
            vote_threshold: case.threshold.unwrap(),
            max_lines: usize::MAX,
        };
        let got = hough_lines(&edges, &window);
        let path = dir().join(&case.output);
        let mut r = csv::Reader::from_path(&path).unwrap_or_else(|e| panic!("missing fixture {}: {e}", path.display()));
        let want: Vec<(f64, f64, u32)> = r.deserialize().map(|row| row.expect("line row")).collect();
        assert_eq!(got.len(), want.len(), "{}: {} lines, OpenCV {}", case.output, got.len(), want.len());
        let key = |rho: f64, theta: f64, votes: u32| {
            (std::cmp::Reverse(votes), (theta * 1e4).round() as i64, (rho * 1e3).round() as i64)
        };
        let mut got: Vec<_> =
            got.iter().map(|l| (key(l.rho_px, l.theta_rad, l.votes), l.rho_px, l.theta_rad, l.votes)).collect();
        let mut want: Vec<_> = want.iter().map(|&(r, t, v)| (key(r, t, v), r, t, v)).collect();
        got.sort_by_key(|a| a.0);
        want.sort_by_key(|a| a.0);
        for (g, w) in got.iter().zip(&want) {
            assert!(
                g.3 == w.3 && (g.1 - w.1).abs() < 1e-5 && (g.2 - w.2).abs() < 1e-5,
                "{}: got (rho, theta, votes) = {:?}, OpenCV {:?}",
                case.output,
                (g.1, g.2, g.3),
                (w.1, w.2, w.3)
            );
        }
    }
}
