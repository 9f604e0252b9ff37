//! Byte edits of a valid file for the parsers' property tests
//! (`#[path = "common/mutate.rs"] mod mutate;`).

/// Apply byte edits (position, new byte, kind: replace, insert, remove, truncate) to a
/// valid file.
pub fn mutate(mut bytes: Vec<u8>, edits: &[(usize, u8, u8)]) -> Vec<u8> {
    for &(pos, b, kind) in edits {
        if bytes.is_empty() {
            bytes.push(b);
            continue;
        }
        let p = pos % (bytes.len() + 1);
        match kind % 4 {
            0 if p < bytes.len() => bytes[p] = b,
            1 => bytes.insert(p, b),
            2 if p < bytes.len() => {
                bytes.remove(p);
            }
            _ => bytes.truncate(p),
        }
    }
    bytes
}
