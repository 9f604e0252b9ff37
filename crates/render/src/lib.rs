//! shapeprint's rendering layer, over the numeric one: score reports as CSV, Markdown
//! and SVG (`report`), the software rasteriser of thumbnails (`render`), and the
//! self-contained HTML page with its query browser and 3D viewer (`html`). Pure: callers
//! gather the data and write the files.

pub mod html;
pub mod render;
pub mod report;
