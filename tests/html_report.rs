//! The HTML report in a real browser (headless Chromium, software WebGL): the page loads
//! offline with zero errors and no network request, the viewer draws the mesh with the
//! colour map, the field slider changes the picture, the 2-D fallback works, and the
//! table in the page equals scores.csv. Browser tests skip (with a printed notice) where
//! no Chromium is installed (`tests/browser/install.sh`).
//!
//! The quickstart's own report is checked by an ignored test (a minute of computing on a
//! cold cache): `cargo test --test html_report -- --ignored`.

#[path = "browser/common.rs"]
mod common;

use common::*;
use shapeprint::experiment::{self, LoadOptions, RunOptions};
use std::path::{Path, PathBuf};

const COLORMAP: [[u8; 3]; 9] = shapeprint::render::COLORMAP;

/// A two-cell experiment on the small built-in creatures, run into `dir/out`.
fn small_report(dir: &Path) -> PathBuf {
    let f = dir.join("small.toml");
    std::fs::write(
        &f,
        "[experiment]\nname = \"small\"\n[dataset]\nbuiltin = \"creatures-small\"\n\
         [operator]\nk = 20\n[descriptor]\nkind = \"hks\"\n[dictionary]\nsize = 4\n\
         training = { models = 12, max_points_per_model = 100 }\n\
         [distance]\nkind = [\"euclidean\", \"emr\"]\nemr = { anchors = 6, neighbours = 3 }\n\
         [evaluation]\nresamples = 20\nflips = 20\n",
    )
    .unwrap();
    let e = experiment::load(&f, &LoadOptions::default()).unwrap();
    let opts = RunOptions {
        jobs: Some(2),
        fail_fast: false,
        cache_dir: dir.join("cache"),
        out_dir: Some(dir.join("out")),
        shard: None,
        progress: false,
        ..Default::default()
    };
    let o = experiment::run(&e, &opts).unwrap();
    assert!(o.failures.is_empty(), "{:?}", o.failures);
    dir.join("out")
}

fn fixture() -> &'static Path {
    use std::sync::OnceLock;
    static DIR: OnceLock<tempfile::TempDir> = OnceLock::new();
    let d = DIR.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        small_report(d.path());
        d
    });
    // The report folder inside it.
    Box::leak(d.path().join("out").into_boxed_path())
}

fn close(a: [u8; 4], b: [u8; 3], tol: i32) -> bool {
    (0..3).all(|k| (a[k] as i32 - b[k] as i32).abs() <= tol)
}

/// Pixels of `rect` (inset by 2 px) that are not the white background.
fn lit_pixels(img: &Rgba, rect: (usize, usize, usize, usize)) -> Vec<(usize, usize)> {
    let (x, y, w, h) = rect;
    let mut out = Vec::new();
    for yy in y + 2..(y + h).saturating_sub(2).min(img.height) {
        for xx in x + 2..(x + w).saturating_sub(2).min(img.width) {
            let p = img.at(xx, yy);
            if !(p[0] > 245 && p[1] > 245 && p[2] > 245) {
                out.push((xx, yy));
            }
        }
    }
    out
}

fn check_ok_status(status: &str, renderer: &str) {
    assert!(status.starts_with("status: ready"), "{status}");
    assert_eq!(status_value(status, "errors"), "0", "{status}");
    assert_eq!(status_value(status, "blocked"), "0", "{status}");
    assert_eq!(status_value(status, "external"), "0", "{status}");
    assert_eq!(status_value(status, "renderer"), renderer, "{status}");
    let tri: usize = status_value(status, "triangles").parse().unwrap();
    assert!(tri > 100, "{status}");
}

#[test]
fn page_table_equals_scores_csv_without_a_browser() {
    let out = fixture();
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(score_table(&html), csv_rows(&out.join("scores.csv")));
    // Thumbnails of every shape (12) are inline PNG data URIs rendered by shapeprint.
    assert_eq!(
        html.matches("\"thumb\":\"data:image/png;base64,").count(),
        12
    );
    assert!(html.contains("pr-curves.svg") && html.contains("<svg"));
    // The HKS slider names its heat times.
    assert!(
        html.contains("\"label\":\"hks t = "),
        "HKS times in the labels"
    );
    // summary.md shows the worst queries with the same thumbnails, written as files.
    let md = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(md.contains("## Worst queries"));
    let png = std::fs::read(out.join("thumbnails/03.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let img = decode_png(&png);
    assert_eq!((img.width, img.height), (96, 96));
    assert!(
        img.px.iter().any(|p| p[..3] != [255, 255, 255]),
        "the shape is drawn"
    );
    assert!(md.contains("](thumbnails/03.png)"));
}

#[test]
fn experiment_report_in_the_browser() {
    let Some(b) = browser_or_skip("experiment_report_in_the_browser") else {
        return;
    };
    let out = fixture();
    let page = out.join("index.html");
    let dom = dump_dom(&b, &page, "");
    let status = status_line(&dom);
    check_ok_status(&status, "webgl");
    // No fallback notice.
    assert!(
        dom.contains("id=\"fallback-note\" class=\"note\" hidden"),
        "{status}"
    );
    // The table after the scripts ran still equals scores.csv.
    assert_eq!(score_table(&dom), csv_rows(&out.join("scores.csv")));
    // The query browser lists every query and marks hits, misses and the first miss.
    assert_eq!(dom.matches("<tr data-q=").count(), 12);
    assert!(dom.contains("class=\"thumb query\""));
    assert!(dom.contains("thumb hit") || dom.contains("thumb miss"));

    // The viewer draws the mesh with colours of the colour map; the slider changes it.
    let shot = |i: usize| {
        let h = format!("#only=viewer&field=eigenfunction&i={i}");
        let st = status_line(&dump_dom(&b, &page, &h));
        check_ok_status(&st, "webgl");
        (screenshot(&b, &page, &h), st)
    };
    let (a, st) = shot(0);
    let view = status_rect(&st, "viewrect");
    let lit = lit_pixels(&a, view);
    let area = view.2 * view.3;
    assert!(
        lit.len() * 20 > area,
        "{} of {area} pixels drawn",
        lit.len()
    );
    let saturated = lit
        .iter()
        .filter(|&&(x, y)| {
            let p = a.at(x, y);
            p[0].max(p[1]).max(p[2]) as i32 - p[0].min(p[1]).min(p[2]) as i32 > 40
        })
        .count();
    assert!(saturated * 2 > lit.len(), "colour-mapped, not grey");
    // Colour bar: its ends and middle are the map's first, middle and last stops.
    let (bx, by, bw, bh) = status_rect(&st, "barrect");
    let row = by + bh / 2;
    assert!(
        close(a.at(bx + 2, row), COLORMAP[0], 12),
        "{:?}",
        a.at(bx + 2, row)
    );
    assert!(
        close(a.at(bx + bw / 2, row), COLORMAP[4], 12),
        "{:?}",
        a.at(bx + bw / 2, row)
    );
    assert!(
        close(a.at(bx + bw - 3, row), COLORMAP[8], 12),
        "{:?}",
        a.at(bx + bw - 3, row)
    );
    // A retrieved shape beside the query gets the same field, coloured too.
    let h = "#only=viewer&field=eigenfunction&i=0&q=0&other=5";
    let st2 = status_line(&dump_dom(&b, &page, h));
    let two = screenshot(&b, &page, h);
    let right = lit_pixels(&two, status_rect(&st2, "viewrect2"));
    let coloured = right
        .iter()
        .filter(|&&(x, y)| {
            let p = two.at(x, y);
            p[0].max(p[1]).max(p[2]) as i32 - p[0].min(p[1]).min(p[2]) as i32 > 40
        })
        .count();
    assert!(
        right.len() * 20 > area && coloured * 2 > right.len(),
        "{st2}"
    );
    let (c, _) = shot(3);
    let differ = (0..a.px.len())
        .filter(|&k| {
            let (x, y) = (k % a.width, k / a.width);
            x >= view.0
                && x < view.0 + view.2
                && y >= view.1
                && y < view.1 + view.3
                && a.px[k] != c.px[k]
        })
        .count();
    assert!(
        differ * 50 > lit.len(),
        "φ1 and φ4 look the same: {differ} pixels differ"
    );
}

#[test]
fn fallback_draws_with_the_2d_canvas_and_says_so() {
    let Some(b) = browser_or_skip("fallback_draws_with_the_2d_canvas_and_says_so") else {
        return;
    };
    let page = fixture().join("index.html");
    let h = "#only=viewer&fallback=1&field=curvature";
    let dom = dump_dom(&b, &page, h);
    let status = status_line(&dom);
    check_ok_status(&status, "canvas2d");
    assert!(
        dom.contains("Fallback: 2-D canvas fallback forced"),
        "{status}"
    );
    let img = screenshot(&b, &page, h);
    let view = status_rect(&status, "viewrect");
    let lit = lit_pixels(&img, view);
    assert!(lit.len() * 20 > view.2 * view.3, "{} pixels", lit.len());
}

#[test]
fn view_command_writes_a_working_page() {
    let dir = tempfile::tempdir().unwrap();
    // A shape of the fixture's built-in dataset.
    let cache = fixture().parent().unwrap().join("cache/builtin");
    let ds = std::fs::read_dir(&cache)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let shape = ds.join("03.off");
    let out = dir.path().join("v.html");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_shapeprint"))
        .args(["view", "--k", "20", "--field", "hks:2", "--out"])
        .arg(&out)
        .arg(&shape)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = std::fs::read_to_string(&out).unwrap();
    assert!(html.contains("\"initialField\":[\"hks\",2]"));
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_shapeprint"))
        .args(["view", "--k", "20", "--field", "nope", "--out"])
        .arg(dir.path().join("x.html"))
        .arg(&shape)
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("no field group \"nope\""));
    let Some(b) = browser_or_skip("view_command_writes_a_working_page") else {
        return;
    };
    let dom = dump_dom(&b, &out, "");
    let status = status_line(&dom);
    check_ok_status(&status, "webgl");
    assert!(dom.contains("hks t = "), "{status}");
}

#[test]
fn score_page_with_shapes() {
    let out = fixture();
    let cache = out.parent().unwrap().join("cache/builtin");
    let ds = std::fs::read_dir(&cache)
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let dir = tempfile::tempdir().unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_shapeprint"))
        .args(["score", "--resamples", "20", "--flips", "20", "--classes"])
        .arg(ds.join("classes.cla"))
        .arg("--shapes")
        .arg(&ds)
        .arg("--out")
        .arg(dir.path())
        .arg(format!("a={}", out.join("matrices/cell-0.txt").display()))
        .arg(format!("b={}", out.join("matrices/cell-1.txt").display()))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let page = dir.path().join("index.html");
    let html = std::fs::read_to_string(&page).unwrap();
    assert_eq!(score_table(&html), csv_rows(&dir.path().join("scores.csv")));
    assert_eq!(
        html.matches("\"thumb\":\"data:image/png;base64,").count(),
        12
    );
    let Some(b) = browser_or_skip("score_page_with_shapes") else {
        return;
    };
    let status = status_line(&dump_dom(&b, &page, ""));
    check_ok_status(&status, "webgl");
}

/// The quickstart's report (`shapeprint run experiments/quickstart.toml`), with the
/// repository's cache (cold: about a minute).
#[test]
#[ignore]
fn quickstart_report_in_the_browser() {
    let Some(b) = browser_or_skip("quickstart_report_in_the_browser") else {
        return;
    };
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let e = experiment::load(
        &root.join("experiments/quickstart.toml"),
        &LoadOptions::default(),
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("quickstart");
    let opts = RunOptions {
        jobs: None,
        fail_fast: false,
        cache_dir: root.join("cache"),
        out_dir: Some(out.clone()),
        shard: None,
        progress: false,
        ..Default::default()
    };
    let o = experiment::run(&e, &opts).unwrap();
    assert!(o.failures.is_empty());
    let page = out.join("index.html");
    let size = std::fs::metadata(&page).unwrap().len();
    eprintln!("quickstart index.html: {size} bytes");
    let t0 = std::time::Instant::now();
    let dom = dump_dom(&b, &page, "");
    eprintln!("dump-dom: {:.2} s", t0.elapsed().as_secs_f64());
    let status = status_line(&dom);
    eprintln!("{status}");
    check_ok_status(&status, "webgl");
    assert_eq!(score_table(&dom), csv_rows(&out.join("scores.csv")));
    assert_eq!(dom.matches("<tr data-q=").count(), 48);
    let h = "#only=viewer&field=hks&i=0";
    let st = status_line(&dump_dom(&b, &page, h));
    let a = screenshot(&b, &page, h);
    let c = screenshot(&b, &page, "#only=viewer&field=hks&i=5");
    let view = status_rect(&st, "viewrect");
    let lit = lit_pixels(&a, view);
    assert!(lit.len() * 20 > view.2 * view.3);
    let differ = a.px.iter().zip(&c.px).filter(|(x, y)| x != y).count();
    assert!(differ * 50 > lit.len());
}

#[test]
fn two_datasets_get_a_page_each_and_a_top_page() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("md.toml");
    std::fs::write(
        &f,
        "[experiment]\nname = \"md\"\n[[dataset]]\nname = \"a\"\nbuiltin = \"creatures-small\"\n\
         [[dataset]]\nname = \"b\"\nbuiltin = \"creatures-small\"\nsample = { points = 200 }\n\
         [operator]\nkind = \"mflo\"\nk = 12\nmflo = { neighbours = 8 }\n\
         [descriptor]\nkind = \"hks\"\nshift = { enabled = false }\n[dictionary]\nsize = 4\n\
         training = { models = 12, max_points_per_model = 50 }\n\
         [distance]\nkind = \"euclidean\"\n[evaluation]\nresamples = 20\nflips = 20\n",
    )
    .unwrap();
    let e = experiment::load(&f, &LoadOptions::default()).unwrap();
    let out = dir.path().join("out");
    let opts = RunOptions {
        jobs: Some(2),
        fail_fast: false,
        cache_dir: dir.path().join("cache"),
        out_dir: Some(out.clone()),
        shard: None,
        progress: false,
        ..Default::default()
    };
    let o = experiment::run(&e, &opts).unwrap();
    assert!(o.failures.is_empty(), "{:?}", o.failures);
    let top = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert_eq!(score_table(&top), csv_rows(&out.join("scores.csv")));
    assert!(top.contains("href=\"a/index.html\"") && top.contains("href=\"b/index.html\""));
    let all = csv_rows(&out.join("scores.csv"));
    for ds in ["a", "b"] {
        let page = std::fs::read_to_string(out.join(ds).join("index.html")).unwrap();
        assert!(page.contains("From <a href=\"../scores.csv\""));
        // Its table: the header and the rows of its dataset.
        let col = all[0].iter().position(|h| h == "dataset").unwrap();
        let mut want = vec![all[0].clone()];
        want.extend(all[1..].iter().filter(|r| r[col] == ds).cloned());
        assert_eq!(score_table(&page), want);
        assert!(out.join(ds).join("thumbnails/00.png").is_file());
    }
}
