//! Annotated frames, as Figures 5.3 and 5.4: the ROI (blue), accepted lines (green), lines
//! rejected by angle (red), the two measured edges (yellow), C0 (cyan), P1 and P2 (magenta)
//! and C (white).

use std::path::{Path, PathBuf};

use image::{DynamicImage, Rgb, RgbImage};
use imageproc::drawing::{draw_cross_mut, draw_filled_circle_mut, draw_hollow_rect_mut, draw_line_segment_mut};
use imageproc::rect::Rect;

use crate::base::grid::PointPx;
use crate::io::SinkError;
use crate::vision::lines::EdgeLine;
use crate::vision::roi::RoiRect;
use crate::vision::{FrameAnalysis, Pipeline};

const GREEN: Rgb<u8> = Rgb([0, 220, 0]);
const RED: Rgb<u8> = Rgb([230, 30, 30]);
const BLUE: Rgb<u8> = Rgb([60, 120, 255]);
const YELLOW: Rgb<u8> = Rgb([255, 230, 0]);
const CYAN: Rgb<u8> = Rgb([0, 230, 230]);
const MAGENTA: Rgb<u8> = Rgb([255, 0, 255]);
const WHITE: Rgb<u8> = Rgb([255, 255, 255]);

/// Draws `analysis` over `frame`.
pub fn draw_overlay(frame: &DynamicImage, pipeline: &Pipeline, analysis: &FrameAnalysis) -> RgbImage {
    let mut img = to_display_rgb(frame);
    let roi = pipeline.roi;
    draw_hollow_rect_mut(&mut img, Rect::at(roi.x as i32, roi.y as i32).of_size(roi.width, roi.height), BLUE);
    for line in &analysis.lines.rejected {
        draw_roi_line(&mut img, &roi, line, RED);
    }
    for line in &analysis.lines.accepted {
        draw_roi_line(&mut img, &roi, line, GREEN);
    }
    if let Some(pair) = &analysis.edges {
        draw_roi_line(&mut img, &roi, &pair.line1, YELLOW);
        draw_roi_line(&mut img, &roi, &pair.line2, YELLOW);
    }
    let c0 = roi.to_frame(pipeline.c0_roi);
    draw_cross_mut(&mut img, CYAN, c0.x.round() as i32, c0.y.round() as i32);
    if let Ok(m) = &analysis.outcome {
        draw_line_segment_mut(&mut img, (m.p1.x as f32, m.p1.y as f32), (m.p2.x as f32, m.p2.y as f32), CYAN);
        for p in [m.p1, m.p2] {
            draw_filled_circle_mut(&mut img, (p.x.round() as i32, p.y.round() as i32), 3, MAGENTA);
        }
        draw_filled_circle_mut(&mut img, (m.center.x.round() as i32, m.center.y.round() as i32), 3, WHITE);
    }
    img
}

/// The frame as 8-bit RGB for display: 16-bit data stretched between its minimum and maximum.
fn to_display_rgb(frame: &DynamicImage) -> RgbImage {
    match frame {
        DynamicImage::ImageLuma16(img) => {
            let raw = img.as_raw();
            let lo = raw.iter().copied().min().unwrap_or(0) as f32;
            let hi = raw.iter().copied().max().unwrap_or(1) as f32;
            let scale = 255.0 / (hi - lo).max(1.0);
            RgbImage::from_fn(img.width(), img.height(), |x, y| {
                let v = ((img.get_pixel(x, y)[0] as f32 - lo) * scale) as u8;
                Rgb([v, v, v])
            })
        }
        other => other.to_rgb8(),
    }
}

/// Draws the part of a ROI-pixel line inside the ROI.
fn draw_roi_line(img: &mut RgbImage, roi: &RoiRect, line: &EdgeLine, color: Rgb<u8>) {
    let (w, h) = (roi.width as f64 - 1.0, roi.height as f64 - 1.0);
    let centre = line.foot(PointPx::new(w / 2.0, h / 2.0));
    let d = line.direction();
    // Liang–Barsky clip of centre + t·d to the ROI.
    let (mut t0, mut t1) = (-1e6f64, 1e6f64);
    for (p, q) in [(-d.x, centre.x), (d.x, w - centre.x), (-d.y, centre.y), (d.y, h - centre.y)] {
        if p.abs() < 1e-12 {
            if q < 0.0 {
                return;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return;
    }
    let a = roi.to_frame(PointPx::new(centre.x + t0 * d.x, centre.y + t0 * d.y));
    let b = roi.to_frame(PointPx::new(centre.x + t1 * d.x, centre.y + t1 * d.y));
    draw_line_segment_mut(img, (a.x as f32, a.y as f32), (b.x as f32, b.y as f32), color);
}

/// Writes overlays of every `every`-th frame into a folder.
#[derive(Debug, Clone)]
pub struct OverlayWriter {
    dir: PathBuf,
    every: usize,
}

impl OverlayWriter {
    /// Creates `dir` if needed.
    ///
    /// # Errors
    /// [`SinkError::Io`] if the folder cannot be created.
    pub fn new(dir: &Path, every: usize) -> Result<OverlayWriter, SinkError> {
        std::fs::create_dir_all(dir).map_err(|source| SinkError::Io { path: dir.to_path_buf(), source })?;
        Ok(OverlayWriter { dir: dir.to_path_buf(), every: every.max(1) })
    }

    /// Whether frame `index` gets an overlay.
    pub fn wants(&self, index: usize) -> bool {
        index.is_multiple_of(self.every)
    }

    /// Writes the overlay of frame `index` as `overlay_NNNNNN.png`.
    ///
    /// # Errors
    /// [`SinkError::Image`] if the PNG cannot be written.
    pub fn write(
        &self,
        index: usize,
        frame: &DynamicImage,
        pipeline: &Pipeline,
        analysis: &FrameAnalysis,
    ) -> Result<(), SinkError> {
        // Written under a temporary name and renamed, like the CSVs: a killed run leaves no
        // truncated PNG under an overlay's name.
        let path = self.dir.join(format!("overlay_{index:06}.png"));
        let tmp = self.dir.join(format!("overlay_{index:06}.png.partial"));
        draw_overlay(frame, pipeline, analysis)
            .save_with_format(&tmp, image::ImageFormat::Png)
            .map_err(|source| SinkError::Image { path: tmp.clone(), source })?;
        std::fs::rename(&tmp, &path).map_err(|source| SinkError::Io { path, source })
    }
}
