//! Greedy TIN insertion (Franklin; paper 4.1.2) as an initial point selection.
//!
//! The grid's bounding rectangle is split along its diagonal into two triangles whose
//! vertices are the four corner cells. Each triangle owns the cells inside it and on its
//! edges (each cell belongs to exactly one triangle) and knows its worst cell, the one
//! farthest (vertically) from the triangle's plane. The next triangle split is the one
//! with the worst cell of all (greedy, the paper's section 2.2) or, breadth first (its
//! section 4.1.2), the oldest one: the worst cell becomes a vertex and splits its triangle
//! into three, or, when it lies on an edge, splits the triangle and its neighbour across
//! that edge into two each. The vertices, in insertion order, are the selection.
//!
//! The two readings differ a lot on the shared tiles (first approximation from 2400
//! points on mtn3: greedy RMS 12.8 m, close to the paper's Table 3 TIN value of 13.2;
//! breadth first 47 m, worse than random): the greedy one is the default.
//!
//! Choices the paper leaves open (also in `docs/algorithm.md`):
//! - breadth first, a triangle's age is the insertion that created it; among triangles of
//!   the same age the one with the larger error goes first (ties: the lower cell index);
//! - a triangle whose cells all lie on its plane (error 0) is split only when no triangle
//!   with a positive error is left: splitting it cannot improve the surface;
//! - after each insertion the triangulation is made Delaunay again by Lawson edge flips,
//!   as Franklin's TIN program does: without them the triangles degenerate into slivers
//!   and the points line up along the first diagonal and the borders (measured on mtn3,
//!   1000 points: first-approximation RMS 59.7 m without flips, against 28.4 m for a
//!   random start);
//! - a void corner still anchors the triangulation, with the mean valid elevation as its
//!   height, but is never returned as a point.

use crate::grid::Grid;
use std::cmp::Ordering;
use std::collections::{BinaryHeap, HashMap, VecDeque};

#[derive(Clone, Copy)]
struct Vertex {
    r: i64,
    c: i64,
    z: f64,
}

struct Triangle {
    v: [usize; 3],
    cells: Vec<usize>,
    /// (error, cell) of the worst cell, if the triangle owns any.
    worst: Option<(f64, usize)>,
    alive: bool,
}

/// A triangle waiting to be split: older first, then worse first, then lower cell.
struct Pending {
    age: usize,
    error: f64,
    cell: usize,
    tri: usize,
}

impl Ord for Pending {
    fn cmp(&self, o: &Self) -> Ordering {
        // BinaryHeap pops the greatest: greatest = youngest age reversed, largest error.
        o.age
            .cmp(&self.age)
            .then(self.error.total_cmp(&o.error))
            .then(o.cell.cmp(&self.cell))
    }
}
impl PartialOrd for Pending {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl PartialEq for Pending {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Pending {}

struct Tin<'a> {
    grid: &'a Grid,
    verts: Vec<Vertex>,
    tris: Vec<Triangle>,
    edges: HashMap<(usize, usize), Vec<usize>>,
    /// Triangles with a positive error.
    queue: BinaryHeap<Pending>,
    /// Triangles whose cells lie on their plane, in creation order.
    flat: VecDeque<usize>,
    /// Insertions so far: the age of the triangles they create.
    age: usize,
    /// Split the oldest triangle first (else the worst).
    breadth_first: bool,
}

/// Twice the signed area of (a, b, p).
fn cross(a: Vertex, b: Vertex, r: i64, c: i64) -> i64 {
    (b.r - a.r) * (c - a.c) - (b.c - a.c) * (r - a.r)
}

fn edge(a: usize, b: usize) -> (usize, usize) {
    (a.min(b), a.max(b))
}

impl<'a> Tin<'a> {
    fn contains(&self, v: [usize; 3], r: i64, c: i64) -> bool {
        let [a, b, d] = v.map(|i| self.verts[i]);
        let (d1, d2, d3) = (cross(a, b, r, c), cross(b, d, r, c), cross(d, a, r, c));
        let neg = d1 < 0 || d2 < 0 || d3 < 0;
        let pos = d1 > 0 || d2 > 0 || d3 > 0;
        !(neg && pos)
    }

    /// Vertical distance of each cell from the plane through the triangle's vertices.
    fn worst(&self, v: [usize; 3], cells: &[usize]) -> Option<(f64, usize)> {
        let [a, b, d] = v.map(|i| self.verts[i]);
        // Plane z = a.z + gr·(r − a.r) + gc·(c − a.c), solved from the other two vertices.
        let (r1, c1, z1) = ((b.r - a.r) as f64, (b.c - a.c) as f64, b.z - a.z);
        let (r2, c2, z2) = ((d.r - a.r) as f64, (d.c - a.c) as f64, d.z - a.z);
        let det = r1 * c2 - r2 * c1;
        let gr = (z1 * c2 - z2 * c1) / det;
        let gc = (r1 * z2 - r2 * z1) / det;
        let cols = self.grid.cols();
        cells
            .iter()
            .map(|&i| {
                let (r, c) = ((i / cols) as i64, (i % cols) as i64);
                let plane = a.z + gr * (r - a.r) as f64 + gc * (c - a.c) as f64;
                ((self.grid.values()[i] - plane).abs(), i)
            })
            .fold(None, |best: Option<(f64, usize)>, (e, i)| match best {
                Some((be, bi)) if be > e || (be == e && bi < i) => Some((be, bi)),
                _ => Some((e, i)),
            })
    }

    fn add_triangle(&mut self, v: [usize; 3], cells: Vec<usize>) {
        let id = self.tris.len();
        let worst = self.worst(v, &cells);
        self.tris.push(Triangle {
            v,
            cells,
            worst,
            alive: true,
        });
        for k in 0..3 {
            self.edges
                .entry(edge(v[k], v[(k + 1) % 3]))
                .or_default()
                .push(id);
        }
        match worst {
            Some((error, cell)) if error > 0.0 => self.queue.push(Pending {
                age: self.age,
                error,
                cell,
                tri: id,
            }),
            Some(_) => self.flat.push_back(id),
            None => {}
        }
    }

    fn kill(&mut self, t: usize) -> Vec<usize> {
        self.tris[t].alive = false;
        let v = self.tris[t].v;
        for k in 0..3 {
            if let Some(list) = self.edges.get_mut(&edge(v[k], v[(k + 1) % 3])) {
                list.retain(|&x| x != t);
            }
        }
        std::mem::take(&mut self.tris[t].cells)
    }

    /// Replaces triangles `olds` by `children`, handing each of their cells (but `skip`)
    /// to the first child that contains it.
    fn replace(&mut self, olds: &[usize], children: &[[usize; 3]], skip: usize) {
        let mut cells = Vec::new();
        for &t in olds {
            cells.extend(self.kill(t));
        }
        let cols = self.grid.cols();
        let mut parts: Vec<Vec<usize>> = vec![Vec::new(); children.len()];
        for i in cells {
            if i == skip {
                continue;
            }
            let (r, c) = ((i / cols) as i64, (i % cols) as i64);
            let k = children
                .iter()
                .position(|&ch| self.contains(ch, r, c))
                .expect("a cell of a triangle lies in one of its parts");
            parts[k].push(i);
        }
        for (ch, part) in children.iter().zip(parts) {
            self.add_triangle(*ch, part);
        }
    }

    /// The alive triangle with edge (x, y) and third vertex `p`, and the one across.
    fn pair(&self, x: usize, y: usize, p: usize) -> Option<(usize, usize)> {
        let list = self.edges.get(&edge(x, y))?;
        let t = list
            .iter()
            .copied()
            .find(|&t| self.tris[t].v.contains(&p))?;
        let o = list.iter().copied().find(|&o| o != t)?;
        Some((t, o))
    }

    /// True when `d` lies strictly inside the circumcircle of (a, b, c).
    fn in_circle(&self, a: usize, b: usize, c: usize, d: usize) -> bool {
        let [a, b, c, d] = [a, b, c, d].map(|i| self.verts[i]);
        let row = |v: Vertex| {
            let (x, y) = ((v.c - d.c) as i128, (v.r - d.r) as i128);
            (x, y, x * x + y * y)
        };
        let (ax, ay, aa) = row(a);
        let (bx, by, bb) = row(b);
        let (cx, cy, cc) = row(c);
        let det = ax * (by * cc - bb * cy) - ay * (bx * cc - bb * cx) + aa * (bx * cy - by * cx);
        let orient = ((b.c - a.c) as i128) * ((c.r - a.r) as i128)
            - ((b.r - a.r) as i128) * ((c.c - a.c) as i128);
        det * orient.signum() > 0
    }

    /// Lawson flips: while the triangle on `p`'s side of an edge has the far vertex of its
    /// neighbour inside its circumcircle, flip the edge and check the two edges it exposes.
    fn legalize(&mut self, p: usize, edges: &[(usize, usize)]) {
        let mut stack: Vec<(usize, usize)> = edges.to_vec();
        while let Some((x, y)) = stack.pop() {
            let Some((t, o)) = self.pair(x, y, p) else {
                continue;
            };
            let d = self.tris[o]
                .v
                .into_iter()
                .find(|&w| w != x && w != y)
                .unwrap();
            if !self.in_circle(x, y, p, d) {
                continue;
            }
            // d inside the circle of (x, y, p) makes the quadrilateral x, d, y, p convex,
            // so the flip gives two proper triangles.
            self.replace(&[t, o], &[[x, d, p], [d, y, p]], usize::MAX);
            stack.push((x, d));
            stack.push((d, y));
        }
    }

    /// Inserts cell `p` of triangle `t` as a new vertex.
    fn insert(&mut self, t: usize, p: usize) {
        if self.breadth_first {
            self.age += 1;
        }
        let cols = self.grid.cols();
        let (r, c) = ((p / cols) as i64, (p % cols) as i64);
        let pv = self.verts.len();
        self.verts.push(Vertex {
            r,
            c,
            z: self.grid.values()[p],
        });
        let [a, b, d] = self.tris[t].v;
        let on_edge = [(a, b, d), (b, d, a), (d, a, b)]
            .into_iter()
            .find(|&(x, y, _)| cross(self.verts[x], self.verts[y], r, c) == 0);
        match on_edge {
            None => {
                self.replace(&[t], &[[a, b, pv], [b, d, pv], [d, a, pv]], p);
                self.legalize(pv, &[(a, b), (b, d), (d, a)]);
            }
            Some((x, y, opposite)) => {
                let neighbour = self.edges[&edge(x, y)].iter().copied().find(|&o| o != t);
                self.replace(&[t], &[[x, pv, opposite], [pv, y, opposite]], p);
                let mut outer = vec![(x, opposite), (opposite, y)];
                if let Some(o) = neighbour {
                    let far = self.tris[o]
                        .v
                        .into_iter()
                        .find(|&w| w != x && w != y)
                        .unwrap();
                    self.replace(&[o], &[[x, pv, far], [pv, y, far]], p);
                    outer.extend([(x, far), (far, y)]);
                }
                self.legalize(pv, &outer);
            }
        }
    }
}

/// The first `count` vertices of a greedy TIN of `grid`, in insertion order: the valid
/// corners first, then the inserted cells, worst first or (`breadth_first`) oldest
/// triangle first. Void cells are never returned.
///
/// The caller guarantees `count <= grid.valid_count()`.
pub(crate) fn tin_cells(grid: &Grid, count: usize, breadth_first: bool) -> Vec<usize> {
    let (rows, cols) = (grid.rows(), grid.cols());
    let mean = {
        let (s, n) = grid
            .values()
            .iter()
            .filter(|v| !v.is_nan())
            .fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
        s / n.max(1) as f64
    };
    let corners = [0, cols - 1, (rows - 1) * cols + cols - 1, (rows - 1) * cols];
    let mut tin = Tin {
        grid,
        verts: Vec::new(),
        tris: Vec::new(),
        edges: HashMap::new(),
        queue: BinaryHeap::new(),
        flat: VecDeque::new(),
        age: 0,
        breadth_first,
    };
    for &i in &corners {
        let z = if grid.is_valid(i) {
            grid.values()[i]
        } else {
            mean
        };
        tin.verts.push(Vertex {
            r: (i / cols) as i64,
            c: (i % cols) as i64,
            z,
        });
    }
    let mut chosen: Vec<usize> = corners
        .iter()
        .copied()
        .filter(|&i| grid.is_valid(i))
        .collect();
    chosen.truncate(count);
    // Cells of the two halves: below-left of the diagonal 0–2 (with the diagonal) and above-right.
    let (mut lower, mut upper) = (Vec::new(), Vec::new());
    let (v0, v2) = (tin.verts[0], tin.verts[2]);
    for i in 0..grid.len() {
        if !grid.is_valid(i) || corners.contains(&i) {
            continue;
        }
        let (r, c) = ((i / cols) as i64, (i % cols) as i64);
        if cross(v0, v2, r, c) >= 0 {
            lower.push(i);
        } else {
            upper.push(i);
        }
    }
    // Triangle (0, 2, 3) holds the cells on the diagonal's side of corner 3.
    let side3 = cross(v0, v2, tin.verts[3].r, tin.verts[3].c) >= 0;
    let (with3, with1) = if side3 {
        (lower, upper)
    } else {
        (upper, lower)
    };
    tin.add_triangle([0, 2, 3], with3);
    tin.add_triangle([0, 1, 2], with1);
    while chosen.len() < count {
        let t = match tin.queue.pop() {
            Some(p) => p.tri,
            None => match tin.flat.pop_front() {
                Some(t) => t,
                None => break,
            },
        };
        if !tin.tris[t].alive {
            continue;
        }
        let Some((_, p)) = tin.tris[t].worst else {
            continue;
        };
        tin.insert(t, p);
        chosen.push(p);
    }
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn starts_at_the_corners_then_takes_a_peak() {
        for bfs in [false, true] {
            let g = Grid::from_fn(21, 31, |r, c| if (r, c) == (7, 19) { 500.0 } else { 100.0 });
            let cells = tin_cells(&g, 6, bfs);
            assert_eq!(&cells[..4], &[0, 30, 20 * 31 + 30, 20 * 31]);
            assert_eq!(cells[4], 7 * 31 + 19, "the peak is inserted next");
            assert_eq!(cells.len(), 6);
        }
    }

    #[test]
    fn distinct_valid_and_complete() {
        for bfs in [false, true] {
            let mut g = Grid::from_fn(17, 23, |r, c| {
                ((r * 7 + c * 3) % 13) as f64 + (r as f64 * 0.3).sin()
            });
            g.values_mut()[0] = f64::NAN; // a void corner
            g.values_mut()[100] = f64::NAN;
            let n = g.valid_count();
            let cells = tin_cells(&g, n, bfs);
            assert_eq!(cells.len(), n, "every valid cell can be inserted");
            let mut sorted = cells.clone();
            sorted.sort_unstable();
            sorted.dedup();
            assert_eq!(sorted.len(), n, "no cell twice");
            assert!(cells.iter().all(|&i| g.is_valid(i)));
        }
    }

    #[test]
    fn a_plane_is_fitted_by_its_corners() {
        // On a plane every cell is on the triangles' planes: the insertions after the
        // corners have zero error but still come breadth first, so any count works.
        let g = Grid::from_fn(10, 12, |r, c| 3.0 * r as f64 - 2.0 * c as f64);
        for bfs in [false, true] {
            assert_eq!(tin_cells(&g, 10, bfs).len(), 10);
        }
    }
}
