//! Candidate movers of unknown class: large, compact, textured, depth-backed regions of
//! the moving cluster outside everything the instances explain (see the guards on the
//! `UNKNOWN_*` constants in the parent module).

use super::*;

/// Candidate movers of unknown class: per-pixel component labels (0 none, c = comps[c-1])
/// and each component's pixel count.
pub(super) fn unknown_components(
    gray: &GrayImage,
    fm: &FlowMask,
    covered: &[bool],
    cell: u32,
) -> (Vec<u16>, Vec<usize>) {
    let (w, h) = gray.dimensions();
    let len = (w * h) as usize;
    let (gw, gh) = (w / cell, h / cell);
    let grid = moving_cell_components(fm, covered, w, h, cell);
    let img_area = f64::from(w) * f64::from(h);
    let (min_px, max_px) = (
        UNKNOWN_MIN_AREA_SHARE * img_area,
        UNKNOWN_MAX_AREA_SHARE * img_area,
    );
    let mut stats: BTreeMap<u16, (usize, [u32; 4])> = BTreeMap::new();
    for (i, &c) in grid.ids.iter().enumerate() {
        if c == 0 {
            continue;
        }
        let (x, y) = (i as u32 % gw, i as u32 / gw);
        let e = stats.entry(c).or_insert((0, [x, y, x, y]));
        e.0 += 1;
        e.1 = [e.1[0].min(x), e.1[1].min(y), e.1[2].max(x), e.1[3].max(y)];
    }
    let mut keep: BTreeMap<u16, u16> = BTreeMap::new();
    let mut comps = Vec::new();
    for (&c, &(cells, [x0, y0, x1, y1])) in &stats {
        let px = cells as f64 * f64::from(cell * cell);
        let fill = cells as f32 / ((x1 - x0 + 1) * (y1 - y0 + 1)) as f32;
        if px < min_px || px > max_px || fill < UNKNOWN_MIN_FILL {
            continue;
        }
        let textured = textured_share(gray, &grid.ids, [gw, cell], c, [x0, y0, x1, y1]);
        if textured < UNKNOWN_MIN_TEXTURED {
            continue;
        }
        comps.push(px as usize);
        keep.insert(c, comps.len() as u16);
    }
    let mut labels = vec![0u16; len];
    if keep.is_empty() {
        return (labels, comps);
    }
    for (i, l) in labels.iter_mut().enumerate() {
        let (x, y) = (i as u32 % w / cell, i as u32 / w / cell);
        if x < gw && y < gh {
            if let Some(&k) = keep.get(&grid.ids[(y * gw + x) as usize]) {
                *l = k;
            }
        }
    }
    (labels, comps)
}

/// Connected components of the grid of `cell`-sized cells that vote moving (outside
/// `covered`), after an opening by one cell: thin strips (occlusion boundaries, flow
/// streaks) vanish.
fn moving_cell_components(
    fm: &FlowMask,
    covered: &[bool],
    w: u32,
    h: u32,
    cell: u32,
) -> InstanceMap {
    let on = moving_cells(fm, covered, w, h, cell);
    crate::motion::instances::components(w / cell, h / cell, &on)
}

/// The grid of [`moving_cell_components`] before labelling.
pub(super) fn moving_cells(
    fm: &FlowMask,
    covered: &[bool],
    w: u32,
    h: u32,
    cell: u32,
) -> Vec<bool> {
    let (gw, gh) = (w / cell, h / cell);
    let mut on = vec![false; (gw * gh) as usize];
    let cell_px = (cell * cell) as f32;
    for gy in 0..gh {
        for gx in 0..gw {
            let (mut known, mut moving) = (0usize, 0usize);
            for y in gy * cell..(gy + 1) * cell {
                for x in gx * cell..(gx + 1) * cell {
                    let i = (y * w + x) as usize;
                    if fm.known[i] {
                        known += 1;
                        moving += usize::from(fm.moving[i] && !covered[i]);
                    }
                }
            }
            on[(gy * gw + gx) as usize] = known as f32 >= UNKNOWN_CELL_KNOWN * cell_px
                && moving as f32 >= UNKNOWN_CELL_MOVING * known as f32;
        }
    }
    grid_dilate(&grid_erode(&on, gw, gh), gw, gh)
}

/// Share of the pixels in component `c`'s cells whose gradient reaches
/// [`TEXTURE_GRADIENT`].
fn textured_share(
    gray: &GrayImage,
    cells: &[u16],
    [gw, cell]: [u32; 2],
    c: u16,
    bbox: [u32; 4],
) -> f32 {
    let (w, h) = gray.dimensions();
    let px = |x: u32, y: u32| i32::from(gray.as_raw()[(y * w + x) as usize]);
    let (mut n, mut textured) = (0usize, 0usize);
    for gy in bbox[1]..=bbox[3] {
        for gx in bbox[0]..=bbox[2] {
            if cells[(gy * gw + gx) as usize] != c {
                continue;
            }
            for y in gy * cell..(gy + 1) * cell {
                for x in gx * cell..(gx + 1) * cell {
                    if x == 0 || y == 0 || x + 1 >= w || y + 1 >= h {
                        continue;
                    }
                    let g =
                        (px(x + 1, y) - px(x - 1, y)).abs() + (px(x, y + 1) - px(x, y - 1)).abs();
                    n += 1;
                    textured += usize::from(g >= 2 * TEXTURE_GRADIENT);
                }
            }
        }
    }
    if n == 0 {
        0.0
    } else {
        textured as f32 / n as f32
    }
}

fn grid_erode(on: &[bool], w: u32, h: u32) -> Vec<bool> {
    let inv: Vec<bool> = on.iter().map(|&v| !v).collect();
    grid_dilate(&inv, w, h).iter().map(|&v| !v).collect()
}

fn grid_dilate(on: &[bool], w: u32, h: u32) -> Vec<bool> {
    dilate(on, w, h, 1)
}
