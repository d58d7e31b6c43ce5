//! The HTML report: one self-contained file with the CSS and the figures' SVG inline, no
//! script and no reference to anything outside the file, so that it can be mailed,
//! archived and opened offline years later. All text given by the caller is escaped.

use std::fmt::Write as _;

/// A report page: a title, an introduction and its sections, in order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Page {
    pub title: String,
    /// Plain text; a blank line separates paragraphs.
    pub intro: String,
    pub sections: Vec<Section>,
}

/// One section of a [`Page`]: a heading, text, figures and an optional table.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Section {
    pub heading: String,
    /// Plain text; a blank line separates paragraphs.
    pub text: String,
    /// `(caption, svg)` pairs, the SVG as made by [`render_svg`](crate::render_svg). An SVG
    /// with anything that could run code or load a resource (scripts, event handlers,
    /// links, embedded images or HTML) is left out and a note says so.
    pub figures: Vec<(String, String)>,
    pub table: Option<Table>,
}

/// A table of text cells. Rows shorter than the header are padded with empty cells; cells
/// that read as numbers are right-aligned.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    pub columns: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

const STYLE: &str = "\
body{margin:0;background:#fff;color:#1e1e1e;\
font-family:\"DejaVu Sans\",\"Segoe UI\",Helvetica,Arial,sans-serif;line-height:1.5}\
main{max-width:62rem;margin:0 auto;padding:1.5rem}\
h1{font-size:1.8rem;margin:0 0 1rem}\
h2{font-size:1.35rem;margin:2.2rem 0 .6rem;border-bottom:1px solid #ccc;padding-bottom:.2rem}\
nav ol{padding-left:1.4rem}a{color:#1f5f99}\
figure{margin:1.2rem 0;text-align:center}\
figure svg{max-width:100%;height:auto}\
figcaption{font-size:.92rem;color:#444;margin-top:.3rem}\
.omitted{color:#a33;font-style:italic}\
table{border-collapse:collapse;margin:1rem 0;font-size:.92rem}\
th,td{border:1px solid #bbb;padding:.25rem .6rem;text-align:left}\
th{background:#f0f0f0}td.num{text-align:right;font-variant-numeric:tabular-nums}\
tbody tr:nth-child(even){background:#fafafa}\
@media print{main{max-width:none}figure{break-inside:avoid}}";

/// Escapes the five characters with a meaning in HTML, for text and attribute values.
pub fn escape_html(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

/// Renders `page` as a complete HTML5 document.
pub fn render_html(page: &Page) -> String {
    let mut out = String::new();
    let title = escape_html(&page.title);
    // Writing to a String cannot fail, so the results of write! are ignored throughout.
    let _ = write!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <meta name=\"generator\" content=\"ridelab-report {}\">\n\
         <title>{title}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<main>\n\
         <h1>{title}</h1>\n",
        env!("CARGO_PKG_VERSION"),
    );
    paragraphs(&mut out, &page.intro);
    if page.sections.len() > 1 {
        out.push_str("<nav><ol>\n");
        for (i, section) in page.sections.iter().enumerate() {
            let _ = writeln!(
                out,
                "<li><a href=\"#section-{}\">{}</a></li>",
                i + 1,
                escape_html(&section.heading)
            );
        }
        out.push_str("</ol></nav>\n");
    }
    for (i, section) in page.sections.iter().enumerate() {
        let _ = writeln!(
            out,
            "<section id=\"section-{}\">\n<h2>{}</h2>",
            i + 1,
            escape_html(&section.heading)
        );
        paragraphs(&mut out, &section.text);
        for (caption, svg) in &section.figures {
            out.push_str("<figure>\n");
            match inline_svg(svg) {
                Some(svg) => {
                    out.push_str(svg);
                    out.push('\n');
                }
                None => out.push_str(
                    "<p class=\"omitted\">Figure omitted: its SVG has content that a \
                     self-contained report does not allow.</p>\n",
                ),
            }
            if !caption.is_empty() {
                let _ = writeln!(out, "<figcaption>{}</figcaption>", escape_html(caption));
            }
            out.push_str("</figure>\n");
        }
        if let Some(table) = &section.table {
            render_table(&mut out, table);
        }
        out.push_str("</section>\n");
    }
    out.push_str("</main>\n</body>\n</html>\n");
    out
}

/// Writes `text` as paragraphs, split at blank lines.
fn paragraphs(out: &mut String, text: &str) {
    let mut paragraph: Vec<&str> = Vec::new();
    let flush = |lines: &mut Vec<&str>, out: &mut String| {
        if !lines.is_empty() {
            let _ = writeln!(out, "<p>{}</p>", escape_html(&lines.join("\n")));
            lines.clear();
        }
    };
    for line in text.lines() {
        if line.trim().is_empty() {
            flush(&mut paragraph, out);
        } else {
            paragraph.push(line.trim_end());
        }
    }
    flush(&mut paragraph, out);
}

fn render_table(out: &mut String, table: &Table) {
    out.push_str("<table>\n<thead><tr>");
    for column in &table.columns {
        let _ = write!(out, "<th>{}</th>", escape_html(column));
    }
    out.push_str("</tr></thead>\n<tbody>\n");
    for row in &table.rows {
        out.push_str("<tr>");
        let width = row.len().max(table.columns.len());
        for i in 0..width {
            let cell = row.get(i).map_or("", String::as_str);
            let numeric = cell.trim().parse::<f64>().is_ok();
            let class = if numeric { " class=\"num\"" } else { "" };
            let _ = write!(out, "<td{class}>{}</td>", escape_html(cell));
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody>\n</table>\n");
}

/// Elements an inline figure may contain: the shapes and text plotters writes, and the
/// harmless containers around them.
const ALLOWED_ELEMENTS: [&str; 13] = [
    "svg", "g", "rect", "line", "polyline", "polygon", "circle", "ellipse", "path", "text",
    "tspan", "title", "desc",
];

/// The SVG element of `svg` (without an XML declaration) if it is safe to inline: only
/// [`ALLOWED_ELEMENTS`], no event handler, no link, no reference outside the document.
/// Anything else, including comments, is refused rather than cleaned: figures come from
/// [`render_svg`](crate::render_svg), which writes none of it.
fn inline_svg(svg: &str) -> Option<&str> {
    let mut body = svg.trim();
    if body.starts_with("<?xml") {
        body = body[body.find("?>")? + 2..].trim_start();
    }
    if !body.starts_with("<svg") {
        return None;
    }
    let mut rest = body;
    while let Some(open) = rest.find('<') {
        let (tag, after) = split_tag(&rest[open + 1..])?;
        if !tag_is_safe(tag) {
            return None;
        }
        rest = after;
    }
    Some(body)
}

/// Splits `s` (just after a `<`) into the tag's inside and the text after its `>`, honouring
/// quoted attribute values.
fn split_tag(s: &str) -> Option<(&str, &str)> {
    let mut quote: Option<char> = None;
    for (i, c) in s.char_indices() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '>') => return Some((&s[..i], &s[i + 1..])),
            (None, '<') => return None,
            (None, _) => {}
        }
    }
    None
}

fn tag_is_safe(tag: &str) -> bool {
    let tag = tag.strip_prefix('/').unwrap_or(tag);
    let name_end = tag
        .find(|c: char| c.is_whitespace() || c == '/')
        .unwrap_or(tag.len());
    let name = tag[..name_end].to_ascii_lowercase();
    if !ALLOWED_ELEMENTS.contains(&name.as_str()) {
        return false;
    }
    attributes(&tag[name_end..]).is_some_and(|attrs| {
        attrs.iter().all(|(name, value)| {
            let name = name.to_ascii_lowercase();
            let value = value.to_ascii_lowercase();
            let refers_out = value.contains("://")
                || value.contains("javascript:")
                || value.contains("url(") && !value.contains("url(#");
            let namespace = name == "xmlns" && value == "http://www.w3.org/2000/svg";
            !name.starts_with("on") && !name.contains("href") && (namespace || !refers_out)
        })
    })
}

/// The `(name, value)` attributes of a tag's inside after its name, or `None` if they do
/// not parse.
fn attributes(mut s: &str) -> Option<Vec<(&str, &str)>> {
    let mut out = Vec::new();
    loop {
        s = s.trim_start();
        if s.is_empty() || s == "/" {
            return Some(out);
        }
        let name_end = s
            .find(|c: char| c == '=' || c == '/' || c.is_whitespace())
            .unwrap_or(s.len());
        if name_end == 0 {
            return None;
        }
        let name = &s[..name_end];
        s = s[name_end..].trim_start();
        let Some(after_eq) = s.strip_prefix('=') else {
            out.push((name, ""));
            continue;
        };
        let after_eq = after_eq.trim_start();
        let quote = after_eq.chars().next()?;
        if quote == '"' || quote == '\'' {
            let end = after_eq[1..].find(quote)? + 1;
            out.push((name, &after_eq[1..end]));
            s = &after_eq[end + 1..];
        } else {
            let end = after_eq.find(char::is_whitespace).unwrap_or(after_eq.len());
            out.push((name, &after_eq[..end]));
            s = &after_eq[end..];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_svg_is_inlined() {
        let svg = "<svg width=\"10\" height=\"10\" viewBox=\"0 0 10 10\" \
                   xmlns=\"http://www.w3.org/2000/svg\">\n<rect x=\"0\" y=\"0\" width=\"5\" \
                   height=\"5\" fill=\"#FF0000\"/>\n<text x=\"1\" y=\"2\">a &lt; b</text>\n</svg>";
        assert_eq!(inline_svg(svg), Some(svg));
        let with_prolog = format!("<?xml version=\"1.0\"?>\n{svg}");
        assert_eq!(inline_svg(&with_prolog), Some(svg));
    }

    #[test]
    fn active_or_linking_svg_is_refused() {
        for bad in [
            "<svg><script>alert(1)</script></svg>",
            "<svg onload=\"alert(1)\"></svg>",
            "<svg><a href=\"#x\"><rect/></a></svg>",
            "<svg><image xlink:href=\"http://example.org/x.png\"/></svg>",
            "<svg><rect style=\"fill:url(http://example.org/p)\"/></svg>",
            "<svg><foreignObject><p>x</p></foreignObject></svg>",
            "<svg><!-- comment --></svg>",
            "<svg><rect x=\"1></svg>",
            "<div>not svg</div>",
            "",
        ] {
            assert_eq!(inline_svg(bad), None, "{bad}");
        }
    }

    #[test]
    fn paragraphs_split_at_blank_lines() {
        let mut out = String::new();
        paragraphs(&mut out, "one\ntwo\n\n  \nthree & <four>");
        assert_eq!(out, "<p>one\ntwo</p>\n<p>three &amp; &lt;four&gt;</p>\n");
    }

    #[test]
    fn tables_pad_short_rows_and_align_numbers() {
        let mut out = String::new();
        let table = Table {
            columns: vec!["design".into(), "RMS [m/s²]".into()],
            rows: vec![vec!["passive".into(), "1.25".into()], vec!["x".into()]],
        };
        render_table(&mut out, &table);
        assert!(out.contains("<td class=\"num\">1.25</td>"));
        assert!(out.contains("<tr><td>x</td><td></td></tr>"));
    }
}
