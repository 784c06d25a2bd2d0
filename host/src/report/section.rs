//! One key frame's section: its images with the overlay, the behaviour and motion figures,
//! the QA graph, and the QAs in answering order beside their ground truth.

use super::escape::Esc;
use super::figures::{behavior as sentence, metres};
use super::graph_svg::{write_graph, STAGE_LABELS};
use super::image;
use super::order::{answering_order, id_index, stage_index};
use super::outcome::Outcome;
use super::overlay::{self, Track};
use crate::agent::behavior::BehaviorSource;
use crate::agent::motion::MotionRecord;
use crate::agent::record::{BehaviorRecord, FrameRecord};
use drivelm_core::motion::GuardFlags;
use std::fmt::Write;
use std::path::Path;

/// On-page scale of the generator's 256 px views: at 1:1 their labels are unreadable.
const BEV_SCALE: u32 = 2;
/// Widest an image is shown, px: a 1600 px camera image fits beside the figures.
const MAX_VIEW_WIDTH: u32 = 720;
/// Waypoints read for L2 at 1, 2 and 3 s (steps 2, 4, 6 of 0.5 s, as the planning metrics
/// of `drivelm_core::metrics::planning` read them).
const L2_STEPS: [usize; 3] = [1, 3, 5];

/// The guard's flags, spelled out.
const GUARD_FLAGS: [(u8, &str); 6] = [
    (
        GuardFlags::SPEED_MISMATCH,
        "speed mismatch: the model's speed bin differs from the one it was told",
    ),
    (
        GuardFlags::STEER_MISMATCH,
        "steering mismatch: the model's steering bin differs from the one it was told",
    ),
    (
        GuardFlags::COLLISION_PREDICTED,
        "collision predicted: the model's plan hits an agent's forecast",
    ),
    (
        GuardFlags::FALLBACK,
        "fallback: the guard replaced the model's plan by braking along its path",
    ),
    (
        GuardFlags::FALLBACK_COLLIDES,
        "fallback collides: even the hardest braking hits a forecast",
    ),
    (
        GuardFlags::STOP_LINE,
        "stop line: the guard held the plan short of a stop sign's line",
    ),
];

/// Writes the section of record `r`, frame `k` (1-based) of `total`.
pub fn write_section(out: &mut String, r: &FrameRecord, anchor: &str, k: usize, total: usize) {
    let _ = write!(
        out,
        r##"<section class="frame" id="{anchor}"><h2><a href="#{anchor}">Frame {k} of {total}</a> <span class="badge {}">{}</span></h2><p class="ids">scene <code>{}</code> frame <code>{}</code> &middot; {} QAs &middot; <a href="#summary">summary</a></p>"##,
        if r.complete { "ok" } else { "err" },
        if r.complete { "complete" } else { "incomplete" },
        Esc(&r.scene),
        Esc(&r.frame),
        r.qas.len()
    );
    out.push_str(r#"<div class="body"><div class="views">"#);
    views(out, r);
    out.push_str(r#"</div><div class="facts">"#);
    behavior(out, r);
    motion(out, r.motion.as_ref(), r.seconds.motion);
    objects(out, r);
    if !r.issues.is_empty() {
        out.push_str("<h3>Input issues</h3><ul>");
        for i in &r.issues {
            let _ = write!(out, "<li>{}</li>", Esc(i));
        }
        out.push_str("</ul>");
    }
    out.push_str("</div></div>");
    let order = answering_order(r);
    out.push_str(
        r#"<h3>QA graph</h3><p class="legend"><span class="sw n-ok"></span>exact <span class="sw n-wrong"></span>mismatch <span class="sw n-err"></span>error item &middot; edges: <span class="ln e-link"></span>link <span class="ln e-object"></span>same object <span class="ln e-stage"></span>stage (B on every P1-P3 QA); parents sit left of their children, or above them within a stage</p><div class="scroll">"#,
    );
    write_graph(out, anchor, &r.qas, &r.edges, &order);
    out.push_str("</div>");
    qa_table(out, r, anchor, &order);
    out.push_str("</section>");
}

fn views(out: &mut String, r: &FrameRecord) {
    if r.images.is_empty() {
        out.push_str(r#"<div class="missing">no image recorded for this frame</div>"#);
    }
    let mut drawn = false;
    for img in &r.images {
        match image::embed(Path::new(&img.path)) {
            Ok(e) => {
                let bev = overlay::is_bev(e.width, e.height);
                let tracks: Vec<Track> = match (&r.motion, bev) {
                    (Some(m), true) => overlay::tracks(m),
                    _ => Vec::new(),
                };
                drawn |= !tracks.is_empty();
                let shown = if bev {
                    e.width * BEV_SCALE
                } else {
                    e.width.min(MAX_VIEW_WIDTH)
                };
                let _ = write!(
                    out,
                    r#"<figure class="view" style="width:{shown}px"><div class="canvas{}"><img src="{}" width="{}" height="{}" alt="{}">"#,
                    if bev { " px" } else { "" },
                    e.url,
                    e.width,
                    e.height,
                    Esc(&img.camera)
                );
                overlay::write_svg(out, e.width, e.height, &img.camera, &r.objects, &tracks);
                let _ = write!(
                    out,
                    "</div><figcaption>{} &middot; {}x{} px &middot; <code>{}</code></figcaption>",
                    Esc(&img.camera),
                    e.width,
                    e.height,
                    Esc(&img.path)
                );
                if !tracks.is_empty() {
                    out.push_str(r#"<p class="legend">"#);
                    for t in &tracks {
                        let _ = write!(
                            out,
                            r#"<span class="ln {}"></span>{} "#,
                            t.class,
                            Esc(t.label)
                        );
                    }
                    out.push_str(r#"<span class="sw ego"></span>ego &middot; <span class="sw obj"></span>c-tag centre and bbox</p>"#);
                }
            }
            Err(why) => {
                let _ = write!(
                    out,
                    r#"<figure class="view"><div class="missing">image missing: <code>{}</code><br><small>{}</small></div><figcaption>{}</figcaption>"#,
                    Esc(&img.path),
                    Esc(&why),
                    Esc(&img.camera)
                );
            }
        }
        out.push_str("</figure>");
    }
    if r.motion.is_some() && !drawn {
        out.push_str(
            r#"<p class="note">trajectories not drawn: this frame has no readable bird's-eye view (the only image the ego frame maps onto)</p>"#,
        );
    }
}

fn kv(out: &mut String, key: &str, value: &str) {
    let _ = write!(out, "<tr><th>{}</th><td>{}</td></tr>", Esc(key), Esc(value));
}

fn source(s: Option<BehaviorSource>) -> &'static str {
    match s {
        Some(BehaviorSource::Sentence) => "the DriveLM sentence",
        Some(BehaviorSource::Letter) => "an option letter of the question",
        Some(BehaviorSource::Phrases) => "speed and steering phrases in free text",
        None => "not read",
    }
}

fn verdict(b: &BehaviorRecord) -> &'static str {
    match (b.truth, b.predicted) {
        (None, _) => "not scored (no true behaviour)",
        (Some(_), None) => "unreadable (counted wrong)",
        (Some(t), Some(p)) => match (t.speed == p.speed, t.steer == p.steer) {
            (true, true) => "right (both bins)",
            (true, false) => "speed right, steering wrong",
            (false, true) => "steering right, speed wrong",
            (false, false) => "wrong (both bins)",
        },
    }
}

fn behavior(out: &mut String, r: &FrameRecord) {
    out.push_str("<h3>Behaviour</h3>");
    let Some(b) = &r.behavior else {
        out.push_str("<p>no behaviour QA in this frame</p>");
        return;
    };
    out.push_str(r#"<table class="kv">"#);
    kv(
        out,
        "true",
        &b.truth.as_ref().map_or("unknown".to_string(), sentence),
    );
    kv(
        out,
        "predicted",
        &b.predicted
            .as_ref()
            .map_or("unreadable".to_string(), sentence),
    );
    kv(out, "read from", source(b.source));
    kv(out, "result", verdict(b));
    if let Some(e) = &b.error {
        kv(out, "error", e);
    }
    let answer = r
        .qas
        .get(b.qa)
        .map_or("(the B QA is not in the record)", |q| {
            q.answer.as_deref().unwrap_or("(no answer)")
        });
    kv(out, "B answer", answer);
    out.push_str("</table>");
}

fn motion(out: &mut String, m: Option<&MotionRecord>, seconds: f64) {
    out.push_str("<h3>Motion</h3>");
    let Some(m) = m else {
        out.push_str("<p>no motion record (M skipped, or no motion data for this frame)</p>");
        return;
    };
    let (plan, truth) = (m.plan.points(), m.truth.points());
    let l2: Vec<String> = L2_STEPS
        .iter()
        .map(|&i| match (plan.get(i), truth.get(i)) {
            (Some(p), Some(t)) => metres(p.distance_f64(*t)),
            _ => "-".to_string(),
        })
        .collect();
    let g = m.guard;
    out.push_str(r#"<table class="kv">"#);
    kv(
        out,
        "told",
        &m.behavior
            .as_ref()
            .map_or("no behaviour (planned without one)".to_string(), sentence),
    );
    kv(out, "model's plan reads as", &sentence(&m.plan_behavior));
    kv(out, "L2 at 1 / 2 / 3 s, m", &l2.join(" / "));
    kv(
        out,
        "planned trajectory collides",
        if g.has(GuardFlags::FALLBACK_COLLIDES) {
            "yes: even the hardest braking fallback hits a forecast"
        } else if g.has(GuardFlags::FALLBACK) {
            "no: the guard replaced the model's colliding plan by braking"
        } else {
            "no collision with the agents' forecasts"
        },
    );
    kv(
        out,
        "model's own plan collides",
        if g.has(GuardFlags::COLLISION_PREDICTED) {
            "yes"
        } else {
            "no"
        },
    );
    let set: Vec<&str> = GUARD_FLAGS
        .iter()
        .filter(|(bit, _)| g.has(*bit))
        .map(|(_, text)| *text)
        .collect();
    let _ = write!(out, "<tr><th>guard flags ({:#04x})</th><td>", g.0);
    if set.is_empty() {
        out.push_str("none");
    } else {
        out.push_str("<ul>");
        for s in set {
            let _ = write!(out, "<li>{}</li>", Esc(s));
        }
        out.push_str("</ul>");
    }
    out.push_str("</td></tr>");
    kv(out, "planning seconds", &format!("{seconds:.6}"));
    out.push_str("</table>");
}

fn objects(out: &mut String, r: &FrameRecord) {
    if r.objects.is_empty() {
        return;
    }
    let _ = write!(
        out,
        "<h3>Objects ({})</h3><ul class=\"objects\">",
        r.objects.len()
    );
    for o in r.objects.iter() {
        let name = overlay::parse_tag(&o.tag).map_or(o.tag.as_str(), |t| t.name);
        let _ = write!(
            out,
            r#"<li title="{}"><code>{}</code> {}: {}</li>"#,
            Esc(&o.tag),
            Esc(name),
            Esc(&o.category),
            Esc(&o.description)
        );
    }
    out.push_str("</ul>");
}

fn qa_table(out: &mut String, r: &FrameRecord, anchor: &str, order: &[usize]) {
    let _ = write!(
        out,
        r#"<details class="qas" open><summary>QAs in answering order ({})</summary><table class="qa"><colgroup><col><col><col class="text"><col class="text"><col class="text"><col class="res"><col></colgroup><tr><th>#</th><th>stage</th><th>question</th><th>predicted</th><th>truth</th><th>result</th><th>context</th></tr>"#,
        r.qas.len()
    );
    for &p in order {
        let Some(q) = r.qas.get(p) else { continue };
        let o = Outcome::of(q);
        let tags = q.tags.as_ref().map_or(String::new(), |t| {
            let t: Vec<String> = t.iter().map(u8::to_string).collect();
            format!("<br><small>tags {}</small>", t.join(","))
        });
        let _ = write!(
            out,
            r#"<tr id="{anchor}-qa-{p}" class="r-{}"><td title="{}">{}</td><td>{}{tags}</td><td>{}</td><td>{}</td><td>{}</td><td class="res"><span class="mark">{}</span>"#,
            o.class(),
            Esc(&q.id),
            id_index(&q.id, p),
            STAGE_LABELS[stage_index(q.stage)],
            Esc(&q.question),
            Esc(q.answer.as_deref().unwrap_or("\u{2014}")),
            Esc(&q.truth),
            o.mark()
        );
        if let Outcome::Error(e) = o {
            let _ = write!(
                out,
                "<br><small>{}{}</small>",
                Esc(&e.message),
                if e.transient {
                    " (transient: a resumed run asks again)"
                } else {
                    ""
                }
            );
        }
        out.push_str("</td><td>");
        if q.context.is_empty() {
            out.push('\u{2014}');
        }
        for (n, &c) in q.context.iter().enumerate() {
            if n > 0 {
                out.push_str(", ");
            }
            match r.qas.get(c) {
                Some(parent) => {
                    let _ = write!(
                        out,
                        r##"<a href="#{anchor}-qa-{c}">{}</a>"##,
                        id_index(&parent.id, c)
                    );
                }
                None => {
                    let _ = write!(out, "?{c}");
                }
            }
        }
        out.push_str("</td></tr>");
    }
    out.push_str("</table></details>");
}
