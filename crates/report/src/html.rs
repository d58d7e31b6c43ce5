//! The HTML report: one self-contained file with the CSS, the font and the figures' SVG
//! inline, no script and no reference to anything outside the file but the report's own
//! files beside it (each figure's SVG, PNG and data), so that it can be mailed, archived
//! and opened offline years later. All text given by the caller is escaped.
//!
//! The page reads at any width: tables scroll inside their own box, never the page; a
//! figure is as wide as the page but no narrower than keeps its smallest text at
//! [`MIN_TEXT_PX`], and scrolls inside its box below that. The face is DejaVu Sans, the
//! one the PNGs are drawn with, embedded once (regular and bold, as `data:` URLs in
//! `@font-face`) and used by the page and its inline SVGs alike. Bitstream Vera's licence,
//! under which DejaVu Sans is distributed, allows embedding and redistributing the fonts
//! with the notice included: the page carries it in a comment beside the fonts.
//!
//! A table row and a figure marker that show the same design link to each other (a row's
//! first cell to the marker, the marker to the row; see [`Table::links`] and
//! [`Tip::link`](crate::Tip::link)); the target of a link is highlighted with `:target`,
//! which needs no script.

use base64::Engine as _;
use std::fmt::Write as _;
use std::sync::OnceLock;

/// The smallest text size, in CSS pixels, an inline figure is allowed to shrink its text
/// to; below the width that gives it, the figure scrolls instead.
pub const MIN_TEXT_PX: f64 = 9.5;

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
    pub figures: Vec<PageFigure>,
    pub table: Option<Table>,
}

/// A figure of a [`Section`]: its SVG, a caption and links to its files.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PageFigure {
    /// The SVG as made by [`render_page_svg`](crate::render_page_svg). An SVG with anything
    /// that could run code or load a resource (scripts, event handlers, links out of the
    /// page, embedded images or HTML) is left out and a note says so.
    pub svg: String,
    /// Plain text: what the figure does not say itself.
    pub caption: String,
    /// `(label, file)` links to the figure's files beside the page, e.g. `("PNG",
    /// "fig4.png")`; a file name is a relative path, written as given.
    pub files: Vec<(String, String)>,
}

/// A table of text cells. Rows shorter than the header are padded with empty cells; cells
/// that read as numbers are right-aligned.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// Plain text above the table, e.g. what all its rows share.
    pub caption: String,
    pub columns: Vec<String>,
    pub rows: Vec<Vec<String>>,
    /// One key per row (or none at all): a row with a key has the id [`row_id`] of it and
    /// its first cell links to the marker of the same key in a figure of the page, which
    /// links back (see [`Tip::link`](crate::Tip::link)).
    pub links: Vec<Option<String>>,
}

/// The id of the table row of link key `key`.
pub fn row_id(key: &str) -> String {
    format!("row-{key}")
}

/// The id of the figure marker of link key `key`.
pub fn marker_id(key: &str) -> String {
    format!("mark-{key}")
}

const STYLE: &str = "\
body{margin:0;background:#fff;color:#1e1e1e;\
font-family:\"DejaVu Sans\",sans-serif;line-height:1.5}\
main{max-width:62rem;margin:0 auto;padding:1.5rem}\
@media (max-width:40rem){main{padding:.8rem}}\
p,li,figcaption{overflow-wrap:anywhere}td{overflow-wrap:break-word}\
td.long{min-width:16em}\
h1{font-size:1.8rem;margin:0 0 1rem;line-height:1.25}\
h2{font-size:1.35rem;margin:2.2rem 0 .6rem;border-bottom:1px solid #ccc;padding-bottom:.2rem;\
line-height:1.3}\
nav ol{padding-left:1.4rem}a{color:#1f5f99}\
figure{margin:1.2rem 0}\
.plot{overflow-x:auto}\
.plot svg{display:block;width:100%;height:auto;margin:0 auto}\
figcaption{font-size:.92rem;color:#444;margin-top:.3rem}\
.files{font-size:.92rem;margin:.2rem 0}\
.omitted{color:#a33;font-style:italic}\
.table-caption{font-size:.92rem;color:#444;margin:1rem 0 .3rem}\
.table-box{overflow-x:auto;margin:.3rem 0 1rem}\
table{border-collapse:collapse;font-size:.92rem}\
th,td{border:1px solid #bbb;padding:.25rem .6rem;text-align:left;vertical-align:top}\
th{background:#f0f0f0;white-space:nowrap}\
td.num{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}\
tbody tr:nth-child(even){background:#fafafa}\
tr:target,tbody tr:target{background:#fff1a8}\
:target{scroll-margin-top:4rem}\
g:target circle,g:target polygon{stroke:#d62728;stroke-width:3}\
@media print{main{max-width:none}figure{break-inside:avoid}.plot{overflow:visible}}";

/// The licence of the embedded fonts, which must travel with them.
const FONT_LICENCE: &str = include_str!("../LICENSE-DejaVu-fonts");

/// The `@font-face` rules of DejaVu Sans regular and bold as `data:` URLs, with the
/// fonts' licence in a comment; built once.
fn font_faces() -> &'static str {
    static FACES: OnceLock<String> = OnceLock::new();
    FACES.get_or_init(|| {
        let face = |weight: &str, bytes: &[u8]| {
            format!(
                "@font-face{{font-family:\"DejaVu Sans\";font-style:normal;font-weight:{weight};\
                 src:url(data:font/ttf;base64,{}) format(\"truetype\")}}\n",
                base64::engine::general_purpose::STANDARD.encode(bytes)
            )
        };
        // The licence contains no "*/", so it cannot end the comment early.
        format!(
            "/* DejaVu Sans 2.37, embedded. Its licence:\n\n{}*/\n{}{}",
            FONT_LICENCE.replace("*/", "* /"),
            face("normal", dejavu::sans::regular()),
            face("bold", dejavu::sans::bold())
        )
    })
}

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
         <title>{title}</title>\n<style>\n{}{STYLE}\n</style>\n</head>\n<body>\n<main>\n\
         <h1>{title}</h1>\n",
        env!("CARGO_PKG_VERSION"),
        font_faces(),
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
        for figure in &section.figures {
            render_figure(&mut out, figure);
        }
        if let Some(table) = &section.table {
            render_table(&mut out, table);
        }
        out.push_str("</section>\n");
    }
    out.push_str("</main>\n</body>\n</html>\n");
    out
}

fn render_figure(out: &mut String, figure: &PageFigure) {
    out.push_str("<figure>\n");
    match inline_svg(&figure.svg) {
        Some(svg) => {
            out.push_str("<div class=\"plot\">");
            out.push_str(&sized(svg));
            out.push_str("</div>\n");
        }
        None => out.push_str(
            "<p class=\"omitted\">Figure omitted: its SVG has content that a \
             self-contained report does not allow.</p>\n",
        ),
    }
    if !figure.caption.is_empty() {
        let _ = writeln!(
            out,
            "<figcaption>{}</figcaption>",
            escape_html(&figure.caption)
        );
    }
    out.push_str("</figure>\n");
    if !figure.files.is_empty() {
        let links: Vec<String> = figure
            .files
            .iter()
            .map(|(label, file)| {
                format!(
                    "<a href=\"{}\">{}</a>",
                    escape_html(file),
                    escape_html(label)
                )
            })
            .collect();
        let _ = writeln!(out, "<p class=\"files\">Files: {}</p>", links.join(" · "));
    }
}

/// `svg` with a CSS width range on its root element: at most its own width, at least the
/// width at which its smallest text is [`MIN_TEXT_PX`].
fn sized(svg: &str) -> String {
    let number = |tag: &str, name: &str| -> Option<f64> {
        let at = tag.find(&format!(" {name}=\""))? + name.len() + 3;
        tag[at..].split('"').next()?.parse().ok()
    };
    let open_end = svg.find('>').unwrap_or(svg.len());
    let Some(width) = number(&svg[..open_end], "width") else {
        return svg.to_string();
    };
    let smallest = svg
        .match_indices(" font-size=\"")
        .filter_map(|(i, m)| svg[i + m.len()..].split('"').next()?.parse::<f64>().ok())
        .filter(|s| *s > 0.0)
        .fold(f64::INFINITY, f64::min);
    let min = if smallest.is_finite() {
        (width * MIN_TEXT_PX / smallest).ceil().min(width)
    } else {
        0.0
    };
    format!(
        "<svg style=\"max-width:{width}px;min-width:{min}px\"{}",
        &svg[4..]
    )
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
    if !table.caption.is_empty() {
        let _ = writeln!(
            out,
            "<p class=\"table-caption\">{}</p>",
            escape_html(&table.caption)
        );
    }
    out.push_str("<div class=\"table-box\">\n<table>\n<thead><tr>");
    for column in &table.columns {
        let _ = write!(out, "<th>{}</th>", escape_html(column));
    }
    out.push_str("</tr></thead>\n<tbody>\n");
    for (r, row) in table.rows.iter().enumerate() {
        let link = table.links.get(r).and_then(Option::as_deref);
        match link {
            Some(key) => {
                let _ = write!(out, "<tr id=\"{}\">", escape_html(&row_id(key)));
            }
            None => out.push_str("<tr>"),
        }
        let width = row.len().max(table.columns.len());
        for i in 0..width {
            let cell = row.get(i).map_or("", String::as_str);
            // Long text keeps a readable column width: the table scrolls in its box.
            let class = if is_number(cell) {
                " class=\"num\""
            } else if cell.chars().count() > LONG_CELL {
                " class=\"long\""
            } else {
                ""
            };
            let text = escape_html(cell);
            match link.filter(|_| i == 0) {
                Some(key) => {
                    let _ = write!(
                        out,
                        "<td{class}><a href=\"#{}\" title=\"show in the figure\">{text}</a></td>",
                        escape_html(&marker_id(key))
                    );
                }
                None => {
                    let _ = write!(out, "<td{class}>{text}</td>");
                }
            }
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody>\n</table>\n</div>\n");
}

/// Cells of more characters than this are set in a column at least 16 em wide.
const LONG_CELL: usize = 40;

/// Whether a cell reads as a number: a decimal, possibly in m×10ᵏ form, possibly with a
/// ± interval.
fn is_number(cell: &str) -> bool {
    let cell = cell.trim();
    !cell.is_empty()
        && cell.split(" ± ").all(|part| {
            let mantissa = part.split('×').next().unwrap_or(part);
            mantissa.parse::<f64>().is_ok()
        })
}

/// Elements an inline figure may contain: the shapes and text plotters writes, and the
/// harmless containers around them.
const ALLOWED_ELEMENTS: [&str; 14] = [
    "svg", "g", "rect", "line", "polyline", "polygon", "circle", "ellipse", "path", "text",
    "tspan", "title", "desc", "a",
];

/// The SVG element of `svg` (without an XML declaration) if it is safe to inline: only
/// [`ALLOWED_ELEMENTS`], no event handler, no link but to an element of the page
/// (`href="#id"`), no reference outside the document.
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
            let in_page = name == "href" && value.starts_with('#') && !value.contains(':');
            !name.starts_with("on")
                && (!name.contains("href") || in_page)
                && (namespace || !refers_out)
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
            "<svg><a href=\"page.html#x\"><rect/></a></svg>",
            "<svg><a xlink:href=\"#x\"><rect/></a></svg>",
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
            rows: vec![
                vec!["passive".into(), "1.25".into()],
                vec!["x".into()],
                vec!["y".into(), "2.5×10⁻⁴".into()],
            ],
            ..Table::default()
        };
        render_table(&mut out, &table);
        assert!(out.contains("<td class=\"num\">1.25</td>"));
        assert!(out.contains("<tr><td>x</td><td></td></tr>"));
        assert!(out.contains("<td class=\"num\">2.5×10⁻⁴</td>"));
        // Tables scroll in their own box.
        assert!(out.starts_with("<div class=\"table-box\">"));
    }
}
