//! A flight path through a real map's free space, planned rather than placed by hand: on a
//! grid of columns, the drone flies a fixed height above the ground (the lowest point of
//! each column); a column is free when no map point comes within the clearance of that
//! flight height in it or its neighbours. The path is the longest shortest path of the
//! largest free region (a double sweep of breadth-first searches), shortened where the
//! straight line stays free, and resampled every half metre at its columns' heights.

use std::collections::VecDeque;

use glam::DVec3;

use super::SceneError;

/// How a path is planned. Defaults: 1 m columns, 2.5 m above the ground, 1.5 m clear of
/// every map point, and columns without a point up to 3 m from ground given the lowest
/// ground around them (a scan's ground is sparse far from the scanner).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPlanning {
    pub cell_m: f64,
    pub height_m: f64,
    pub clearance_m: f64,
    pub fill_holes_m: f64,
}

impl Default for PathPlanning {
    fn default() -> Self {
        Self {
            cell_m: 1.0,
            height_m: 2.5,
            clearance_m: 1.5,
            fill_holes_m: 3.0,
        }
    }
}

struct Grid {
    origin: DVec3,
    cell: f64,
    nx: usize,
    ny: usize,
    /// Lowest point of each column, `None` where the map has no point.
    ground: Vec<Option<f64>>,
    free: Vec<bool>,
}

impl Grid {
    fn index(&self, x: usize, y: usize) -> usize {
        y * self.nx + x
    }

    fn column_of(&self, p: DVec3) -> (usize, usize) {
        let x = ((p.x - self.origin.x) / self.cell).floor().max(0.0) as usize;
        let y = ((p.y - self.origin.y) / self.cell).floor().max(0.0) as usize;
        (x.min(self.nx - 1), y.min(self.ny - 1))
    }

    fn centre(&self, x: usize, y: usize, height: f64) -> DVec3 {
        let i = self.index(x, y);
        DVec3::new(
            self.origin.x + (x as f64 + 0.5) * self.cell,
            self.origin.y + (y as f64 + 0.5) * self.cell,
            self.ground[i].unwrap_or(self.origin.z) + height,
        )
    }
}

/// The planned path through `points`, or why there is none.
pub fn plan_path(
    name: &str,
    points: &[DVec3],
    planning: &PathPlanning,
) -> Result<Vec<DVec3>, SceneError> {
    let invalid = |reason: String| SceneError::Invalid {
        scene: name.to_string(),
        reason,
    };
    let (min, max) = points.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), p| (lo.min(*p), hi.max(*p)),
    );
    if points.is_empty() || !min.is_finite() || !max.is_finite() {
        return Err(invalid("the map has no finite points".into()));
    }
    let cell = planning.cell_m;
    let nx = (((max.x - min.x) / cell).ceil() as usize).max(1);
    let ny = (((max.y - min.y) / cell).ceil() as usize).max(1);
    if nx * ny > 25_000_000 {
        return Err(invalid(format!("a {nx} x {ny} planning grid is too large")));
    }
    let mut grid = Grid {
        origin: min,
        cell,
        nx,
        ny,
        ground: vec![None; nx * ny],
        free: vec![false; nx * ny],
    };
    for p in points {
        let (x, y) = grid.column_of(*p);
        let i = grid.index(x, y);
        grid.ground[i] = Some(grid.ground[i].map_or(p.z, |g: f64| g.min(p.z)));
    }
    fill_ground_holes(&mut grid, planning.fill_holes_m);
    for i in 0..nx * ny {
        grid.free[i] = grid.ground[i].is_some();
    }
    // A point blocks every column within the clearance whose flight height it comes near.
    let reach = (planning.clearance_m / cell).ceil() as isize;
    for p in points {
        let (cx, cy) = grid.column_of(*p);
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let (x, y) = (cx as isize + dx, cy as isize + dy);
                if x < 0 || y < 0 || x >= nx as isize || y >= ny as isize {
                    continue;
                }
                let (x, y) = (x as usize, y as usize);
                let i = grid.index(x, y);
                if !grid.free[i] {
                    continue;
                }
                let centre = grid.centre(x, y, planning.height_m);
                let horizontal = (p.truncate() - centre.truncate()).length();
                if horizontal <= planning.clearance_m + cell * 0.71
                    && (p.z - centre.z).abs() <= planning.clearance_m
                {
                    grid.free[i] = false;
                }
            }
        }
    }
    let start = largest_region(&grid)
        .ok_or_else(|| invalid("no column of the map is free to fly".into()))?;
    let (far, _) = sweep(&grid, start);
    let (end, parents) = sweep(&grid, far);
    let mut cells = vec![end];
    while let Some(&p) = parents.get(cells[cells.len() - 1]).and_then(|p| p.as_ref()) {
        cells.push(p);
    }
    if cells.len() < 10 {
        return Err(invalid(format!(
            "the largest free region is only {} m across",
            cells.len() as f64 * cell
        )));
    }
    let corners = shortcut(&grid, &cells);
    Ok(resample(&grid, &corners, planning.height_m))
}

/// Gives each column without ground the lowest ground of its neighbours, one ring of
/// columns per pass, out to `reach_m`.
fn fill_ground_holes(grid: &mut Grid, reach_m: f64) {
    let passes = (reach_m / grid.cell).round() as usize;
    for _ in 0..passes {
        let before = grid.ground.clone();
        for y in 0..grid.ny {
            for x in 0..grid.nx {
                let i = grid.index(x, y);
                if before[i].is_some() {
                    continue;
                }
                let mut lowest: Option<f64> = None;
                for (dx, dy) in [(-1, 0), (1, 0), (0, -1), (0, 1)] {
                    let (a, b) = (x as isize + dx, y as isize + dy);
                    if a < 0 || b < 0 || a >= grid.nx as isize || b >= grid.ny as isize {
                        continue;
                    }
                    if let Some(g) = before[grid.index(a as usize, b as usize)] {
                        lowest = Some(lowest.map_or(g, |l: f64| l.min(g)));
                    }
                }
                grid.ground[i] = lowest;
            }
        }
    }
}

fn neighbours(grid: &Grid, i: usize) -> impl Iterator<Item = usize> + '_ {
    let (x, y) = ((i % grid.nx) as isize, (i / grid.nx) as isize);
    (-1..=1isize)
        .flat_map(move |dy| (-1..=1isize).map(move |dx| (x + dx, y + dy)))
        .filter(move |&(a, b)| {
            (a, b) != (x, y) && a >= 0 && b >= 0 && a < grid.nx as isize && b < grid.ny as isize
        })
        .map(|(a, b)| grid.index(a as usize, b as usize))
        .filter(|&j| grid.free[j])
}

/// A cell of the largest 8-connected free region.
fn largest_region(grid: &Grid) -> Option<usize> {
    let mut seen = vec![false; grid.nx * grid.ny];
    let mut best: Option<(usize, usize)> = None;
    for start in 0..grid.nx * grid.ny {
        if !grid.free[start] || seen[start] {
            continue;
        }
        seen[start] = true;
        let mut queue = VecDeque::from([start]);
        let mut size = 0;
        while let Some(i) = queue.pop_front() {
            size += 1;
            for j in neighbours(grid, i) {
                if !seen[j] {
                    seen[j] = true;
                    queue.push_back(j);
                }
            }
        }
        if best.is_none_or(|(_, s)| size > s) {
            best = Some((start, size));
        }
    }
    best.map(|(cell, _)| cell)
}

/// Breadth-first from `start`: the farthest cell and every cell's parent.
fn sweep(grid: &Grid, start: usize) -> (usize, Vec<Option<usize>>) {
    let mut parents = vec![None; grid.nx * grid.ny];
    let mut seen = vec![false; grid.nx * grid.ny];
    seen[start] = true;
    let mut queue = VecDeque::from([start]);
    let mut last = start;
    while let Some(i) = queue.pop_front() {
        last = i;
        for j in neighbours(grid, i) {
            if !seen[j] {
                seen[j] = true;
                parents[j] = Some(i);
                queue.push_back(j);
            }
        }
    }
    (last, parents)
}

/// Whether the straight line between two cells crosses only free columns.
fn line_free(grid: &Grid, a: usize, b: usize) -> bool {
    let (pa, pb) = (
        grid.centre(a % grid.nx, a / grid.nx, 0.0),
        grid.centre(b % grid.nx, b / grid.nx, 0.0),
    );
    let steps = ((pb - pa).truncate().length() / (grid.cell * 0.25))
        .ceil()
        .max(1.0) as usize;
    (0..=steps).all(|k| {
        let p = pa.lerp(pb, k as f64 / steps as f64);
        let (x, y) = grid.column_of(p);
        grid.free[grid.index(x, y)]
    })
}

/// The corners of the path: from each corner, the farthest later cell in straight sight.
fn shortcut(grid: &Grid, cells: &[usize]) -> Vec<usize> {
    let mut corners = vec![cells[0]];
    let mut k = 0;
    while k + 1 < cells.len() {
        let mut next = k + 1;
        for j in (k + 1..cells.len()).rev() {
            if line_free(grid, cells[k], cells[j]) {
                next = j;
                break;
            }
        }
        corners.push(cells[next]);
        k = next;
    }
    corners
}

/// Every half metre between the corners, at the height above the ground of each sample's
/// column, the height smoothed over 5 m so that the drone does not follow every bump.
fn resample(grid: &Grid, corners: &[usize], height: f64) -> Vec<DVec3> {
    let mut samples = Vec::new();
    for pair in corners.windows(2) {
        let a = grid.centre(pair[0] % grid.nx, pair[0] / grid.nx, 0.0);
        let b = grid.centre(pair[1] % grid.nx, pair[1] / grid.nx, 0.0);
        let steps = ((b - a).truncate().length() / 0.5).ceil().max(1.0) as usize;
        for k in 0..steps {
            let p = a.lerp(b, k as f64 / steps as f64);
            let (x, y) = grid.column_of(p);
            samples.push(DVec3::new(p.x, p.y, grid.centre(x, y, height).z));
        }
    }
    if let Some(&last) = corners.last() {
        samples.push(grid.centre(last % grid.nx, last / grid.nx, height));
    }
    let window = 5;
    let heights: Vec<f64> = (0..samples.len())
        .map(|i| {
            let lo = i.saturating_sub(window);
            let hi = (i + window + 1).min(samples.len());
            samples[lo..hi].iter().map(|p| p.z).sum::<f64>() / (hi - lo) as f64
        })
        .collect();
    for (p, z) in samples.iter_mut().zip(heights) {
        p.z = z;
    }
    samples
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 60 x 20 m floor with a 2 m-thick wall across it except for a gap at one side.
    fn floor_with_wall() -> Vec<DVec3> {
        let mut points = Vec::new();
        for x in 0..120 {
            for y in 0..40 {
                points.push(DVec3::new(x as f64 * 0.5, y as f64 * 0.5, 0.0));
            }
        }
        for y in 0..30 {
            for z in 0..16 {
                points.push(DVec3::new(30.0, y as f64 * 0.5, z as f64 * 0.5));
            }
        }
        points
    }

    #[test]
    fn the_path_goes_around_the_wall_clear_of_every_point() {
        let points = floor_with_wall();
        let planning = PathPlanning::default();
        let path = plan_path("test", &points, &planning).unwrap();
        let length: f64 = path.windows(2).map(|w| (w[1] - w[0]).length()).sum();
        assert!(length > 50.0, "{length} m");
        // It crosses x = 30 only through the gap (y > 15 + clearance).
        for w in path.windows(2) {
            if (w[0].x - 30.0) * (w[1].x - 30.0) <= 0.0 {
                assert!(w[0].y > 16.0, "crosses the wall at y = {}", w[0].y);
            }
        }
        for p in &path {
            assert!((p.z - 2.5).abs() < 1e-9);
            let nearest = points
                .iter()
                .map(|q| (*q - *p).length())
                .fold(f64::INFINITY, f64::min);
            assert!(nearest >= 1.4, "{p} is {nearest} m from the map");
        }
    }

    #[test]
    fn a_map_without_free_space_says_so() {
        let points: Vec<DVec3> = (0..100)
            .map(|k| DVec3::new((k % 10) as f64, (k / 10) as f64, 1.0 + (k % 3) as f64))
            .collect();
        let e = plan_path("solid", &points, &PathPlanning::default()).unwrap_err();
        assert!(e.to_string().contains("solid"), "{e}");
    }
}
