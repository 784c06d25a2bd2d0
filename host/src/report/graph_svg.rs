//! A compact drawing of a frame's QA graph: one column per stage (P1 | P2 | P3 | B), one
//! small node per QA (coloured by its outcome, linking to its table row), stacked in
//! answering order, and the edges styled by kind. Parents are always in an earlier column,
//! or above in the same one (answering order), so edges need no arrowheads.

use super::escape::Esc;
use super::order::{id_index, stage_index};
use super::outcome::Outcome;
use crate::agent::graph::{Edge, EdgeKind};
use crate::agent::record::QaRecord;
use crate::dataset::Stage;
use std::fmt::Write;

/// Horizontal distance between stage columns, px.
const COLUMN_WIDTH: f64 = 150.0;
/// Vertical distance between nodes, px (room for a 9 px label).
const ROW_HEIGHT: f64 = 14.0;
/// Left margin, px: room for the arcs of edges within a stage, which bulge to the left.
const LEFT: f64 = 48.0;
/// Top margin, px: the column headings.
const TOP: f64 = 30.0;
/// Right margin, px: the B column's heading.
const RIGHT: f64 = 100.0;
/// Node radius, px.
const NODE_RADIUS: f64 = 4.5;
/// Largest bulge of an edge within a stage, px (keeps it clear of the previous column).
const MAX_BULGE: f64 = 40.0;

/// Short stage names, in [`Stage::ALL`] order.
pub const STAGE_LABELS: [&str; 4] = ["P1", "P2", "P3", "B"];

/// The pixel centre of each QA's node.
pub fn layout(qas: &[QaRecord], order: &[usize]) -> (Vec<(f64, f64)>, [usize; 4]) {
    let mut rows = [0usize; 4];
    let mut pos = vec![(0.0, 0.0); qas.len()];
    for &q in order {
        let Some(qa) = qas.get(q) else { continue };
        let col = stage_index(qa.stage);
        pos[q] = (
            LEFT + col as f64 * COLUMN_WIDTH,
            TOP + rows[col] as f64 * ROW_HEIGHT,
        );
        rows[col] += 1;
    }
    (pos, rows)
}

fn edge_class(k: EdgeKind) -> &'static str {
    match k {
        EdgeKind::Link => "e-link",
        EdgeKind::Object => "e-object",
        EdgeKind::Stage => "e-stage",
    }
}

/// Writes the graph of `qas` and `edges` (rows link to `#{anchor}-qa-{position}`).
pub fn write_graph(
    out: &mut String,
    anchor: &str,
    qas: &[QaRecord],
    edges: &[Edge],
    order: &[usize],
) {
    let (pos, rows) = layout(qas, order);
    let height = TOP + rows.iter().max().copied().unwrap_or(0) as f64 * ROW_HEIGHT;
    let width = LEFT + 3.0 * COLUMN_WIDTH + RIGHT;
    let _ = write!(
        out,
        r#"<svg class="graph" width="{width:.0}" height="{height:.0}" viewBox="0 0 {width:.0} {height:.0}" xmlns="http://www.w3.org/2000/svg" role="img" aria-label="QA graph">"#
    );
    for (k, (label, n)) in STAGE_LABELS.iter().zip(rows).enumerate() {
        let _ = write!(
            out,
            r#"<text class="col" x="{:.1}" y="14">{label} {} ({n})</text>"#,
            LEFT + k as f64 * COLUMN_WIDTH - NODE_RADIUS,
            Stage::ALL[k].key()
        );
    }
    // Stage edges (many, least telling) first, links last, on top.
    let mut sorted: Vec<&Edge> = edges
        .iter()
        .filter(|e| e.parent < qas.len() && e.child < qas.len())
        .collect();
    sorted.sort_by_key(|e| (std::cmp::Reverse(e.kind), e.child, e.parent));
    for e in sorted {
        let ((xp, yp), (xc, yc)) = (pos[e.parent], pos[e.child]);
        let d = if (xp - xc).abs() < 0.5 {
            let b = (8.0 + 0.25 * (yc - yp).abs()).min(MAX_BULGE);
            let x = xp - NODE_RADIUS;
            format!(
                "M{x:.1},{yp:.1} C{:.1},{yp:.1} {:.1},{yc:.1} {x:.1},{yc:.1}",
                x - b,
                x - b
            )
        } else {
            let (x0, x1) = (xp + NODE_RADIUS, xc - NODE_RADIUS);
            let mid = 0.5 * (x0 + x1);
            format!("M{x0:.1},{yp:.1} C{mid:.1},{yp:.1} {mid:.1},{yc:.1} {x1:.1},{yc:.1}")
        };
        let _ = write!(out, r#"<path class="{}" d="{d}"/>"#, edge_class(e.kind));
    }
    for &q in order {
        let Some(qa) = qas.get(q) else { continue };
        let (x, y) = pos[q];
        let o = Outcome::of(qa);
        let idx = id_index(&qa.id, q);
        let _ = write!(
            out,
            r##"<a href="#{anchor}-qa-{q}"><circle class="n-{}" cx="{x:.1}" cy="{y:.1}" r="{NODE_RADIUS}"/><text x="{:.1}" y="{:.1}">{idx}</text><title>#{idx} {}: {} ({})</title></a>"##,
            o.class(),
            x + NODE_RADIUS + 2.0,
            y + 3.0,
            STAGE_LABELS[stage_index(qa.stage)],
            Esc(&qa.question),
            o.mark()
        );
    }
    out.push_str("</svg>");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::order::tests::qa;

    #[test]
    fn nodes_are_layered_by_stage_and_edges_styled_by_kind() {
        let mut qas = vec![
            qa(0, Stage::Perception),
            qa(1, Stage::Perception),
            qa(2, Stage::Planning),
            qa(3, Stage::Behavior),
        ];
        qas[1].answer = Some("no".to_string());
        qas[2].answer = None;
        let edge = |parent, child, kind| Edge {
            parent,
            child,
            kind,
        };
        let edges = [
            edge(0, 1, EdgeKind::Link),
            edge(1, 2, EdgeKind::Object),
            edge(0, 3, EdgeKind::Stage),
            edge(7, 3, EdgeKind::Stage),
        ];
        let order = [0, 1, 2, 3];
        let (pos, rows) = layout(&qas, &order);
        assert_eq!(rows, [2, 0, 1, 1]);
        assert_eq!(pos[1], (LEFT, TOP + ROW_HEIGHT));
        assert_eq!(pos[3], (LEFT + 3.0 * COLUMN_WIDTH, TOP));
        let mut svg = String::new();
        write_graph(&mut svg, "f", &qas, &edges, &order);
        assert_eq!(svg.matches("<circle").count(), 4);
        assert_eq!(svg.matches("class=\"n-ok\"").count(), 2);
        assert_eq!(svg.matches("class=\"n-wrong\"").count(), 1);
        assert_eq!(svg.matches("class=\"n-err\"").count(), 1);
        for k in ["e-link", "e-object", "e-stage"] {
            assert_eq!(svg.matches(k).count(), 1, "{k}");
        }
        assert!(svg.contains(r##"href="#f-qa-2""##));
    }
}
