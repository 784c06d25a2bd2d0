//! Sampled paths with arc length: lane centre lines, junction connectors and routes.

use super::geometry::{wrap_angle, P2};

/// A path sampled at (nearly) uniform arc-length spacing, with heading and curvature per
/// sample. Queries interpolate between samples, so they are continuous in `s`.
#[derive(Clone, Debug, Default)]
pub struct Polyline {
    pts: Vec<P2>,
    s: Vec<f64>,
    yaw: Vec<f64>,
    kappa: Vec<f64>,
}

impl Polyline {
    /// Resamples `raw` (at least two distinct points) every `step` metres.
    pub fn resampled(raw: &[P2], step: f64) -> Polyline {
        let mut cum = Vec::with_capacity(raw.len());
        let mut acc = 0.0;
        for (i, p) in raw.iter().enumerate() {
            if i > 0 {
                acc += p.dist(raw[i - 1]);
            }
            cum.push(acc);
        }
        let total = acc;
        let n = ((total / step).ceil() as usize).max(1);
        let mut pts = Vec::with_capacity(n + 1);
        let mut j = 0;
        for k in 0..=n {
            let s = total * k as f64 / n as f64;
            while j + 2 < raw.len() && cum[j + 1] < s {
                j += 1;
            }
            let seg = (cum[j + 1] - cum[j]).max(1e-12);
            let t = ((s - cum[j]) / seg).clamp(0.0, 1.0);
            pts.push(raw[j].lerp(raw[j + 1], t));
        }
        Polyline::from_points(pts)
    }

    /// A path through `pts` as given (consecutive points must differ).
    pub fn from_points(pts: Vec<P2>) -> Polyline {
        let n = pts.len();
        let mut s = vec![0.0; n];
        for i in 1..n {
            s[i] = s[i - 1] + pts[i].dist(pts[i - 1]);
        }
        let mut yaw = vec![0.0; n];
        for i in 0..n {
            let a = pts[i.saturating_sub(1)];
            let b = pts[(i + 1).min(n - 1)];
            yaw[i] = (b - a).angle();
        }
        let mut kappa = vec![0.0; n];
        for i in 1..n.saturating_sub(1) {
            let ds = s[i + 1] - s[i - 1];
            if ds > 1e-9 {
                kappa[i] = wrap_angle(yaw[i + 1] - yaw[i - 1]) / ds;
            }
        }
        if n > 2 {
            kappa[0] = kappa[1];
            kappa[n - 1] = kappa[n - 2];
        }
        Polyline { pts, s, yaw, kappa }
    }

    /// Total length, metres.
    pub fn length(&self) -> f64 {
        self.s.last().copied().unwrap_or(0.0)
    }
    /// The samples.
    pub fn points(&self) -> &[P2] {
        &self.pts
    }
    /// Arc length of each sample.
    pub fn arc(&self) -> &[f64] {
        &self.s
    }
    /// Heading of each sample.
    pub fn yaws(&self) -> &[f64] {
        &self.yaw
    }
    /// Curvature of each sample (1/m, positive = turning left).
    pub fn curvatures(&self) -> &[f64] {
        &self.kappa
    }

    fn segment(&self, s: f64) -> (usize, f64) {
        let n = self.pts.len();
        if n < 2 {
            return (0, 0.0);
        }
        let s = s.clamp(0.0, self.length());
        let i = match self.s.binary_search_by(|v| v.total_cmp(&s)) {
            Ok(i) => i.min(n - 2),
            Err(i) => i.saturating_sub(1).min(n - 2),
        };
        let seg = (self.s[i + 1] - self.s[i]).max(1e-12);
        (i, ((s - self.s[i]) / seg).clamp(0.0, 1.0))
    }

    /// Position at arc length `s` (clamped to the path).
    pub fn point_at(&self, s: f64) -> P2 {
        let (i, t) = self.segment(s);
        if self.pts.len() < 2 {
            return self.pts.first().copied().unwrap_or_default();
        }
        self.pts[i].lerp(self.pts[i + 1], t)
    }
    /// Heading at arc length `s`.
    pub fn yaw_at(&self, s: f64) -> f64 {
        let (i, t) = self.segment(s);
        if self.pts.len() < 2 {
            return 0.0;
        }
        self.yaw[i] + wrap_angle(self.yaw[i + 1] - self.yaw[i]) * t
    }
    /// Curvature at arc length `s`.
    pub fn curvature_at(&self, s: f64) -> f64 {
        let (i, t) = self.segment(s);
        if self.pts.len() < 2 {
            return 0.0;
        }
        self.kappa[i] * (1.0 - t) + self.kappa[i + 1] * t
    }

    /// Projection of `p` onto the path, searching samples whose arc length lies in
    /// `[s_lo, s_hi]`: the arc length of the nearest point and the signed lateral offset
    /// (positive to the left).
    pub fn project(&self, p: P2, s_lo: f64, s_hi: f64) -> (f64, f64) {
        let n = self.pts.len();
        if n < 2 {
            return (0.0, 0.0);
        }
        let (i0, _) = self.segment(s_lo);
        let (i1, _) = self.segment(s_hi);
        let mut best = (f64::INFINITY, 0.0, 0.0);
        for i in i0..=i1.min(n - 2) {
            let a = self.pts[i];
            let b = self.pts[i + 1];
            let ab = b - a;
            let len2 = ab.dot(ab).max(1e-12);
            let t = ((p - a).dot(ab) / len2).clamp(0.0, 1.0);
            let q = a.lerp(b, t);
            let d2 = (p - q).dot(p - q);
            if d2 < best.0 {
                let lateral = ab.unit().cross(p - a);
                best = (d2, self.s[i] + t * (self.s[i + 1] - self.s[i]), lateral);
            }
        }
        (best.1, best.2)
    }

    /// The same path offset sideways by `offset` metres (positive to the left).
    pub fn offset(&self, offset: f64) -> Polyline {
        let pts = self
            .pts
            .iter()
            .zip(&self.yaw)
            .map(|(p, y)| *p + P2::from_angle(*y).left() * offset)
            .collect();
        Polyline::from_points(pts)
    }

    /// The path walked backwards.
    pub fn reversed(&self) -> Polyline {
        let mut pts = self.pts.clone();
        pts.reverse();
        Polyline::from_points(pts)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn circle_curvature_and_projection() {
        let r = 20.0;
        let raw: Vec<P2> = (0..=90)
            .map(|k| {
                let a = (k as f64).to_radians();
                P2::new(r * a.cos(), r * a.sin())
            })
            .collect();
        let p = Polyline::resampled(&raw, 0.5);
        assert!((p.length() - r * std::f64::consts::FRAC_PI_2).abs() < 0.05);
        let mid = p.length() / 2.0;
        assert!((p.curvature_at(mid) - 1.0 / r).abs() < 2e-3);
        let q = p.point_at(mid) * 1.1; // outside the circle: to the right of a CCW path
        let (s, lat) = p.project(q, 0.0, p.length());
        assert!(
            (s - mid).abs() < 0.1 && (lat + 2.0).abs() < 0.05,
            "{s} {lat}"
        );
    }
}
