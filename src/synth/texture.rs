//! Procedural, multi-scale, surface-anchored textures.
//!
//! ORB needs FAST corners at all 8 pyramid levels (scale 1.2, so a 3.6x range) and at
//! every depth in the scene, so a texture is a sum of piecewise-constant "cell" octaves
//! whose sizes halve from octave to octave: each octave adds rectangles (corners) one scale
//! finer. Cells are hashed from integer lattice coordinates in the part's own frame, so a
//! surface point has the same colour from every view: static pixels reproject onto the same
//! colour, which the photometric ground-truth test relies on.
//!
//! Anti-aliasing: octaves whose cells would be smaller than a pixel are faded out (their
//! mean is zero, so dropping them is the ideal prefilter), the rest is supersampled by the
//! renderer.

use nalgebra::Vector3;

/// Number of cell octaves; the finest is `cell / 2^(OCTAVES-1)`.
const OCTAVES: usize = 7;

/// Contrast of each octave (fraction of the dark-light range). Chosen so that the finest
/// octave still gives edges of ~30 grey levels on a 200-level palette: above OpenCV's
/// default FAST threshold of 20.
const AMPLITUDE: [f32; OCTAVES] = [0.30, 0.28, 0.26, 0.25, 0.24, 0.22, 0.20];

/// An octave starts fading in when its cells are this many pixels wide, and is at full
/// contrast from `FADE_END` pixels.
const FADE_START: f64 = 0.9;
const FADE_END: f64 = 1.8;

/// Per-octave cell aspect ratios lie in `[1 - ASPECT_SPREAD, 1 + ASPECT_SPREAD]`: rectangles
/// of varied shapes look less like a grid and give corners of every orientation.
const ASPECT_SPREAD: f64 = 0.45;

/// Strength of the per-cell brightness and colour tints (fractions of the colour).
const TINT_BRIGHTNESS: f32 = 0.4;
const TINT_COLOUR: f32 = 0.25;

/// A two-tone procedural material.
#[derive(Debug, Clone)]
pub struct Material {
    dark: [f32; 3],
    light: [f32; 3],
    /// Per octave: lattice scale (cells per metre along each local axis) and offset.
    scale: [Vector3<f64>; OCTAVES],
    offset: [Vector3<f64>; OCTAVES],
    seed: u64,
}

impl Material {
    /// `dark` and `light` are linear colours in [0, 255]; `cell` is the side of the
    /// coarsest cells in metres.
    pub fn new(dark: [f32; 3], light: [f32; 3], cell: f64, seed: u64) -> Self {
        let mut scale = [Vector3::zeros(); OCTAVES];
        let mut offset = [Vector3::zeros(); OCTAVES];
        let mut side = cell;
        for k in 0..OCTAVES {
            let h = |axis: u64| unit(mix(seed, k as u64, axis, 0x5eed));
            for a in 0..3 {
                let aspect = 1.0 + ASPECT_SPREAD * (2.0 * h(a as u64) - 1.0);
                scale[k][a] = 1.0 / (side * aspect);
                offset[k][a] = 1000.0 * h(3 + a as u64);
            }
            side *= 0.5;
        }
        Material {
            dark,
            light,
            scale,
            offset,
            seed,
        }
    }

    /// Colour at local point `p`, for a pixel footprint of `footprint` metres.
    pub fn sample(&self, p: &Vector3<f64>, footprint: f64) -> [f32; 3] {
        let mut v = 0.5f32;
        let mut tint = [1.0f32; 3];
        for (k, amplitude) in AMPLITUDE.iter().enumerate() {
            // Cell size in pixels along the finest axis of this octave.
            let inv = self.scale[k].max();
            let pixels = 1.0 / (inv * footprint);
            if pixels < FADE_START {
                break;
            }
            let weight = ((pixels - FADE_START) / (FADE_END - FADE_START)).min(1.0) as f32;
            let q = p.component_mul(&self.scale[k]) + self.offset[k];
            let h = cell_hash(
                self.seed.wrapping_add(k as u64),
                floor(q.x),
                floor(q.y),
                floor(q.z),
            );
            v += weight * amplitude * ((h & 0xffff) as f32 / 65535.0 - 0.5);
            if k == 1 {
                // A tint per mid-size cell, so the scene is not two-tone: a brightness
                // part (corners at coarse pyramid levels) and a colour part.
                let brightness = ((h >> 40) & 0xff) as f32 / 255.0 - 0.5;
                for (c, t) in tint.iter_mut().enumerate() {
                    let bits = (h >> (16 + 8 * c)) & 0xff;
                    *t += weight
                        * (TINT_BRIGHTNESS * brightness
                            + TINT_COLOUR * (bits as f32 / 255.0 - 0.5));
                }
            }
        }
        let v = v.clamp(0.0, 1.0);
        let mut out = [0.0; 3];
        for c in 0..3 {
            out[c] = (self.dark[c] + (self.light[c] - self.dark[c]) * v) * tint[c];
        }
        out
    }
}

/// `x.floor() as i64` without the libm call (baseline x86-64 has no rounding
/// instruction, and this runs several times per ray).
fn floor(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) > x {
        i - 1
    } else {
        i
    }
}

/// Hash of a lattice cell: the coordinates are spread by large odd multipliers and
/// finished with one SplitMix64 round (cheaper than [`mix`], which runs per ray octave).
fn cell_hash(seed: u64, x: i64, y: i64, z: i64) -> u64 {
    let mut h = seed
        ^ (x as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (y as u64).wrapping_mul(0xc2b2_ae3d_27d4_eb4f)
        ^ (z as u64).wrapping_mul(0x1656_67b1_9e37_79f9);
    h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
}

/// A 64-bit hash of four words (SplitMix64 finaliser rounds): deterministic on every
/// platform, so the same seed gives the same bytes.
pub fn mix(a: u64, b: u64, c: u64, d: u64) -> u64 {
    let mut h = a ^ 0x243f_6a88_85a3_08d3;
    for w in [b, c, d] {
        h = h.wrapping_add(w).wrapping_add(0x9e37_79b9_7f4a_7c15);
        h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        h ^= h >> 31;
    }
    h
}

/// A hash mapped to [0, 1).
pub fn unit(h: u64) -> f64 {
    (h >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_floor_matches_floor() {
        for x in [-2.5, -2.0, -0.1, 0.0, 0.3, 1.0, 7.9, -1e6 - 0.5] {
            assert_eq!(floor(x), x.floor() as i64, "{x}");
        }
    }

    #[test]
    fn texture_is_anchored_and_multiscale() {
        let m = Material::new([20.0; 3], [220.0; 3], 0.5, 7);
        let p = Vector3::new(0.3, -1.2, 2.0);
        assert_eq!(m.sample(&p, 0.002), m.sample(&p, 0.002));
        // Fine footprint adds detail: neighbouring points 1 cm apart differ somewhere.
        let differs = (0..50).any(|i| {
            let q = p + Vector3::new(0.01 * i as f64, 0.0, 0.0);
            let r = q + Vector3::new(0.01, 0.0, 0.0);
            m.sample(&q, 0.001) != m.sample(&r, 0.001)
        });
        assert!(differs);
        // A huge footprint removes every octave: flat mid colour.
        let flat = m.sample(&p, 100.0);
        assert!((flat[0] - 120.0).abs() < 1e-3);
    }
}
