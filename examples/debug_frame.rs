use beadscope::config::Config;
use beadscope::vision::*;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cfg = Config::load(std::path::Path::new(&args[1])).unwrap();
    let img = image::open(&args[2]).unwrap();
    let p = Pipeline::new(&cfg, img.width(), img.height()).unwrap();
    let g = gray::to_gray(&img, &p.roi, &cfg.gray).unwrap();
    let s = gaussian::gaussian_blur(&g.plane, &cfg.gaussian);
    let t = threshold::adaptive_threshold(&s, p.c0_roi, p.travel_direction_rad, cfg.measure.polarity, &cfg.threshold);
    println!("sat {} band_mean {} T {}", g.saturated_fraction, t.band_mean, t.threshold);
    let e = canny::canny(&t.mask, &cfg.canny);
    println!("edge px {}", e.data.iter().filter(|&&v| v > 0).count());
    let lines = hough::hough_lines(&e, &p.hough_window);
    println!("window {:?}", p.hough_window);
    for l in &lines {
        println!("  line rho {:.1} theta {:.2}deg votes {}", l.rho_px, l.theta_rad.to_degrees(), l.votes);
    }
    let f = line_filter::filter_lines(&lines, p.theta_c_rad, &cfg.lines);
    println!("accepted {:?}", f.accepted);
    let a = p.measure(&img);
    println!("{:?}", a.outcome);
    if let Some(w) = &a.w2 {
        println!("evidence {:?}", w.evidence);
    }
    let prof = previous_bead::cross_profile(&s, p.c0_roi, p.theta_c_rad, cfg.measure.polarity, 15.0);
    let v: Vec<String> = (-240..240).step_by(4).filter_map(|t| prof.at(t).map(|x| format!("{t}:{x:.0}"))).collect();
    println!("{}", v.join(" "));
    image::GrayImage::from_raw(t.mask.width as u32, t.mask.height as u32, t.mask.data.clone())
        .unwrap()
        .save("/tmp/mask.png")
        .unwrap();
    image::GrayImage::from_raw(e.width as u32, e.height as u32, e.data.clone())
        .unwrap()
        .save("/tmp/edges.png")
        .unwrap();
}
#[allow(dead_code)]
fn unused() {}
