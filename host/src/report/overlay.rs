//! The SVG drawn over a frame image, in the image's own pixels: each c-tagged object of the
//! image's camera (a marker at the tag's pixel centre, its label and its bbox) and, on a
//! generated bird's-eye view, the ego's trajectories (planned, the model's own when the
//! guard changed it, and the true future) as polylines from the ego through the waypoints.

use super::escape::Esc;
use crate::agent::motion::MotionRecord;
use crate::agent::record::ObjectRecord;
use crate::gvqa_gen::bev;
use drivelm_core::Trajectory;
use std::fmt::Write;

/// A c-tag's parts: `<c1,CAM_FRONT,72.0,194.5>`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TagPoint<'a> {
    /// `c1`.
    pub name: &'a str,
    /// The camera whose image the centre is in.
    pub camera: &'a str,
    /// Pixel column of the object's centre.
    pub x: f64,
    /// Pixel row.
    pub y: f64,
}

/// Reads a c-tag, `None` when it is not of the form `<cN,CAMERA,x,y>` with finite numbers.
pub fn parse_tag(tag: &str) -> Option<TagPoint<'_>> {
    let inner = tag.strip_prefix('<')?.strip_suffix('>')?;
    let mut parts = inner.split(',');
    let (name, camera, x, y) = (parts.next()?, parts.next()?, parts.next()?, parts.next()?);
    if parts.next().is_some() || !name.starts_with('c') {
        return None;
    }
    let (x, y): (f64, f64) = (x.trim().parse().ok()?, y.trim().parse().ok()?);
    (x.is_finite() && y.is_finite()).then_some(TagPoint { name, camera, x, y })
}

/// Whether an image of this size is the generator's bird's-eye view, the only image the
/// ego frame maps onto (motion records exist for generated data only).
pub fn is_bev(width: u32, height: u32) -> bool {
    usize::try_from(width).is_ok_and(|w| w == bev::IMAGE_SIZE)
        && usize::try_from(height).is_ok_and(|h| h == bev::IMAGE_SIZE)
}

/// The pixels of a trajectory on the bird's-eye view: the ego (the origin, not a waypoint)
/// first, then every waypoint.
pub fn track_pixels(t: &Trajectory) -> Vec<(f64, f64)> {
    std::iter::once(bev::to_pixel([0.0, 0.0]))
        .chain(
            t.points()
                .iter()
                .map(|p| bev::to_pixel([f64::from(p.x), f64::from(p.y)])),
        )
        .collect()
}

/// One trajectory to draw.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    /// Legend text.
    pub label: &'static str,
    /// CSS class (its colour and dash).
    pub class: &'static str,
    /// Line width relative to the plan's: the true future is a wide band under the plans,
    /// so that it stays visible where a good plan covers it.
    pub width: f64,
    /// Pixels, the ego first.
    pub points: Vec<(f64, f64)>,
}

/// The trajectories of a motion record, drawn in this order (the plan last, on top): the
/// true future, the model's own plan when the guard replaced it, the planned trajectory.
pub fn tracks(m: &MotionRecord) -> Vec<Track> {
    let mut out = vec![Track {
        label: "true future",
        class: "tr-truth",
        width: 2.6,
        points: track_pixels(&m.truth),
    }];
    if m.model_plan != m.plan {
        out.push(Track {
            label: "model's own plan (before the guard)",
            class: "tr-model",
            width: 1.0,
            points: track_pixels(&m.model_plan),
        });
    }
    out.push(Track {
        label: "planned (guard output)",
        class: "tr-plan",
        width: 1.0,
        points: track_pixels(&m.plan),
    });
    out
}

/// Image side the overlay's line widths and font are tuned for (the generator's 256 px):
/// larger images (a 1600 px camera image) get proportionally larger marks, so they look
/// the same once the image is scaled to the page.
const REFERENCE_SIDE: f64 = 256.0;

/// Writes the overlay of an image `width` x `height` pixels: the objects whose c-tag names
/// `camera`, and `tracks`.
pub fn write_svg(
    out: &mut String,
    width: u32,
    height: u32,
    camera: &str,
    objects: &[ObjectRecord],
    tracks: &[Track],
) {
    let u = f64::from(width.max(height)) / REFERENCE_SIDE;
    let _ = write!(
        out,
        r#"<svg class="overlay" viewBox="0 0 {width} {height}" preserveAspectRatio="none" xmlns="http://www.w3.org/2000/svg" role="img" aria-label="overlay">"#
    );
    for o in objects {
        let Some(t) = parse_tag(&o.tag).filter(|t| t.camera == camera) else {
            continue;
        };
        let _ = write!(
            out,
            r#"<g class="obj"><title>{}</title>"#,
            Esc(&format!("{} {}: {}", o.tag, o.category, o.description))
        );
        if let [x0, y0, x1, y1] = o.bbox[..] {
            if [x0, y0, x1, y1].iter().all(|v| v.is_finite()) && x1 > x0 && y1 > y0 {
                let _ = write!(
                    out,
                    r#"<rect x="{x0:.2}" y="{y0:.2}" width="{:.2}" height="{:.2}" stroke-width="{:.2}"/>"#,
                    x1 - x0,
                    y1 - y0,
                    0.8 * u
                );
            }
        }
        let _ = write!(
            out,
            r#"<circle cx="{:.2}" cy="{:.2}" r="{:.2}" stroke-width="{:.2}"/><text x="{:.2}" y="{:.2}" font-size="{:.2}" stroke-width="{:.2}">{}</text></g>"#,
            t.x,
            t.y,
            2.5 * u,
            1.0 * u,
            t.x + 3.5 * u,
            t.y - 3.0 * u,
            9.0 * u,
            2.0 * u,
            Esc(t.name)
        );
    }
    for tr in tracks {
        let pts: Vec<String> = tr
            .points
            .iter()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .map(|(x, y)| format!("{x:.2},{y:.2}"))
            .collect();
        let _ = write!(
            out,
            r#"<g class="{}"><title>{}</title><polyline points="{}" stroke-width="{:.2}"/>"#,
            Esc(tr.class),
            Esc(tr.label),
            pts.join(" "),
            1.4 * tr.width * u
        );
        for (x, y) in tr.points.iter().skip(1) {
            let _ = write!(
                out,
                r#"<circle cx="{x:.2}" cy="{y:.2}" r="{:.2}"/>"#,
                (0.7 * tr.width + 0.5) * u
            );
        }
        out.push_str("</g>");
    }
    if !tracks.is_empty() {
        let (x, y) = bev::to_pixel([0.0, 0.0]);
        let _ = write!(
            out,
            r#"<circle class="ego" cx="{x:.2}" cy="{y:.2}" r="{:.2}"><title>ego (rear axle)</title></circle>"#,
            2.2 * u
        );
    }
    out.push_str("</svg>");
}

#[cfg(test)]
mod tests {
    use super::*;
    use drivelm_core::behavior::{Behavior, SpeedBin, SteerBin};
    use drivelm_core::motion::GuardFlags;

    #[test]
    fn tags_parse_and_malformed_ones_do_not() {
        let t = parse_tag("<c1,CAM_FRONT,72.0,194.5>").unwrap();
        assert_eq!(
            (t.name, t.camera, t.x, t.y),
            ("c1", "CAM_FRONT", 72.0, 194.5)
        );
        assert_eq!(parse_tag("<c1,CAM_FRONT,72.0>"), None);
        assert_eq!(parse_tag("<c1,CAM_FRONT,72.0,1,2>"), None);
        assert_eq!(parse_tag("c1,CAM_FRONT,72.0,1"), None);
        assert_eq!(parse_tag("<c1,CAM_FRONT,NaN,1>"), None);
    }

    #[test]
    fn waypoints_map_to_bev_pixels_and_polylines_start_at_the_ego() {
        // 0.25 m per pixel, the rear axle at column 128, row 192, +y forward is up.
        let t = Trajectory::from_xy(&[
            [0.0, 2.0],
            [1.0, 4.0],
            [-2.0, 8.0],
            [0.0, 12.0],
            [0.0, 16.0],
            [4.0, 20.0],
        ])
        .unwrap();
        let px = track_pixels(&t);
        assert_eq!(px.len(), 7);
        assert_eq!(px[0], (128.0, 192.0));
        assert_eq!(px[1], (128.0, 184.0));
        assert_eq!(px[2], (132.0, 176.0));
        assert_eq!(px[3], (120.0, 160.0));
        assert_eq!(px[6], (144.0, 112.0));

        let m = MotionRecord {
            behavior: Some(Behavior::new(SpeedBin::Moderate, SteerBin::Straight)),
            plan: t,
            model_plan: t,
            plan_behavior: Behavior::new(SpeedBin::Moderate, SteerBin::Straight),
            guard: GuardFlags(0),
            truth: t,
        };
        // The model's plan is drawn only when the guard changed it.
        let classes: Vec<&str> = tracks(&m).iter().map(|t| t.class).collect();
        assert_eq!(classes, ["tr-truth", "tr-plan"]);
        let mut svg = String::new();
        write_svg(&mut svg, 256, 256, "CAM_FRONT", &[], &tracks(&m));
        assert!(svg.contains(r#"viewBox="0 0 256 256""#));
        assert!(svg.contains(r#"points="128.00,192.00 128.00,184.00 132.00,176.00"#));
    }

    #[test]
    fn objects_of_other_cameras_are_not_drawn_and_text_is_escaped() {
        let o = |tag: &str| ObjectRecord {
            tag: tag.to_string(),
            category: "Vehicle".to_string(),
            description: "A <red> & \"fast\" car.".to_string(),
            bbox: vec![10.0, 20.0, 30.0, 50.0],
        };
        let mut svg = String::new();
        write_svg(
            &mut svg,
            1600,
            900,
            "CAM_FRONT",
            &[o("<c1,CAM_FRONT,20.0,35.0>"), o("<c2,CAM_BACK,5.0,5.0>")],
            &[],
        );
        assert_eq!(svg.matches("<circle").count(), 1);
        assert!(svg.contains(r#"<rect x="10.00" y="20.00" width="20.00" height="30.00""#));
        assert!(svg.contains("A &lt;red&gt; &amp; &quot;fast&quot; car."));
        assert!(!svg.contains("class=\"ego\""));
    }
}
