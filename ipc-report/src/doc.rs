//! A tiny document model rendered both as Markdown (report.md) and as HTML (index.html,
//! report.html), so the two carry the same content and every page escapes and lays out its text
//! in one place. Inline markup in text: `**bold**` and `` `code` ``.

use crate::plot::Svg;

pub enum Block {
    Heading(u8, String),
    Para(String),
    List(Vec<String>),
    Table(Table),
    Image {
        src: String,
        alt: String,
    },
    /// A plot drawn by [`crate::plot`], inline in the page, with its caption.
    Figure {
        svg: Svg,
        caption: String,
    },
    /// A short remark set apart from the text.
    Note(Tone, String),
    /// Text shown as it is, in a fixed-width font (a JSON file's content, a command).
    Pre(String),
    /// A part the reader opens when wanted (the method's details, a long listing): its summary
    /// line, then its blocks.
    Details {
        summary: String,
        blocks: Vec<Block>,
    },
}

/// What kind of remark a [`Block::Note`] is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tone {
    /// Something worth knowing (an assumption the page made, where else a result is).
    Note,
    /// Something that limits the result (a residual above the noise, data left out).
    Warning,
}

/// How a table column's cells sit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Align {
    /// Numbers right, words left, cell by cell; the header goes with most of its column.
    #[default]
    Auto,
    Left,
    /// For columns of numbers that [`Align::Auto`] would take for words: an interval
    /// "[0.1, 0.2]", a change "3.1 → 0.9", a count with another in brackets.
    Right,
}

/// One cell of a [`Table`].
#[derive(Clone, Debug, PartialEq)]
pub enum Cell {
    /// Words or a number, with inline markup.
    Text(String),
    /// Several lines in one cell (HTML: each on a line of its own, wrapping at spaces when the
    /// column is narrow; Markdown: joined by "; ").
    Lines(Vec<String>),
    /// A name (a file, a variable) shown as it is: no markup, never wrapped.
    Name(String),
    /// A name made of parts joined by `separator` ("a+b+c"), that may wrap after each
    /// separator and nowhere else; the text copied from the page is the joined name.
    Joined { parts: Vec<String>, separator: String },
}

impl From<String> for Cell {
    fn from(s: String) -> Cell {
        Cell::Text(s)
    }
}

impl From<&str> for Cell {
    fn from(s: &str) -> Cell {
        Cell::Text(s.to_string())
    }
}

impl Cell {
    /// The cell as plain text (the Markdown form, before escaping).
    fn plain(&self) -> String {
        match self {
            Cell::Text(t) | Cell::Name(t) => t.clone(),
            Cell::Lines(lines) => lines.join("; "),
            Cell::Joined { parts, separator } => parts.join(separator),
        }
    }

    fn is_number(&self) -> bool {
        matches!(self, Cell::Text(t) if is_number(t))
    }
}

/// A table. Every table sits in its own box that scrolls sideways when the table is wider than
/// the page, so a wide one never widens the page; numbers never wrap.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    pub head: Vec<String>,
    pub rows: Vec<Vec<Cell>>,
    /// Per column; columns without an entry are [`Align::Auto`].
    pub align: Vec<Align>,
}

impl Table {
    pub fn new(head: &[&str]) -> Table {
        Table { head: head.iter().map(|s| s.to_string()).collect(), ..Default::default() }
    }

    /// Set the alignment of column `column` (0-based).
    pub fn align(mut self, column: usize, align: Align) -> Table {
        if self.align.len() <= column {
            self.align.resize(column + 1, Align::Auto);
        }
        self.align[column] = align;
        self
    }

    pub fn row(&mut self, cells: Vec<Cell>) {
        self.rows.push(cells);
    }

    fn column_align(&self, column: usize) -> Align {
        self.align.get(column).copied().unwrap_or_default()
    }
}

#[derive(Default)]
pub struct Doc {
    pub title: String,
    pub blocks: Vec<Block>,
}

impl Doc {
    pub fn h(&mut self, level: u8, text: impl Into<String>) {
        self.blocks.push(Block::Heading(level, text.into()));
    }
    pub fn p(&mut self, text: impl Into<String>) {
        self.blocks.push(Block::Para(text.into()));
    }
    pub fn list(&mut self, items: Vec<String>) {
        self.blocks.push(Block::List(items));
    }
    /// A table of text cells, every column [`Align::Auto`].
    pub fn table(&mut self, head: &[&str], rows: Vec<Vec<String>>) {
        let rows = rows.into_iter().map(|r| r.into_iter().map(Cell::Text).collect()).collect();
        self.blocks.push(Block::Table(Table { rows, ..Table::new(head) }));
    }
    pub fn push_table(&mut self, table: Table) {
        self.blocks.push(Block::Table(table));
    }
    pub fn img(&mut self, src: impl Into<String>, alt: impl Into<String>) {
        self.blocks.push(Block::Image { src: src.into(), alt: alt.into() });
    }
    pub fn figure(&mut self, svg: Svg, caption: impl Into<String>) {
        self.blocks.push(Block::Figure { svg, caption: caption.into() });
    }
    pub fn note(&mut self, text: impl Into<String>) {
        self.blocks.push(Block::Note(Tone::Note, text.into()));
    }
    pub fn warning(&mut self, text: impl Into<String>) {
        self.blocks.push(Block::Note(Tone::Warning, text.into()));
    }
    pub fn pre(&mut self, text: impl Into<String>) {
        self.blocks.push(Block::Pre(text.into()));
    }
    /// A collapsed part with `summary` as its visible line, its content built by `body`.
    pub fn details(&mut self, summary: impl Into<String>, body: impl FnOnce(&mut Doc)) {
        let mut inner = Doc::default();
        body(&mut inner);
        self.blocks.push(Block::Details { summary: summary.into(), blocks: inner.blocks });
    }

    pub fn markdown(&self) -> String {
        let mut out = format!("# {}\n\n", self.title);
        markdown_blocks(&self.blocks, &mut out);
        out
    }

    pub fn html(&self) -> String {
        let mut out = String::from("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>");
        out += &escape(&self.title);
        out += "</title>\n<style>\n\
body { font-family: sans-serif; max-width: 1000px; margin: 2em auto; padding: 0 1em; line-height: 1.45; color: #222; }\n\
table { border-collapse: collapse; font-size: 0.9em; }\n\
.table { overflow-x: auto; max-width: 100%; margin: 0.5em 0 1.2em; }\n\
th, td { border: 1px solid #bbb; padding: 0.25em 0.55em; text-align: right; }\n\
td { white-space: nowrap; } th { background: #eee; } .text { text-align: left; white-space: normal; }\n\
td.lines { white-space: normal; min-width: 22em; } td.name, .num { white-space: nowrap; }\n\
img { max-width: 100%; border: 1px solid #ddd; }\n\
figure { margin: 0.5em 0 1.2em; } figure svg { max-width: 100%; height: auto; display: block; }\n\
figcaption { font-size: 0.9em; color: #444; }\n\
.note, .warning { padding: 0.4em 0.8em; border-left: 4px solid #7a9cc6; background: #f2f6fb; }\n\
.warning { border-left-color: #d08a1c; background: #fdf5e8; }\n\
pre { background: #f6f6f6; padding: 0.5em 0.8em; overflow-x: auto; }\n\
details { margin: 0.5em 0 1em; } summary { cursor: pointer; font-weight: bold; }\n\
code { background: #f3f3f3; padding: 0 0.2em; }\n\
</style>\n</head>\n<body>\n";
        out += &format!("<h1>{}</h1>\n", inline(&self.title));
        html_blocks(&self.blocks, &mut out);
        out += "</body>\n</html>\n";
        out
    }
}

fn markdown_blocks(blocks: &[Block], out: &mut String) {
    for b in blocks {
        match b {
            Block::Heading(l, t) => *out += &format!("{} {t}\n\n", "#".repeat(*l as usize)),
            Block::Para(t) => *out += &format!("{t}\n\n"),
            Block::List(items) => {
                for i in items {
                    *out += &format!("- {i}\n");
                }
                *out += "\n";
            }
            Block::Table(t) => {
                let cell = |s: &str| s.replace('|', "\\|");
                *out += &format!("| {} |\n", t.head.iter().map(|h| cell(h)).collect::<Vec<_>>().join(" | "));
                *out += &format!("|{}\n", "---|".repeat(t.head.len()));
                for r in &t.rows {
                    *out += &format!("| {} |\n", r.iter().map(|c| cell(&c.plain())).collect::<Vec<_>>().join(" | "));
                }
                *out += "\n";
            }
            Block::Image { src, alt } => *out += &format!("![{alt}]({src})\n\n"),
            // Markdown has no inline SVG that its viewers show; the figure is in the HTML page.
            Block::Figure { caption, .. } => *out += &format!("*Figure: {caption}* (drawn in the HTML page)\n\n"),
            Block::Note(tone, t) => {
                let label = match tone {
                    Tone::Note => "Note",
                    Tone::Warning => "Warning",
                };
                *out += &format!("> **{label}:** {t}\n\n");
            }
            Block::Pre(t) => *out += &format!("```\n{}\n```\n\n", t.trim_end()),
            Block::Details { summary, blocks } => {
                *out += &format!("**{summary}**\n\n");
                markdown_blocks(blocks, out);
            }
        }
    }
}

fn html_blocks(blocks: &[Block], out: &mut String) {
    for b in blocks {
        match b {
            Block::Heading(l, t) => {
                let l = (*l).clamp(1, 6);
                *out += &format!("<h{l}>{}</h{l}>\n", inline(t));
            }
            Block::Para(t) => *out += &format!("<p>{}</p>\n", inline(t)),
            Block::List(items) => {
                *out += "<ul>\n";
                for i in items {
                    *out += &format!("<li>{}</li>\n", inline(i));
                }
                *out += "</ul>\n";
            }
            Block::Table(t) => html_table(t, out),
            Block::Image { src, alt } => {
                *out += &format!("<p><img src=\"{}\" alt=\"{}\"></p>\n", escape(src), escape(alt))
            }
            Block::Figure { svg, caption } => {
                *out += "<figure>\n";
                if svg.is_empty() {
                    // Said, not left as a silent gap where the plot would be.
                    *out += "<p class=\"note\">Nothing to draw: no finite points.</p>\n";
                } else {
                    *out += svg.as_str();
                    *out += "\n";
                }
                *out += &format!("<figcaption>{}</figcaption>\n</figure>\n", inline(caption));
            }
            Block::Note(tone, t) => {
                let class = match tone {
                    Tone::Note => "note",
                    Tone::Warning => "warning",
                };
                *out += &format!("<p class=\"{class}\">{}</p>\n", inline(t));
            }
            Block::Pre(t) => *out += &format!("<pre>{}</pre>\n", escape(t.trim_end())),
            Block::Details { summary, blocks } => {
                *out += &format!("<details>\n<summary>{}</summary>\n", inline(summary));
                html_blocks(blocks, out);
                *out += "</details>\n";
            }
        }
    }
}

fn html_table(t: &Table, out: &mut String) {
    // Numbers align right so that their digits line up, words (a claim, a case name, "not
    // settled") left; a header goes with most of its column.
    let class = |words: bool| if words { " class=\"text\"" } else { "" };
    *out += "<div class=\"table\"><table>\n<tr>";
    for (j, h) in t.head.iter().enumerate() {
        let words = match t.column_align(j) {
            Align::Left => true,
            Align::Right => false,
            Align::Auto => {
                let words = t.rows.iter().filter(|r| r.get(j).is_some_and(|c| !c.is_number())).count();
                2 * words >= t.rows.len()
            }
        };
        *out += &format!("<th{}>{}</th>", class(words), inline(h));
    }
    *out += "</tr>\n";
    for r in &t.rows {
        *out += "<tr>";
        for (j, c) in r.iter().enumerate() {
            let words = match t.column_align(j) {
                Align::Left => true,
                Align::Right => false,
                Align::Auto => !c.is_number(),
            };
            match c {
                // A cell that is a number does not wrap anyway (td), and has no markup.
                Cell::Text(s) if is_number(s) => *out += &format!("<td{}>{}</td>", class(words), escape(s)),
                Cell::Text(s) => *out += &format!("<td{}>{}</td>", class(words), inline(s)),
                Cell::Name(s) => {
                    let align = if words { "text name" } else { "name" };
                    *out += &format!("<td class=\"{align}\">{}</td>", escape(s));
                }
                Cell::Lines(lines) => {
                    let align = if words { "text lines" } else { "lines" };
                    let body = lines.iter().map(|l| inline(l)).collect::<Vec<_>>().join("<br>");
                    *out += &format!("<td class=\"{align}\">{body}</td>");
                }
                Cell::Joined { parts, separator } => {
                    // <wbr>: a break opportunity that adds no character to copied text.
                    let sep = format!("{}<wbr>", escape(separator));
                    let body = parts.iter().map(|p| escape(p)).collect::<Vec<_>>().join(&sep);
                    *out += &format!("<td{}>{body}</td>", class(words));
                }
            }
        }
        *out += "</tr>\n";
    }
    *out += "</table></div>\n";
}

/// A table cell that shows a number (with an optional marker such as the `*` of a default, or
/// "n/a"), as opposed to words.
fn is_number(cell: &str) -> bool {
    let c = cell.trim().trim_end_matches('*');
    c == "n/a" || c.parse::<f64>().is_ok()
}

pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            _ => o.push(c),
        }
    }
    o
}

/// Escape, then turn `**x**` into <strong> and `` `x` `` into <code> (paired markers only), and
/// keep each number with a minus sign in it on one line.
fn inline(s: &str) -> String {
    let s = unbroken_numbers(&escape(s));
    let s = pairs(&s, "**", "strong");
    pairs(&s, "`", "code")
}

/// Wrap each word that is a number with a '-' in it ("1.5e-5", "[-0.0013,") in a span that does
/// not wrap: browsers break lines after a hyphen, also inside an exponent.
fn unbroken_numbers(s: &str) -> String {
    let number = |w: &str| {
        let core = w.trim_start_matches(['[', '(']).trim_end_matches([',', ';', ':', '.', ']', ')', '%']);
        core.contains('-') && core.parse::<f64>().is_ok()
    };
    s.split(' ')
        .map(|w| if number(w) { format!("<span class=\"num\">{w}</span>") } else { w.to_string() })
        .collect::<Vec<_>>()
        .join(" ")
}

fn pairs(s: &str, marker: &str, tag: &str) -> String {
    let parts: Vec<&str> = s.split(marker).collect();
    if parts.len() < 3 {
        return s.to_string();
    }
    let mut o = String::new();
    let paired = if parts.len() % 2 == 1 { parts.len() } else { parts.len() - 1 };
    for (i, p) in parts.iter().enumerate() {
        if i > 0 {
            if i < paired {
                o += &if i % 2 == 1 { format!("<{tag}>") } else { format!("</{tag}>") };
            } else {
                o += marker;
            }
        }
        o += p;
    }
    o
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inline_markup() {
        assert_eq!(inline("a **b** `c<d>` e"), "a <strong>b</strong> <code>c&lt;d&gt;</code> e");
        assert_eq!(inline("a ** b"), "a ** b");
    }

    #[test]
    fn numbers_with_a_minus_do_not_break() {
        assert_eq!(
            inline("p 1.5e-5, [-0.2, 0.3] a-b"),
            "p <span class=\"num\">1.5e-5,</span> <span class=\"num\">[-0.2,</span> 0.3] a-b"
        );
        assert_eq!(inline("x = -3."), "x = <span class=\"num\">-3.</span>");
    }

    #[test]
    fn markdown_table_escapes_pipes() {
        let mut d = Doc { title: "T".into(), ..Default::default() };
        d.table(&["peak |F|"], vec![vec!["1".into()]]);
        assert!(d.markdown().contains("| peak \\|F\\| |"));
        assert!(d.html().contains("<th>peak |F|</th>"));
    }

    #[test]
    fn words_align_left_numbers_right() {
        let mut d = Doc { title: "T".into(), ..Default::default() };
        d.table(
            &["case", "IAE", "settling"],
            vec![
                vec!["nominal".into(), "0.731".into(), "2.05".into()],
                vec!["length".into(), "1e-3*".into(), "not settled".into()],
            ],
        );
        let html = d.html();
        assert!(html.contains("<th class=\"text\">case</th><th>IAE</th><th class=\"text\">settling</th>"), "{html}");
        assert!(html.contains("<td class=\"text\">nominal</td><td>0.731</td><td>2.05</td>"), "{html}");
        assert!(html.contains("<td>1e-3*</td><td class=\"text\">not settled</td>"), "{html}");
    }

    #[test]
    fn a_column_can_be_set_right_or_left() {
        let mut t = Table::new(&["interval", "count"]).align(0, Align::Right).align(1, Align::Left);
        t.row(vec!["[0.1, 0.2]".into(), "3".into()]);
        let mut d = Doc::default();
        d.push_table(t);
        let html = d.html();
        assert!(html.contains("<th>interval</th><th class=\"text\">count</th>"), "{html}");
        assert!(html.contains("<td>[0.1, 0.2]</td><td class=\"text\">3</td>"), "{html}");
    }

    #[test]
    fn a_joined_name_breaks_only_after_its_separators_and_a_name_not_at_all() {
        let mut t = Table::new(&["effect", "lines"]);
        let joined = Cell::Joined { parts: vec!["a_b".into(), "c<d".into()], separator: "+".into() };
        t.row(vec![joined, Cell::Lines(vec!["x = 1".into(), "y = 2".into()])]);
        t.row(vec![Cell::Name("Experiment-**1**.csv".into()), "z".into()]);
        let mut d = Doc::default();
        d.push_table(t);
        let html = d.html();
        assert!(html.contains("<td class=\"text\">a_b+<wbr>c&lt;d</td>"), "{html}");
        assert!(html.contains("<td class=\"text lines\">x = 1<br>y = 2</td>"), "{html}");
        // A name: whole, and its characters are not markup.
        assert!(html.contains("<td class=\"text name\">Experiment-**1**.csv</td>"), "{html}");
        assert!(html.contains("td.name, .num { white-space: nowrap; }"), "{html}");
        let md = d.markdown();
        assert!(md.contains("| a_b+c<d | x = 1; y = 2 |"), "{md}");
    }

    #[test]
    fn every_table_scrolls_in_its_own_box() {
        let mut d = Doc::default();
        d.table(&["a"], vec![vec!["1".into()]]);
        let html = d.html();
        assert!(html.contains("<div class=\"table\"><table>") && html.contains("</table></div>"), "{html}");
        assert!(html.contains(".table { overflow-x: auto;"), "{html}");
    }

    #[test]
    fn notes_details_and_preformatted_text_are_escaped() {
        let mut d = Doc::default();
        d.warning("residual > noise");
        d.details("how <it> works", |inner| {
            inner.p("inside");
            inner.pre("{\"a\": 1 < 2}\n");
        });
        let html = d.html();
        assert!(html.contains("<p class=\"warning\">residual &gt; noise</p>"), "{html}");
        assert!(html.contains("<details>\n<summary>how &lt;it&gt; works</summary>\n<p>inside</p>\n"), "{html}");
        assert!(html.contains("<pre>{&quot;a&quot;: 1 &lt; 2}</pre>\n</details>"), "{html}");
        let md = d.markdown();
        assert!(md.contains("> **Warning:** residual > noise") && md.contains("**how <it> works**"), "{md}");
        assert!(md.contains("```\n{\"a\": 1 < 2}\n```"), "{md}");
    }
}
