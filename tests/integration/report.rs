//! `beadscope report`, checked in a real headless browser (Debian's chromium, which `.ci/run`
//! installs): the page loads with no console message, fetches nothing, and every plot is drawn
//! (the screenshot is not blank where each plot stands).

use std::path::{Path, PathBuf};

use crate::util::beadscope;

/// The browser: `BEADSCOPE_CHROMIUM`, else `chromium` on the PATH. Without one the check is
/// skipped, unless `BEADSCOPE_REQUIRE_BROWSER` is set (`.ci/run` sets it).
fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("BEADSCOPE_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let found = std::env::var_os("PATH")
        .and_then(|paths| std::env::split_paths(&paths).map(|d| d.join("chromium")).find(|p| p.is_file()));
    if found.is_none() {
        assert!(
            std::env::var_os("BEADSCOPE_REQUIRE_BROWSER").is_none(),
            "BEADSCOPE_REQUIRE_BROWSER is set but there is no chromium (apt-get install chromium)"
        );
        eprintln!("no chromium: the browser check of the report is skipped");
    }
    found
}

fn headless(browser: &Path, profile: &Path) -> std::process::Command {
    let mut cmd = std::process::Command::new(browser);
    cmd.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        "--enable-logging=stderr",
        "--v=0",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    cmd
}

/// Loads `html` in the browser; returns the problems found (empty when the page is fine):
/// console messages, and plots (`figure.plot`) whose area of the screenshot is blank.
fn browser_problems(browser: &Path, html: &Path) -> Vec<String> {
    let dir = tempfile::tempdir().unwrap();
    // The page plus a probe that writes each plot's box and the page height into the DOM.
    let probe = "<script>document.body.insertAdjacentHTML('beforeend','<pre id=\"layout\">'+JSON.stringify({\
                 height:document.documentElement.scrollHeight,plots:[...document.querySelectorAll('figure.plot')]\
                 .map(f=>{const r=f.getBoundingClientRect();return [r.x,r.y,r.width,r.height]})})+'</pre>')</script>";
    let page = std::fs::read_to_string(html).unwrap().replace("</body>", &format!("{probe}</body>"));
    // Beside the original, so that relative links resolve the same.
    let probed = html.with_file_name("report.probe.html");
    std::fs::write(&probed, page).unwrap();
    let url = format!("file://{}", probed.display());
    let out = headless(browser, &dir.path().join("p1")).arg("--dump-dom").arg(&url).output().unwrap();
    let dom = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    let mut problems: Vec<String> =
        stderr.lines().filter(|l| l.contains(":CONSOLE")).map(|l| format!("console: {l}")).collect();
    // The last match: the first is in the probe script's own text.
    let marker = "<pre id=\"layout\">";
    let written = dom.matches(marker).count() >= 2;
    let Some(json) = dom.rsplit(marker).next().filter(|_| written).and_then(|s| s.split("</pre>").next()) else {
        problems.push(format!("the page did not load: {stderr}"));
        return problems;
    };
    let layout: serde_json::Value = serde_json::from_str(&json.replace("&quot;", "\"")).unwrap();
    let height = layout["height"].as_f64().unwrap().ceil() as u32;
    let shot = dir.path().join("shot.png");
    let status = headless(browser, &dir.path().join("p2"))
        .arg(format!("--window-size=1100,{height}"))
        .arg(format!("--screenshot={}", shot.display()))
        .arg(&url)
        .output()
        .unwrap();
    assert!(shot.is_file(), "no screenshot: {}", String::from_utf8_lossy(&status.stderr));
    let image = image::open(&shot).unwrap().into_rgb8();
    let plots = layout["plots"].as_array().unwrap();
    if plots.is_empty() {
        problems.push("no plot on the page".into());
    }
    for (k, p) in plots.iter().enumerate() {
        let r: Vec<u32> = p.as_array().unwrap().iter().map(|v| v.as_f64().unwrap().max(0.0) as u32).collect();
        let (mut inked, mut total) = (0usize, 0usize);
        let mut colours = std::collections::HashSet::new();
        for y in r[1]..(r[1] + r[3]).min(image.height()) {
            for x in r[0]..(r[0] + r[2]).min(image.width()) {
                let px = image.get_pixel(x, y).0;
                total += 1;
                inked += usize::from(px.iter().any(|&c| c < 200));
                colours.insert(px);
            }
        }
        // A drawn plot: axes, grid, text and series ink at least 2 % of its box, many colours.
        if total == 0 || inked * 50 < total || colours.len() < 8 {
            problems
                .push(format!("plot {k} at {r:?} is blank: {inked} of {total} px inked, {} colours", colours.len()));
        }
    }
    let _ = std::fs::remove_file(&probed);
    problems
}

/// The checker catches what it is for: a console error and a blank plot.
#[test]
fn the_browser_check_catches_errors_and_blank_plots() {
    let Some(browser) = chromium() else { return };
    let dir = tempfile::tempdir().unwrap();
    let page = dir.path().join("report.html");
    std::fs::write(
        &page,
        "<!DOCTYPE html><html><body><figure class=\"plot\" style=\"width:400px;height:200px\"></figure>\
         <script>console.error('deliberate')</script></body></html>",
    )
    .unwrap();
    let problems = browser_problems(&browser, &page);
    assert!(problems.iter().any(|p| p.contains("deliberate")), "{problems:?}");
    assert!(problems.iter().any(|p| p.contains("blank")), "{problems:?}");
}

fn assert_self_contained(html: &str) {
    for needle in ["src=\"http", "href=\"http", "<link", "@import", "url("] {
        assert!(!html.contains(needle), "the page fetches something: {needle}");
    }
    for src in html.split("src=\"").skip(1) {
        assert!(
            src.starts_with("data:image/png;base64,"),
            "an image that is not inline: {}",
            &src[..40.min(src.len())]
        );
    }
}

/// A layer (NIT, three beads, overlays, macrograph cuts): width, valid share, bead table,
/// overlay strip; then the shared robot deposition ([`crate::util::line_deposition`]) with
/// the EKF: placement and deviation plots.
#[test]
fn the_report_is_self_contained_and_draws_every_plot() {
    let browser = chromium();
    let dir = tempfile::tempdir().unwrap();
    crate::util::synth(
        dir.path(),
        &["--camera", "nit", "--beads", "3", "--frames", "60", "--gap-frames", "20", "--seed", "5"],
    );
    crate::util::measure(dir.path(), &["-q", "--overlay", "25"]).success();
    let out = dir.path().join("out");
    let macro_csv = dir.path().join("macro.csv");
    std::fs::write(&macro_csv, "section,width_mm,time_s\nA,6.55,0.6\nB,7.40,2.3\nC,7.0,99\n").unwrap();
    beadscope()
        .args(["compare", "--travel-speed-mm-s", "10", "--width"])
        .arg(out.join("width.csv"))
        .arg("--macro")
        .arg(&macro_csv)
        .assert()
        // Exit 1: cut C lies outside the recording, named on stderr; the others are compared.
        .code(1)
        .stderr(predicates::str::contains("cut C is not matched"));
    beadscope().arg("report").arg(&out).assert().success().stdout(predicates::str::contains("report.html"));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert_self_contained(&html);
    assert_eq!(html.matches("<figure class=\"plot\"").count(), 2, "width and valid share without placement");
    for name in ["width_time", "valid_share"] {
        let svg = std::fs::read_to_string(out.join(format!("report/{name}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("time (s)"), "{name}: axis with its unit");
        let png = image::open(out.join(format!("report/{name}.png"))).unwrap();
        assert_eq!((png.width(), png.height()), (960, 480));
    }
    let width_svg = std::fs::read_to_string(out.join("report/width_time.svg")).unwrap();
    for text in ["width (mm)", "filtered, bead 3", "macrograph cut", "bead start / end", "bead 2"] {
        assert!(width_svg.contains(text), "width plot lacks {text:?}");
    }
    assert!(html.contains("<h2>Beads</h2>") && html.contains("Overlay frames") && html.contains("Macrograph"));
    assert!(html.matches("data:image/png;base64,").count() >= 3, "overlay thumbnails");
    if let Some(b) = &browser {
        let problems = browser_problems(b, &out.join("report.html"));
        assert!(problems.is_empty(), "{problems:?}");
    }

    // With placement and the EKF, on the shared straight deposition.
    let rec = crate::util::line_deposition();
    let out = dir.path().join("robot_out");
    crate::util::measure_with_joints(&rec.frames_dir, &rec.config_path, &rec.joints_path, &out)
        .arg("--path")
        .arg(&rec.path_path)
        .args(["--ekf", "-q"])
        .assert()
        .success();
    beadscope().arg("report").arg(&out).arg("--path").arg(&rec.path_path).assert().success();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert_self_contained(&html);
    assert_eq!(html.matches("<figure class=\"plot\"").count(), 4);
    let xy = std::fs::read_to_string(out.join("report/placement_xy.svg")).unwrap();
    for text in ["x (mm)", "y (mm)", "planned path", "EKF estimate", "centerline"] {
        assert!(xy.contains(text), "placement plot lacks {text:?}");
    }
    if let Some(b) = &browser {
        let problems = browser_problems(b, &out.join("report.html"));
        assert!(problems.is_empty(), "{problems:?}");
    }

    // A folder without width.csv is an error that says what to do.
    beadscope()
        .arg("report")
        .arg(dir.path())
        .assert()
        .failure()
        .stderr(predicates::str::contains("no width.csv").and(predicates::str::contains("beadscope measure")));
}

use predicates::prelude::PredicateBooleanExt;
