//! Small 2-D geometry helpers: convex polygon proximity (Box2D's sensor
//! overlap with polygon skins) and point-in-polygon tests.

/// Signed area ×2 of a polygon (positive = counter-clockwise), m².
pub fn signed_area2(p: &[[f64; 2]]) -> f64 {
    let n = p.len();
    let mut a = 0.0;
    for i in 0..n {
        let q = p[i];
        let r = p[(i + 1) % n];
        a += q[0] * r[1] - r[0] * q[1];
    }
    a
}

/// Largest separation of `b` from `a` along `a`'s outward edge normals, metres
/// (≤ 0 means no separating axis among `a`'s edges).
fn max_separation(a: &[[f64; 2]], b: &[[f64; 2]]) -> f64 {
    let n = a.len();
    let ccw = signed_area2(a) >= 0.0;
    let mut best = f64::NEG_INFINITY;
    for i in 0..n {
        let p = a[i];
        let q = a[(i + 1) % n];
        let (ex, ey) = (q[0] - p[0], q[1] - p[1]);
        let len = ex.hypot(ey);
        if len == 0.0 {
            continue;
        }
        // Outward normal: (ey, -ex) for counter-clockwise polygons.
        let (nx, ny) = if ccw {
            (ey / len, -ex / len)
        } else {
            (-ey / len, ex / len)
        };
        let mut m = f64::INFINITY;
        for v in b {
            m = m.min(nx * (v[0] - p[0]) + ny * (v[1] - p[1]));
        }
        best = best.max(m);
    }
    best
}

fn point_segment_dist2(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
    let l2 = ex * ex + ey * ey;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let dx = a[0] + t * ex - p[0];
    let dy = a[1] + t * ey - p[1];
    dx * dx + dy * dy
}

/// True if convex polygons `a` and `b` overlap or lie closer than `margin` metres.
pub fn convex_touching(a: &[[f64; 2]], b: &[[f64; 2]], margin: f64) -> bool {
    let s = max_separation(a, b).max(max_separation(b, a));
    if s > margin {
        return false;
    }
    if s <= 0.0 {
        return true;
    }
    let m2 = margin * margin;
    for (x, y) in [(a, b), (b, a)] {
        let n = y.len();
        for &p in x {
            for i in 0..n {
                if point_segment_dist2(p, y[i], y[(i + 1) % n]) < m2 {
                    return true;
                }
            }
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn touching_with_margin() {
        let a = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let b = [[1.015, 0.0], [2.0, 0.0], [2.0, 1.0], [1.015, 1.0]];
        assert!(convex_touching(&a, &b, 0.02));
        let c = [[1.025, 0.0], [2.0, 0.0], [2.0, 1.0], [1.025, 1.0]];
        assert!(!convex_touching(&a, &c, 0.02));
        // corner to corner, 0.015 apart on each axis: distance 0.0212 > 0.02
        let d = [[1.015, 1.015], [2.0, 1.015], [2.0, 2.0], [1.015, 2.0]];
        assert!(!convex_touching(&a, &d, 0.02));
        let e = [[0.5, 0.5], [0.6, 0.5], [0.6, 0.6]];
        assert!(convex_touching(&a, &e, 0.02));
    }
}
