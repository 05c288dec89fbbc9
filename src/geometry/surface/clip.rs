//! Clipping a welded mesh to axis-aligned planes (Sutherland-Hodgman per
//! triangle) with welding of the cut vertices.

use std::collections::HashMap;

use super::{Surface, SurfaceError};

/// Keep the half-space `x[axis] >= value` (`lower`) or `x[axis] <= value`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Plane {
    pub(super) axis: usize,
    pub(super) value: f64,
    pub(super) lower: bool,
    /// Coordinates this close to `value` (m) are snapped onto the plane.
    pub(super) tolerance: f64,
}

impl Plane {
    #[inline]
    fn distance(&self, x: &[f64; 3]) -> f64 {
        if self.lower {
            x[self.axis] - self.value
        } else {
            self.value - x[self.axis]
        }
    }
}

/// What a clipped-polygon vertex is, symbolically: the key under which it is
/// welded. Cut points of a mesh edge are computed from the edge's original
/// end points in canonical order, so both triangles on the edge get the same
/// bits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum Label {
    /// An input vertex.
    Orig(u32),
    /// Where input edge (a < b) crosses plane p.
    Cut(u32, u32, u8),
    /// A point inside input triangle t where two planes meet (nth such point);
    /// not shared with any other triangle.
    Corner(u32, u8),
}

/// What an edge of a clipped polygon lies on.
#[derive(Debug, Clone, Copy)]
enum Support {
    /// (Part of) input edge (a, b).
    Edge(u32, u32),
    /// A clipping plane.
    Plane,
}

#[derive(Debug, Clone, Copy)]
struct PolyVertex {
    label: Label,
    x: [f64; 3],
    /// Support of the edge from this vertex to the next.
    next: Support,
}

/// Clips `input` to the intersection of the half-spaces `planes`.
///
/// A vertex exactly on a plane counts as inside, and an edge is cut only when
/// its ends are strictly on opposite sides, so no zero-length edges arise
/// from a vertex on a plane. Cut coordinates are set exactly to the plane
/// value. Triangles entirely outside are dropped; vertices no longer used
/// are removed (ids are renumbered by first use).
pub(super) fn clip(input: &Surface, planes: &[Plane]) -> Result<Surface, SurfaceError> {
    let mut ids: HashMap<Label, u32> = HashMap::new();
    let mut vertices: Vec<[f64; 3]> = Vec::new();
    let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(input.triangles.len());
    let mut poly: Vec<PolyVertex> = Vec::with_capacity(12);
    let mut next_poly: Vec<PolyVertex> = Vec::with_capacity(12);
    let mut id_of = |label: Label, x: [f64; 3], vertices: &mut Vec<[f64; 3]>| -> Result<u32, SurfaceError> {
        if let Some(&id) = ids.get(&label) {
            return Ok(id);
        }
        let id = u32::try_from(vertices.len()).map_err(|_| SurfaceError::TooLarge)?;
        ids.insert(label, id);
        vertices.push(x);
        Ok(id)
    };
    // Snap coordinates within rounding of a plane onto it, so that a mesh
    // edge or vertex that lies on a plane in exact arithmetic (e.g. the
    // lattice diagonals through the box corner lines) is treated as on it and
    // produces no near-coincident extra vertex.
    let snap = |x: &mut [f64; 3], skip: Option<usize>| {
        for (pi, plane) in planes.iter().enumerate() {
            if Some(pi) != skip && (x[plane.axis] - plane.value).abs() <= plane.tolerance {
                x[plane.axis] = plane.value;
            }
        }
    };
    let snapped: Vec<[f64; 3]> = input
        .vertices
        .iter()
        .map(|&v| {
            let mut v = v;
            snap(&mut v, None);
            v
        })
        .collect();
    for (t, tri) in input.triangles.iter().enumerate() {
        let t = t as u32;
        let pos = |v: u32| snapped[v as usize];
        poly.clear();
        for c in 0..3 {
            let (a, b) = (tri[c], tri[(c + 1) % 3]);
            poly.push(PolyVertex { label: Label::Orig(a), x: pos(a), next: Support::Edge(a, b) });
        }
        let mut corners = 0u8;
        for (pi, plane) in planes.iter().enumerate() {
            if poly.iter().all(|v| plane.distance(&v.x) >= 0.0) {
                continue;
            }
            next_poly.clear();
            let n = poly.len();
            for s in 0..n {
                let cur = poly[s];
                let nxt = poly[(s + 1) % n];
                let (dc, dn) = (plane.distance(&cur.x), plane.distance(&nxt.x));
                let crossing = (dc > 0.0 && dn < 0.0) || (dc < 0.0 && dn > 0.0);
                let cut = || -> (Label, [f64; 3]) {
                    match cur.next {
                        Support::Edge(a, b) => {
                            let (a, b) = if a < b { (a, b) } else { (b, a) };
                            let (xa, xb) = (pos(a), pos(b));
                            let mut x = interpolate(plane, xa, xb);
                            snap(&mut x, Some(pi));
                            (Label::Cut(a, b, pi as u8), x)
                        }
                        Support::Plane => {
                            let mut x = interpolate(plane, cur.x, nxt.x);
                            snap(&mut x, Some(pi));
                            (Label::Corner(t, corners), x)
                        }
                    }
                };
                if dc >= 0.0 {
                    if crossing {
                        next_poly.push(cur);
                        let (label, x) = cut();
                        next_poly.push(PolyVertex { label, x, next: Support::Plane });
                    } else if dn < 0.0 {
                        // cur is on the plane and the polygon leaves here.
                        next_poly.push(PolyVertex { next: Support::Plane, ..cur });
                    } else {
                        next_poly.push(cur);
                    }
                } else if crossing {
                    let (label, x) = cut();
                    next_poly.push(PolyVertex { label, x, next: cur.next });
                }
                if crossing && matches!(cur.next, Support::Plane) {
                    corners += 1;
                }
            }
            std::mem::swap(&mut poly, &mut next_poly);
            if poly.len() < 3 {
                break;
            }
        }
        if poly.len() < 3 {
            continue;
        }
        let mut fan = Vec::with_capacity(poly.len());
        for v in &poly {
            fan.push(id_of(v.label, v.x, &mut vertices)?);
        }
        for s in 1..fan.len() - 1 {
            triangles.push([fan[0], fan[s], fan[s + 1]]);
        }
    }
    Ok(compact(&vertices, &triangles))
}

/// The point where segment `a`-`b` crosses `plane`, its plane coordinate set
/// exactly to the plane value.
fn interpolate(plane: &Plane, a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let (da, db) = (plane.distance(&a), plane.distance(&b));
    let t = if da != db { (da / (da - db)).clamp(0.0, 1.0) } else { 0.5 };
    let mut x = [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])];
    x[plane.axis] = plane.value;
    x
}

/// Drops unused vertices, renumbering by first use.
pub(super) fn compact(vertices: &[[f64; 3]], triangles: &[[u32; 3]]) -> Surface {
    let mut map = vec![u32::MAX; vertices.len()];
    let mut out_v = Vec::new();
    let mut out_t = Vec::with_capacity(triangles.len());
    for tri in triangles {
        let mut t = [0u32; 3];
        for (slot, &v) in t.iter_mut().zip(tri) {
            let m = &mut map[v as usize];
            if *m == u32::MAX {
                *m = out_v.len() as u32;
                out_v.push(vertices[v as usize]);
            }
            *slot = *m;
        }
        out_t.push(t);
    }
    Surface { vertices: out_v, triangles: out_t }
}
