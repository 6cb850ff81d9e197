//! Movers cut short: a masked track grown through the moving cluster's cells at its own
//! depth, where the segmentation stopped short of the body the flow sees move.

use super::unknown::moving_cells;
use super::*;
use crate::motion::fusion::median;

/// The parts of masked movers that their instance masks miss: the moving cluster's cells
/// (as for unknown movers) reached from a masked track's cells through moving cells at
/// the track's depth ([`MOVER_DEPTH_BAND_MIN_M`]). Why: the embedded segmenter cuts
/// people short (a near walker cut by the image border came out as a leg, heads and
/// torsos go missing; on `walking_halfsphere` and `walking_xyz` seeds 300-307, 552 of 663
/// walker misses were a moving instance covering under half of its walker), while the
/// flow sees the whole body move. The depth keeps the band the flow drags around every
/// mover, the background behind it, out: a complete silhouette grows nothing. Pixels of
/// objects decided static are never taken. Without depth (depth-free residuals), nothing.
/// Returns, per track extended, its index and the pixels added.
pub(super) fn extend_movers(
    ev: &FrameEvidence,
    inst: &InstanceMap,
    mask: &mut [bool],
    labels: &[u16],
    cell: u32,
) -> Vec<(usize, usize)> {
    let (w, h) = ev.gray.dimensions();
    let (gw, gh) = (w / cell, h / cell);
    let (Some(fm), Some(depth)) = (ev.flow_mask, ev.depth) else {
        return Vec::new();
    };
    if gw == 0 || gh == 0 || inst.ids.len() != mask.len() || depth.dimensions() != (w, h) {
        return Vec::new();
    }
    let Some(depths) = mover_depths(depth, fm, mask, labels) else {
        return Vec::new();
    };
    let z = depth.as_raw();
    let blocked: Vec<bool> = inst
        .ids
        .iter()
        .zip(mask.iter())
        .map(|(&id, &m)| id != 0 && !m)
        .collect();
    let on = moving_cells(fm, &blocked, w, h, cell);
    // Per cell: the median depth, and the track most of its masked pixels belong to.
    let n_cells = (gw * gh) as usize;
    let mut cell_z = vec![0f32; n_cells];
    let mut cell_track = vec![0u16; n_cells];
    let (mut values, mut count) = (Vec::new(), Vec::<(u16, usize)>::new());
    for gy in 0..gh {
        for gx in 0..gw {
            let k = (gy * gw + gx) as usize;
            values.clear();
            // Labels in the cell and their pixels (a cell holds one or two).
            count.clear();
            for y in gy * cell..(gy + 1) * cell {
                for x in gx * cell..(gx + 1) * cell {
                    let i = (y * w + x) as usize;
                    if valid_depth(z[i]) {
                        values.push(z[i]);
                    }
                    if mask[i] && labels[i] > 0 {
                        match count.iter_mut().find(|(l, _)| *l == labels[i]) {
                            Some((_, n)) => *n += 1,
                            None => count.push((labels[i], 1)),
                        }
                    }
                }
            }
            cell_z[k] = median(&mut values).unwrap_or(0.0);
            if let Some(&(l, n)) = count.iter().max_by_key(|&&(l, n)| (n, l)) {
                if 4 * n >= (cell * cell) as usize {
                    cell_track[k] = l;
                }
            }
        }
    }
    let near = |l: u16, zc: f32| {
        depths
            .get(&l)
            .is_some_and(|&zt| valid_depth(zc) && (zc - zt).abs() <= depth_band(zt))
    };
    // Breadth first from every track's own moving cells, through moving cells at its depth.
    let mut owner = vec![0u16; n_cells];
    let mut queue = std::collections::VecDeque::new();
    for k in 0..n_cells {
        if on[k] && cell_track[k] > 0 && near(cell_track[k], cell_z[k]) {
            owner[k] = cell_track[k];
            queue.push_back(k);
        }
    }
    let mut grown: BTreeMap<u16, Vec<usize>> = BTreeMap::new();
    while let Some(k) = queue.pop_front() {
        let (gx, gy) = (k as u32 % gw, k as u32 / gw);
        let l = owner[k];
        let neighbours = [
            (gx > 0).then(|| k - 1),
            (gx + 1 < gw).then(|| k + 1),
            (gy > 0).then(|| k - gw as usize),
            (gy + 1 < gh).then(|| k + gw as usize),
        ];
        for j in neighbours.into_iter().flatten() {
            if on[j] && owner[j] == 0 && near(l, cell_z[j]) {
                owner[j] = l;
                grown.entry(l).or_default().push(j);
                queue.push_back(j);
            }
        }
    }
    let img_area = f64::from(w) * f64::from(h);
    let mut taken = Vec::new();
    for (l, cells) in grown {
        // A frame-wide failure of the motion estimate is not a mover.
        if (cells.len() as f64) * f64::from(cell * cell) > UNKNOWN_MAX_AREA_SHARE * img_area {
            continue;
        }
        let mut added = 0;
        for k in cells {
            let (gx, gy) = (k as u32 % gw, k as u32 / gw);
            for y in gy * cell..(gy + 1) * cell {
                for x in gx * cell..(gx + 1) * cell {
                    let i = (y * w + x) as usize;
                    if !mask[i] && !blocked[i] {
                        mask[i] = true;
                        added += 1;
                    }
                }
            }
        }
        if added > 0 {
            taken.push((l as usize - 1, added));
        }
    }
    taken
}

pub(super) fn valid_depth(z: f32) -> bool {
    z > 0.0 && z.is_finite()
}

/// How far from a mover's median depth its own pixels lie ([`MOVER_DEPTH_BAND_SHARE`]).
pub(super) fn depth_band(z: f32) -> f32 {
    (MOVER_DEPTH_BAND_SHARE * z).max(MOVER_DEPTH_BAND_MIN_M)
}

/// Per masked track label, the median depth of its masked pixels that the flow sees
/// move: a mask that bled onto the background behind does not move it. None when the
/// depth is not the image's size.
fn mover_depths(
    depth: &DepthImage,
    fm: &FlowMask,
    mask: &[bool],
    labels: &[u16],
) -> Option<BTreeMap<u16, f32>> {
    let z = depth.as_raw();
    if z.len() != mask.len() || labels.len() != mask.len() || fm.moving.len() != mask.len() {
        return None;
    }
    let mut values: BTreeMap<u16, Vec<f32>> = BTreeMap::new();
    for i in 0..mask.len() {
        if mask[i] && labels[i] > 0 && fm.moving[i] && valid_depth(z[i]) {
            values.entry(labels[i]).or_default().push(z[i]);
        }
    }
    Some(
        values
            .into_iter()
            .filter_map(|(l, mut v)| median(&mut v).map(|m| (l, m)))
            .collect(),
    )
}
