//! The page's first section: the run's settings, the stage table, behaviour accuracy with
//! its confusion matrices, the motion metrics, the challenge scores, and the frames with
//! problems (linked to their sections when shown).

use super::escape::Esc;
use super::figures::{fig, metres, pct};
use super::load::{Challenge, RunData};
use super::order::id_index;
use super::scores::ChallengeView;
use crate::agent::record::{ErrorKind, FrameRecord};
use crate::agent::summary::RunSummary;
use crate::eval::missing::Part;
use drivelm_core::behavior::{SpeedBin, SteerBin};
use std::fmt::Write;

/// Problems listed per frame; the rest are counted (a failing backend fails every QA of a
/// frame, and the frame's own section lists them all).
const LISTED_PROBLEMS: usize = 4;

/// Writes the summary section. `anchors` are the ids of every record's section, the first
/// `shown` of which are on the page.
pub fn write_overview(out: &mut String, run: &RunData, anchors: &[String], shown: usize) {
    out.push_str(r#"<section class="summary" id="summary"><h2>Summary</h2>"#);
    let _ = write!(
        out,
        r#"<p class="shown">showing {shown} of {} frames</p>"#,
        run.records.len()
    );
    for n in &run.notes {
        let _ = write!(out, r#"<p class="note">{}</p>"#, Esc(n));
    }
    out.push_str(r#"<div class="grid">"#);
    settings(out, run);
    stages(out, &run.summary);
    out.push_str(r#"</div><div class="grid">"#);
    behavior(out, &run.summary);
    motion(out, &run.summary);
    out.push_str(r#"</div><div class="grid">"#);
    challenge(out, &run.challenge);
    problems(out, &run.records, anchors, shown);
    out.push_str("</div>");
    frame_index(out, &run.records, anchors, shown);
    out.push_str("</section>");
}

fn row(out: &mut String, key: &str, value: &str) {
    let _ = write!(out, "<tr><th>{}</th><td>{}</td></tr>", Esc(key), Esc(value));
}

fn settings(out: &mut String, run: &RunData) {
    let c = &run.config;
    out.push_str(r#"<div class="box"><h3>Run</h3><table class="kv">"#);
    row(out, "folder", &run.dir.display().to_string());
    row(out, "data", &c.data);
    row(out, "backend", &c.backend);
    row(out, "context", c.context.name());
    row(out, "questions", &c.questions);
    row(
        out,
        "motion container",
        c.container.as_deref().unwrap_or("none (M skipped)"),
    );
    row(out, "system message", c.system.as_deref().unwrap_or("none"));
    row(out, "images", &c.images);
    let s = &run.summary;
    row(
        out,
        "frames",
        &format!(
            "{} ({} complete, {} with input issues)",
            s.frames, s.complete_frames, s.frames_with_issues
        ),
    );
    out.push_str("</table></div>");
}

fn stages(out: &mut String, s: &RunSummary) {
    out.push_str(
        r#"<div class="box"><h3>Stages</h3><table class="num"><tr><th>stage</th><th>QAs</th><th>answered</th><th>failed</th><th>not asked</th><th>exact %</th><th>backend s</th><th>prompt tok</th><th>answer tok</th></tr>"#,
    );
    let mut total = [0usize; 4];
    let (mut secs, mut tok) = (0.0, [0u64; 2]);
    for st in &s.stages {
        let _ = write!(
            out,
            "<tr><th>{}</th><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.3}</td><td>{}</td><td>{}</td></tr>",
            st.stage.key(),
            st.qas,
            st.answered,
            st.failed,
            st.not_asked,
            pct(st.exact),
            st.seconds,
            st.prompt_tokens,
            st.completion_tokens
        );
        for (t, v) in total
            .iter_mut()
            .zip([st.qas, st.answered, st.failed, st.not_asked])
        {
            *t += v;
        }
        secs += st.seconds;
        tok[0] += st.prompt_tokens;
        tok[1] += st.completion_tokens;
    }
    let exact: f64 = s
        .stages
        .iter()
        .map(|st| st.exact.unwrap_or(0.0) * st.qas as f64)
        .sum();
    let _ = write!(
        out,
        r#"<tr class="total"><th>all</th><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{secs:.3}</td><td>{}</td><td>{}</td></tr></table></div>"#,
        total[0],
        total[1],
        total[2],
        total[3],
        pct((total[0] > 0).then(|| exact / total[0] as f64)),
        tok[0],
        tok[1]
    );
}

fn confusion(out: &mut String, title: &str, names: [&str; 5], m: &[[u64; 5]; 5]) {
    let _ = write!(
        out,
        r#"<table class="num confusion"><caption>{title}: rows true, columns predicted</caption><tr><th></th>"#
    );
    for n in names {
        let _ = write!(out, "<th>{n}</th>");
    }
    out.push_str("</tr>");
    for (i, (n, r)) in names.iter().zip(m).enumerate() {
        let _ = write!(out, "<tr><th>{n}</th>");
        for (j, v) in r.iter().enumerate() {
            let class = match (i == j, *v == 0) {
                (true, _) => " class=\"diag\"",
                (false, true) => " class=\"zero\"",
                (false, false) => " class=\"off\"",
            };
            let _ = write!(out, "<td{class}>{v}</td>");
        }
        out.push_str("</tr>");
    }
    out.push_str("</table>");
}

fn behavior(out: &mut String, s: &RunSummary) {
    let b = &s.behavior;
    let a = b.accuracy;
    out.push_str(r#"<div class="box"><h3>Behaviour</h3><table class="kv">"#);
    row(
        out,
        "frames",
        &format!("{} ({} unreadable, counted wrong)", b.frames, b.unreadable),
    );
    row(
        out,
        "overall / speed / steering %",
        &format!(
            "{} / {} / {}",
            pct(a.map(|a| a.overall)),
            pct(a.map(|a| a.speed)),
            pct(a.map(|a| a.steer))
        ),
    );
    out.push_str("</table>");
    confusion(
        out,
        "speed",
        SpeedBin::ALL.map(SpeedBin::name),
        &b.counts.speed_confusion,
    );
    confusion(
        out,
        "steering",
        SteerBin::ALL.map(SteerBin::name),
        &b.counts.steer_confusion,
    );
    out.push_str("</div>");
}

fn motion(out: &mut String, s: &RunSummary) {
    out.push_str(r#"<div class="box"><h3>Motion</h3>"#);
    let Some(m) = &s.motion else {
        out.push_str(
            "<p>not computed: no frame was planned (M skipped, no motion records in the data, \
             or the data file was unreadable; see the notes above)</p></div>",
        );
        return;
    };
    let p = &m.planning;
    let at = |v: [f64; 3]| {
        format!(
            "{} / {} / {}",
            pct(Some(v[0])),
            pct(Some(v[1])),
            pct(Some(v[2]))
        )
    };
    out.push_str(r#"<table class="kv">"#);
    row(out, "frames planned", &p.frames.to_string());
    row(
        out,
        "L2 at 1 / 2 / 3 s, m",
        &format!(
            "{} / {} / {}",
            metres(p.l2[0]),
            metres(p.l2[1]),
            metres(p.l2[2])
        ),
    );
    row(out, "avg L2 (mean of 1 / 2 / 3 s), m", &metres(p.avg_l2));
    row(out, "ADE (mean over the 6 waypoints), m", &metres(p.ade));
    row(out, "FDE, m", &metres(p.fde));
    row(
        out,
        "box collision % (the simulator's footprint, every agent), 1 / 2 / 3 s (mean)",
        &format!("{} ({})", at(p.collision), pct(Some(p.collision_mean))),
    );
    row(
        out,
        "grid collision % (UniAD's: vehicles, its ego box), 1 / 2 / 3 s (mean)",
        &match (p.uniad_box, p.uniad_box_mean) {
            (Some(v), Some(mean)) => format!("{} ({})", at(v), pct(Some(mean))),
            _ => "not computed (no frame has an occupancy grid)".to_string(),
        },
    );
    row(
        out,
        "behaviour consistency %",
        &pct(Some(m.behavior_consistency)),
    );
    row(
        out,
        "guard interventions %",
        &m.guard_interventions
            .map_or("not computed (no guard flags)".to_string(), |g| {
                pct(Some(g))
            }),
    );
    row(
        out,
        "planned without a behaviour",
        &m.without_behavior.to_string(),
    );
    row(out, "planning seconds", &format!("{:.3}", m.seconds));
    out.push_str("</table></div>");
}

fn challenge(out: &mut String, c: &Challenge) {
    out.push_str(r#"<div class="box"><h3>Challenge</h3>"#);
    let v: &ChallengeView = match c {
        Challenge::Scored(e) => {
            let _ = write!(out, "<p>judge: {}</p>", Esc(&e.judge));
            &e.challenge
        }
        Challenge::NotComputed(why) => {
            let _ = write!(out, "<p>not computed: {}</p></div>", Esc(why));
            return;
        }
    };
    let count = |tag: usize| {
        v.counts
            .get(tag)
            .map_or(String::new(), |c| format!("{}/{}", c.scored, c.total))
    };
    let lang = |f: fn(&super::scores::LanguageView) -> f64| v.language.as_ref().map(f);
    let rows: [(&str, Option<f64>, Part, String); 12] = [
        ("accuracy", v.accuracy, Part::Accuracy, count(0)),
        ("ChatGPT", v.chatgpt, Part::Chatgpt, count(1)),
        ("BLEU-1", lang(|l| l.bleu[0]), Part::Language, count(2)),
        ("BLEU-2", lang(|l| l.bleu[1]), Part::Language, count(2)),
        ("BLEU-3", lang(|l| l.bleu[2]), Part::Language, count(2)),
        ("BLEU-4", lang(|l| l.bleu[3]), Part::Language, count(2)),
        ("ROUGE_L", lang(|l| l.rouge_l), Part::Language, count(2)),
        ("CIDEr", lang(|l| l.cider), Part::Language, count(2)),
        (
            "language (normalised)",
            v.language_score,
            Part::Language,
            count(2),
        ),
        ("match F1 x 100", v.match_f1, Part::Match, count(3)),
        ("match", v.match_score, Part::Match, count(3)),
        ("final", v.final_score, Part::FinalScore, String::new()),
    ];
    out.push_str(r#"<table class="kv"><tr><th>part</th><td><i>scored/total</i></td><td><i>score</i></td></tr>"#);
    for (name, value, part, n) in rows {
        let shown = value.map_or_else(|| format!("not computed ({})", v.reason(part)), fig);
        let _ = write!(
            out,
            "<tr><th>{name}</th><td>{n}</td><td>{}</td></tr>",
            Esc(&shown)
        );
    }
    out.push_str("</table></div>");
}

/// The problems of a record, each a short sentence.
pub fn problems_of(r: &FrameRecord) -> Vec<String> {
    let mut out = Vec::new();
    if !r.complete {
        out.push("incomplete record (a resumed run asks it again)".to_string());
    }
    out.extend(r.issues.iter().map(|i| format!("input: {i}")));
    for (p, q) in r.qas.iter().enumerate() {
        if let Some(e) = &q.error {
            let kind = match e.kind {
                ErrorKind::Backend => "backend error",
                ErrorKind::NotAsked => "not asked",
            };
            out.push(format!("QA #{}: {kind}: {}", id_index(&q.id, p), e.message));
        }
    }
    if let Some(e) = r.behavior.as_ref().and_then(|b| b.error.as_ref()) {
        out.push(format!("behaviour unreadable: {e}"));
    }
    out
}

fn problems(out: &mut String, records: &[FrameRecord], anchors: &[String], shown: usize) {
    let with: Vec<(usize, Vec<String>)> = records
        .iter()
        .enumerate()
        .map(|(i, r)| (i, problems_of(r)))
        .filter(|(_, p)| !p.is_empty())
        .collect();
    let _ = write!(
        out,
        r#"<div class="box problems"><h3>Frames with problems ({})</h3>"#,
        with.len()
    );
    if with.is_empty() {
        out.push_str(
            "<p>none: every QA has an answer, every behaviour was read, no input issues</p></div>",
        );
        return;
    }
    out.push_str("<ul>");
    for (i, p) in with {
        let id = records[i].id();
        match anchors.get(i).filter(|_| i < shown) {
            Some(a) => {
                let _ = write!(out, r##"<li><a href="#{a}">{}</a>"##, Esc(&id));
            }
            None => {
                let _ = write!(out, "<li>{} <i>(beyond --limit, not shown)</i>", Esc(&id));
            }
        }
        out.push_str("<ul>");
        for m in p.iter().take(LISTED_PROBLEMS) {
            let _ = write!(out, "<li>{}</li>", Esc(m));
        }
        if p.len() > LISTED_PROBLEMS {
            let _ = write!(out, "<li>and {} more</li>", p.len() - LISTED_PROBLEMS);
        }
        out.push_str("</ul></li>");
    }
    out.push_str("</ul></div>");
}

fn frame_index(out: &mut String, records: &[FrameRecord], anchors: &[String], shown: usize) {
    let _ = write!(
        out,
        r#"<details class="index"><summary>Frames shown ({shown})</summary><ol>"#
    );
    for (r, a) in records.iter().zip(anchors).take(shown) {
        let exact = r
            .qas
            .iter()
            .filter(|q| q.answer.as_deref() == Some(&*q.truth))
            .count();
        let _ = write!(
            out,
            r##"<li><a href="#{a}">{}</a> {exact}/{} exact{}</li>"##,
            Esc(&r.id()),
            r.qas.len(),
            if r.complete { "" } else { ", incomplete" }
        );
    }
    out.push_str("</ol></details>");
}
