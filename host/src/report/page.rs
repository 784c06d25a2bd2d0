//! The whole page: one HTML document with its style inline and every image embedded, so it
//! opens anywhere without the run folder or a network; no script (sections collapse with
//! `<details>`). The same run gives the same bytes: nothing depends on time or hashing.

use super::escape::{anchor, Esc};
use super::load::RunData;
use super::overview::write_overview;
use super::section::write_section;
use crate::agent::record::FrameRecord;
use std::collections::HashSet;
use std::fmt::Write;

/// The style sheet. Overlay colours are chosen against the bird's-eye view's own palette
/// (grass, asphalt, white markings and the class outlines of `gvqa_gen::bev`).
const STYLE: &str = r#"
:root{--ok:#1a8f45;--wrong:#cf3a2c;--err:#e08a00;--ink:#1d232a;--mute:#5e6873;--line:#d0d7de;--bg:#f6f8fa}
body{font:14px/1.4 system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:var(--ink);margin:0;background:#fff}
header{background:var(--ink);color:#fff;padding:10px 20px}
header h1{font-size:20px;margin:0}
header p{margin:2px 0 0;color:#c9d1d9}
header code{background:#2d333b;color:#fff}
main{padding:0 20px 40px}
section{border-top:3px solid var(--ink);margin-top:22px;padding-top:4px}
h2{font-size:18px;margin:6px 0}
h2 a{color:inherit;text-decoration:none}
h3{font-size:15px;margin:12px 0 4px}
code{font-size:12px;background:var(--bg);padding:0 3px;border-radius:3px;word-break:break-all}
.grid{display:flex;flex-wrap:wrap;gap:12px;align-items:flex-start;margin-top:8px}
.box{background:var(--bg);border:1px solid var(--line);border-radius:6px;padding:4px 10px 8px}
.box h3{margin-top:4px}
table{border-collapse:collapse}
th,td{padding:2px 6px;text-align:left;vertical-align:top}
table.num td{text-align:right;font-variant-numeric:tabular-nums}
table.num tr.total{border-top:1px solid var(--ink)}
.kv th{font-weight:600;color:#3b434b;white-space:nowrap}
.kv td{overflow-wrap:break-word}
.confusion{display:inline-table;margin:6px 12px 0 0;font-size:12px}
.confusion caption{text-align:left;color:var(--mute)}
.confusion th,.confusion td{padding:1px 4px}
.confusion td.diag{background:#cdeccf;font-weight:600}
.confusion td.off{background:#f8d7d3}
.confusion td.zero{color:#b0b7bf}
.note{background:#fff8c5;border:1px solid #e3c55b;padding:4px 8px;border-radius:4px}
.shown{font-weight:600}
.problems{flex:1;min-width:300px}
.problems ul ul{color:var(--mute);font-size:13px}
.problems a{word-break:break-all}
.index{margin-top:10px}
.badge{font-size:12px;padding:1px 8px;border-radius:10px;color:#fff;vertical-align:middle}
.badge.ok{background:var(--ok)}
.badge.err{background:var(--err)}
.ids{margin:0;color:var(--mute)}
.body{display:flex;flex-wrap:wrap;gap:18px;align-items:flex-start}
.views figure{margin:6px 0}
figcaption{font-size:12px;color:var(--mute);word-break:break-all}
.canvas{position:relative;max-width:100%}
.canvas img{display:block;width:100%;height:auto}
.canvas.px img{image-rendering:pixelated}
.overlay{position:absolute;left:0;top:0;width:100%;height:100%}
.overlay .obj rect{fill:none;stroke:#ffd21f}
.overlay .obj circle{fill:#ffd21f;stroke:#000}
.overlay text{fill:#fff;stroke:#000;paint-order:stroke;font-family:sans-serif;font-weight:700}
.overlay polyline{fill:none;stroke-linejoin:round;stroke-linecap:round}
.tr-plan polyline{stroke:#ff2e63}.tr-plan circle{fill:#ff2e63}
.tr-model polyline{stroke:#fff;stroke-dasharray:3 2}.tr-model circle{fill:#fff}
.tr-truth{opacity:.8}.tr-truth polyline{stroke:#3cff9e}.tr-truth circle{fill:#3cff9e}
.overlay .ego{fill:#0a6cff;stroke:#fff}
.facts{flex:1;min-width:420px}
.facts ul{margin:0;padding-left:18px}
.missing{min-width:260px;min-height:80px;border:2px dashed var(--wrong);color:var(--wrong);padding:16px;background:#fff5f5;margin:6px 0}
.legend{font-size:12px;color:var(--mute);margin:2px 0}
.sw{display:inline-block;width:10px;height:10px;border-radius:50%;margin:0 3px 0 8px;vertical-align:middle}
.ln{display:inline-block;width:22px;height:0;border-top:2px solid;margin:0 3px 0 8px;vertical-align:middle}
.sw.n-ok{background:var(--ok)}.sw.n-wrong{background:var(--wrong)}.sw.n-err{background:var(--err)}
.sw.ego{background:#0a6cff}.sw.obj{background:#ffd21f;border:1px solid #000}
.ln.e-link{border-color:#2f5fa8}.ln.e-object{border-color:#b35c00;border-top-style:dashed}.ln.e-stage{border-color:#99a;border-top-style:dotted}
.ln.tr-plan{border-color:#ff2e63}.ln.tr-model{border-color:#777;border-top-style:dashed}.ln.tr-truth{border-color:#1fbf6a;border-top-width:5px;opacity:.8}
.scroll{overflow-x:auto}
.graph circle{stroke:#fff;stroke-width:1}
.graph .n-ok{fill:var(--ok)}.graph .n-wrong{fill:var(--wrong)}.graph .n-err{fill:var(--err)}
.graph text{font-size:9px;fill:#222;paint-order:stroke;stroke:#fff;stroke-width:2.5px}
.graph text.col{font-size:11px;font-weight:600}
.graph path{fill:none}
.graph .e-link{stroke:#2f5fa8;stroke-width:.9;opacity:.85}
.graph .e-object{stroke:#b35c00;stroke-dasharray:4 2}
.graph .e-stage{stroke:#99a;stroke-width:.6;stroke-dasharray:1 2;opacity:.7}
details.qas summary{font-weight:600;margin:10px 0 4px;cursor:pointer}
table.qa{width:100%;font-size:13px}
table.qa th{background:var(--bg);border-bottom:1px solid var(--line)}
table.qa td{border-top:1px solid var(--line);white-space:pre-wrap;word-break:break-word}
table.qa td:first-child,table.qa .mark{white-space:nowrap}
table.qa col.res{width:13%}
table.qa col.text{width:26%}
tr.r-ok td.res{color:var(--ok)}
tr.r-wrong td.res{color:var(--wrong)}
tr.r-err{background:#fff6e5}
tr.r-err td.res{color:#9a5400}
tr:target{outline:2px solid #0a6cff}
"#;

/// Section ids for `records`: the frame id made id-safe, with `-2`, `-3` ... where two
/// frames would otherwise share one.
pub fn frame_anchors(records: &[FrameRecord]) -> Vec<String> {
    let mut used = HashSet::new();
    records
        .iter()
        .map(|r| {
            let base = format!("f-{}", anchor(&r.id()));
            let mut a = base.clone();
            let mut n = 1;
            while !used.insert(a.clone()) {
                n += 1;
                a = format!("{base}-{n}");
            }
            a
        })
        .collect()
}

/// The page of `run`, with the sections of its first `limit` frames (all without one).
pub fn render(run: &RunData, limit: Option<usize>) -> String {
    let total = run.records.len();
    let shown = limit.map_or(total, |n| n.min(total));
    let anchors = frame_anchors(&run.records);
    let mut out = String::with_capacity(64 * 1024 * (shown + 1));
    let dir = run.dir.display().to_string();
    let _ = write!(
        out,
        r#"<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1"><title>DriveLM-RS run {}</title><style>{STYLE}</style></head><body><header><h1>DriveLM-RS run report</h1><p><code>{}</code> &middot; backend {} &middot; context {} &middot; questions {}</p></header><main>"#,
        Esc(&dir),
        Esc(&dir),
        Esc(&run.config.backend),
        run.config.context.name(),
        Esc(&run.config.questions)
    );
    write_overview(&mut out, run, &anchors, shown);
    for (k, (r, a)) in run.records.iter().zip(&anchors).take(shown).enumerate() {
        write_section(&mut out, r, a, k + 1, total);
    }
    out.push_str("</main></body></html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agent::prompt::ContextMode;
    use crate::agent::record::{ImageRecord, StageSeconds, StageTokens};
    use crate::agent::rundir::RunConfig;
    use crate::dataset::Stage;
    use crate::report::load::Challenge;
    use crate::report::order::tests::qa;

    fn record(frame: &str) -> FrameRecord {
        FrameRecord {
            scene: "s".to_string(),
            frame: frame.to_string(),
            complete: true,
            images: vec![ImageRecord {
                camera: "CAM_FRONT".to_string(),
                path: "/nonexistent/drivelm-report-test.png".to_string(),
            }],
            objects: std::sync::Arc::from([]),
            qas: vec![qa(0, Stage::Perception), qa(1, Stage::Behavior)],
            edges: Vec::new(),
            order: vec![0, 1],
            behavior: None,
            motion: None,
            issues: Vec::new(),
            seconds: StageSeconds::default(),
            tokens: StageTokens::default(),
        }
    }

    fn run(records: Vec<FrameRecord>) -> RunData {
        let refs: Vec<&FrameRecord> = records.iter().collect();
        let summary = crate::agent::summary::summarize(&refs, &vec![None; records.len()]).unwrap();
        RunData {
            dir: "run".into(),
            config: RunConfig {
                format: "drivelm-run".to_string(),
                version: 1,
                data: "val.json".to_string(),
                backend: "prior <&>".to_string(),
                context: ContextMode::Graph,
                questions: "all".to_string(),
                container: None,
                system: None,
                images: "root .".to_string(),
                ego_state: false,
                behavior_context: None,
            },
            records,
            summary,
            challenge: Challenge::NotComputed("no tags".to_string()),
            notes: Vec::new(),
        }
    }

    #[test]
    fn one_section_per_frame_shown_and_the_summary_first() {
        let r = run(vec![record("a"), record("b"), record("a b")]);
        for (limit, n) in [(None, 3), (Some(2), 2), (Some(0), 0), (Some(9), 3)] {
            let html = render(&r, limit);
            assert_eq!(
                html.matches(r#"<section class="frame""#).count(),
                n,
                "{limit:?}"
            );
            assert_eq!(html.matches(r#"<section class="summary""#).count(), 1);
            assert!(html.contains(&format!("showing {n} of 3 frames")));
            assert!(html.find(r#"class="summary""#) < html.find(r#"class="frame""#) || n == 0);
        }
        let html = render(&r, None);
        // Unreadable images are a box naming the path, never an error.
        assert_eq!(
            html.matches("image missing: <code>/nonexistent/drivelm-report-test.png</code>")
                .count(),
            3
        );
        assert!(html.contains("backend prior &lt;&amp;&gt;"));
        assert!(html.contains(r#"id="f-s_a-b""#));
        assert_eq!(html, render(&r, None), "deterministic");
    }

    #[test]
    fn anchors_are_unique() {
        let a = frame_anchors(&[record("x/y"), record("x-y"), record("x y")]);
        assert_eq!(a, ["f-s_x-y", "f-s_x-y-2", "f-s_x-y-3"]);
    }
}
