//! Motion-removal timings at 640x480 on this machine (not a test: timings never gate).
//!
//! `cargo bench --bench motion` prints the median per stage over real footage
//! (`vtest.avi`, resized to 640x480) with a synthetic slanted-plane depth map:
//! - flow path: DIS + PnP camera motion + rigid flow + 2-means + fusion;
//! - semantic path: NanoDet + person segmentation per person box.

use std::time::Instant;

use image::imageops::FilterType;
use nalgebra::Isometry3;
use sfgslam::dataset::DepthImage;
use sfgslam::infer::EmbeddedSegmenter;
use sfgslam::motion::flow::{DisFlow, DisPreset, FlowEstimator};
use sfgslam::motion::fusion::{dilate, flow_mask, fuse, MaskConfig};
use sfgslam::motion::pose::estimate_motion;
use sfgslam::motion::rigid::visible_rigid_residual;
use sfgslam::motion::tracks::{FrameEvidence, TrackConfig, Tracker};
use sfgslam::motion::Intrinsics;
use sfgslam::vision::VideoReader;

const VIDEO: &str = "/usr/share/doc/opencv-doc/examples/data/vtest.avi";
const W: u32 = 640;
const H: u32 = 480;
const FRAMES: usize = 40;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut reader = VideoReader::open(VIDEO)?;
    let mut rgb = Vec::new();
    while rgb.len() < FRAMES {
        let Some(img) = reader.next_frame()? else {
            break;
        };
        rgb.push(image::imageops::resize(&img, W, H, FilterType::Triangle));
    }
    let gray: Vec<_> = rgb
        .iter()
        .map(|c| image::DynamicImage::ImageRgb8(c.clone()).to_luma8())
        .collect();
    let k = Intrinsics {
        fx: 525.0,
        fy: 525.0,
        cx: 319.5,
        cy: 239.5,
    };
    let depth = DepthImage::from_raw(
        W,
        H,
        (0..W * H).map(|i| 2.0 + 0.002 * (i / W) as f32).collect(),
    )
    .unwrap();
    let config = MaskConfig::default();
    for preset in [DisPreset::Ultrafast, DisPreset::Fast, DisPreset::Medium] {
        let mut dis = DisFlow::new(preset)?;
        let mut tracker = Tracker::new(TrackConfig::default());
        let (mut t_flow, mut t_rest) = (Vec::new(), Vec::new());
        for i in 1..gray.len() {
            let t0 = Instant::now();
            let flow = dis.flow(&gray[i], &gray[i - 1])?;
            let t1 = Instant::now();
            let est = estimate_motion(&flow, &depth, &k, Isometry3::identity(), 1.0)?;
            let res =
                visible_rigid_residual(&flow, &depth, Some(&depth), &k, &est.t_other_from_this)
                    .residual;
            let fm = flow_mask(&res, &config, None);
            let (mut mask, mut dec) = fuse(None, Some(&fm), &config, (W * H) as usize);
            let evidence = FrameEvidence {
                gray: &gray[i],
                flow: Some((&flow, 1.0)),
                flow_mask: Some(&fm),
                depth: Some(&depth),
                dt: 1.0 / 30.0,
            };
            tracker.apply(None, &mut dec, &mut mask, &evidence, &config);
            let _ = dilate(&mask, W, H, config.dilation_px);
            t_flow.push((t1 - t0).as_secs_f64() * 1e3);
            t_rest.push(t1.elapsed().as_secs_f64() * 1e3);
        }
        let (f, r) = (median(t_flow), median(t_rest));
        println!("flow path, DIS {preset:?}: DIS {f:.1} ms + pose/rigid/occlusion/2-means/fusion/tracks {r:.1} ms = {:.1} ms", f + r);
    }
    for threads in [1, 2] {
        let mut det = sfgslam::infer::nanodet::NanoDet::shipped(threads)?;
        let t: Vec<f64> = rgb
            .iter()
            .map(|img| {
                let t0 = Instant::now();
                let _ = det.detect(img);
                t0.elapsed().as_secs_f64() * 1e3
            })
            .collect();
        println!("  NanoDet alone ({threads} thread(s)): {:.1} ms", median(t));
        let mut seg = EmbeddedSegmenter::shipped(threads, &config.movable_classes)?;
        let mut t = Vec::new();
        let mut n = Vec::new();
        for img in &rgb {
            let t0 = Instant::now();
            let (_, dets) = seg.instances(img, None)?;
            t.push(t0.elapsed().as_secs_f64() * 1e3);
            n.push(dets.iter().filter(|d| d.class == "person").count() as f64);
        }
        println!(
            "semantic path, NanoDet ({threads} thread(s)) + person segmentation per box: {:.1} ms (median {} persons)",
            median(t),
            median(n)
        );
    }
    Ok(())
}
