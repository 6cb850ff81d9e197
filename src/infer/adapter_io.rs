//! What the ONNX adapters for users' exports share.
//!
//! Exports of the same network differ in tensor names (torch.onnx numbers unnamed
//! outputs), in fixed or dynamic input sizes and in value ranges. So an adapter reads
//! the model's declared [`Signature`], finds each tensor by name first and by element
//! type and rank second, and when nothing fits says what it expected next to what the
//! model declares. Images go in and out as planar float tensors ([`planar_rgb`],
//! [`resize_plane`]).

use std::fmt;
use std::path::{Path, PathBuf};

use image::{GrayImage, RgbImage};
use ort::session::{Session, SessionOutputs};
use ort::value::{Outlet, PrimitiveTensorElementType, TensorElementType, ValueType};

use super::InferError;
use crate::motion::instances::InstanceMap;

/// A tensor as a model declares it; `shape` holds -1 for dynamic dimensions.
#[derive(Debug, Clone, PartialEq)]
pub struct TensorInfo {
    pub name: String,
    /// `None` for non-tensor values (sequences, maps), which no adapter takes.
    pub ty: Option<TensorElementType>,
    pub shape: Vec<i64>,
}

impl TensorInfo {
    fn from_outlet(outlet: &Outlet) -> Self {
        let (ty, shape) = match outlet.dtype() {
            ValueType::Tensor { ty, shape, .. } => (Some(*ty), shape.to_vec()),
            _ => (None, Vec::new()),
        };
        Self {
            name: outlet.name().to_string(),
            ty,
            shape,
        }
    }

    /// A tensor of element type `ty` and rank `rank`.
    pub fn is(&self, ty: TensorElementType, rank: usize) -> bool {
        self.ty == Some(ty) && self.shape.len() == rank
    }

    /// Dimension `axis` when the model fixes it.
    pub fn fixed(&self, axis: usize) -> Option<usize> {
        self.shape
            .get(axis)
            .and_then(|&d| usize::try_from(d).ok())
            .filter(|&d| d > 0)
    }

    /// Whether dimension `axis` is `value` or dynamic.
    pub fn allows(&self, axis: usize, value: usize) -> bool {
        self.fixed(axis).is_none_or(|d| d == value)
    }
}

impl fmt::Display for TensorInfo {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Some(ty) = self.ty else {
            return write!(f, "{} (not a tensor)", self.name);
        };
        let dims: Vec<String> = self
            .shape
            .iter()
            .map(|&d| {
                if d > 0 {
                    d.to_string()
                } else {
                    "?".to_string()
                }
            })
            .collect();
        write!(f, "{}: {ty}[{}]", self.name, dims.join(", "))
    }
}

/// A model's inputs and outputs, with the path its errors name.
#[derive(Debug, Clone)]
pub struct Signature {
    pub path: PathBuf,
    pub inputs: Vec<TensorInfo>,
    pub outputs: Vec<TensorInfo>,
}

impl Signature {
    pub fn of(session: &Session, path: &Path) -> Self {
        Self {
            path: path.to_path_buf(),
            inputs: session
                .inputs()
                .iter()
                .map(TensorInfo::from_outlet)
                .collect(),
            outputs: session
                .outputs()
                .iter()
                .map(TensorInfo::from_outlet)
                .collect(),
        }
    }

    /// An error naming the model file.
    pub fn error(&self, message: impl Into<String>) -> InferError {
        InferError::Model {
            path: self.path.clone(),
            message: message.into(),
        }
    }

    /// The model is not the export an adapter reads: what was expected, what it has.
    pub fn mismatch(&self, expected: &str) -> InferError {
        let list = |t: &[TensorInfo]| {
            t.iter()
                .map(ToString::to_string)
                .collect::<Vec<_>>()
                .join("; ")
        };
        self.error(format!(
            "expected {expected}; the model has inputs ({}) and outputs ({})",
            list(&self.inputs),
            list(&self.outputs)
        ))
    }

    /// The output called `name` if it `fits`, else the only output that fits.
    pub fn pick_output(&self, name: &str, fits: impl Fn(&TensorInfo) -> bool) -> Option<String> {
        if let Some(named) = self.outputs.iter().find(|o| o.name == name) {
            return fits(named).then(|| named.name.clone());
        }
        let mut fitting = self.outputs.iter().filter(|o| fits(o));
        match (fitting.next(), fitting.next()) {
            (Some(only), None) => Some(only.name.clone()),
            _ => None,
        }
    }

    /// Output `name` of a run as its shape and data.
    pub fn tensor<'o, T: PrimitiveTensorElementType>(
        &self,
        outputs: &'o SessionOutputs<'_>,
        name: &str,
    ) -> Result<(Vec<usize>, &'o [T]), InferError> {
        let value = outputs
            .get(name)
            .ok_or_else(|| self.error(format!("the run gave no output {name:?}")))?;
        let (shape, data) = value
            .try_extract_tensor::<T>()
            .map_err(|e| self.error(format!("output {name:?}: {e}")))?;
        let dims = shape
            .iter()
            .map(|&d| usize::try_from(d).unwrap_or(0))
            .collect();
        Ok((dims, data))
    }
}

/// How 8-bit pixels become network input: `(v / 255 * max - mean[c]) / std[c]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelNorm {
    /// The value of a white pixel before mean and std.
    pub max: f32,
    pub mean: [f32; 3],
    pub std: [f32; 3],
}

impl PixelNorm {
    /// 0..1, what torchvision detectors, ultralytics and PWC-Net take.
    pub const UNIT: PixelNorm = PixelNorm {
        max: 1.0,
        mean: [0.0; 3],
        std: [1.0; 3],
    };
    /// 0..255, what RAFT takes (it normalises inside the graph).
    pub const BYTE: PixelNorm = PixelNorm {
        max: 255.0,
        mean: [0.0; 3],
        std: [1.0; 3],
    };

    #[inline]
    fn apply(&self, channel: usize, v: u8) -> f32 {
        (f32::from(v) / 255.0 * self.max - self.mean[channel]) / self.std[channel]
    }
}

/// `[3, H, W]` planes of an RGB image.
pub fn planar_rgb(image: &RgbImage, norm: &PixelNorm) -> Vec<f32> {
    let plane = (image.width() * image.height()) as usize;
    let mut out = vec![0.0; 3 * plane];
    for (i, px) in image.pixels().enumerate() {
        for c in 0..3 {
            out[c * plane + i] = norm.apply(c, px.0[c]);
        }
    }
    out
}

/// `[3, H, W]` planes of a grey image replicated to the three channels.
pub fn planar_grey3(image: &GrayImage, norm: &PixelNorm) -> Vec<f32> {
    let plane = (image.width() * image.height()) as usize;
    let mut out = vec![0.0; 3 * plane];
    for (i, px) in image.pixels().enumerate() {
        for c in 0..3 {
            out[c * plane + i] = norm.apply(c, px.0[0]);
        }
    }
    out
}

/// A `w x h` float plane resampled bilinearly to `to_w x to_h` (pixel centres
/// aligned, as `align_corners = false`). Not `image`'s resize: it clamps float pixels
/// to 0..1.
pub fn resize_plane(
    data: &[f32],
    (w, h): (u32, u32),
    (to_w, to_h): (u32, u32),
) -> Result<Vec<f32>, InferError> {
    let (w, h) = (w as usize, h as usize);
    if data.len() != w * h || w * h == 0 {
        return Err(InferError::Run(format!(
            "a {w}x{h} plane holds {} values",
            data.len()
        )));
    }
    if (w, h) == (to_w as usize, to_h as usize) {
        return Ok(data.to_vec());
    }
    let (gx, gy) = (w as f32 / to_w as f32, h as f32 / to_h as f32);
    let mut out = Vec::with_capacity((to_w * to_h) as usize);
    for y in 0..to_h {
        let sy = (y as f32 + 0.5) * gy - 0.5;
        for x in 0..to_w {
            out.push(bilinear(data, w, h, (x as f32 + 0.5) * gx - 0.5, sy));
        }
    }
    Ok(out)
}

/// Bilinear sample of a non-empty `w x h` grid at cell coordinates (cell centres at
/// integers), clamped at the borders.
#[inline]
pub fn bilinear(grid: &[f32], w: usize, h: usize, x: f32, y: f32) -> f32 {
    let x = x.clamp(0.0, (w - 1) as f32);
    let y = y.clamp(0.0, (h - 1) as f32);
    let (xi, yi) = (x.floor() as usize, y.floor() as usize);
    let (x1, y1) = ((xi + 1).min(w - 1), (yi + 1).min(h - 1));
    let (fx, fy) = (x - xi as f32, y - yi as f32);
    let row = |yy: usize| grid[yy * w + xi] * (1.0 - fx) + grid[yy * w + x1] * fx;
    row(yi) * (1.0 - fy) + row(y1) * fy
}

/// Adds an instance of `class` over the pixels of `bbox` (x0, y0, x1, y1, clamped to
/// the map) where `pixels` holds; nothing when no pixel does, so that empty masks do
/// not become instances. Returns whether it was added.
pub fn add_instance(
    map: &mut InstanceMap,
    class: &str,
    bbox: [u32; 4],
    pixels: impl Fn(u32, u32) -> bool,
) -> bool {
    let [x0, y0, x1, y1] = bbox;
    let (x1, y1) = (x1.min(map.width), y1.min(map.height));
    let bw = x1.saturating_sub(x0);
    let on: Vec<bool> = (y0..y1)
        .flat_map(|y| (x0..x1).map(move |x| (x, y)))
        .map(|(x, y)| pixels(x, y))
        .collect();
    if !on.iter().any(|&b| b) {
        return false;
    }
    map.add(
        class,
        |x, y| on[((y - y0) * bw + (x - x0)) as usize],
        [x0, y0, x1, y1],
    );
    true
}

/// The pixels `[x0, y0, x1, y1)` a float box in image pixels covers, clamped to `w x h`.
pub fn pixel_box([x0, y0, x1, y1]: [f32; 4], w: u32, h: u32) -> [u32; 4] {
    let clamp = |v: f32, hi: u32| (v.max(0.0) as u32).min(hi);
    [
        clamp(x0.floor(), w),
        clamp(y0.floor(), h),
        clamp(x1.ceil(), w),
        clamp(y1.ceil(), h),
    ]
}

/// The `(width, height)` an image input takes: the model's own when it fixes them
/// (axes `h_axis`, `h_axis + 1`), else the image's rounded up to `multiple` (the
/// factor the network downsamples by).
pub fn input_size(
    input: &TensorInfo,
    h_axis: usize,
    (w, h): (u32, u32),
    multiple: u32,
) -> (u32, u32) {
    let round = |v: u32| v.div_ceil(multiple.max(1)) * multiple.max(1);
    let fixed = |axis: usize| input.fixed(axis).and_then(|d| u32::try_from(d).ok());
    (
        fixed(h_axis + 1).unwrap_or_else(|| round(w)),
        fixed(h_axis).unwrap_or_else(|| round(h)),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info(shape: &[i64]) -> TensorInfo {
        TensorInfo {
            name: "x".into(),
            ty: Some(TensorElementType::Float32),
            shape: shape.to_vec(),
        }
    }

    #[test]
    fn input_size_is_fixed_or_rounded_up() {
        assert_eq!(
            input_size(&info(&[1, 3, 48, 64]), 2, (100, 60), 8),
            (64, 48)
        );
        assert_eq!(
            input_size(&info(&[1, 3, -1, -1]), 2, (100, 60), 8),
            (104, 64)
        );
        assert_eq!(input_size(&info(&[3, -1, -1]), 1, (100, 60), 1), (100, 60));
        assert_eq!(info(&[1, 3, -1, 7]).to_string(), "x: f32[1, 3, ?, 7]");
    }

    #[test]
    fn pixel_norm_and_planes() {
        let img = RgbImage::from_fn(2, 1, |x, _| image::Rgb([255, 0, 51 * x as u8]));
        let p = planar_rgb(&img, &PixelNorm::UNIT);
        assert_eq!(p, vec![1.0, 1.0, 0.0, 0.0, 0.0, 0.2]);
        let g = GrayImage::from_raw(2, 1, vec![0, 255]).unwrap();
        assert_eq!(
            planar_grey3(&g, &PixelNorm::BYTE),
            vec![0.0, 255.0, 0.0, 255.0, 0.0, 255.0]
        );
        // Values beyond 0..1 survive; centres align: [0, 4] -> [0, 1, 3, 4].
        let up = resize_plane(&[0.0, 4.0], (2, 1), (4, 1)).unwrap();
        assert_eq!(up, vec![0.0, 1.0, 3.0, 4.0]);
        let g = [0.0, 1.0, 2.0, 3.0];
        assert!((bilinear(&g, 2, 2, 0.5, 0.5) - 1.5).abs() < 1e-6);
        assert_eq!(bilinear(&g, 2, 2, -3.0, 9.0), 2.0);
    }
}
