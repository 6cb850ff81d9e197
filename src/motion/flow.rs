//! Dense optical flow, the "full" flow of eq. 3: camera motion plus object motion.
//!
//! The default estimator is OpenCV's DIS (fast on a CPU, no weights to ship); users with
//! a RAFT / PWC-Net export plug it in through [`crate::infer::flow_onnx`].

use image::GrayImage;

use super::MotionError;
use crate::vision::DenseFlow;
pub use crate::vision::DisPreset;

/// A flow field: for pixel p of the source image, p + flow(p) is where it went.
#[derive(Debug, Clone, PartialEq)]
pub struct FlowField {
    pub width: u32,
    pub height: u32,
    /// Interleaved (dx, dy), row-major.
    pub data: Vec<f32>,
}

impl FlowField {
    pub fn zeros(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            data: vec![0.0; 2 * (width * height) as usize],
        }
    }

    #[inline]
    pub fn at(&self, x: u32, y: u32) -> (f32, f32) {
        let i = 2 * (y * self.width + x) as usize;
        (self.data[i], self.data[i + 1])
    }

    /// Labels of the previous frame pulled into this one: pixel p takes the label at
    /// p + `scale` x flow(p), the nearest pixel (`scale` = 1 / the frames the flow
    /// spans, negative when it points forward). Labels of another size come back as
    /// they are.
    pub fn pull_labels(&self, labels: &[u16], scale: f32) -> Vec<u16> {
        if labels.len() != (self.width * self.height) as usize {
            return labels.to_vec();
        }
        let (w, h) = (self.width as usize, self.height as usize);
        let (wf, hf) = (w as f32, h as f32);
        let mut out = vec![0u16; labels.len()];
        for y in 0..h {
            let row = y * w;
            for x in 0..w {
                let i = row + x;
                let px = x as f32 + self.data[2 * i] * scale + 0.5;
                let py = y as f32 + self.data[2 * i + 1] * scale + 0.5;
                // Also false for NaN. Truncation after +0.5 is the nearest pixel here,
                // where both are non-negative (far cheaper than `round` per pixel).
                if px >= 0.0 && py >= 0.0 && px < wf && py < hf {
                    out[i] = labels[py as usize * w + px as usize];
                }
            }
        }
        out
    }
}

/// Anything that estimates dense flow from one grey image to another.
pub trait FlowEstimator: Send {
    fn flow(&mut self, from: &GrayImage, to: &GrayImage) -> Result<FlowField, MotionError>;
}

/// How many times smaller than the frame DIS runs by default (see [`DisFlow::downscaled`]).
pub const DEFAULT_FLOW_DOWNSCALE: u32 = 1;

/// Dense Inverse Search flow (OpenCV's, through [`crate::vision`]).
pub struct DisFlow {
    inner: DenseFlow,
}

impl DisFlow {
    /// DIS on the full-size images.
    pub fn new(preset: DisPreset) -> Result<Self, MotionError> {
        Self::downscaled(preset, 1, 1)
    }

    /// DIS on images `downscale` times smaller, the flow resized back (bilinear) with
    /// its displacements in full-size pixels: DIS's cost falls with the area.
    /// `shrunk`: how many times smaller than the frame the images it gets already are
    /// (the mask's working resolution); DIS then stops log2(shrunk) pyramid levels
    /// finer than the preset, so it estimates the flow on as fine a grid of the scene
    /// as the preset does at full size (the presets start at a quarter of the image:
    /// `fast` on a 320x240 image would otherwise work at 80x60 and blur a walker's
    /// flow into the background).
    pub fn downscaled(preset: DisPreset, downscale: u32, shrunk: u32) -> Result<Self, MotionError> {
        let finer = shrunk.max(1).ilog2();
        Ok(Self {
            inner: DenseFlow::new(preset, downscale, finer)?,
        })
    }
}

impl FlowEstimator for DisFlow {
    fn flow(&mut self, from: &GrayImage, to: &GrayImage) -> Result<FlowField, MotionError> {
        if from.dimensions() != to.dimensions() {
            return Err(MotionError::Size(format!(
                "flow between {:?} and {:?}",
                from.dimensions(),
                to.dimensions()
            )));
        }
        let (width, height) = from.dimensions();
        Ok(FlowField {
            width,
            height,
            data: self.inner.compute(from, to)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn textured(w: u32, h: u32, shift: f32) -> GrayImage {
        GrayImage::from_fn(w, h, |x, y| {
            let xf = x as f32 - shift;
            let v = 128.0
                + 60.0 * (xf * 0.31).sin() * (y as f32 * 0.23).cos()
                + 40.0 * (xf * 0.07 + y as f32 * 0.11).sin();
            image::Luma([v.clamp(0.0, 255.0) as u8])
        })
    }

    #[test]
    fn dis_recovers_a_known_shift() {
        // `to` is `from` shifted right by 3 px: flow(p) should be (+3, 0).
        let from = textured(160, 120, 0.0);
        let to = textured(160, 120, 3.0);
        let f = DisFlow::new(DisPreset::Medium)
            .unwrap()
            .flow(&from, &to)
            .unwrap();
        let mut dx = Vec::new();
        for y in 20..100 {
            for x in 20..140 {
                dx.push(f.at(x, y).0);
            }
        }
        dx.sort_by(f32::total_cmp);
        let median = dx[dx.len() / 2];
        assert!((median - 3.0).abs() < 0.2, "median dx {median}");
    }
}
