//! The bird's-eye-view raster of a key frame: 256 x 256 pixels, heading up, in the frame
//! view's [`Sensor`] setup (by default 0.25 m per pixel, the ego's rear axle at column 128,
//! row 192: 48 m visible ahead, 16 m behind). Roads, sidewalks, lane markings, stop lines,
//! crosswalks, lights in their colour, stop signs, cones; agents as boxes filled with their
//! paint and outlined by class.

use super::sensor::{Palette, Sensor};
use super::view::{light_position, FrameView};
use crate::sim::actor::{ActorClass, ActorState, PAINTS};
use crate::sim::geometry::{EgoFrame, P2};
use crate::sim::network::{
    Control, LightState, Network, CROSSWALK_WIDTH, LANE_WIDTH, SIDEWALK_WIDTH,
};

/// Image side, pixels.
pub const IMAGE_SIZE: usize = 256;

/// Pixel `(column, row)` of an ego-frame point in the default setup (the one the report's
/// overlays draw in).
pub fn to_pixel(p: [f64; 2]) -> (f64, f64) {
    Sensor::DEFAULT.to_pixel(p)
}

/// Outline colour of a class.
pub fn class_colour(c: ActorClass) -> [u8; 3] {
    match c {
        ActorClass::Car => [0, 230, 230],
        ActorClass::Van => [230, 0, 230],
        ActorClass::Truck => [255, 140, 0],
        ActorClass::Bicycle => [0, 230, 0],
        ActorClass::Motorcycle => [250, 250, 0],
        ActorClass::Pedestrian => [255, 60, 160],
        ActorClass::TrafficCone => [255, 110, 0],
        ActorClass::ConstructionWarning => [255, 170, 0],
    }
}

fn light_colour(s: LightState) -> [u8; 3] {
    match s {
        LightState::Green => [40, 230, 60],
        LightState::Yellow => [250, 210, 0],
        LightState::Red => [240, 30, 30],
    }
}

/// An RGB canvas.
pub struct Canvas {
    px: Vec<u8>,
    frame: EgoFrame,
    sensor: Sensor,
}

impl Canvas {
    fn new(frame: EgoFrame, sensor: Sensor) -> Canvas {
        let mut px = Vec::with_capacity(IMAGE_SIZE * IMAGE_SIZE * 3);
        for _ in 0..IMAGE_SIZE * IMAGE_SIZE {
            px.extend_from_slice(&sensor.palette.ground);
        }
        Canvas { px, frame, sensor }
    }

    fn pix(&self, p: P2) -> (f64, f64) {
        self.sensor.to_pixel(self.frame.point(p))
    }

    /// Fills a convex polygon given in world coordinates (pixel centres inside are set).
    fn fill(&mut self, poly: &[P2], rgb: [u8; 3]) {
        let pts: Vec<(f64, f64)> = poly.iter().map(|p| self.pix(*p)).collect();
        let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
        for p in &pts {
            y0 = y0.min(p.1);
            y1 = y1.max(p.1);
        }
        let n = IMAGE_SIZE as f64;
        if y1 < 0.0 || y0 >= n {
            return;
        }
        let r0 = (y0 - 0.5).ceil().max(0.0) as usize;
        let r1 = ((y1 - 0.5).floor().min(n - 1.0)).max(-1.0);
        if r1 < 0.0 {
            return;
        }
        for r in r0..=(r1 as usize) {
            let yc = r as f64 + 0.5;
            let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
            for i in 0..pts.len() {
                let a = pts[i];
                let b = pts[(i + 1) % pts.len()];
                if (a.1 <= yc && b.1 > yc) || (b.1 <= yc && a.1 > yc) {
                    let x = a.0 + (yc - a.1) / (b.1 - a.1) * (b.0 - a.0);
                    x0 = x0.min(x);
                    x1 = x1.max(x);
                }
            }
            if x0 > x1 {
                continue;
            }
            let c0 = (x0 - 0.5).ceil().max(0.0) as usize;
            let c1 = (x1 - 0.5).floor().min(n - 1.0);
            if c1 < 0.0 {
                continue;
            }
            for c in c0..=(c1 as usize) {
                let i = (r * IMAGE_SIZE + c) * 3;
                self.px[i..i + 3].copy_from_slice(&rgb);
            }
        }
    }

    /// A thick segment.
    fn line(&mut self, a: P2, b: P2, width: f64, rgb: [u8; 3]) {
        let d = b - a;
        if d.norm() < 1e-6 {
            return;
        }
        // At least a pixel wide, so thin markings never vanish between pixel centres.
        let n = d.unit().left() * (0.5 * width.max(self.sensor.metres_per_pixel * 1.1));
        self.fill(&[a - n, b - n, b + n, a + n], rgb);
    }

    fn disc(&mut self, c: P2, r: f64, rgb: [u8; 3]) {
        let poly: Vec<P2> = (0..12)
            .map(|k| c + P2::from_angle(k as f64 * std::f64::consts::TAU / 12.0) * r)
            .collect();
        self.fill(&poly, rgb);
    }

    fn agent(&mut self, a: &ActorState, fill: [u8; 3]) {
        let fp = a.footprint();
        let outline = class_colour(a.class);
        self.fill(&fp.corners(), outline);
        let inner = crate::sim::geometry::WorldBox {
            length: (fp.length - 0.5).max(0.2),
            width: (fp.width - 0.5).max(0.2),
            ..fp
        };
        self.fill(&inner.corners(), fill);
        // The front edge in white shows the heading.
        let c = fp.corners();
        self.line(c[1], c[2], 0.3, self.sensor.palette.marking);
    }

    /// The raw RGB pixels, row-major.
    pub fn pixels(&self) -> &[u8] {
        &self.px
    }
}

fn near(frame: &EgoFrame, p: P2) -> bool {
    let q = frame.point(p);
    q[0].abs() < 60.0 && q[1] > -35.0 && q[1] < 70.0
}

/// Draws the static map.
fn draw_map(cv: &mut Canvas, net: &Network, t: f64) {
    let frame = cv.frame;
    let Palette {
        sidewalk,
        asphalt,
        marking,
        centre_line,
        ..
    } = cv.sensor.palette;
    // Sidewalks, then asphalt, of every road near the view.
    for pass in 0..2 {
        for r in &net.roads {
            let pts = r.center.points();
            let yaws = r.center.yaws();
            let step = 4;
            let mut i = 0;
            while i + step < pts.len() + step - 1 {
                let j = (i + step).min(pts.len() - 1);
                if j <= i {
                    break;
                }
                if near(&frame, pts[i]) || near(&frame, pts[j]) {
                    let (ra, la) = (r.half_width(true), r.half_width(false));
                    let extra = if pass == 0 { SIDEWALK_WIDTH } else { 0.0 };
                    let na = P2::from_angle(yaws[i]).left();
                    let nb = P2::from_angle(yaws[j]).left();
                    let poly = [
                        pts[i] - na * (ra + extra),
                        pts[j] - nb * (ra + extra),
                        pts[j] + nb * (la + extra),
                        pts[i] + na * (la + extra),
                    ];
                    cv.fill(&poly, if pass == 0 { sidewalk } else { asphalt });
                }
                i = j;
            }
        }
        for j in &net.junctions {
            if !near(&frame, j.center) {
                continue;
            }
            let h = j.stop_dist + if pass == 0 { SIDEWALK_WIDTH } else { 0.0 };
            let c = j.center;
            cv.fill(
                &[
                    c + P2::new(-h, -h),
                    c + P2::new(h, -h),
                    c + P2::new(h, h),
                    c + P2::new(-h, h),
                ],
                if pass == 0 { sidewalk } else { asphalt },
            );
        }
    }
    // Lane markings.
    for r in &net.roads {
        let pts = r.center.points();
        let yaws = r.center.yaws();
        let n = r.lanes_per_dir;
        for (k, w) in pts.windows(2).enumerate() {
            if !near(&frame, w[0]) {
                continue;
            }
            let na = P2::from_angle(yaws[k]).left();
            let nb = P2::from_angle(yaws[k + 1]).left();
            // Double solid yellow centre line.
            for off in [-0.18, 0.18] {
                cv.line(w[0] + na * off, w[1] + nb * off, 0.15, centre_line);
            }
            let s = r.center.arc()[k];
            let dash_on = (s % 6.0) < 3.0;
            for side in [-1.0, 1.0] {
                for lane in 1..n {
                    if dash_on {
                        let off = side * lane as f64 * LANE_WIDTH;
                        cv.line(w[0] + na * off, w[1] + nb * off, 0.15, marking);
                    }
                }
                let off = side * n as f64 * LANE_WIDTH;
                cv.line(w[0] + na * off, w[1] + nb * off, 0.15, marking);
            }
        }
    }
    // Closed-lane cones and warnings are drawn as actors; stop lines, crosswalks, signals.
    for j in &net.junctions {
        if !near(&frame, j.center) {
            continue;
        }
        for (arm_i, arm) in j.arms.iter().enumerate() {
            let Some(arm) = arm else { continue };
            let r = &net.roads[arm.road];
            let width = r.lanes_per_dir as f64 * LANE_WIDTH;
            let dir = arm.dir;
            let side = dir.left();
            // Crosswalk stripes across the whole road.
            let d0 = j.half;
            let mut x = -(width + 1.0);
            while x < width + 1.0 {
                let a = j.center + dir * d0 + side * x;
                let b = j.center + dir * (d0 + CROSSWALK_WIDTH) + side * x;
                cv.line(a, b, 0.5, marking);
                x += 1.2;
            }
            // Stop line over the incoming half (on the right when driving in, i.e. the
            // arm's right side seen from the centre).
            let sd = j.stop_dist - 0.2;
            let a = j.center + dir * sd;
            let b = j.center + dir * sd + side * width;
            cv.line(a, b, 0.4, marking);
            if let Some(lane) = arm.incoming.last() {
                let pos = light_position(&net.lanes[*lane]);
                match &j.control {
                    Control::Lights(plan) => {
                        cv.disc(pos, 1.1, [20, 20, 20]);
                        cv.disc(pos, 0.8, light_colour(plan.state(arm_i, t)));
                    }
                    Control::Stop => {
                        cv.disc(pos, 1.0, marking);
                        cv.disc(pos, 0.8, [200, 20, 20]);
                    }
                }
            }
        }
    }
}

/// Renders the bird's-eye view of a key frame.
pub fn render(v: &FrameView) -> Canvas {
    let mut cv = Canvas::new(v.ego_frame, v.sensor);
    draw_map(&mut cv, &v.ep.world.net, v.frame.t);
    for a in &v.frame.actors {
        if !near(&v.ego_frame, a.pose.pos) {
            continue;
        }
        let fill = match a.class {
            ActorClass::Pedestrian | ActorClass::TrafficCone | ActorClass::ConstructionWarning => {
                class_colour(a.class)
            }
            _ => PAINTS
                .get(a.paint as usize)
                .map(|p| p.rgb)
                .unwrap_or([128, 128, 128]),
        };
        cv.agent(a, fill);
    }
    let ego = v.frame.ego.state();
    cv.agent(&ego, v.sensor.palette.ego);
    cv
}

/// PNG bytes of a canvas (fast compression: the images are mostly flat colour).
pub fn encode_png(cv: &Canvas) -> anyhow::Result<Vec<u8>> {
    let mut out = Vec::with_capacity(32 * 1024);
    {
        let mut enc = png::Encoder::new(&mut out, IMAGE_SIZE as u32, IMAGE_SIZE as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        let mut w = enc.write_header()?;
        w.write_image_data(cv.pixels())?;
    }
    Ok(out)
}
