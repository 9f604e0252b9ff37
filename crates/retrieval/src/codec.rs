//! Little-endian encodings of the retrieval stages' values for the cache: a flat
//! writer/reader of u64s and f64 arrays (the big matrices stay raw arrays; postcard is
//! used for small structured values).
//!
//! Two compact layouts, each announced by a leading tag that no length can equal, so
//! entries written before them still read: a dense matrix whose every value is exactly
//! an f32 (values rounded to the storage precision, `round_to_f32`) is written in f32;
//! a sparse matrix is written as compressed columns with u32 row indices instead of
//! (row, column, value) triplets.

use faer::Mat;
use faer::sparse::{SparseColMat, Triplet};
use shapeprint_engine::stage::CodecError;
use shapeprint_numerics::shape::Mesh;

/// Tag before a dense matrix stored in f32 (larger than any row count).
const F32_MATRIX: u64 = 0xF32F_32F3_2F32_F32F;
/// Tag before a sparse matrix stored as compressed columns with u32 row indices.
const CSC_U32: u64 = 0xC5C3_2C5C_32C5_C32C;

/// Whether `x` is exactly representable in f32 (NaN included).
fn is_f32(x: f64) -> bool {
    (x as f32) as f64 == x || x.is_nan()
}

/// Round every value to the nearest f32 (the single storage precision): the value a
/// stage passes on then equals the one read back from the cache.
pub fn round_to_f32(m: &mut Mat<f64>) {
    for j in 0..m.ncols() {
        for x in m.col_mut(j).iter_mut() {
            *x = (*x as f32) as f64;
        }
    }
}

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
    /// A dense matrix: rows, cols, then the values column by column (as f32 after the
    /// tag [`F32_MATRIX`] when every value is exactly an f32, else as f64).
    pub fn mat(&mut self, m: &Mat<f64>) -> &mut Self {
        let single = (0..m.ncols()).all(|j| m.col(j).iter().all(|&x| is_f32(x)));
        if single {
            self.u64(F32_MATRIX);
        }
        self.u64(m.nrows() as u64).u64(m.ncols() as u64);
        let width = if single { 4 } else { 8 };
        self.bytes.reserve(width * m.nrows() * m.ncols());
        for j in 0..m.ncols() {
            for &x in m.col(j).iter() {
                if single {
                    self.bytes.extend_from_slice(&(x as f32).to_le_bytes());
                } else {
                    self.bytes.extend_from_slice(&x.to_le_bytes());
                }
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
    fn take(&mut self, n: usize) -> Result<&'a [u8], CodecError> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or(CodecError::Truncated { at: self.pos })?;
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    pub fn u64(&mut self) -> Result<u64, CodecError> {
        let mut a = [0u8; 8];
        a.copy_from_slice(self.take(8)?);
        Ok(u64::from_le_bytes(a))
    }
    pub fn usize(&mut self) -> Result<usize, CodecError> {
        usize::try_from(self.u64()?).map_err(|_| CodecError::TooLong)
    }
    /// `n` little-endian words of `W` bytes, each converted by `word`.
    fn words<const W: usize, T>(
        &mut self,
        n: usize,
        word: impl Fn([u8; W]) -> T,
    ) -> Result<Vec<T>, CodecError> {
        let bytes = self.take(n.checked_mul(W).ok_or(CodecError::TooLong)?)?;
        Ok(bytes
            .chunks_exact(W)
            .map(|c| {
                let mut a = [0u8; W];
                a.copy_from_slice(c);
                word(a)
            })
            .collect())
    }
    fn f64_run(&mut self, n: usize) -> Result<Vec<f64>, CodecError> {
        self.words(n, f64::from_le_bytes)
    }
    pub fn f64s(&mut self) -> Result<Vec<f64>, CodecError> {
        let n = self.usize()?;
        self.f64_run(n)
    }
    /// The next u64, without consuming it.
    fn peek_u64(&self) -> Option<u64> {
        let b = self.bytes.get(self.pos..self.pos.checked_add(8)?)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Some(u64::from_le_bytes(a))
    }
    /// Consumes `tag` if it comes next.
    fn tagged(&mut self, tag: u64) -> bool {
        let found = self.peek_u64() == Some(tag);
        if found {
            self.pos += 8;
        }
        found
    }
    fn f32_run(&mut self, n: usize) -> Result<Vec<f64>, CodecError> {
        self.words(n, |a| f32::from_le_bytes(a) as f64)
    }
    pub fn mat(&mut self) -> Result<Mat<f64>, CodecError> {
        let single = self.tagged(F32_MATRIX);
        let rows = self.usize()?;
        let cols = self.usize()?;
        let n = rows.checked_mul(cols).ok_or(CodecError::TooLong)?;
        let data = if single {
            self.f32_run(n)?
        } else {
            self.f64_run(n)?
        };
        Ok(Mat::from_fn(rows, cols, |i, j| data[j * rows + i]))
    }
    fn u32s(&mut self, n: usize) -> Result<Vec<usize>, CodecError> {
        self.words(n, |a| u32::from_le_bytes(a) as usize)
    }
    /// Fails unless every byte was read.
    pub fn end(&self) -> Result<(), CodecError> {
        if self.pos == self.bytes.len() {
            Ok(())
        } else {
            Err(CodecError::Trailing(self.bytes.len() - self.pos))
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

pub fn read_mesh(r: &mut Reader<'_>) -> Result<Mesh, CodecError> {
    let flat = r.f64s()?;
    if flat.len() % 3 != 0 {
        return Err(CodecError::Invalid(format!(
            "{} coordinates is not a multiple of 3",
            flat.len()
        )));
    }
    let vertices: Vec<[f64; 3]> = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let nf = r.usize()?;
    let mut faces = Vec::with_capacity(nf.min(1 << 24));
    for _ in 0..nf {
        let mut f = [0usize; 3];
        for x in &mut f {
            *x = r.usize()?;
            if *x >= vertices.len() {
                return Err(CodecError::Invalid(format!("face index {x} out of range")));
            }
        }
        faces.push(f);
    }
    Ok(Mesh { vertices, faces })
}

/// A sparse matrix as compressed columns: tag, rows, cols, nnz, the column pointers, the
/// row indices (u32), the values (f64). Matrices with 2³² rows or more keep the triplet
/// layout (rows, cols, nnz, then (row, col, value) per entry).
pub fn write_sparse(w: &mut Writer, m: &SparseColMat<usize, f64>) {
    let m = m.as_ref();
    let nnz: usize = (0..m.ncols()).map(|j| m.row_idx_of_col_raw(j).len()).sum();
    if u32::try_from(m.nrows()).is_err() {
        w.u64(m.nrows() as u64)
            .u64(m.ncols() as u64)
            .u64(nnz as u64);
        for t in m.triplet_iter() {
            w.u64(t.row as u64).u64(t.col as u64);
            w.bytes.extend_from_slice(&t.val.to_le_bytes());
        }
        return;
    }
    w.u64(CSC_U32)
        .u64(m.nrows() as u64)
        .u64(m.ncols() as u64)
        .u64(nnz as u64);
    let mut at = 0u64;
    w.u64(0);
    for j in 0..m.ncols() {
        at += m.row_idx_of_col_raw(j).len() as u64;
        w.u64(at);
    }
    w.bytes.reserve(12 * nnz);
    for j in 0..m.ncols() {
        for &i in m.row_idx_of_col_raw(j) {
            w.bytes.extend_from_slice(&(i as u32).to_le_bytes());
        }
    }
    for j in 0..m.ncols() {
        for x in m.val_of_col(j) {
            w.bytes.extend_from_slice(&x.to_le_bytes());
        }
    }
}

pub fn read_sparse(r: &mut Reader<'_>) -> Result<SparseColMat<usize, f64>, CodecError> {
    let compressed = r.tagged(CSC_U32);
    let rows = r.usize()?;
    let cols = r.usize()?;
    let nnz = r.usize()?;
    let mut t = Vec::with_capacity(nnz.min(1 << 26));
    if compressed {
        let mut ptr = Vec::with_capacity(cols.saturating_add(1).min(1 << 26));
        for _ in 0..=cols {
            ptr.push(r.usize()?);
        }
        if ptr.first() != Some(&0)
            || ptr.last() != Some(&nnz)
            || ptr.windows(2).any(|w| w[0] > w[1])
        {
            return Err(CodecError::Invalid(
                "sparse matrix with inconsistent column pointers".into(),
            ));
        }
        let idx = r.u32s(nnz)?;
        let val = r.f64_run(nnz)?;
        for j in 0..cols {
            for k in ptr[j]..ptr[j + 1] {
                t.push((idx[k], j, val[k]));
            }
        }
    } else {
        for _ in 0..nnz {
            let i = r.usize()?;
            let j = r.usize()?;
            t.push((i, j, r.f64_run(1)?[0]));
        }
    }
    let mut triplets = Vec::with_capacity(t.len());
    for (i, j, v) in t {
        if i >= rows || j >= cols {
            return Err(CodecError::Invalid(format!(
                "entry ({i}, {j}) outside a {rows}×{cols} matrix"
            )));
        }
        triplets.push(Triplet::new(i, j, v));
    }
    SparseColMat::try_new_from_triplets(rows, cols, &triplets)
        .map_err(|e| CodecError::Invalid(format!("sparse matrix: {e:?}")))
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

    #[test]
    fn f32_numbers_are_stored_in_four_bytes_and_others_in_eight() {
        let mut m = Mat::from_fn(5, 3, |i, j| (i as f64 - 2.0) * 0.1 + j as f64);
        round_to_f32(&mut m);
        let mut w = Writer::default();
        w.mat(&m);
        let b = w.finish();
        assert_eq!(b.len(), 8 + 16 + 4 * 15);
        let mut r = Reader::new(&b);
        assert_eq!(r.mat().unwrap(), m);
        r.end().unwrap();
        // One value that is not an f32 keeps the whole matrix in f64.
        m[(4, 2)] = 0.1;
        let mut w = Writer::default();
        w.mat(&m);
        let b = w.finish();
        assert_eq!(b.len(), 16 + 8 * 15);
        assert_eq!(Reader::new(&b).mat().unwrap(), m);
        // Rounding is to the nearest f32.
        let mut x = Mat::from_fn(1, 1, |_, _| 0.1);
        round_to_f32(&mut x);
        assert_eq!(x[(0, 0)], 0.1f32 as f64);
    }

    #[test]
    fn sparse_matrices_in_the_triplet_layout_still_read() {
        let s = SparseColMat::try_new_from_triplets(
            4,
            3,
            &[
                Triplet::new(0, 0, 2.0),
                Triplet::new(3, 0, 0.5),
                Triplet::new(2, 2, -1.5),
            ],
        )
        .unwrap();
        // rows, cols, nnz, then (row, col, value) per entry: the earlier layout.
        let mut w = Writer::default();
        w.u64(4).u64(3).u64(3);
        for (i, j, v) in [(0u64, 0u64, 2.0f64), (3, 0, 0.5), (2, 2, -1.5)] {
            w.u64(i).u64(j);
            w.bytes.extend_from_slice(&v.to_le_bytes());
        }
        let legacy = w.finish();
        let mut w = Writer::default();
        write_sparse(&mut w, &s);
        let compact = w.finish();
        // tag + 3 sizes + 4 column pointers + 3 × (u32 + f64).
        assert_eq!(compact.len(), 8 + 24 + 32 + 3 * 12);
        for b in [&legacy, &compact] {
            let mut r = Reader::new(b);
            assert_eq!(read_sparse(&mut r).unwrap().to_dense(), s.to_dense());
            r.end().unwrap();
        }
        // A row index outside the matrix is an error, not a panic.
        let mut bad = compact.clone();
        let at = 8 + 24 + 32;
        bad[at..at + 4].copy_from_slice(&9u32.to_le_bytes());
        assert!(read_sparse(&mut Reader::new(&bad)).is_err());
    }
}
