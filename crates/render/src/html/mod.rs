//! The offline HTML report: one self-contained page (CSS, JavaScript, figures, data and
//! thumbnails inline; a Content-Security-Policy that forbids any network access), with
//! the score table (sortable, best per column in bold, confidence intervals, ties with
//! the best marked), the SVG figures, links to the CSV files, a grid-cell selector, the
//! query browser (top-2R thumbnails in rank order, hits and misses, first miss, AP and
//! class error) and the WebGL viewer with its 2-D canvas fallback (`viewer.js`).
//!
//! Building the page is pure: plain data in ([`Page`]), a `String` out. [`shapes`] turns
//! meshes and per-vertex fields into display data (decimated, quantised); the callers
//! (`shapeprint score --shapes`, the experiment report, `shapeprint view`) collect them.

pub mod shapes;

use crate::render::png::base64;
use crate::report::csv::num;
use crate::report::{Exporter, OutputFile, ScoreReport, best_row};
use serde_json::json;
use shapeprint_numerics::eval::matrix::Dissimilarity;
use shapeprint_numerics::eval::metrics::SCORE_NAMES;
use shapeprint_numerics::shape::classes::Assignment;

pub use shapes::{DisplayField, DisplayShape};

const STYLE: &str = include_str!("report.css");
const REPORT_JS: &str = include_str!("report.js");
const VIEWER_JS: &str = include_str!("viewer.js");

/// The score table exactly as its CSV file (`header`, `rows` of the same strings), with
/// what the page adds: which columns show by default, and per row and column whether the
/// value is not significantly different from the column's best.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// File the table comes from (shown and linked), e.g. `scores.csv`.
    pub file: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
    /// Columns shown without "all columns" (others are hidden, not dropped).
    pub shown: Vec<bool>,
    /// `tied[row][col]`: not the best, but not significantly different from it.
    pub tied: Vec<Vec<bool>>,
}

impl Table {
    /// Index of a column by name.
    pub fn col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}

/// One scored method (a grid cell, or a submitted matrix) for the query browser.
#[derive(Debug, Clone, PartialEq)]
pub struct Method {
    /// Name used in the per-query tables (`cell-3`, or the matrix's name).
    pub id: String,
    /// Human-readable label (the cell's axis values).
    pub label: String,
    /// Row of this method in the score table (to highlight it).
    pub table_row: Option<usize>,
    /// Per query row: the first retrieved rows (query excluded), in rank order.
    pub ranking: Vec<Vec<usize>>,
    /// Per row: average precision (NaN: undefined).
    pub ap: Vec<f64>,
    /// Per class: 1 − area under its PR curve (NaN: undefined).
    pub class_error: Vec<f64>,
}

/// One shape (matrix row) as the page shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeEntry {
    pub name: String,
    /// Class index into `Page::classes`.
    pub class: usize,
    /// Thumbnail PNG bytes.
    pub thumbnail: Option<Vec<u8>>,
    /// Index into `Page::meshes`.
    pub mesh: Option<usize>,
}

/// Everything a report page shows. Every part is optional: an empty table hides the
/// table section, no methods hide the query browser, no meshes hide the viewer.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Page {
    pub title: String,
    pub description: Option<String>,
    pub table: Option<Table>,
    /// Inline figures: (file name, SVG text).
    pub figures: Vec<(String, String)>,
    /// Files next to the page to link to.
    pub links: Vec<String>,
    pub classes: Vec<String>,
    pub methods: Vec<Method>,
    pub shapes: Vec<ShapeEntry>,
    pub meshes: Vec<DisplayShape>,
    pub notes: Vec<String>,
    /// Field group and member the viewer starts with (else the first group).
    pub initial_field: Option<(String, usize)>,
}

/// Escape text for HTML content and attribute values.
pub fn esc(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&#39;"),
            c => o.push(c),
        }
    }
    o
}

/// JSON for embedding in `<script type="application/json">`: `</` cannot end the
/// element.
fn script_json(v: &serde_json::Value) -> String {
    serde_json::to_string(v)
        .unwrap_or_else(|_| "null".into())
        .replace("</", "<\\/")
}

fn finite_or_null(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

/// Whether a column of a score table is one of the six scores, and which.
fn score_index(name: &str) -> Option<usize> {
    SCORE_NAMES.iter().position(|s| *s == name)
}

fn table_html(t: &Table) -> String {
    let mut h = String::new();
    // Best (largest) value per score column.
    let best: Vec<Option<f64>> = t
        .header
        .iter()
        .enumerate()
        .map(|(c, name)| {
            score_index(name)?;
            t.rows
                .iter()
                .filter_map(|r| r.get(c)?.parse::<f64>().ok())
                .filter(|x| x.is_finite())
                .reduce(f64::max)
        })
        .collect();
    h.push_str(&format!(
        "<p class=\"tablehead\">From <a href=\"{0}\">{0}</a>. Click a heading to sort. \
         <b>Bold</b>: best in its column; <span class=\"tie-key\">dotted</span>: not \
         significantly different from the best (Holm-corrected paired randomisation test); \
         brackets: bootstrap confidence interval. \
         <label><input type=\"checkbox\" id=\"allcols\"> all columns</label></p>\n",
        esc(&t.file)
    ));
    h.push_str("<div class=\"tablewrap\"><table id=\"scores\" class=\"scores\">\n<thead><tr>");
    for (c, name) in t.header.iter().enumerate() {
        let cls = if t.shown.get(c).copied().unwrap_or(true) {
            ""
        } else {
            " class=\"aux\""
        };
        h.push_str(&format!("<th{cls} data-col=\"{c}\">{}</th>", esc(name)));
    }
    h.push_str("</tr></thead>\n<tbody>\n");
    for (r, row) in t.rows.iter().enumerate() {
        h.push_str(&format!("<tr data-row=\"{r}\">"));
        for (c, v) in row.iter().enumerate() {
            let mut cls: Vec<&str> = Vec::new();
            if !t.shown.get(c).copied().unwrap_or(true) {
                cls.push("aux");
            }
            let name = t.header.get(c).map_or("", |s| s.as_str());
            let mut attrs = String::new();
            let mut inner = esc(v);
            if score_index(name).is_some() {
                cls.push("num");
                let parsed = v.parse::<f64>().ok();
                if let (Some(b), Some(x)) = (best[c], parsed)
                    && x == b
                {
                    inner = format!("<b>{inner}</b>");
                }
                if t.tied
                    .get(r)
                    .and_then(|x| x.get(c))
                    .copied()
                    .unwrap_or(false)
                {
                    cls.push("tie");
                    attrs.push_str(" title=\"not significantly different from the best\"");
                }
                let lo = t.col(&format!("{name}_lo")).and_then(|i| row.get(i));
                let hi = t.col(&format!("{name}_hi")).and_then(|i| row.get(i));
                if let (Some(lo), Some(hi)) = (lo, hi)
                    && !lo.is_empty()
                    && !hi.is_empty()
                {
                    attrs.push_str(&format!(" data-ci=\"[{}, {}]\"", esc(lo), esc(hi)));
                }
            }
            let cls = if cls.is_empty() {
                String::new()
            } else {
                format!(" class=\"{}\"", cls.join(" "))
            };
            h.push_str(&format!("<td{cls}{attrs}>{inner}</td>"));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</tbody></table></div>\n");
    h
}

/// The data the scripts read: classes, methods (rankings, AP, class errors), shapes
/// (names, classes, thumbnails as data URIs) and display meshes.
fn page_data(p: &Page) -> serde_json::Value {
    json!({
        "title": p.title,
        "classes": p.classes,
        "methods": p.methods.iter().map(|m| json!({
            "id": m.id,
            "label": m.label,
            "row": m.table_row,
            "ranking": m.ranking,
            "ap": m.ap.iter().map(|&x| finite_or_null(x)).collect::<Vec<_>>(),
            "classError": m.class_error.iter().map(|&x| finite_or_null(x)).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "shapes": p.shapes.iter().map(|s| json!({
            "name": s.name,
            "class": s.class,
            "thumb": s.thumbnail.as_ref().map(|b| format!("data:image/png;base64,{}", base64(b))),
            "mesh": s.mesh,
        })).collect::<Vec<_>>(),
        "meshes": p.meshes.iter().map(shapes::to_json).collect::<Vec<_>>(),
        "initialField": p.initial_field.as_ref().map(|(g, i)| json!([g, i])),
    })
}

/// The page as one HTML document.
pub fn build(p: &Page) -> String {
    let mut h = String::with_capacity(1 << 20);
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\n");
    // No network: nothing but inline scripts/styles and data: images may load.
    h.push_str(
        "<meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; \
         script-src 'unsafe-inline'; style-src 'unsafe-inline'; img-src data:; \
         connect-src 'none'; font-src 'none'\">\n",
    );
    h.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    h.push_str(&format!("<title>{}</title>\n", esc(&p.title)));
    h.push_str(&format!("<style>\n{STYLE}\n</style>\n</head>\n<body>\n"));
    h.push_str(
        "<script>window.SP_T0 = performance.now(); window.SP_ERRORS = []; \
         window.SP_BLOCKED = 0; \
         window.addEventListener('error', function (e) { window.SP_ERRORS.push(String(e.message || e)); }); \
         document.addEventListener('securitypolicyviolation', function () { window.SP_BLOCKED++; });</script>\n",
    );
    h.push_str(&format!("<header><h1>{}</h1>\n", esc(&p.title)));
    if let Some(d) = &p.description {
        h.push_str(&format!("<p class=\"desc\">{}</p>\n", esc(d)));
    }
    h.push_str(
        // The status line the browser tests read; shown only with `#debug` in the URL.
        "<p id=\"status\" class=\"status\" hidden>status: loading (if this stays, JavaScript \
         is off or failed)</p>\n<nav>",
    );
    let mut nav = Vec::new();
    if p.table.is_some() {
        nav.push(("scores", "Scores"));
    }
    if !p.figures.is_empty() {
        nav.push(("figures", "Figures"));
    }
    if !p.methods.is_empty() {
        nav.push(("queries", "Query browser"));
    }
    if !p.meshes.is_empty() {
        nav.push(("viewer", "3D viewer"));
    }
    if !p.links.is_empty() {
        nav.push(("files", "Files"));
    }
    for (id, label) in &nav {
        h.push_str(&format!("<a href=\"#{id}\" data-nav=\"{id}\">{label}</a> "));
    }
    h.push_str("</nav></header>\n<main>\n");
    for n in &p.notes {
        h.push_str(&format!("<p class=\"note\">{}</p>\n", esc(n)));
    }
    if let Some(t) = &p.table {
        h.push_str("<section id=\"sec-scores\"><h2 id=\"scores-h\">Scores</h2>\n");
        h.push_str(&table_html(t));
        h.push_str("</section>\n");
    }
    if !p.methods.is_empty() {
        h.push_str(
            "<section id=\"sec-queries\"><h2>Query browser</h2>\n\
             <p>Method: <select id=\"method\"></select> \
             <span id=\"method-label\" class=\"muted\"></span></p>\n\
             <p class=\"muted\">Queries sorted worst first (lowest AP). Click a query to see \
             its first 2R retrieved shapes (R = its class size − 1) in rank order: \
             <span class=\"hit-key\">hit</span>, <span class=\"miss-key\">miss</span>, \
             <span class=\"first-key\">first miss</span>. Click a retrieved shape to view \
             it next to the query.</p>\n\
             <div class=\"qb\"><div class=\"qlist\"><table id=\"queries\"><thead><tr>\
             <th>query</th><th>class</th><th>AP</th><th>class error</th><th>first miss</th>\
             </tr></thead><tbody></tbody></table></div>\n\
             <div class=\"qdetail\" id=\"qdetail\"></div></div>\n</section>\n",
        );
    }
    if !p.meshes.is_empty() {
        h.push_str(
            "<section id=\"sec-viewer\"><h2>3D viewer</h2>\n\
             <div class=\"vcontrols\">Field: <select id=\"field\"></select> \
             <input type=\"range\" id=\"slider\" min=\"0\" max=\"0\" value=\"0\"> \
             <span id=\"field-label\"></span> \
             <label><input type=\"checkbox\" id=\"shared\" checked> same colour scale</label> \
             <span class=\"muted\">drag: orbit, wheel: zoom</span></div>\n\
             <p id=\"fallback-note\" class=\"note\" hidden></p>\n\
             <div class=\"views\">\
             <figure><canvas id=\"view-a\" width=\"520\" height=\"440\"></canvas>\
             <figcaption id=\"cap-a\"></figcaption></figure>\
             <figure id=\"fig-b\"><canvas id=\"view-b\" width=\"520\" height=\"440\"></canvas>\
             <figcaption id=\"cap-b\"></figcaption></figure></div>\n\
             <div class=\"cbar\"><span id=\"cbar-lo\"></span>\
             <canvas id=\"colorbar\" width=\"300\" height=\"16\"></canvas>\
             <span id=\"cbar-hi\"></span></div>\n</section>\n",
        );
    }
    if !p.figures.is_empty() {
        h.push_str("<section id=\"sec-figures\"><h2>Figures</h2>\n");
        for (name, svg) in &p.figures {
            // Inline SVG: drop any XML declaration.
            let body = svg.find("<svg").map_or(svg.as_str(), |i| &svg[i..]);
            h.push_str(&format!(
                "<figure class=\"svg\">{body}<figcaption><a href=\"{0}\">{0}</a></figcaption></figure>\n",
                esc(name)
            ));
        }
        h.push_str("</section>\n");
    }
    if !p.links.is_empty() {
        h.push_str("<section id=\"sec-files\"><h2>Files</h2><ul class=\"files\">\n");
        for l in &p.links {
            h.push_str(&format!("<li><a href=\"{0}\">{0}</a></li>\n", esc(l)));
        }
        h.push_str("</ul></section>\n");
    }
    h.push_str("</main>\n<footer>Written by shapeprint ");
    h.push_str(env!("CARGO_PKG_VERSION"));
    h.push_str(". Works offline: everything is in this file.</footer>\n");
    h.push_str("<script type=\"application/json\" id=\"sp-data\">");
    h.push_str(&script_json(&page_data(p)));
    h.push_str("</script>\n<script>\n");
    h.push_str(VIEWER_JS);
    h.push_str("\n</script>\n<script>\n");
    h.push_str(REPORT_JS);
    h.push_str("\n</script>\n</body></html>\n");
    h
}

/// The ranked lists of one matrix: per row, the first `2·(|class| − 1)` other rows by
/// increasing dissimilarity (ties by row index, as the metrics rank), at least 1.
pub fn rankings(d: &Dissimilarity, a: &Assignment) -> Vec<Vec<usize>> {
    let sizes = a.class_sizes();
    (0..d.n)
        .map(|q| {
            let r = sizes
                .get(a.row_class[q])
                .copied()
                .unwrap_or(1)
                .saturating_sub(1);
            let k = (2 * r).max(1).min(d.n.saturating_sub(1));
            let row = d.row(q);
            let mut idx: Vec<usize> = (0..d.n).filter(|&j| j != q).collect();
            idx.sort_by(|&x, &y| row[x].total_cmp(&row[y]).then(x.cmp(&y)));
            idx.truncate(k);
            idx
        })
        .collect()
}

/// Query-browser methods of a score report: the rankings of each named matrix, the
/// per-query AP and per-class error the report holds.
pub fn methods_of(
    r: &ScoreReport,
    matrices: &[(String, &Dissimilarity)],
    a: &Assignment,
    labels: &[String],
    table_rows: &[Option<usize>],
) -> Vec<Method> {
    matrices
        .iter()
        .enumerate()
        .map(|(m, (name, d))| {
            let mut ap = vec![f64::NAN; d.n];
            for q in r.per_query.iter().filter(|q| q.method == *name) {
                if let Some(x) = ap.get_mut(q.row) {
                    *x = q.scores[5];
                }
            }
            let class_error = a
                .class_names
                .iter()
                .map(|c| {
                    r.per_class
                        .iter()
                        .find(|x| x.method == *name && x.class == *c)
                        .and_then(|x| x.error)
                        .unwrap_or(f64::NAN)
                })
                .collect();
            Method {
                id: name.clone(),
                label: labels.get(m).cloned().unwrap_or_default(),
                table_row: table_rows.get(m).copied().flatten(),
                ranking: rankings(d, a),
                ap,
                class_error,
            }
        })
        .collect()
}

/// The psbTable score table of a report, as `scores.csv` writes it, with the ties.
pub fn score_table_of(r: &ScoreReport) -> Table {
    let t = &r.psb;
    let mut header: Vec<String> = vec!["method".into()];
    header.extend(t.param_names.iter().cloned());
    header.extend(SCORE_NAMES.iter().map(|s| s.to_string()));
    for s in SCORE_NAMES {
        header.push(format!("{s}_lo"));
        header.push(format!("{s}_hi"));
    }
    let first_score = 1 + t.param_names.len();
    let mut rows = Vec::new();
    let mut tied = Vec::new();
    for row in &t.rows {
        let mut cells = vec![row.method.clone()];
        cells.extend(row.params.iter().cloned());
        cells.extend(row.scores.iter().map(|e| num(e.value)));
        for e in &row.scores {
            let (lo, hi) = e.ci.unwrap_or((f64::NAN, f64::NAN));
            cells.push(num(lo));
            cells.push(num(hi));
        }
        let mut tr = vec![false; header.len()];
        tr[first_score..first_score + 6].copy_from_slice(&row.tied_with_best);
        rows.push(cells);
        tied.push(tr);
    }
    let shown = (0..header.len()).map(|c| c < first_score + 6).collect();
    let _ = best_row; // bold is recomputed from the strings, as in the CSV
    Table {
        file: "scores.csv".into(),
        header,
        rows,
        shown,
        tied,
    }
}

/// `index.html` for `shapeprint score`: the report's table, figures and query browser;
/// the 3D parts when shapes are given (`shapes[row]`, with `meshes`).
pub struct HtmlExporter<'a> {
    pub matrices: Vec<(String, &'a Dissimilarity)>,
    pub assignment: &'a Assignment,
    /// Row names (file names or model ids).
    pub names: Vec<String>,
    /// Per row: thumbnail and mesh index (empty: no shapes given).
    pub shapes: Vec<ShapeEntry>,
    pub meshes: Vec<DisplayShape>,
    pub notes: Vec<String>,
}

impl Exporter for HtmlExporter<'_> {
    fn export(&self, r: &ScoreReport) -> Vec<OutputFile> {
        let mut others: Vec<OutputFile> = Vec::new();
        for e in crate::report::all_exporters() {
            others.extend(e.export(r));
        }
        let figures = others
            .iter()
            .filter(|f| f.name.ends_with(".svg"))
            .map(|f| {
                (
                    f.name.clone(),
                    String::from_utf8_lossy(&f.bytes).into_owned(),
                )
            })
            .collect();
        let links = others
            .iter()
            .filter(|f| !f.name.ends_with(".svg"))
            .map(|f| f.name.clone())
            .collect();
        let n = self.assignment.len();
        let shapes = if self.shapes.len() == n {
            self.shapes.clone()
        } else {
            (0..n)
                .map(|i| ShapeEntry {
                    name: self.names.get(i).cloned().unwrap_or_else(|| i.to_string()),
                    class: self.assignment.row_class[i],
                    thumbnail: None,
                    mesh: None,
                })
                .collect()
        };
        let rows: Vec<Option<usize>> = (0..self.matrices.len()).map(Some).collect();
        let labels: Vec<String> = self.matrices.iter().map(|(n, _)| n.clone()).collect();
        let page = Page {
            title: r.title.clone(),
            description: Some(format!(
                "{} models in {} classes; {} queries in the psbTable average ({} in all).",
                r.models, r.classes, r.psb_queries, r.all_queries
            )),
            table: Some(score_table_of(r)),
            figures,
            links,
            classes: self.assignment.class_names.clone(),
            methods: methods_of(r, &self.matrices, self.assignment, &labels, &rows),
            shapes,
            meshes: self.meshes.clone(),
            notes: r.notes.iter().chain(&self.notes).cloned().collect(),
            initial_field: None,
        };
        vec![OutputFile::text("index.html", build(&page))]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shapeprint_numerics::shape::classes::Order;

    fn assignment(classes: &[usize]) -> Assignment {
        Assignment {
            class_names: vec!["a".into(), "b".into()],
            distractor: vec![false, false],
            row_class: classes.to_vec(),
            row_model: (0..classes.len() as u64).collect(),
            order: Order::Id,
        }
    }

    #[test]
    fn rankings_take_2r_nearest_with_index_ties() {
        // Rows 0,1,2 in class a (R = 2 → 4 retrieved), row 3 in b (R = 0 → 1).
        let a = assignment(&[0, 0, 0, 1, 1]);
        #[rustfmt::skip]
        let d = Dissimilarity::new(5, vec![
            0.0, 3.0, 1.0, 1.0, 9.0,
            3.0, 0.0, 2.0, 5.0, 4.0,
            1.0, 2.0, 0.0, 7.0, 8.0,
            1.0, 5.0, 7.0, 0.0, 6.0,
            9.0, 4.0, 8.0, 6.0, 0.0,
        ]).unwrap();
        let r = rankings(&d, &a);
        assert_eq!(r[0], vec![2, 3, 1, 4]); // 1.0 (row 2) before 1.0 (row 3): index order
        assert_eq!(r[1], vec![2, 0, 4, 3]);
        assert_eq!(r[3], vec![0, 1]); // class b has 2 models: R = 1 → 2
    }

    #[test]
    fn page_is_offline_and_escapes_its_data() {
        let page = Page {
            title: "a <b> & \"c\"".into(),
            table: Some(Table {
                file: "scores.csv".into(),
                header: vec!["method".into(), "NN".into(), "NN_lo".into(), "NN_hi".into()],
                rows: vec![
                    vec![
                        "x</script>".into(),
                        "0.5".into(),
                        "0.4".into(),
                        "0.6".into(),
                    ],
                    vec!["y".into(), "0.7".into(), "".into(), "".into()],
                ],
                shown: vec![true, true, false, false],
                tied: vec![vec![false, true, false, false], vec![false; 4]],
            }),
            ..Page::default()
        };
        let h = build(&page);
        assert!(h.contains("<title>a &lt;b&gt; &amp; &quot;c&quot;</title>"));
        assert!(h.contains("<td>x&lt;/script&gt;</td>"));
        // Best of the NN column bold, the other marked as a tie, with its interval.
        assert!(h.contains("<td class=\"num\"><b>0.7</b></td>"));
        assert!(h.contains("class=\"num tie\""));
        assert!(h.contains("data-ci=\"[0.4, 0.6]\""));
        assert!(h.contains("<th class=\"aux\" data-col=\"2\">NN_lo</th>"));
        // No external reference anywhere (only data: and in-page anchors).
        for bad in ["http://", "https://", "src=\"/", "@import", "url("] {
            let n = h.matches(bad).count();
            let allowed = if bad == "http://" {
                h.matches("http://www.w3.org/").count()
            } else {
                0
            };
            assert_eq!(n, allowed, "{bad}");
        }
        assert!(h.contains("default-src 'none'"));
        let data_start = h.find("id=\"sp-data\">").unwrap();
        let data_end = h[data_start..].find("</script>").unwrap();
        assert!(!h[data_start..data_start + data_end].contains("</"));
    }
}
