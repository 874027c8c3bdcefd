//! A small document model for the `rotorsync reproduce` report, rendered both
//! to GitHub-flavoured Markdown (`report.md`) and to one self-contained HTML
//! file (`report.html`, embedded CSS, figures referenced by relative path).
//!
//! All text is plain text: it is escaped for the target format, so `<`, `&`,
//! `|`, `*` or `_` in a label never turn into markup.
//!
//! Verdict cells: put [`Verdict::cell`] (`"✔ holds"`, `"≠ differs"` and its
//! reason on the next line, `"✘ fails"`) or [`verdict`]`(holds)` in a table
//! cell. The marks are plain Unicode symbols (present in DejaVu and most text
//! fonts, unlike emoji), so they read in Markdown and terminals too; the HTML
//! renderer additionally gives any cell starting with [`HOLDS_MARK`],
//! [`DIFFERS_MARK`] or [`FAILS_MARK`] the CSS class `holds` (green),
//! `differs` (amber) or `fails` (red).

use std::fmt::Write as _;

/// Prefix of a table cell that reports a claim holding (see [`Verdict`]).
pub const HOLDS_MARK: &str = "✔";
/// Prefix of a table cell that reports a measurement differing from the
/// paper's printed figure (see [`Verdict::Differs`]).
pub const DIFFERS_MARK: &str = "≠";
/// Prefix of a table cell that reports a claim failing (see [`Verdict`]).
pub const FAILS_MARK: &str = "✘";

/// The outcome of checking one claim against what rotorsync measured.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// The claim holds: the measurement is within the paper's bound, or
    /// matches its printed number.
    Holds,
    /// The measured number differs from the paper's printed number (the
    /// qualitative claim may still be met), or the printed figure cannot be
    /// matched for a documented reason; the text says why.
    Differs(String),
    /// The claim does not hold.
    Fails,
}

impl Verdict {
    /// `Holds` or `Fails`.
    pub fn of(holds: bool) -> Self {
        if holds {
            Verdict::Holds
        } else {
            Verdict::Fails
        }
    }

    /// The text of the table cell: `"✔ holds"`, `"≠ differs"` followed by the
    /// reason on a second line, or `"✘ fails"`.
    pub fn cell(&self) -> String {
        match self {
            Verdict::Holds => format!("{HOLDS_MARK} holds"),
            Verdict::Differs(why) if why.trim().is_empty() => format!("{DIFFERS_MARK} differs"),
            Verdict::Differs(why) => format!("{DIFFERS_MARK} differs\n{why}"),
            Verdict::Fails => format!("{FAILS_MARK} fails"),
        }
    }
}

/// The text of a holds/fails table cell: `"✔ holds"` or `"✘ fails"`.
pub fn verdict(holds: bool) -> String {
    Verdict::of(holds).cell()
}

/// Counts of the three verdicts, e.g. for a report's summary line.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tally {
    /// Claims that hold.
    pub holds: usize,
    /// Claims whose measurement differs from the paper's printed figure.
    pub differs: usize,
    /// Claims that fail.
    pub fails: usize,
}

impl Tally {
    /// Counts one verdict.
    pub fn add(&mut self, v: &Verdict) {
        match v {
            Verdict::Holds => self.holds += 1,
            Verdict::Differs(_) => self.differs += 1,
            Verdict::Fails => self.fails += 1,
        }
    }

    /// Adds another tally.
    pub fn merge(&mut self, other: Tally) {
        self.holds += other.holds;
        self.differs += other.differs;
        self.fails += other.fails;
    }

    /// Number of claims counted.
    pub fn total(&self) -> usize {
        self.holds + self.differs + self.fails
    }
}

impl std::fmt::Display for Tally {
    /// `"31 claims: 25 hold, 6 differ from the paper's printed figures, 0 fail"`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} claims: {} hold, {} differ from the paper's printed figures, {} fail",
            self.total(),
            self.holds,
            self.differs,
            self.fails
        )
    }
}

/// One element of a [`Report`], in document order.
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    /// A section heading; the level is clamped to 1–6 when rendered.
    Heading(u8, String),
    /// A paragraph of plain text.
    Paragraph(String),
    /// A table; rows shorter than the widest row (or the header) are padded
    /// with empty cells.
    Table {
        /// Column titles.
        header: Vec<String>,
        /// Body rows.
        rows: Vec<Vec<String>>,
    },
    /// A figure: `path` is relative to the report file (e.g. `"fig/x.png"`).
    Image {
        /// Image path relative to the report.
        path: String,
        /// Caption shown under the image (also its alt text).
        caption: String,
    },
    /// Preformatted text, shown verbatim in a monospace block.
    Code(String),
    /// A link to a file beside the report (e.g. a replay page), on a line
    /// of its own.
    Link {
        /// Target path relative to the report.
        path: String,
        /// Link text.
        text: String,
    },
}

/// A titled document, built block by block and rendered with
/// [`Report::to_markdown`] or [`Report::to_html`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Report {
    /// Document title (Markdown `#` line, HTML `<title>` and `<h1>`).
    pub title: String,
    /// Content in document order.
    pub blocks: Vec<Block>,
}

impl Report {
    /// An empty report called `title`.
    pub fn new(title: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            blocks: Vec::new(),
        }
    }

    /// Appends a heading of `level` (1 = top; the title is already level 1).
    pub fn heading(&mut self, level: u8, text: impl Into<String>) -> &mut Self {
        self.blocks.push(Block::Heading(level, text.into()));
        self
    }

    /// Appends a paragraph.
    pub fn paragraph(&mut self, text: impl Into<String>) -> &mut Self {
        self.blocks.push(Block::Paragraph(text.into()));
        self
    }

    /// Appends a table.
    pub fn table(&mut self, header: Vec<String>, rows: Vec<Vec<String>>) -> &mut Self {
        self.blocks.push(Block::Table { header, rows });
        self
    }

    /// Appends a figure whose `path` is relative to the report file.
    pub fn image(&mut self, path: impl Into<String>, caption: impl Into<String>) -> &mut Self {
        self.blocks.push(Block::Image {
            path: path.into(),
            caption: caption.into(),
        });
        self
    }

    /// Appends a link to `path` (relative to the report).
    pub fn link(&mut self, path: impl Into<String>, text: impl Into<String>) -> &mut Self {
        self.blocks.push(Block::Link {
            path: path.into(),
            text: text.into(),
        });
        self
    }

    /// Appends a verbatim code block.
    pub fn code(&mut self, text: impl Into<String>) -> &mut Self {
        self.blocks.push(Block::Code(text.into()));
        self
    }

    /// Renders GitHub-flavoured Markdown.
    pub fn to_markdown(&self) -> String {
        let mut out = format!("# {}\n", md_line(&self.title));
        for block in &self.blocks {
            out.push('\n');
            match block {
                Block::Heading(level, text) => {
                    let hashes = "#".repeat(usize::from((*level).clamp(1, 6)));
                    let _ = writeln!(out, "{hashes} {}", md_line(text));
                }
                Block::Paragraph(text) => {
                    let _ = writeln!(out, "{}", md_text(text));
                }
                Block::Table { header, rows } => md_table(&mut out, header, rows),
                Block::Image { path, caption } => {
                    let _ = writeln!(out, "![{}]({})", md_line(caption), url_path(path));
                    if !caption.trim().is_empty() {
                        let _ = writeln!(out, "\n*{}*", md_line(caption));
                    }
                }
                Block::Link { path, text } => {
                    let _ = writeln!(out, "[{}]({})", md_line(text), url_path(path));
                }
                Block::Code(text) => {
                    let fence = "`".repeat(longest_run(text, '`').max(2) + 1);
                    let body = text.strip_suffix('\n').unwrap_or(text);
                    let _ = writeln!(out, "{fence}text\n{body}\n{fence}");
                }
            }
        }
        out
    }

    /// Renders one self-contained HTML page (embedded CSS, no scripts, no
    /// external resources other than the relative image paths).
    pub fn to_html(&self) -> String {
        let title = html(&self.title);
        let mut out = format!(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n\
             <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
             <title>{title}</title>\n<style>\n{CSS}</style>\n</head>\n<body>\n<main>\n\
             <h1>{title}</h1>\n"
        );
        for block in &self.blocks {
            match block {
                Block::Heading(level, text) => {
                    let l = (*level).clamp(1, 6);
                    let _ = writeln!(out, "<h{l}>{}</h{l}>", html(text));
                }
                Block::Paragraph(text) => {
                    let _ = writeln!(out, "<p>{}</p>", html(text));
                }
                Block::Table { header, rows } => html_table(&mut out, header, rows),
                Block::Image { path, caption } => {
                    let _ = write!(
                        out,
                        "<figure>\n<img src=\"{}\" alt=\"{}\">\n",
                        html(&url_path(path)),
                        html(caption)
                    );
                    if !caption.trim().is_empty() {
                        let _ = writeln!(out, "<figcaption>{}</figcaption>", html(caption));
                    }
                    out.push_str("</figure>\n");
                }
                Block::Link { path, text } => {
                    let _ = writeln!(
                        out,
                        "<p><a href=\"{}\">{}</a></p>",
                        html(&url_path(path)),
                        html(text)
                    );
                }
                Block::Code(text) => {
                    let _ = writeln!(out, "<pre><code>{}</code></pre>", html(text));
                }
            }
        }
        out.push_str("</main>\n</body>\n</html>\n");
        out
    }
}

/// Embedded stylesheet of the HTML rendering.
const CSS: &str = "\
body { font-family: system-ui, -apple-system, 'Segoe UI', 'DejaVu Sans', sans-serif;
  line-height: 1.55; color: #1d1d1f; background: #fff; margin: 0; }
main { max-width: 1000px; margin: 0 auto; padding: 1.5rem 1.25rem 4rem; }
h1, h2, h3, h4 { line-height: 1.25; margin: 1.6em 0 0.5em; }
h1 { font-size: 1.9rem; border-bottom: 2px solid #ddd; padding-bottom: 0.3em; }
h2 { font-size: 1.45rem; border-bottom: 1px solid #e5e5e5; padding-bottom: 0.2em; }
.table-wrap { overflow-x: auto; margin: 1em 0; }
table { border-collapse: collapse; font-size: 0.95rem; }
th, td { border: 1px solid #c8c8c8; padding: 0.35em 0.7em; text-align: left; vertical-align: top; }
th { background: #f0f2f5; font-weight: 600; }
tbody tr:nth-child(even) { background: #fafbfc; }
th.num, td.num { text-align: right; font-variant-numeric: tabular-nums; }
td.holds { background: #e6f4ea; color: #1e6b32; font-weight: 600; }
td.differs { background: #fff4e0; color: #7a4a00; }
td.differs::first-line { font-weight: 600; }
td.fails { background: #fdecea; color: #a31515; font-weight: 600; }
figure { margin: 1.5em 0; text-align: center; }
img { max-width: 100%; height: auto; border: 1px solid #eee; }
figcaption { font-style: italic; color: #555; margin-top: 0.4em; }
pre { background: #f6f8fa; border: 1px solid #e1e4e8; border-radius: 4px; padding: 0.8em 1em;
  overflow-x: auto; font-size: 0.88rem; line-height: 1.4; }
code { font-family: 'DejaVu Sans Mono', Menlo, Consolas, monospace; }
";

/// HTML-escapes text for element content and quoted attribute values.
fn html(text: &str) -> String {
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

/// Percent-encodes the characters of a relative path that would break a
/// Markdown link or an HTML attribute (space, parentheses, angle brackets, `%`…).
fn url_path(path: &str) -> String {
    let mut out = String::with_capacity(path.len());
    for c in path.chars() {
        match c {
            ' ' | '(' | ')' | '<' | '>' | '"' | '\'' | '%' | '#' | '?' | '\\' | '\t' | '\n' => {
                let mut buf = [0u8; 4];
                for b in c.encode_utf8(&mut buf).bytes() {
                    let _ = write!(out, "%{b:02X}");
                }
            }
            _ => out.push(c),
        }
    }
    out
}

/// Escapes inline Markdown: HTML-significant characters become entities and
/// Markdown punctuation is backslash-escaped (including `|`, for tables).
fn md_inline(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '\\' | '`' | '*' | '_' | '[' | ']' | '|' | '~' => {
                out.push('\\');
                out.push(c);
            }
            _ => out.push(c),
        }
    }
    out
}

/// Escapes one line so it cannot start a block construct (heading, list,
/// rule, numbered item) and stays a single line.
fn md_line(text: &str) -> String {
    let one_line = text.split(['\r', '\n']).collect::<Vec<_>>().join(" ");
    let escaped = md_inline(one_line.trim());
    protect_line_start(&escaped)
}

/// Escapes a (possibly multi-line) paragraph; blank lines are collapsed so
/// the text stays one paragraph.
fn md_text(text: &str) -> String {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(|l| protect_line_start(&md_inline(l)))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Backslash-escapes a leading `#`, `-`, `+`, `=` or the dot of `12.` so a line
/// is not read as a heading, list item, setext underline or numbered item.
fn protect_line_start(line: &str) -> String {
    if line.starts_with(['#', '-', '+', '=']) {
        return format!("\\{line}");
    }
    let digits = line.chars().take_while(char::is_ascii_digit).count();
    if digits > 0 && line[digits..].starts_with(['.', ')']) {
        return format!("{}\\{}", &line[..digits], &line[digits..]);
    }
    line.to_string()
}

/// Longest run of `c` in `text`.
fn longest_run(text: &str, c: char) -> usize {
    let (mut best, mut run) = (0, 0);
    for ch in text.chars() {
        run = if ch == c { run + 1 } else { 0 };
        best = best.max(run);
    }
    best
}

/// Header and rows padded to a common column count.
fn rectangular(header: &[String], rows: &[Vec<String>]) -> (Vec<String>, Vec<Vec<String>>) {
    let width = rows
        .iter()
        .map(Vec::len)
        .chain([header.len(), 1])
        .max()
        .unwrap_or(1);
    let pad = |r: &[String]| {
        let mut r = r.to_vec();
        r.resize(width, String::new());
        r
    };
    (pad(header), rows.iter().map(|r| pad(r)).collect())
}

/// Whether every non-empty cell of column `j` is a number (and one is).
fn numeric_column(rows: &[Vec<String>], j: usize) -> bool {
    let mut any = false;
    for cell in rows.iter().map(|r| r[j].trim()).filter(|c| !c.is_empty()) {
        if cell.parse::<f64>().is_err() {
            return false;
        }
        any = true;
    }
    any
}

fn md_cell(text: &str) -> String {
    text.lines()
        .map(|l| md_inline(l.trim()))
        .collect::<Vec<_>>()
        .join("<br>")
}

fn md_table(out: &mut String, header: &[String], rows: &[Vec<String>]) {
    let (header, rows) = rectangular(header, rows);
    let row = |cells: &[String]| {
        let cells: Vec<String> = cells.iter().map(|c| md_cell(c)).collect();
        format!("| {} |\n", cells.join(" | "))
    };
    out.push_str(&row(&header));
    let rule: Vec<&str> = (0..header.len())
        .map(|j| {
            if numeric_column(&rows, j) {
                "---:"
            } else {
                "---"
            }
        })
        .collect();
    let _ = writeln!(out, "| {} |", rule.join(" | "));
    for r in &rows {
        out.push_str(&row(r));
    }
}

fn html_table(out: &mut String, header: &[String], rows: &[Vec<String>]) {
    let (header, rows) = rectangular(header, rows);
    let numeric: Vec<bool> = (0..header.len())
        .map(|j| numeric_column(&rows, j))
        .collect();
    out.push_str("<div class=\"table-wrap\"><table>\n<thead><tr>");
    for (h, &num) in header.iter().zip(&numeric) {
        let class = if num { " class=\"num\"" } else { "" };
        let _ = write!(out, "<th{class}>{}</th>", html(h));
    }
    out.push_str("</tr></thead>\n<tbody>\n");
    for r in &rows {
        out.push_str("<tr>");
        for (j, cell) in r.iter().enumerate() {
            let t = cell.trim_start();
            let class = if t.starts_with(HOLDS_MARK) {
                " class=\"holds\""
            } else if t.starts_with(DIFFERS_MARK) {
                " class=\"differs\""
            } else if t.starts_with(FAILS_MARK) {
                " class=\"fails\""
            } else if numeric[j] {
                " class=\"num\""
            } else {
                ""
            };
            let body = cell.lines().map(html).collect::<Vec<_>>().join("<br>");
            let _ = write!(out, "<td{class}>{body}</td>");
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody>\n</table></div>\n");
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Report {
        let mut r = Report::new("Results <A & B>");
        r.heading(2, "Claim | 1")
            .paragraph("x < y & z | w, *not bold*, a_b")
            .table(
                vec!["claim".into(), "value".into(), "verdict".into()],
                vec![
                    vec!["a|b".into(), "1.5".into(), verdict(true)],
                    vec!["<c>".into(), "-2e-3".into(), verdict(false)],
                    vec!["short row".into()],
                ],
            )
            .image("fig/consensus x.png", "Consensus <x> & y")
            .code("fn main() { let a = 1 < 2 && true; }\n```\n");
        r
    }

    /// Splits a Markdown table row on unescaped pipes.
    fn md_cells(line: &str) -> usize {
        let mut n = 0;
        let mut prev = ' ';
        for c in line.chars() {
            if c == '|' && prev != '\\' {
                n += 1;
            }
            prev = c;
        }
        n
    }

    #[test]
    fn markdown_escapes_text() {
        let md = sample().to_markdown();
        assert!(md.starts_with("# Results &lt;A &amp; B&gt;\n"), "{md}");
        assert!(md.contains("## Claim \\| 1\n"));
        assert!(md.contains("x &lt; y &amp; z \\| w, \\*not bold\\*, a\\_b"));
        assert!(!md.contains("<c>") && !md.contains("<x>"));
        assert!(md.contains("![Consensus &lt;x&gt; &amp; y](fig/consensus%20x.png)"));
    }

    #[test]
    fn markdown_table_is_rectangular_and_aligned() {
        let md = sample().to_markdown();
        let table: Vec<&str> = md.lines().filter(|l| l.starts_with('|')).collect();
        assert_eq!(table.len(), 5, "{md}");
        assert!(table.iter().all(|l| md_cells(l) == 4), "{table:#?}");
        assert_eq!(table[1], "| --- | ---: | --- |");
        assert!(table[2].contains("a\\|b") && table[2].contains("✔ holds"));
        assert!(table[4].starts_with("| short row |  |  |"));
    }

    #[test]
    fn markdown_code_block_is_verbatim_with_a_longer_fence() {
        let md = sample().to_markdown();
        assert!(md.contains("````text\nfn main() { let a = 1 < 2 && true; }\n```\n````\n"));
    }

    #[test]
    fn markdown_line_starts_cannot_become_blocks() {
        let mut r = Report::new("t");
        r.paragraph("# not a heading\n- not a list\n12. not numbered");
        let md = r.to_markdown();
        assert!(md.contains("\\# not a heading\n\\- not a list\n12\\. not numbered"));
    }

    #[test]
    fn html_escapes_and_is_self_contained() {
        let h = sample().to_html();
        assert!(h.starts_with("<!DOCTYPE html>"));
        assert!(h.contains("<title>Results &lt;A &amp; B&gt;</title>"));
        assert!(h.contains("<p>x &lt; y &amp; z | w, *not bold*, a_b</p>"));
        assert!(h.contains("<td>&lt;c&gt;</td>"));
        assert!(
            h.contains("<img src=\"fig/consensus%20x.png\" alt=\"Consensus &lt;x&gt; &amp; y\">")
        );
        assert!(h.contains("1 &lt; 2 &amp;&amp; true"));
        assert!(h.contains("<style>") && h.contains("max-width: 100%"));
        assert!(!h.contains("<script") && !h.contains("http"));
        assert_eq!(h.matches("<tr>").count(), 4);
    }

    #[test]
    fn html_marks_verdicts_and_numbers() {
        let h = sample().to_html();
        assert!(h.contains("<td class=\"holds\">✔ holds</td>"));
        assert!(h.contains("<td class=\"fails\">✘ fails</td>"));
        assert!(h.contains("<td class=\"num\">1.5</td>"));
    }

    #[test]
    fn three_verdicts_render_and_count() {
        let verdicts = [
            Verdict::Holds,
            Verdict::Differs("printed 0.85 | <measured> 0.49".into()),
            Verdict::Fails,
            Verdict::of(true),
        ];
        let mut r = Report::new("t");
        r.table(
            vec!["claim".into(), "verdict".into()],
            verdicts
                .iter()
                .map(|v| vec!["c".into(), v.cell()])
                .collect(),
        );
        let h = r.to_html();
        assert!(h.contains("<td class=\"holds\">✔ holds</td>"), "{h}");
        assert!(h.contains(
            "<td class=\"differs\">≠ differs<br>printed 0.85 | &lt;measured&gt; 0.49</td>"
        ));
        assert!(h.contains("<td class=\"fails\">✘ fails</td>"));
        assert!(h.contains("td.differs::first-line"));
        let md = r.to_markdown();
        assert!(
            md.contains("| c | ≠ differs<br>printed 0.85 \\| &lt;measured&gt; 0.49 |"),
            "{md}"
        );
        let mut tally = Tally::default();
        for v in &verdicts {
            tally.add(v);
        }
        assert_eq!((tally.holds, tally.differs, tally.fails), (2, 1, 1));
        assert_eq!(
            tally.to_string(),
            "4 claims: 2 hold, 1 differ from the paper's printed figures, 1 fail"
        );
        assert_eq!(Verdict::Differs(" ".into()).cell(), "≠ differs");
    }

    #[test]
    fn heading_levels_are_clamped() {
        let mut r = Report::new("t");
        r.heading(0, "zero").heading(9, "nine");
        assert!(r.to_markdown().contains("\n# zero\n\n###### nine\n"));
        let h = r.to_html();
        assert!(h.contains("<h1>zero</h1>") && h.contains("<h6>nine</h6>"));
    }
}
