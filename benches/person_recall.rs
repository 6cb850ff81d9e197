//! Person recall of the embedded person detectors on real video, and their cost.
//!
//! `cargo bench --bench person_recall [-- VIDEO [FRAMES [wide]]]` (default: `vtest.avi`
//! from Debian's `opencv-doc`, 200 frames). `wide` first crops each frame to 16:9 and
//! scales it to 960 px wide, as handheld footage is; `wide-blur` adds a 9 px camera-shake
//! blur whose direction turns from frame to frame.
//!
//! There is no ground truth for real footage, so the reference is the people that at
//! least two of three independent models agree on (box IoU >= 0.3): NanoDet, MoveNet
//! MultiPose at 512 and the blobs of RVM's matte. Each backend's recall is the share of
//! those it finds; the frame recall is the share of frames with a reference person in
//! which the backend finds at least one (the measure a mask that is empty without an
//! instance depends on). `OVERLAY_DIR` writes every 20th frame with the boxes drawn
//! (NanoDet yellow, NanoDet with the aspect kept red, MoveNet 384 green, RVM blobs blue,
//! references white) to check by eye.

use std::path::PathBuf;
use std::time::Instant;

use image::{Rgb, RgbImage};
use sfgslam::infer::movenet::MoveNet;
use sfgslam::infer::nanodet::{box_iou as iou, Detection, NanoDet};
use sfgslam::infer::rvm::{Matte, Rvm};
use sfgslam::vision::VideoReader;

#[path = "../tests/support/footage.rs"]
mod footage;
use footage::{shake, widescreen, HANDHELD_BLUR_PX, VTEST};

/// Box overlap at which two models found the same person.
const SAME_PERSON_IOU: f32 = 0.3;
/// RVM blobs smaller than this share of the frame are specks, not people.
const MIN_BLOB_SHARE: f32 = 0.0005;

/// Bounding boxes of the person blobs of a matte.
fn blobs(m: &Matte) -> Vec<[f32; 4]> {
    let min_px = (MIN_BLOB_SHARE * (m.width * m.height) as f32) as usize;
    m.blobs(min_px)
        .0
        .iter()
        .map(|b| b.bbox.map(|v| v as f32))
        .collect()
}

/// People at least two of the judges agree on.
fn references(judges: &[&[[f32; 4]]]) -> Vec<[f32; 4]> {
    let mut refs: Vec<[f32; 4]> = Vec::new();
    for (a, ja) in judges.iter().enumerate() {
        for jb in &judges[a + 1..] {
            for ba in ja.iter() {
                if jb.iter().any(|bb| iou(ba, bb) >= SAME_PERSON_IOU)
                    && !refs.iter().any(|r| iou(r, ba) >= SAME_PERSON_IOU)
                {
                    refs.push(*ba);
                }
            }
        }
    }
    refs
}

fn draw_box(img: &mut RgbImage, b: &[f32; 4], c: Rgb<u8>, inset: u32) {
    let (w, h) = img.dimensions();
    let x0 = (b[0].max(0.0) as u32 + inset).min(w - 1);
    let y0 = (b[1].max(0.0) as u32 + inset).min(h - 1);
    let x1 = ((b[2].max(0.0) as u32).saturating_sub(inset + 1)).clamp(x0, w - 1);
    let y1 = ((b[3].max(0.0) as u32).saturating_sub(inset + 1)).clamp(y0, h - 1);
    for x in x0..=x1 {
        img.put_pixel(x, y0, c);
        img.put_pixel(x, y1, c);
    }
    for y in y0..=y1 {
        img.put_pixel(x0, y, c);
        img.put_pixel(x1, y, c);
    }
}

struct Backend {
    name: &'static str,
    found: usize,
    frames_any: usize,
    /// Boxes that match no reference: false alarms, or people only this model sees.
    unmatched: usize,
    ms: Vec<f64>,
}

impl Backend {
    fn new(name: &'static str) -> Self {
        Self {
            name,
            found: 0,
            frames_any: 0,
            unmatched: 0,
            ms: Vec::new(),
        }
    }

    fn score(&mut self, boxes: &[[f32; 4]], refs: &[[f32; 4]]) {
        let hit = refs
            .iter()
            .filter(|r| boxes.iter().any(|b| iou(r, b) >= SAME_PERSON_IOU))
            .count();
        self.found += hit;
        self.unmatched += boxes
            .iter()
            .filter(|b| !refs.iter().any(|r| iou(r, b) >= SAME_PERSON_IOU))
            .count();
        if !refs.is_empty() && hit > 0 {
            self.frames_any += 1;
        }
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
}

fn timed<T>(ms: &mut Vec<f64>, f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = f();
    ms.push(t.elapsed().as_secs_f64() * 1e3);
    out
}

fn persons(dets: Vec<Detection>) -> Vec<[f32; 4]> {
    dets.into_iter()
        .filter(|d| d.class == "person")
        .map(|d| d.bbox)
        .collect()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let video = args.first().map_or(VTEST, String::as_str);
    let frames: usize = args.get(1).map_or(Ok(200), |s| s.parse())?;
    let mode = args.get(2).map_or("", String::as_str);
    let wide = mode.starts_with("wide");
    let blur = mode.ends_with("blur");
    let overlay = std::env::var_os("OVERLAY_DIR").map(PathBuf::from);
    if let Some(dir) = &overlay {
        std::fs::create_dir_all(dir)?;
    }

    let mut nanodet = NanoDet::shipped(2)?;
    nanodet.keep_aspect = false;
    let mut nanodet_low = NanoDet::shipped(2)?;
    nanodet_low.keep_aspect = false;
    nanodet_low.score_threshold = 0.2;
    let mut nanodet_pad = NanoDet::shipped(2)?;
    nanodet_pad.keep_aspect = true;
    let mut movenet = [
        MoveNet::shipped(2)?,
        MoveNet::shipped(2)?,
        MoveNet::shipped(2)?,
    ];
    for (m, s) in movenet.iter_mut().zip([256, 384, 512]) {
        m.input_size = s;
    }
    let mut rvm = Rvm::shipped(2)?;
    let mut backends = [
        Backend::new("NanoDet squashed >= 0.35 (before)"),
        Backend::new("NanoDet squashed >= 0.2"),
        Backend::new("MoveNet 256"),
        Backend::new("MoveNet 384"),
        Backend::new("MoveNet 512 (judge)"),
        Backend::new("RVM blobs (judge)"),
        Backend::new("NanoDet squashed + MoveNet 384"),
        Backend::new("NanoDet aspect kept + RVM blobs"),
        Backend::new("NanoDet, aspect kept (default)"),
        Backend::new("NanoDet aspect kept + MoveNet 384"),
    ];
    let (mut total_refs, mut frames_with_refs, mut frames_seen) = (0, 0, 0);
    let mut reader = VideoReader::open(video).map_err(|e| format!("{video}: {e}"))?;
    for i in 0..frames {
        let Some(frame) = reader.next_frame()? else {
            break;
        };
        let frame = if wide { widescreen(&frame) } else { frame };
        let frame = if blur {
            shake(&frame, i, HANDHELD_BLUR_PX)
        } else {
            frame
        };
        frames_seen += 1;
        let nd = persons(timed(&mut backends[0].ms, || nanodet.detect(&frame))?);
        let nl = persons(timed(&mut backends[1].ms, || nanodet_low.detect(&frame))?);
        let mut mv: Vec<Vec<[f32; 4]>> = Vec::new();
        for (k, m) in movenet.iter_mut().enumerate() {
            mv.push(persons(timed(&mut backends[2 + k].ms, || {
                m.detect(&frame)
            })?));
        }
        let matte = timed(&mut backends[5].ms, || rvm.matte(&frame))?;
        let rb = blobs(&matte);
        let refs = references(&[&nd, &mv[2], &rb]);
        total_refs += refs.len();
        frames_with_refs += usize::from(!refs.is_empty());
        let both_mv: Vec<[f32; 4]> = nd.iter().chain(&mv[1]).copied().collect();
        let np = persons(timed(&mut backends[8].ms, || nanodet_pad.detect(&frame))?);
        let pad_mv: Vec<[f32; 4]> = np.iter().chain(&mv[1]).copied().collect();
        let pad_rvm: Vec<[f32; 4]> = np.iter().chain(&rb).copied().collect();
        let found: [&[[f32; 4]]; 10] = [
            &nd, &nl, &mv[0], &mv[1], &mv[2], &rb, &both_mv, &pad_rvm, &np, &pad_mv,
        ];
        for (b, boxes) in backends.iter_mut().zip(found) {
            b.score(boxes, &refs);
        }
        // The combinations cost what their parts cost.
        let (nd_ms, mv_ms, rvm_ms) = (backends[0].ms[i], backends[3].ms[i], backends[5].ms[i]);
        backends[6].ms.push(nd_ms + mv_ms);
        backends[7].ms.push(backends[8].ms[i] + rvm_ms);
        backends[9].ms.push(backends[8].ms[i] + mv_ms);
        if let Some(dir) = &overlay {
            if i % 20 == 0 {
                let mut img = frame.clone();
                for b in &refs {
                    draw_box(&mut img, b, Rgb([255, 255, 255]), 0);
                }
                for b in &nd {
                    draw_box(&mut img, b, Rgb([255, 255, 0]), 1);
                }
                for b in &np {
                    draw_box(&mut img, b, Rgb([255, 0, 0]), 4);
                }
                for b in &mv[1] {
                    draw_box(&mut img, b, Rgb([0, 255, 0]), 2);
                }
                for b in &rb {
                    draw_box(&mut img, b, Rgb([0, 96, 255]), 3);
                }
                img.save(dir.join(format!("{i:04}.png")))?;
            }
        }
    }
    println!(
        "{video}{}: {frames_with_refs} frames with reference people, {total_refs} references",
        if wide { " (16:9, 960x540)" } else { "" }
    );
    println!("| backend | person recall | frames with a person found | unmatched boxes per frame | median ms |");
    println!("|---|---:|---:|---:|---:|");
    for b in &mut backends {
        println!(
            "| {} | {:.3} | {:.3} | {:.2} | {:.1} |",
            b.name,
            b.found as f64 / total_refs.max(1) as f64,
            b.frames_any as f64 / frames_with_refs.max(1) as f64,
            b.unmatched as f64 / frames_seen.max(1) as f64,
            median(&mut b.ms)
        );
    }
    Ok(())
}
