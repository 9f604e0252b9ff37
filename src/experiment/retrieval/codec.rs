//! Little-endian encodings of the retrieval stages' values for the cache: a flat
//! writer/reader of u64s and f64 arrays (the big matrices stay raw arrays; postcard is
//! used for small structured values).

use crate::shape::Mesh;
use faer::Mat;
use faer::sparse::{SparseColMat, Triplet};

/// Appends fields to a byte buffer.
#[derive(Default)]
pub struct Writer {
    pub bytes: Vec<u8>,
}

impl Writer {
    pub fn u64(&mut self, x: u64) -> &mut Self {
        self.bytes.extend_from_slice(&x.to_le_bytes());
        self
    }
    pub fn f64s(&mut self, xs: &[f64]) -> &mut Self {
        self.u64(xs.len() as u64);
        self.bytes.reserve(8 * xs.len());
        for x in xs {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
        self
    }
    /// A dense matrix: rows, cols, then the values column by column.
    pub fn mat(&mut self, m: &Mat<f64>) -> &mut Self {
        self.u64(m.nrows() as u64).u64(m.ncols() as u64);
        self.bytes.reserve(8 * m.nrows() * m.ncols());
        for j in 0..m.ncols() {
            for x in m.col(j).iter() {
                self.bytes.extend_from_slice(&x.to_le_bytes());
            }
        }
        self
    }
    pub fn finish(self) -> Vec<u8> {
        self.bytes
    }
}

/// Reads fields written by [`Writer`]; every read is bounds-checked.
pub struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub fn new(bytes: &'a [u8]) -> Self {
        Reader { bytes, pos: 0 }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| format!("payload truncated at byte {}", self.pos))?;
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    pub fn u64(&mut self) -> Result<u64, String> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
    pub fn usize(&mut self) -> Result<usize, String> {
        usize::try_from(self.u64()?).map_err(|_| "length does not fit in memory".to_string())
    }
    fn f64_run(&mut self, n: usize) -> Result<Vec<f64>, String> {
        let bytes = self.take(n.checked_mul(8).ok_or("length overflow")?)?;
        Ok(bytes
            .chunks_exact(8)
            .map(|c| {
                let mut a = [0u8; 8];
                a.copy_from_slice(c);
                f64::from_le_bytes(a)
            })
            .collect())
    }
    pub fn f64s(&mut self) -> Result<Vec<f64>, String> {
        let n = self.usize()?;
        self.f64_run(n)
    }
    pub fn mat(&mut self) -> Result<Mat<f64>, String> {
        let rows = self.usize()?;
        let cols = self.usize()?;
        let data = self.f64_run(rows.checked_mul(cols).ok_or("matrix size overflow")?)?;
        Ok(Mat::from_fn(rows, cols, |i, j| data[j * rows + i]))
    }
    /// Fails unless every byte was read.
    pub fn end(&self) -> Result<(), String> {
        if self.pos == self.bytes.len() {
            Ok(())
        } else {
            Err(format!(
                "{} trailing bytes after the value",
                self.bytes.len() - self.pos
            ))
        }
    }
}

pub fn write_mesh(w: &mut Writer, m: &Mesh) {
    let flat: Vec<f64> = m.vertices.iter().flatten().copied().collect();
    w.f64s(&flat);
    w.u64(m.faces.len() as u64);
    for f in &m.faces {
        for &i in f {
            w.u64(i as u64);
        }
    }
}

pub fn read_mesh(r: &mut Reader<'_>) -> Result<Mesh, String> {
    let flat = r.f64s()?;
    if flat.len() % 3 != 0 {
        return Err(format!("{} coordinates is not a multiple of 3", flat.len()));
    }
    let vertices: Vec<[f64; 3]> = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let nf = r.usize()?;
    let mut faces = Vec::with_capacity(nf.min(1 << 24));
    for _ in 0..nf {
        let mut f = [0usize; 3];
        for x in &mut f {
            *x = r.usize()?;
            if *x >= vertices.len() {
                return Err(format!("face index {x} out of range"));
            }
        }
        faces.push(f);
    }
    Ok(Mesh { vertices, faces })
}

pub fn write_sparse(w: &mut Writer, m: &SparseColMat<usize, f64>) {
    w.u64(m.nrows() as u64).u64(m.ncols() as u64);
    let t: Vec<(usize, usize, f64)> = m
        .as_ref()
        .triplet_iter()
        .map(|t| (t.row, t.col, *t.val))
        .collect();
    w.u64(t.len() as u64);
    for (i, j, v) in t {
        w.u64(i as u64).u64(j as u64);
        w.bytes.extend_from_slice(&v.to_le_bytes());
    }
}

pub fn read_sparse(r: &mut Reader<'_>) -> Result<SparseColMat<usize, f64>, String> {
    let rows = r.usize()?;
    let cols = r.usize()?;
    let nnz = r.usize()?;
    let mut t = Vec::with_capacity(nnz.min(1 << 26));
    for _ in 0..nnz {
        let i = r.usize()?;
        let j = r.usize()?;
        let v = r.f64_run(1)?[0];
        if i >= rows || j >= cols {
            return Err(format!("entry ({i}, {j}) outside a {rows}×{cols} matrix"));
        }
        t.push(Triplet::new(i, j, v));
    }
    SparseColMat::try_new_from_triplets(rows, cols, &t).map_err(|e| format!("{e:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_and_truncation_is_an_error() {
        let mesh = Mesh {
            vertices: vec![[0.0, 1.0, -0.0], [2.5, 3.0, 4.0], [1e-300, 5.0, 6.0]],
            faces: vec![[0, 1, 2]],
        };
        let m = Mat::from_fn(3, 2, |i, j| (i * 10 + j) as f64);
        let s = SparseColMat::try_new_from_triplets(
            3,
            3,
            &[Triplet::new(0, 0, 2.0), Triplet::new(2, 1, -1.5)],
        )
        .unwrap();
        let mut w = Writer::default();
        write_mesh(&mut w, &mesh);
        w.mat(&m);
        write_sparse(&mut w, &s);
        w.f64s(&[7.0]);
        let b = w.finish();
        let mut r = Reader::new(&b);
        assert_eq!(read_mesh(&mut r).unwrap(), mesh);
        assert_eq!(r.mat().unwrap(), m);
        let s2 = read_sparse(&mut r).unwrap();
        assert_eq!(s2.to_dense(), s.to_dense());
        assert_eq!(r.f64s().unwrap(), vec![7.0]);
        r.end().unwrap();
        let mut short = Reader::new(&b[..b.len() - 1]);
        read_mesh(&mut short).unwrap();
        short.mat().unwrap();
        read_sparse(&mut short).unwrap();
        assert!(short.f64s().is_err());
    }
}
