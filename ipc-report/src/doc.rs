//! A tiny document model rendered both as Markdown (report.md) and as HTML (index.html), so the
//! two carry the same content. Inline markup in text: `**bold**` and `` `code` ``.

pub enum Block {
    Heading(u8, String),
    Para(String),
    List(Vec<String>),
    Table { head: Vec<String>, rows: Vec<Vec<String>> },
    Image { src: String, alt: String },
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
    pub fn table(&mut self, head: &[&str], rows: Vec<Vec<String>>) {
        self.blocks.push(Block::Table { head: head.iter().map(|s| s.to_string()).collect(), rows });
    }
    pub fn img(&mut self, src: impl Into<String>, alt: impl Into<String>) {
        self.blocks.push(Block::Image { src: src.into(), alt: alt.into() });
    }

    pub fn markdown(&self) -> String {
        let mut out = format!("# {}\n\n", self.title);
        for b in &self.blocks {
            match b {
                Block::Heading(l, t) => out += &format!("{} {t}\n\n", "#".repeat(*l as usize)),
                Block::Para(t) => out += &format!("{t}\n\n"),
                Block::List(items) => {
                    for i in items {
                        out += &format!("- {i}\n");
                    }
                    out += "\n";
                }
                Block::Table { head, rows } => {
                    let cell = |s: &String| s.replace('|', "\\|");
                    out += &format!("| {} |\n", head.iter().map(cell).collect::<Vec<_>>().join(" | "));
                    out += &format!("|{}\n", "---|".repeat(head.len()));
                    for r in rows {
                        out += &format!("| {} |\n", r.iter().map(cell).collect::<Vec<_>>().join(" | "));
                    }
                    out += "\n";
                }
                Block::Image { src, alt } => out += &format!("![{alt}]({src})\n\n"),
            }
        }
        out
    }

    pub fn html(&self) -> String {
        let mut out = String::from("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>");
        out += &escape(&self.title);
        out += "</title>\n<style>\n\
body { font-family: sans-serif; max-width: 1000px; margin: 2em auto; padding: 0 1em; line-height: 1.45; color: #222; }\n\
table { border-collapse: collapse; margin: 0.5em 0 1.2em; font-size: 0.9em; }\n\
th, td { border: 1px solid #bbb; padding: 0.25em 0.55em; text-align: right; }\n\
th { background: #eee; } .text { text-align: left; }\n\
img { max-width: 100%; border: 1px solid #ddd; }\n\
code { background: #f3f3f3; padding: 0 0.2em; }\n\
</style>\n</head>\n<body>\n";
        out += &format!("<h1>{}</h1>\n", inline(&self.title));
        for b in &self.blocks {
            match b {
                Block::Heading(l, t) => {
                    let l = (*l).clamp(1, 6);
                    out += &format!("<h{l}>{}</h{l}>\n", inline(t));
                }
                Block::Para(t) => out += &format!("<p>{}</p>\n", inline(t)),
                Block::List(items) => {
                    out += "<ul>\n";
                    for i in items {
                        out += &format!("<li>{}</li>\n", inline(i));
                    }
                    out += "</ul>\n";
                }
                Block::Table { head, rows } => {
                    // Numbers align right so that their digits line up, words (a claim, a case
                    // name, "not settled") left; a header goes with most of its column.
                    let class = |left: bool| if left { " class=\"text\"" } else { "" };
                    out += "<table>\n<tr>";
                    for (j, h) in head.iter().enumerate() {
                        let words = rows.iter().filter(|r| r.get(j).is_some_and(|c| !is_number(c))).count();
                        out += &format!("<th{}>{}</th>", class(2 * words >= rows.len()), inline(h));
                    }
                    out += "</tr>\n";
                    for r in rows {
                        out += "<tr>";
                        for c in r {
                            out += &format!("<td{}>{}</td>", class(!is_number(c)), inline(c));
                        }
                        out += "</tr>\n";
                    }
                    out += "</table>\n";
                }
                Block::Image { src, alt } => {
                    out += &format!("<p><img src=\"{}\" alt=\"{}\"></p>\n", escape(src), escape(alt))
                }
            }
        }
        out += "</body>\n</html>\n";
        out
    }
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

/// Escape, then turn `**x**` into <strong> and `` `x` `` into <code> (paired markers only).
fn inline(s: &str) -> String {
    let s = escape(s);
    let s = pairs(&s, "**", "strong");
    pairs(&s, "`", "code")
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
}
