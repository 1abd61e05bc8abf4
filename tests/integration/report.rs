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

/// What the browser made of a page.
struct Browsed {
    /// Console messages, a page that did not load, plots whose box is blank.
    problems: Vec<String>,
    /// The DOM after loading (empty when it did not load).
    dom: String,
    /// The screenshot of the whole page (none when it did not load).
    shot: Option<image::RgbImage>,
    /// Each plot (`figure.plot`): its id and its box in the screenshot, px `[x, y, w, h]`.
    plots: Vec<(String, [u32; 4])>,
    /// The top of the spec verdict (`#verdict`), px, when the page has one.
    verdict_y: Option<f64>,
}

/// Loads `html` in the browser; returns the problems found (empty when the page is fine):
/// console messages, and plots (`figure.plot`) whose area of the screenshot is blank.
fn browser_problems(browser: &Path, html: &Path) -> Vec<String> {
    browse(browser, html).problems
}

/// Loads `html` in the browser, takes a screenshot of the whole page and checks that each
/// plot's box is inked.
fn browse(browser: &Path, html: &Path) -> Browsed {
    let dir = tempfile::tempdir().unwrap();
    // The page plus a probe that writes each plot's box and the page height into the DOM.
    let probe = "<script>document.body.insertAdjacentHTML('beforeend','<pre id=\"layout\">'+JSON.stringify({\
                 height:document.documentElement.scrollHeight,plots:[...document.querySelectorAll('figure.plot')]\
                 .map(f=>{const r=f.getBoundingClientRect();return [f.id,r.x,r.y,r.width,r.height]}),\
                 verdict:document.getElementById('verdict')?.getBoundingClientRect().y??null})+'</pre>')</script>";
    let page = std::fs::read_to_string(html).unwrap().replace("</body>", &format!("{probe}</body>"));
    // Beside the original, so that relative links resolve the same.
    let probed = html.with_file_name("report.probe.html");
    std::fs::write(&probed, page).unwrap();
    let url = format!("file://{}", probed.display());
    let out = headless(browser, &dir.path().join("p1")).arg("--dump-dom").arg(&url).output().unwrap();
    let dom = String::from_utf8_lossy(&out.stdout).to_string();
    let stderr = String::from_utf8_lossy(&out.stderr);
    let mut problems: Vec<String> =
        stderr.lines().filter(|l| l.contains(":CONSOLE")).map(|l| format!("console: {l}")).collect();
    // The last match: the first is in the probe script's own text.
    let marker = "<pre id=\"layout\">";
    let written = dom.matches(marker).count() >= 2;
    let Some(json) = dom.rsplit(marker).next().filter(|_| written).and_then(|s| s.split("</pre>").next()) else {
        problems.push(format!("the page did not load: {stderr}"));
        return Browsed { problems, dom: String::new(), shot: None, plots: Vec::new(), verdict_y: None };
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
    let plots: Vec<(String, [u32; 4])> = layout["plots"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let p = p.as_array().unwrap();
            let px = |k: usize| p[k].as_f64().unwrap().max(0.0) as u32;
            (p[0].as_str().unwrap_or_default().to_string(), [px(1), px(2), px(3), px(4)])
        })
        .collect();
    if plots.is_empty() {
        problems.push("no plot on the page".into());
    }
    for (k, (_, r)) in plots.iter().enumerate() {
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
    let verdict_y = layout["verdict"].as_f64();
    Browsed { problems, dom, shot: Some(image), plots, verdict_y }
}

/// Pixels of `shot` within `tolerance` (per channel) of `colour`, inside the box of the plot
/// `id` (the whole page when `id` is `None`).
fn colour_pixels(b: &Browsed, id: Option<&str>, colour: [u8; 3], tolerance: u8) -> usize {
    let shot = b.shot.as_ref().expect("a screenshot");
    let r = match id {
        Some(id) => b.plots.iter().find(|(name, _)| name == id).unwrap_or_else(|| panic!("no plot {id}")).1,
        None => [0, 0, shot.width(), shot.height()],
    };
    let mut n = 0;
    for y in r[1]..(r[1] + r[3]).min(shot.height()) {
        for x in r[0]..(r[0] + r[2]).min(shot.width()) {
            let px = shot.get_pixel(x, y).0;
            n += usize::from(px.iter().zip(colour).all(|(&a, b)| a.abs_diff(b) <= tolerance));
        }
    }
    n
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

/// The spec band's fill over white in the width plot: `BAND` (0, 170, 110) at 20 % opacity.
const BAND_FILL: [u8; 3] = [204, 238, 226];
/// An out-of-spec segment's span over white: `DEFECT` (220, 0, 120) at 22 % opacity.
const DEFECT_SPAN: [u8; 3] = [247, 199, 225];
/// The defect marks on the placement (and the kinds' labels): `DEFECT`, solid.
const DEFECT_MARK: [u8; 3] = [220, 0, 120];
/// Per channel, for the browser's rounding of a blend.
const TOLERANCE: u8 = 3;
/// Pixels of a colour that say it is drawn: the band covers tens of thousands, a segment's
/// span thousands, the mark on the placement (a 9 px circle and a cross, 3 px strokes, and its
/// label) about a few hundred.
const DRAWN_PX: [usize; 3] = [5000, 500, 60];

/// Every `<td>` of the row of `table_id` whose first cell is `first`, from the browser's DOM.
fn table_row(dom: &str, table_id: &str, first: &str) -> Option<Vec<String>> {
    let table = dom.split(&format!("<table id=\"{table_id}\">")).nth(1)?.split("</table>").next()?;
    table
        .split("<tr>")
        .skip(1)
        .map(|row| {
            row.split("<td")
                .skip(1)
                .filter_map(|c| Some(c.split_once('>')?.1.split("</td>").next()?.to_string()))
                .collect::<Vec<_>>()
        })
        .find(|cells| cells.first().is_some_and(|c| c == first))
}

/// A deposition with a planted narrow stretch, measured with a band: the page opens with the
/// verdict (bead 1 OUT OF SPEC, its segment listed, the same as `check`), the width plot
/// against distance shades the band and spans the segment, the placement marks it where it
/// lies; in the browser's screenshot the band's fill, the span and the mark each have their
/// pixels. The same run measured without a spec reports as before: no verdict, no spec plot,
/// none of those colours; given the spec file (`report --spec`), it is judged the same.
#[test]
fn a_spec_gives_the_verdict_the_band_and_the_defects_where_they_lie() {
    let browser = chromium();
    let root = tempfile::tempdir().unwrap();
    let dir = root.path().join("narrow");
    crate::util::synth(&dir, &["--path", "line", "--path-fps", "25", "--defect", "narrow:22:34:0.8"]);
    let spec_toml = "[spec]\nwidth_nominal_mm = 6.5\nwidth_tolerance_mm = 0.4\nmin_length_mm = 1.0\n";
    let config = dir.join("config.toml");
    let with_spec = crate::util::config_with(&config, "config_spec.toml", spec_toml);
    let measure = |config: &Path, out: &Path| {
        crate::util::measure_with_joints(&dir.join("frames"), config, &dir.join("joints.csv"), out)
            .arg("--path")
            .arg(dir.join("path.csv"))
            .arg("-q")
            .assert()
            .success();
    };
    let (out, plain) = (dir.join("out"), dir.join("plain"));
    measure(&with_spec, &out);
    measure(&config, &plain);

    // 1. With the run's spec: the verdict at the top, five plots, the segment as check has it.
    beadscope().arg("report").arg(&out).arg("--path").arg(dir.join("path.csv")).assert().success();
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert_self_contained(&html);
    assert!(html.contains("<section id=\"verdict\">") && html.contains("Spec from the run's config"), "no verdict");
    let verdict_at = html.find("id=\"verdict\"").unwrap();
    assert!(verdict_at < html.find("<figure").unwrap(), "the verdict comes before the plots");
    assert_eq!(html.matches("<figure class=\"plot\"").count(), 5);
    let check = beadscope().arg("check").arg(&out).arg("--json").assert().code(1);
    let json: serde_json::Value = serde_json::from_slice(&check.get_output().stdout).unwrap();
    let rows = json["defect_rows"].as_array().unwrap();
    assert_eq!(rows.len(), 1, "{json}");
    assert_eq!(rows[0]["kind"], "too_narrow");
    let svg = std::fs::read_to_string(out.join("report/width_spec.svg")).unwrap();
    for text in ["distance along the bead (mm)", "spec band 6.10–6.90 mm", "nominal 6.50 mm", "too_narrow"] {
        assert!(svg.contains(text), "the spec plot lacks {text:?}");
    }
    let xy = std::fs::read_to_string(out.join("report/placement_xy.svg")).unwrap();
    assert!(xy.contains("too_narrow (bead 1)") && xy.contains("out of spec (worst point)"), "no mark on the part");
    if let Some(browser) = &browser {
        let judged = browse(browser, &out.join("report.html"));
        assert!(judged.problems.is_empty(), "{:?}", judged.problems);
        let row = table_row(&judged.dom, "verdict-beads", "1").expect("bead 1 in the verdict table");
        assert_eq!(row.get(1).map(String::as_str), Some("OUT OF SPEC"), "{row:?}");
        let first_plot_y = judged.plots.iter().map(|(_, r)| r[1]).min().unwrap();
        assert!(judged.verdict_y.is_some_and(|y| y < f64::from(first_plot_y)), "the verdict is above the plots");
        let band = colour_pixels(&judged, Some("width_spec"), BAND_FILL, TOLERANCE);
        let span = colour_pixels(&judged, Some("width_spec"), DEFECT_SPAN, TOLERANCE);
        let mark = colour_pixels(&judged, Some("placement_xy"), DEFECT_MARK, TOLERANCE);
        eprintln!("spec report: band fill {band} px, segment span {span} px, placement mark {mark} px");
        let drawn = [("band fill", band), ("segment span", span), ("placement mark", mark)];
        for ((what, n), min) in drawn.into_iter().zip(DRAWN_PX) {
            assert!(n >= min, "{what}: {n} px of its colour, at least {min} expected");
        }
    }

    // 2. Without a spec: as before.
    beadscope().arg("report").arg(&plain).arg("--path").arg(dir.join("path.csv")).assert().success();
    let plain_html = std::fs::read_to_string(plain.join("report.html")).unwrap();
    assert!(!plain_html.contains("id=\"verdict\"") && !plain_html.contains("width_spec"), "a verdict without a spec");
    assert_eq!(plain_html.matches("<figure class=\"plot\"").count(), 4);
    assert!(!std::fs::read_to_string(plain.join("report/placement_xy.svg")).unwrap().contains("too_narrow"));
    if let Some(browser) = &browser {
        let unjudged = browse(browser, &plain.join("report.html"));
        assert!(unjudged.problems.is_empty(), "{:?}", unjudged.problems);
        assert!(unjudged.verdict_y.is_none() && !unjudged.dom.contains("verdict-beads"), "a verdict without a spec");
        let colours = [("band fill", BAND_FILL), ("segment span", DEFECT_SPAN), ("defect mark", DEFECT_MARK)];
        let found: Vec<(&str, usize)> =
            colours.iter().map(|&(what, c)| (what, colour_pixels(&unjudged, None, c, TOLERANCE))).collect();
        eprintln!("report without a spec, whole page: {found:?}");
        assert!(found.iter().all(|&(_, n)| n == 0), "spec colours without a spec: {found:?}");
    }

    // 3. The plain run judged by the spec file: the same verdict and segment.
    let spec_file = root.path().join("spec.toml");
    std::fs::write(&spec_file, spec_toml).unwrap();
    beadscope().arg("report").arg(&plain).arg("--spec").arg(&spec_file).assert().success();
    let by_file = std::fs::read_to_string(plain.join("report.html")).unwrap();
    assert!(by_file.contains(&format!("Spec from {}", spec_file.display())), "the spec file is named");
    for page in [&html, &by_file] {
        assert!(page.contains("<tr><td>1</td><td class=\"out\">OUT OF SPEC</td>"), "bead 1 OUT OF SPEC");
        assert!(page.contains("<td class=\"text\">too_narrow</td>"), "the segment is listed");
    }
    // A spec file that is no spec is an error that names it.
    let bad = root.path().join("bad.toml");
    std::fs::write(&bad, "[spec]\nwidth_nominal_mm = 6.5\n").unwrap();
    beadscope()
        .arg("report")
        .arg(&plain)
        .arg("--spec")
        .arg(&bad)
        .assert()
        .failure()
        .stderr(predicates::str::contains("spec.width_nominal_mm"));
}
