//! The retrieval pipeline's part of the report folder, after the engine's files: the
//! shuffled-label control (`control.csv`, `control.md`), the per-stage timing table
//! (`timings.md`, `timings.csv`, from the manifest just written) and the HTML pages
//! (`index.html` with the query browser and the 3D viewer, `thumbnails/`), which link
//! every other file and so come last.

use crate::timings;
use shapeprint_engine::cache::Cache;
use shapeprint_engine::exec::RunOptions;
use shapeprint_engine::plan::Plan;
use shapeprint_engine::report::{
    ReportExtension, ReportFolder, ReportRun, SummaryText, Table, excluded_lines, scalar, table_of,
};
use shapeprint_engine::schema::{ControlSpec, Experiment};
use shapeprint_engine::stage::Value;
use shapeprint_numerics::io_util::PathError;
use shapeprint_render::html::{DisplayShape, Page};
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The retrieval pipeline's report extension.
pub struct RetrievalReport;

impl ReportExtension for RetrievalReport {
    fn extend(
        &self,
        run: &ReportRun<'_>,
        folder: &mut ReportFolder,
    ) -> Result<SummaryText, PathError> {
        let (control_md, control_notes) = write_controls(run, folder)?;
        let table = timings::timing_table(run.manifest);
        folder.put(Path::new("timings.md"), table.markdown().as_bytes())?;
        folder.put(Path::new("timings.csv"), table.csv().as_bytes())?;
        // The timing link belongs to the main table, before any section (so the
        // summary's first part is the same with and without the shuffled-label control).
        let after_table = format!("{}{control_md}", timings::summary_link(&run.exp.tables));
        let written = folder.written().to_vec();
        let (pages, tail) = write_html(run, folder.path(), &written, &control_notes);
        for (name, bytes) in pages {
            folder.put(&name, &bytes)?;
        }
        Ok(SummaryText { after_table, tail })
    }
}

/// The shuffled-label control (`[dataset] control`): its own files and a section of
/// summary.md, never rows of scores.csv or of a compare table. Returns the section and
/// each dataset's note for its page.
fn write_controls(
    run: &ReportRun<'_>,
    folder: &mut ReportFolder,
) -> Result<(String, Vec<Option<String>>), PathError> {
    let (exp, plan) = (run.exp, run.plan);
    let mut control_md = String::new();
    let mut notes: Vec<Option<String>> = vec![None; plan.datasets.len()];
    for (di, ds) in plan.datasets.iter().enumerate() {
        let Some(spec) = exp.datasets.get(di).and_then(|d| d.control.as_ref()) else {
            continue;
        };
        let Some(c) = control_of(exp, plan, run.memo, di, spec) else {
            continue;
        };
        let axis_names: Vec<String> = exp
            .axes
            .iter()
            .filter(|a| a.as_str() != "dataset")
            .cloned()
            .collect();
        let axes = |ci: usize| -> Vec<(String, String)> {
            axis_names
                .iter()
                .map(|k| {
                    let v = exp.cells[ci]
                        .axis_values
                        .iter()
                        .find(|(n, _)| n == k)
                        .map(|(_, v)| scalar(v))
                        .unwrap_or_default();
                    (k.clone(), v)
                })
                .collect()
        };
        let section = c.markdown(&ds.name, &spec.shuffled_labels, &axis_names, &|ci| {
            axes(ci).into_iter().map(|(_, v)| v).collect()
        });
        let prefix = if plan.datasets.len() > 1 {
            format!("{}/", ds.name)
        } else {
            String::new()
        };
        folder.put_csv(
            &format!("{prefix}control.csv"),
            &table_of(&c.csv_rows(&ds.name, &axes)),
        )?;
        folder.put(
            Path::new(&format!("{prefix}control.md")),
            format!("# {} — control\n\n{section}", exp.name).as_bytes(),
        )?;
        control_md.push('\n');
        control_md.push_str(&section);
        notes[di] = Some(format!(
            "Control with shuffled class labels (control.md, control.csv; not in the table above): {}",
            c.verdict()
        ));
    }
    Ok((control_md, notes))
}

/// The score stage's values of the cells of dataset `di`, with their cell indices.
fn dataset_score_cells<'a>(
    exp: &Experiment,
    plan: &Plan,
    memo: &'a HashMap<usize, Value>,
    di: usize,
    score_s: usize,
) -> Vec<(usize, &'a super::score::ScoreValue)> {
    (0..exp.cells.len())
        .filter(|&ci| exp.cells[ci].dataset == di)
        .filter_map(|ci| {
            let id = plan.cell_nodes[ci][score_s].first()?;
            Some((ci, memo.get(id)?.downcast_ref()?))
        })
        .collect()
}

/// The shuffled-label control of dataset `di`: every cell's matrix (the score stage's
/// values) against each seed's permutation of the labels.
fn control_of(
    exp: &Experiment,
    plan: &Plan,
    memo: &HashMap<usize, Value>,
    di: usize,
    spec: &ControlSpec,
) -> Option<crate::control::Control> {
    use super::score::ground_truth;
    let score_s = exp.pipeline.stage_index("score")?;
    let cells = dataset_score_cells(exp, plan, memo, di, score_s);
    let (_, first) = cells.first()?;
    let (a, _) = ground_truth(&plan.datasets[di]).ok()?;
    let cfg = first.significance_config();
    let matrices: Vec<(usize, &shapeprint_numerics::eval::matrix::Dissimilarity)> =
        cells.iter().map(|(ci, v)| (*ci, &v.matrix)).collect();
    Some(crate::control::run_control(
        &matrices,
        &a,
        &spec.shuffled_labels,
        spec.permutations,
        &cfg,
    ))
}

// ---- index.html ------------------------------------------------------------------------

/// Thumbnail size in pixels (square).
const THUMB_PX: usize = 96;
/// Embedded mesh data budget for a whole page (bytes before base64).
const MESH_BYTES: usize = 10_000_000;
/// Eigenfunctions and descriptor columns shown per shape, and descriptors per shape.
const EIGENFUNCTIONS: usize = 6;
const DESCRIPTOR_COLUMNS: usize = 6;
const MAX_DESCRIPTORS: usize = 3;

/// The stages the viewer shows: load, operator, spectrum, descriptor.
struct ViewerStages {
    load: usize,
    op: usize,
    sp: usize,
    de: usize,
}

impl ViewerStages {
    /// The viewer's stages of the pipeline (None when one is missing).
    fn of(exp: &Experiment) -> Option<ViewerStages> {
        let st = |name: &str| exp.pipeline.stage_index(name);
        Some(ViewerStages {
            load: st("load")?,
            op: st("operator")?,
            sp: st("spectrum")?,
            de: st("descriptor")?,
        })
    }
}

/// One shape's values, read from the cache or computed once (its descriptors share
/// one spectrum).
struct ItemValues<'a> {
    exp: &'a Experiment,
    plan: &'a Plan,
    item: usize,
    values: shapeprint_engine::exec::CachedValues<'a>,
}

impl ItemValues<'_> {
    /// The node of this shape in cell `ci`, stage `s`.
    fn node(&self, ci: usize, s: usize) -> Option<usize> {
        self.plan.cell_nodes[ci][s].get(self.item).copied()
    }

    /// The value of node `id`.
    fn cached(&self, id: usize) -> Option<Value> {
        self.values.get(id)
    }

    /// The value of this shape in cell `ci`, stage `s`.
    fn value(&self, ci: usize, s: usize) -> Option<Value> {
        self.node(ci, s).and_then(|id| self.cached(id))
    }
}

/// One item's thumbnail and display mesh, from the cached values of the viewer cell.
fn item_display(
    exp: &Experiment,
    plan: &Plan,
    cache: &Cache,
    cells: &[usize],
    item: usize,
    budget: usize,
) -> (Option<Vec<u8>>, Option<DisplayShape>) {
    use super::operator::OperatorValue;
    use shapeprint_numerics::shape::Shape;
    use shapeprint_render::html::shapes::{ShapeFields, fields_of, thumbnail};
    let (Some(st), Some(&c0)) = (ViewerStages::of(exp), cells.first()) else {
        return (None, None);
    };
    let vals = ItemValues {
        exp,
        plan,
        item,
        values: shapeprint_engine::exec::CachedValues::new(exp, plan, cache),
    };
    let Some(shape_v) = vals.value(c0, st.load) else {
        return (None, None);
    };
    let Some(shape) = shape_v.downcast_ref::<Shape>() else {
        return (None, None);
    };
    let name = plan.datasets[exp.cells[c0].dataset].items[item]
        .name
        .clone();
    let (verts, faces): (&[[f64; 3]], &[[usize; 3]]) = match shape {
        Shape::Mesh(m) => (&m.vertices, &m.faces),
        Shape::Cloud(c) => (&c.points, &[]),
    };
    let thumb = thumbnail(verts, faces, THUMB_PX);
    let op_params = exp.cells[c0].params[st.op]
        .0
        .downcast_ref::<super::operator::OperatorParams>();
    let op_v = vals.value(c0, st.op);
    let op = op_v
        .as_ref()
        .and_then(|v| v.downcast_ref::<OperatorValue>());
    let (dv, df) = display_mesh(shape, op_params);
    let n = dv.len();
    let sp_v = vals.value(c0, st.sp);
    let spectrum = sp_v
        .as_ref()
        .and_then(|v| v.downcast_ref::<shapeprint_numerics::spectrum::Spectrum>());
    let desc_vals = descriptor_values(&vals, &st, cells, spectrum, op);
    let descriptors: Vec<(String, &faer::Mat<f64>, Vec<String>)> = desc_vals
        .iter()
        .filter_map(|(k, v, labels)| {
            v.downcast_ref::<faer::Mat<f64>>()
                .map(|m| (k.clone(), m, labels.clone()))
        })
        .collect();
    let k1 = op.filter(|o| o.k1.len() == n).map(|o| &o.k1[..]);
    let mean_curvature = if df.is_empty() || k1.is_none() {
        None
    } else {
        mean_curvature(&dv, &df)
    };
    let fields = fields_of(
        n,
        &ShapeFields {
            spectrum: spectrum.map(|s| (&s.vectors, &s.values[..])),
            eigenfunctions: EIGENFUNCTIONS,
            descriptors,
            descriptor_columns: DESCRIPTOR_COLUMNS,
            k1,
            mean_curvature,
            shift: shift_of(exp, c0, st.de, op),
            klbo_weight: klbo_weight(op, op_params),
        },
    );
    let display = DisplayShape::new(&name, &dv, &df, fields, budget);
    (thumb, Some(display))
}

/// The mesh the viewer shows: for the mesh operators the operator's own mesh
/// (cleaned, oriented outward, scaled), so the viewer's fields and curvature sign are
/// the pipeline's; else the shape as read.
fn display_mesh(
    shape: &shapeprint_numerics::shape::Shape,
    op_params: Option<&super::operator::OperatorParams>,
) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    use shapeprint_numerics::shape::Shape;
    match (shape, op_params) {
        (Shape::Mesh(m), Some(p)) if !p.kind.on_points() => match p.operator_mesh(m) {
            Ok(mesh) => (mesh.vertices, mesh.faces),
            Err(_) => (m.vertices.clone(), m.faces.clone()),
        },
        (Shape::Mesh(m), _) => (m.vertices.clone(), m.faces.clone()),
        (Shape::Cloud(c), _) => (c.points.clone(), Vec::new()),
    }
}

/// The descriptors of the cells on the viewer cell's operator node (distinct nodes, in
/// cell order, at most `MAX_DESCRIPTORS`): label, value, column labels.
fn descriptor_values(
    vals: &ItemValues<'_>,
    st: &ViewerStages,
    cells: &[usize],
    spectrum: Option<&shapeprint_numerics::spectrum::Spectrum>,
    op: Option<&super::operator::OperatorValue>,
) -> Vec<(String, Value, Vec<String>)> {
    let exp = vals.exp;
    let c0 = cells[0];
    let mut desc_vals: Vec<(String, Value, Vec<String>)> = Vec::new();
    let mut seen = Vec::new();
    for &ci in cells {
        if desc_vals.len() >= MAX_DESCRIPTORS {
            break;
        }
        if vals.node(ci, st.op) != vals.node(c0, st.op) {
            continue;
        }
        let Some(id) = vals.node(ci, st.de) else {
            continue;
        };
        if seen.contains(&id) {
            continue;
        }
        seen.push(id);
        let Some(v) = vals.cached(id) else {
            continue;
        };
        let kind = exp.cells[ci].params[st.de]
            .1
            .get("kind")
            .and_then(|k| k.as_str())
            .unwrap_or("descriptor")
            .to_string();
        let label = if desc_vals.iter().any(|(k, _, _)| *k == kind) {
            format!("{kind} (cell {ci})")
        } else {
            kind
        };
        let own_sp = if vals.node(ci, st.sp) == vals.node(c0, st.sp) {
            None
        } else {
            vals.value(ci, st.sp)
        };
        let sp_for = match &own_sp {
            Some(v) => v.downcast_ref::<shapeprint_numerics::spectrum::Spectrum>(),
            None => spectrum,
        };
        let params = exp.cells[ci].params[st.de]
            .0
            .downcast_ref::<super::descriptor::DescriptorStageParams>();
        let samples = match (sp_for, op, params) {
            (Some(sp), Some(o), Some(d)) => {
                shapeprint_render::html::shapes::sample_labels(&d.0.signature, sp, &o.operator.mass)
            }
            _ => Vec::new(),
        };
        desc_vals.push((label, v, samples));
    }
    desc_vals
}

/// The curvature shift (eq. 4.1) of the viewer cell's descriptor, when it applies one.
fn shift_of(
    exp: &Experiment,
    c0: usize,
    de_s: usize,
    op: Option<&super::operator::OperatorValue>,
) -> Option<Vec<f64>> {
    use shapeprint_numerics::descriptor::shift::curvature_shift;
    exp.cells[c0].params[de_s]
        .0
        .downcast_ref::<super::descriptor::DescriptorStageParams>()
        .filter(|d| d.0.shift.enabled)
        .and_then(|d| {
            let o = op?;
            curvature_shift(&o.k1, &o.operator.mass, &d.0.shift).ok()
        })
}

/// The KLBO's vertex weights (mass over area), for the KLBO only.
fn klbo_weight(
    op: Option<&super::operator::OperatorValue>,
    op_params: Option<&super::operator::OperatorParams>,
) -> Option<Vec<f64>> {
    match (op, op_params) {
        (Some(o), Some(p)) if p.kind == super::operator::OperatorKind::Klbo => Some(
            o.operator
                .mass
                .iter()
                .zip(&o.area)
                .map(|(m, a)| m / a)
                .collect(),
        ),
        _ => None,
    }
}

/// The mean curvature H of the display mesh (None when it cannot be computed).
fn mean_curvature(dv: &[[f64; 3]], df: &[[usize; 3]]) -> Option<Vec<f64>> {
    shapeprint_numerics::geometry::curvature::curvatures(&shapeprint_numerics::shape::Mesh {
        vertices: dv.to_vec(),
        faces: df.to_vec(),
    })
    .ok()
    .map(|c| c.mean())
}

/// The page of one dataset: the experiment's score table (rows of this dataset), the
/// figures the score stage wrote, links, and, for the retrieval pipeline, the query
/// browser and the viewer.
#[allow(clippy::too_many_arguments)]
fn dataset_page(
    exp: &Experiment,
    plan: &Plan,
    memo: &HashMap<usize, Value>,
    opts: &RunOptions,
    scores: &Table,
    di: usize,
    files: &[String],
    out: &Path,
) -> Page {
    use super::score::ground_truth;
    use shapeprint_render::html::methods_of;
    let ds = &plan.datasets[di];
    let multi = plan.datasets.len() > 1;
    let prefix = if multi {
        format!("{}/", ds.name)
    } else {
        String::new()
    };
    let back = if prefix.is_empty() { "" } else { "../" };
    let mut table = score_table(exp, scores, &ds.name, multi, back);
    let mut page = Page {
        title: if multi {
            format!("{} — {}", exp.name, ds.name)
        } else {
            exp.name.clone()
        },
        description: exp.description.clone(),
        table: Some(table.clone()),
        figures: page_figures(files, &prefix, out),
        links: page_links(files, &prefix, back),
        ..Page::default()
    };
    let Some(score_s) = exp.pipeline.stage_index("score") else {
        return page;
    };
    let cells = dataset_score_cells(exp, plan, memo, di, score_s);
    let Some((_, first)) = cells.first() else {
        return page;
    };
    let Ok((a, poses)) = ground_truth(ds) else {
        return page;
    };
    let cfg = first.significance_config();
    let methods: Vec<(String, shapeprint_numerics::eval::matrix::Dissimilarity)> = cells
        .iter()
        .map(|(ci, v)| (format!("cell-{ci}"), v.matrix.clone()))
        .collect();
    let report =
        shapeprint_render::report::score_report(&ds.name, &methods, &a, poses.as_ref(), &cfg);
    mark_ties(&mut table, &cells, &report);
    let labels: Vec<String> = cells.iter().map(|(ci, _)| cell_label(exp, *ci)).collect();
    let table_rows: Vec<Option<usize>> = cells
        .iter()
        .map(|(ci, _)| row_of_cell(&table, *ci))
        .collect();
    page.table = Some(table);
    let refs: Vec<(String, &shapeprint_numerics::eval::matrix::Dissimilarity)> =
        methods.iter().map(|(n, d)| (n.clone(), d)).collect();
    page.methods = methods_of(&report, &refs, &a, &labels, &table_rows);
    page.classes = a.class_names.clone();
    let cell_ids: Vec<usize> = cells.iter().map(|(ci, _)| *ci).collect();
    add_shapes(&mut page, exp, plan, opts, di, &cell_ids, &a);
    page
}

/// The score table of one dataset's page: its rows, the score, axis and cell columns
/// shown, no ties marked yet.
fn score_table(
    exp: &Experiment,
    scores: &Table,
    dataset: &str,
    multi: bool,
    back: &str,
) -> shapeprint_render::html::Table {
    let ds_col = scores.header.iter().position(|h| h == "dataset");
    let rows: Vec<Vec<String>> = scores
        .rows
        .iter()
        .filter(|r| !multi || ds_col.is_none_or(|c| r[c] == dataset))
        .cloned()
        .collect();
    let shown: Vec<bool> = scores
        .header
        .iter()
        .map(|h| {
            h == "cell"
                || (multi && h == "dataset")
                || shapeprint_numerics::eval::metrics::SCORE_NAMES.contains(&h.as_str())
                || exp
                    .axes
                    .iter()
                    .any(|a| a == h || (a == "experiment.seed" && h == "seed"))
        })
        .collect();
    shapeprint_render::html::Table {
        file: format!("{back}scores.csv"),
        header: scores.header.clone(),
        tied: vec![vec![false; scores.header.len()]; rows.len()],
        rows,
        shown,
    }
}

/// The row of cell `ci` in a page's score table.
fn row_of_cell(table: &shapeprint_render::html::Table, ci: usize) -> Option<usize> {
    let c = table.header.iter().position(|h| h == "cell")?;
    table.rows.iter().position(|r| r[c] == ci.to_string())
}

/// Ties with the best, by cell, onto the table's score columns.
fn mark_ties(
    table: &mut shapeprint_render::html::Table,
    cells: &[(usize, &super::score::ScoreValue)],
    report: &shapeprint_render::report::ScoreReport,
) {
    for (m, (ci, _)) in cells.iter().enumerate() {
        let (Some(r), Some(row)) = (row_of_cell(table, *ci), report.psb.rows.get(m)) else {
            continue;
        };
        for (s, name) in shapeprint_numerics::eval::metrics::SCORE_NAMES
            .iter()
            .enumerate()
        {
            if let Some(c) = table.header.iter().position(|h| h == name) {
                table.tied[r][c] = row.tied_with_best[s];
            }
        }
    }
}

/// A cell's axis values, `key = value, ...` (the query browser's method label).
fn cell_label(exp: &Experiment, ci: usize) -> String {
    exp.cells[ci]
        .axis_values
        .iter()
        .map(|(k, v)| format!("{k} = {}", scalar(v)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// The SVG figures of the dataset's folder (`prefix`), embedded: (file name, text).
fn page_figures(files: &[String], prefix: &str, out: &Path) -> Vec<(String, String)> {
    files
        .iter()
        .filter(|f| f.ends_with(".svg") && f.starts_with(prefix))
        .filter_map(|f| {
            let text = std::fs::read_to_string(out.join(f)).ok()?;
            Some((f[prefix.len()..].to_string(), text))
        })
        .collect()
}

/// Links to the report's other files (not figures, matrices or pages), relative to the
/// page; the matrices folder once.
fn page_links(files: &[String], prefix: &str, back: &str) -> Vec<String> {
    let mut links: Vec<String> = files
        .iter()
        .filter(|f| {
            !f.ends_with(".svg") && !f.starts_with("matrices/") && !f.contains("/matrices/")
        })
        .filter(|f| !f.ends_with(".html"))
        .map(|f| {
            if f.starts_with(prefix) && !prefix.is_empty() {
                f[prefix.len()..].to_string()
            } else {
                format!("{back}{f}")
            }
        })
        .collect();
    if files.iter().any(|f| f.contains("matrices/")) {
        links.push(format!("{back}matrices/"));
    }
    links
}

/// Shapes: thumbnails and display meshes, in parallel over items.
fn add_shapes(
    page: &mut Page,
    exp: &Experiment,
    plan: &Plan,
    opts: &RunOptions,
    di: usize,
    cell_ids: &[usize],
    a: &shapeprint_numerics::shape::classes::Assignment,
) {
    use rayon::prelude::*;
    use shapeprint_render::html::ShapeEntry;
    let ds = &plan.datasets[di];
    let cache = Cache::existing(&opts.cache_dir);
    let fields_guess =
        EIGENFUNCTIONS + DESCRIPTOR_COLUMNS * MAX_DESCRIPTORS.min(cell_ids.len()) + 4;
    let budget =
        shapeprint_render::html::shapes::vertex_budget(ds.items.len(), fields_guess, MESH_BYTES);
    let shown: Vec<(Option<Vec<u8>>, Option<DisplayShape>)> = (0..ds.items.len())
        .into_par_iter()
        .map(|i| item_display(exp, plan, &cache, cell_ids, i, budget))
        .collect();
    for (i, (thumb, mesh)) in shown.into_iter().enumerate() {
        let mesh_idx = mesh.map(|m| {
            page.meshes.push(m);
            page.meshes.len() - 1
        });
        page.shapes.push(ShapeEntry {
            name: ds.items[i].name.clone(),
            class: a.row_class.get(i).copied().unwrap_or(0),
            thumbnail: thumb,
            mesh: mesh_idx,
        });
    }
    if page.meshes.is_empty() {
        page.notes
            .push("No shape data in the cache: the 3D viewer and thumbnails are left out.".into());
    }
}

/// The pages: `index.html` (one per dataset, in the dataset's folder, when there are
/// several) and, with several datasets, a top-level `index.html` linking to them; the
/// thumbnails as `thumbnails/<stem>.png`. Also the "worst queries" section for
/// summary.md (with those thumbnails).
fn write_html(
    run: &ReportRun<'_>,
    out: &Path,
    written: &[PathBuf],
    control_notes: &[Option<String>],
) -> (Vec<(PathBuf, Vec<u8>)>, String) {
    let (exp, plan, memo, opts, scores) = (run.exp, run.plan, run.memo, run.opts, run.scores);
    let files: Vec<String> = written
        .iter()
        .filter_map(|p| p.strip_prefix(out).ok())
        .map(|p| p.to_string_lossy().replace('\\', "/"))
        .collect();
    let mut pages = Vec::new();
    let mut md = String::new();
    for di in 0..plan.datasets.len() {
        let mut page = dataset_page(exp, plan, memo, opts, scores, di, &files, out);
        page.notes.splice(0..0, excluded_lines(&plan.datasets[di]));
        if let Some(Some(note)) = control_notes.get(di) {
            page.notes.push(note.clone());
        }
        let folder = if plan.datasets.len() > 1 {
            PathBuf::from(&plan.datasets[di].name)
        } else {
            PathBuf::new()
        };
        // Thumbnails as files too, and the worst queries in summary.md.
        let thumb_name = |i: usize| -> String {
            let stem = Path::new(&page.shapes[i].name)
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| i.to_string());
            format!("thumbnails/{stem}.png")
        };
        for (i, s) in page.shapes.iter().enumerate() {
            if let Some(png) = &s.thumbnail {
                pages.push((folder.join(thumb_name(i)), png.clone()));
            }
        }
        if !page.methods.is_empty() && page.shapes.iter().any(|s| s.thumbnail.is_some()) {
            let rel = |f: String| -> String {
                if folder.as_os_str().is_empty() {
                    f
                } else {
                    format!("{}/{f}", folder.display())
                }
            };
            md.push_str(&format!(
                "\n## Worst queries{}\n\nPer cell, the three queries of lowest AP and their first 2R retrieved shapes in rank order (✓ hit, ✗ miss); see index.html to browse all.\n",
                if plan.datasets.len() > 1 {
                    format!(" ({})", plan.datasets[di].name)
                } else {
                    String::new()
                }
            ));
            for m in &page.methods {
                let mut order: Vec<usize> = (0..page.shapes.len())
                    .filter(|&q| m.ap.get(q).is_some_and(|x| x.is_finite()))
                    .collect();
                order.sort_by(|&a, &b| m.ap[a].total_cmp(&m.ap[b]).then(a.cmp(&b)));
                md.push_str(&format!("\n### {} ({})\n\n", m.id, m.label));
                for &q in order.iter().take(3) {
                    let cls = page.shapes[q].class;
                    let imgs: Vec<String> = m.ranking[q]
                        .iter()
                        .map(|&j| {
                            let mark = if page.shapes[j].class == cls {
                                "✓"
                            } else {
                                "✗"
                            };
                            format!("{mark}![{}]({})", page.shapes[j].name, rel(thumb_name(j)))
                        })
                        .collect();
                    md.push_str(&format!(
                        "- ![{}]({}) **{}** ({}), AP {:.4}: {}\n",
                        page.shapes[q].name,
                        rel(thumb_name(q)),
                        page.shapes[q].name,
                        page.classes.get(cls).map_or("", |c| c.as_str()),
                        m.ap[q],
                        imgs.join(" ")
                    ));
                }
            }
        }
        pages.push((
            folder.join("index.html"),
            shapeprint_render::html::build(&page).into_bytes(),
        ));
    }
    if plan.datasets.len() > 1 {
        let page = Page {
            title: exp.name.clone(),
            description: exp.description.clone(),
            table: Some(shapeprint_render::html::Table {
                file: "scores.csv".into(),
                header: scores.header.clone(),
                rows: scores.rows.clone(),
                shown: vec![true; scores.header.len()],
                tied: vec![vec![false; scores.header.len()]; scores.rows.len()],
            }),
            links: plan
                .datasets
                .iter()
                .map(|d| format!("{}/index.html", d.name))
                .chain(files.iter().filter(|f| !f.contains('/')).cloned())
                .collect(),
            ..Page::default()
        };
        pages.push((
            PathBuf::from("index.html"),
            shapeprint_render::html::build(&page).into_bytes(),
        ));
    }
    (pages, md)
}
