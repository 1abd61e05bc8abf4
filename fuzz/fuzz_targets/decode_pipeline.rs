//! Decode-plus-pipeline on arbitrary bytes: the bytes are a frame file (a scratch `.png`, its
//! format told by its content, as the folder source reads frames: the header's size first,
//! then the decode within the budget), measured by `vision::Pipeline` set up with the default
//! config for the frame's size (the ROI the whole frame, C0 its centre). No panic; a
//! measurement is finite, not negative, inside the ROI; a reason is one `width.csv` documents.
#![no_main]

use beadscope::config::Config;
use beadscope::io::source::{FrameData, FrameRef};
use beadscope::vision::pipeline::PipelineParams;
use beadscope::vision::{Pipeline, Reason};
use libfuzzer_sys::fuzz_target;

fn params() -> PipelineParams {
    Config::default().pipeline_params()
}

fuzz_target!(|data: &[u8]| {
    let path = beadscope_fuzz::scratch("frame.png", data);
    let frame = FrameRef::new(0, "frame.png".into(), 0.0, FrameData::File(path));
    let Ok((w, h)) = frame.dimensions() else { return };
    if !beadscope_fuzz::small_enough(&frame) {
        return;
    }
    let Ok(decoded) = frame.decode_within_budget() else { return };
    let mut p = params();
    if w < 8 || h < 8 {
        return; // no ROI fits: the recording refuses the size before measuring
    }
    p.roi = beadscope::vision::roi::RoiParams { x: 0, y: 0, width: w, height: h };
    p.measure.c0_px = [f64::from(w) / 2.0, f64::from(h) / 2.0];
    let pipeline = Pipeline::new(&p, w, h).expect("a whole-frame ROI with C0 at its centre");
    let analysis = pipeline.measure(&decoded.image);
    beadscope_fuzz::check_analysis(&pipeline, &analysis);
    // The pipeline's reasons are its own: the measurement filter's come later.
    if let Err(reason) = &analysis.outcome {
        assert!(!matches!(reason, Reason::Outlier | Reason::WarmUp | Reason::NewNormal), "{reason:?}");
    }
});
