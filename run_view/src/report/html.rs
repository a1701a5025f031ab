//! `index.html`: the run's summary, the log's metadata and every figure, one self-contained
//! page (inline style, relative image links, no script), so it opens from the disk in any
//! browser with no server and no network.

use super::analysis::Summary;
use super::Figure;
use crate::log::RunLog;

/// Escapes text for HTML content and attribute values.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

const STYLE: &str = "body{font-family:sans-serif;margin:2em auto;max-width:1000px;color:#222}\
table{border-collapse:collapse;margin:0.5em 0 1.5em}\
td,th{border:1px solid #bbb;padding:0.25em 0.6em;text-align:left;vertical-align:top}\
th{background:#eef}figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ddd}\
figcaption{font-size:0.95em;color:#444;margin-top:0.3em}\
nav a{margin-right:0.8em}";

/// The page.
pub fn page(log: &RunLog, source: &str, summary: &Summary, figures: &[Figure]) -> String {
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str(&format!(
        "<title>VGT run report: {}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n",
        escape(source)
    ));
    h.push_str(&format!(
        "<h1>VGT run report</h1>\n<p>From the run log <code>{}</code>: {} rows, {} bays, {} \
         columns.</p>\n",
        escape(source),
        log.rows(),
        log.bays,
        log.columns.len()
    ));
    h.push_str("<nav>");
    for f in figures {
        h.push_str(&format!(
            "<a href=\"#{}\">{}</a>",
            escape(&anchor(&f.file)),
            escape(&f.title)
        ));
    }
    h.push_str("</nav>\n<h2>Summary</h2>\n<table>\n");
    for (k, v) in &summary.rows {
        h.push_str(&format!(
            "<tr><th>{}</th><td>{}</td></tr>\n",
            escape(k),
            escape(v)
        ));
    }
    h.push_str("</table>\n<h2>Log metadata</h2>\n");
    if log.metadata.is_empty() {
        h.push_str("<p>The log has no metadata lines.</p>\n");
    } else {
        h.push_str("<table>\n");
        for (k, v) in &log.metadata {
            h.push_str(&format!(
                "<tr><th>{}</th><td>{}</td></tr>\n",
                escape(if k.is_empty() { "note" } else { k }),
                escape(v)
            ));
        }
        h.push_str("</table>\n");
    }
    h.push_str("<h2>Figures</h2>\n");
    for f in figures {
        h.push_str(&format!(
            "<figure id=\"{}\">\n<h3>{}</h3>\n<img src=\"{}\" alt=\"{}\">\n<figcaption>{}</figcaption>\n</figure>\n",
            escape(&anchor(&f.file)),
            escape(&f.title),
            escape(&f.file),
            escape(&f.title),
            escape(&f.caption)
        ));
    }
    h.push_str("</body>\n</html>\n");
    h
}

fn anchor(file: &str) -> String {
    file.trim_end_matches(".svg").replace('.', "-")
}
