//! The box a track was last seen whole in: how a still object hidden by a passer-by is
//! found again (see [`super::OCCLUDED_MEMORY_S`]), and the boxes a mover hidden behind
//! another comes out beside.

/// A bounding box, `x1` / `y1` exclusive, and the pixels inside it that were the object's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Extent {
    pub(super) x0: u32,
    pub(super) y0: u32,
    pub(super) x1: u32,
    pub(super) y1: u32,
    pub(super) pixels: usize,
}

impl Extent {
    pub(super) fn empty() -> Self {
        Self {
            x0: u32::MAX,
            y0: u32::MAX,
            x1: 0,
            y1: 0,
            pixels: 0,
        }
    }

    pub(super) fn add(&mut self, x: u32, y: u32) {
        self.x0 = self.x0.min(x);
        self.y0 = self.y0.min(y);
        self.x1 = self.x1.max(x + 1);
        self.y1 = self.y1.max(y + 1);
        self.pixels += 1;
    }

    fn area(&self) -> u64 {
        u64::from(self.x1.saturating_sub(self.x0)) * u64::from(self.y1.saturating_sub(self.y0))
    }

    /// This box grown by `r` on every side (clamped at 0).
    pub(super) fn grown(&self, r: u32) -> Extent {
        Extent {
            x0: self.x0.saturating_sub(r),
            y0: self.y0.saturating_sub(r),
            x1: self.x1.saturating_add(r),
            y1: self.y1.saturating_add(r),
            pixels: self.pixels,
        }
    }

    /// The area the two boxes share (px).
    pub(super) fn overlap(&self, other: &Extent) -> u64 {
        let w = self.x1.min(other.x1).saturating_sub(self.x0.max(other.x0));
        let h = self.y1.min(other.y1).saturating_sub(self.y0.max(other.y0));
        u64::from(w) * u64::from(h)
    }

    /// Whether the two boxes overlap.
    pub(super) fn meets(&self, other: &Extent) -> bool {
        self.x0.max(other.x0) < self.x1.min(other.x1)
            && self.y0.max(other.y0) < self.y1.min(other.y1)
    }

    /// Share of this box that lies inside `other`.
    pub(super) fn inside(&self, other: &Extent) -> f32 {
        let w = self.x1.min(other.x1).saturating_sub(self.x0.max(other.x0));
        let h = self.y1.min(other.y1).saturating_sub(self.y0.max(other.y0));
        (u64::from(w) * u64::from(h)) as f32 / self.area().max(1) as f32
    }
}
