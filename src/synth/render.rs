//! Ray casting of a posed scene through a pinhole camera, and the sensor models.
//!
//! Rays are parameterised so that the ray parameter equals the camera z depth (the
//! camera-frame direction has z = 1): the depth image is the hit parameter itself, with no
//! conversion error. Each pixel gets one ray through its centre (depth, instance id, half
//! the colour) and shares four corner rays with its neighbours (the other half of the
//! colour): quincunx anti-aliasing at two rays per pixel.
//!
//! Speed: parts are binned into 16x16-pixel tiles by the screen rectangle of their bounding
//! sphere, so a ray only tests the few parts that can cover its tile.

use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use super::camera::Intrinsics;
use super::scene::{face_index, intersect, local_normal, PosedPart, PosedScene, Shape, World};
use super::texture::{mix, unit};
use crate::trajectory::Pose;

/// Tile side in pixels for binning parts.
const TILE: usize = 16;
/// Lambertian shading: ambient term and diffuse gain (albedo * (AMBIENT + DIFFUSE n.l)).
const AMBIENT: f32 = 0.55;
const DIFFUSE: f32 = 0.45;
/// Grazing-angle floor of the footprint's cosine: keeps the texture prefilter finite on
/// surfaces seen edge-on.
const MIN_COSINE: f64 = 0.2;
/// Texture coordinate standing in for the normal coordinate of box face `f`
/// (`f * FACE_TEXTURE_OFFSET`): decorrelates the faces of one box; not a lattice multiple.
const FACE_TEXTURE_OFFSET: f64 = 3.17;
/// Nearest camera depth (m) treated as in front of the camera when bounding parts.
const NEAR_PLANE: f64 = 1e-3;
/// Colour weight of the pixel-centre ray; the four corners share the rest.
const CENTRE_WEIGHT: f32 = 0.5;

/// One rendered view, before sensor noise: linear colour in [0, 255], z depth in metres
/// (0 where no surface: sky) and the instance id of the surface at each pixel centre.
#[derive(Debug, Clone)]
pub struct Rendered {
    pub width: usize,
    pub height: usize,
    pub colour: Vec<[f32; 3]>,
    pub depth: Vec<f32>,
    pub instance: Vec<u16>,
}

struct View<'w> {
    world: &'w World,
    posed: &'w PosedScene,
    rot: Matrix3<f64>,
    intr: Intrinsics,
    /// Camera centre in each part's frame.
    local_origin: Vec<Vector3<f64>>,
    tiles_x: usize,
    tiles: Vec<Vec<u32>>,
}

impl<'w> View<'w> {
    fn new(world: &'w World, posed: &'w PosedScene, pose: &Pose, intr: Intrinsics) -> Self {
        let origin = pose.translation.vector;
        let rot = *pose.rotation.to_rotation_matrix().matrix();
        let local_origin = posed
            .parts
            .iter()
            .map(|p| p.rot_lw * (origin - p.centre))
            .collect();
        let tiles_x = intr.width.div_ceil(TILE);
        let tiles_y = intr.height.div_ceil(TILE);
        let mut tiles = vec![Vec::new(); tiles_x * tiles_y];
        for (index, part) in posed.parts.iter().enumerate() {
            let Some(rect) = part_rect(part, &origin, &rot, &intr) else {
                continue;
            };
            let tx0 = (rect[0].max(0.0) as usize) / TILE;
            let ty0 = (rect[2].max(0.0) as usize) / TILE;
            let tx1 = ((rect[1].max(0.0) as usize) / TILE).min(tiles_x - 1);
            let ty1 = ((rect[3].max(0.0) as usize) / TILE).min(tiles_y - 1);
            for ty in ty0..=ty1 {
                for tx in tx0..=tx1 {
                    tiles[ty * tiles_x + tx].push(index as u32);
                }
            }
        }
        View {
            world,
            posed,
            rot,
            intr,
            local_origin,
            tiles_x,
            tiles,
        }
    }

    /// Ray through image point (u, v): world direction with camera-frame z = 1.
    fn direction(&self, u: f64, v: f64) -> Vector3<f64> {
        let a = (u - self.intr.cx) / self.intr.fx;
        let b = (v - self.intr.cy) / self.intr.fy;
        self.rot.column(0) * a + self.rot.column(1) * b + self.rot.column(2)
    }

    /// Nearest hit (depth, part index) of the ray through (u, v).
    fn cast(&self, u: f64, v: f64) -> (Vector3<f64>, Option<(f64, usize)>) {
        let d = self.direction(u, v);
        let tx = ((u + 0.5).max(0.0) as usize / TILE).min(self.tiles_x - 1);
        let ty = ((v + 0.5).max(0.0) as usize / TILE).min(self.tiles.len() / self.tiles_x - 1);
        let mut best: Option<(f64, usize)> = None;
        for &index in &self.tiles[ty * self.tiles_x + tx] {
            let index = index as usize;
            let part = &self.posed.parts[index];
            let dl = part.rot_lw * d;
            if let Some(t) = intersect(&part.shape, &self.local_origin[index], &dl) {
                if best.is_none_or(|(b, _)| t < b) {
                    best = Some((t, index));
                }
            }
        }
        (d, best)
    }

    /// Shaded colour of a hit (or the sky).
    fn shade(&self, d: &Vector3<f64>, hit: Option<(f64, usize)>) -> [f32; 3] {
        let Some((t, index)) = hit else {
            let sky = &self.world.sky;
            let e = (d.normalize().dot(&sky.up)).clamp(0.0, 1.0) as f32;
            return std::array::from_fn(|c| sky.horizon[c] + (sky.zenith[c] - sky.horizon[c]) * e);
        };
        let part = &self.posed.parts[index];
        let dl = part.rot_lw * d;
        let local = self.local_origin[index] + dl * t;
        let normal = part.rot_wl * local_normal(&part.shape, &local);
        let (material, coords) = match part.shape {
            Shape::Cuboid(h) | Shape::Room(h) => {
                // A face's texture depends only on the in-face coordinates: the normal
                // coordinate is replaced by a per-face constant (no rounding flicker).
                let face = face_index(&local, &h);
                let mut coords = local;
                coords[face / 2] = FACE_TEXTURE_OFFSET * face as f64;
                (part.materials[face], coords)
            }
            Shape::Ellipsoid(_) => (part.materials[0], local),
        };
        let norm = d.norm();
        let cosine = (normal.dot(d) / norm).abs().max(MIN_COSINE);
        let footprint = t * norm / (self.intr.fx * cosine);
        let albedo = self.world.materials[usize::from(material)].sample(&coords, footprint);
        let light = AMBIENT + DIFFUSE * normal.dot(&self.world.light).max(0.0) as f32;
        albedo.map(|c| c * light)
    }
}

/// Conservative pixel rectangle of a part: the projected corners of its local bounding
/// box when they all lie in front of the camera (tight for the long, thin boxes of
/// furniture), else that of its bounding sphere.
fn part_rect(
    part: &PosedPart,
    origin: &Vector3<f64>,
    rot: &Matrix3<f64>,
    intr: &Intrinsics,
) -> Option<[f64; 4]> {
    let centre = rot.transpose() * (part.centre - origin);
    let radius = part.shape.bounding_radius();
    let half = match part.shape {
        Shape::Cuboid(h) | Shape::Ellipsoid(h) => h,
        Shape::Room(_) => return screen_rect(&centre, radius, intr),
    };
    let to_camera = rot.transpose() * part.rot_wl;
    let mut rect = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for corner in 0..8 {
        let sign = |bit: usize| if corner & bit == 0 { -1.0 } else { 1.0 };
        let local = Vector3::new(sign(1) * half.x, sign(2) * half.y, sign(4) * half.z);
        let c = centre + to_camera * local;
        if c.z <= NEAR_PLANE {
            return screen_rect(&centre, radius, intr);
        }
        let (u, v) = (intr.cx + intr.fx * c.x / c.z, intr.cy + intr.fy * c.y / c.z);
        rect = [
            rect[0].min(u),
            rect[1].max(u),
            rect[2].min(v),
            rect[3].max(v),
        ];
    }
    // One pixel of margin for the corner rays and rounding.
    let [u0, u1, v0, v1] = [rect[0] - 1.0, rect[1] + 1.0, rect[2] - 1.0, rect[3] + 1.0];
    if u1 < -1.0 || v1 < -1.0 || u0 > intr.width as f64 || v0 > intr.height as f64 {
        return None;
    }
    Some([u0, u1, v0, v1])
}

/// Conservative pixel rectangle [u0, u1, v0, v1] of a sphere (camera-frame centre), or
/// `None` when it is out of view; `radius == None` means everywhere (a room).
fn screen_rect(c: &Vector3<f64>, radius: Option<f64>, intr: &Intrinsics) -> Option<[f64; 4]> {
    let full = [0.0, intr.width as f64, 0.0, intr.height as f64];
    let Some(r) = radius else {
        return Some(full);
    };
    if c.z + r <= 0.0 {
        return None;
    }
    if c.z - r <= NEAR_PLANE {
        return Some(full);
    }
    let bound = |x: f64, f: f64, centre: f64| {
        let hi = x + r;
        let lo = x - r;
        let max = if hi >= 0.0 {
            hi / (c.z - r)
        } else {
            hi / (c.z + r)
        };
        let min = if lo <= 0.0 {
            lo / (c.z - r)
        } else {
            lo / (c.z + r)
        };
        // One pixel of margin for the corner rays and rounding.
        (centre + f * min - 1.0, centre + f * max + 1.0)
    };
    let (u0, u1) = bound(c.x, intr.fx, intr.cx);
    let (v0, v1) = bound(c.y, intr.fy, intr.cy);
    if u1 < -1.0 || v1 < -1.0 || u0 > intr.width as f64 || v0 > intr.height as f64 {
        return None;
    }
    Some([u0, u1, v0, v1])
}

/// Renders one view of a posed scene.
pub fn render(world: &World, posed: &PosedScene, pose: &Pose, intr: Intrinsics) -> Rendered {
    let view = View::new(world, posed, pose, intr);
    let (w, h) = (intr.width, intr.height);
    // Corner rays at (u - 0.5, v - 0.5), shared by the four pixels around each corner.
    let mut corners = vec![[0.0f32; 3]; (w + 1) * (h + 1)];
    corners
        .par_chunks_mut(w + 1)
        .enumerate()
        .for_each(|(row, out)| {
            for (col, c) in out.iter_mut().enumerate() {
                let (u, v) = (col as f64 - 0.5, row as f64 - 0.5);
                let (d, hit) = view.cast(u, v);
                *c = view.shade(&d, hit);
            }
        });
    let mut colour = vec![[0.0f32; 3]; w * h];
    let mut depth = vec![0.0f32; w * h];
    let mut instance = vec![0u16; w * h];
    colour
        .par_chunks_mut(w)
        .zip(depth.par_chunks_mut(w))
        .zip(instance.par_chunks_mut(w))
        .enumerate()
        .for_each(|(row, ((colour, depth), instance))| {
            for col in 0..w {
                let (d, hit) = view.cast(col as f64, row as f64);
                let centre = view.shade(&d, hit);
                if let Some((t, index)) = hit {
                    depth[col] = t as f32;
                    let object = posed.parts[index].object;
                    instance[col] = posed.objects[object].id;
                }
                let k = row * (w + 1) + col;
                let around = [k, k + 1, k + w + 1, k + w + 2];
                colour[col] = std::array::from_fn(|c| {
                    let corner: f32 = around.iter().map(|&i| corners[i][c]).sum();
                    CENTRE_WEIGHT * centre[c] + (1.0 - CENTRE_WEIGHT) * 0.25 * corner
                });
            }
        });
    Rendered {
        width: w,
        height: h,
        colour,
        depth,
        instance,
    }
}

/// An approximately standard-normal number from a hash: the sum of four uniform 16-bit
/// chunks (Irwin-Hall), centred and scaled to unit variance. Cheap and deterministic.
pub fn gaussian(h: u64) -> f32 {
    let sum: u64 = (0..4).map(|i| (h >> (16 * i)) & 0xffff).sum();
    // Each chunk has mean 32767.5 and variance 65536^2 / 12.
    (sum as f32 / 65536.0 - 2.0) * 3.0f32.sqrt()
}

/// Rounds to the nearest byte (no libm call: the value is clamped non-negative first).
fn to_u8(v: f32) -> u8 {
    (v.clamp(0.0, 255.0) + 0.5) as u8
}

/// Image noise: Gaussian with this sigma (grey levels), as a lit indoor sensor shows.
const IMAGE_NOISE: f32 = 1.2;

/// 8-bit RGB with sensor noise, deterministic per (seed, frame, pixel).
pub fn noisy_rgb(r: &Rendered, seed: u64, frame: u64) -> Vec<u8> {
    let mut out = vec![0u8; r.colour.len() * 3];
    out.par_chunks_mut(3 * r.width)
        .enumerate()
        .for_each(|(row, line)| {
            for (col, px) in line.chunks_mut(3).enumerate() {
                let i = (row * r.width + col) as u64;
                for (c, v) in px.iter_mut().enumerate() {
                    let n = gaussian(mix(seed, frame, i, c as u64 + 1));
                    *v = (r.colour[i as usize][c] + IMAGE_NOISE * n)
                        .round()
                        .clamp(0.0, 255.0) as u8;
                }
            }
        });
    out
}

/// 8-bit grey (ITU-R BT.601 luma, as OpenCV's RGB2GRAY) with sensor noise.
pub fn noisy_grey(r: &Rendered, seed: u64, frame: u64) -> Vec<u8> {
    r.colour
        .par_iter()
        .enumerate()
        .map(|(i, c)| {
            let luma = 0.299 * c[0] + 0.587 * c[1] + 0.114 * c[2];
            let n = gaussian(mix(seed, frame, i as u64, 0x6e6f));
            to_u8(luma + IMAGE_NOISE * n)
        })
        .collect()
}

/// Kinect depth range (m): nothing is measured outside it.
const KINECT_MIN_DEPTH: f32 = 0.4;
const KINECT_MAX_DEPTH: f32 = 8.0;
/// Kinect depth noise sigma(z) = A + B (z - 0.4)^2 metres (Nguyen et al., 2012).
const KINECT_SIGMA_A: f32 = 0.0012;
const KINECT_SIGMA_B: f32 = 0.0019;
/// A pixel whose 4-neighbour differs by more than this fraction of its depth is on a
/// depth edge; the Kinect loses such pixels about half of the time.
const EDGE_JUMP: f32 = 0.04;
const EDGE_DROP: f64 = 0.5;

/// TUM depth: `round(z * factor)` with Kinect noise, 0 = no measurement.
pub fn kinect_depth(r: &Rendered, factor: f32, seed: u64, frame: u64) -> Vec<u16> {
    let (w, h) = (r.width, r.height);
    (0..w * h)
        .into_par_iter()
        .map(|i| {
            let z = r.depth[i];
            if !(KINECT_MIN_DEPTH..=KINECT_MAX_DEPTH).contains(&z) {
                return 0;
            }
            let (x, y) = (i % w, i / w);
            let neighbours = [
                (x > 0).then(|| i - 1),
                (x + 1 < w).then(|| i + 1),
                (y > 0).then(|| i - w),
                (y + 1 < h).then(|| i + w),
            ];
            let edge = neighbours
                .into_iter()
                .flatten()
                .any(|j| (r.depth[j] - z).abs() > EDGE_JUMP * z);
            if edge && unit(mix(seed, frame, i as u64, 0xed6e)) < EDGE_DROP {
                return 0;
            }
            let sigma = KINECT_SIGMA_A + KINECT_SIGMA_B * (z - KINECT_MIN_DEPTH).powi(2);
            let noisy = z + sigma * gaussian(mix(seed, frame, i as u64, 0xde97));
            (noisy * factor).round().clamp(1.0, f32::from(u16::MAX)) as u16
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaussian_has_unit_variance() {
        let n = 20000;
        let xs: Vec<f32> = (0..n).map(|i| gaussian(mix(1, 2, i, 3))).collect();
        let mean = xs.iter().sum::<f32>() / n as f32;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / n as f32;
        assert!(mean.abs() < 0.03, "{mean}");
        assert!((var - 1.0).abs() < 0.05, "{var}");
    }

    #[test]
    fn screen_rect_is_conservative() {
        let intr = super::super::camera::TUM_INTRINSICS;
        let c = Vector3::new(0.3, -0.2, 2.0);
        let r = 0.25;
        let rect = screen_rect(&c, Some(r), &intr).unwrap();
        for i in 0..200 {
            let a = i as f64 * 0.7;
            let b = i as f64 * 1.3;
            let p = c + r * Vector3::new(a.sin() * b.cos(), a.sin() * b.sin(), a.cos());
            let u = intr.cx + intr.fx * p.x / p.z;
            let v = intr.cy + intr.fy * p.y / p.z;
            assert!(u >= rect[0] && u <= rect[1] && v >= rect[2] && v <= rect[3]);
        }
        assert!(screen_rect(&Vector3::new(0.0, 0.0, -2.0), Some(0.5), &intr).is_none());
        assert!(screen_rect(&Vector3::new(50.0, 0.0, 2.0), Some(0.5), &intr).is_none());
    }
}
