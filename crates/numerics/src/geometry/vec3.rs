//! Arithmetic on 3-vectors (`[f64; 3]`, by value): the one definition the geometry,
//! operator and render code share. Each function evaluates left to right in the order
//! written (`dot` is (a₀b₀ + a₁b₁) + a₂b₂), so results do not depend on the caller.

/// a − b.
#[inline]
pub fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// a + b.
#[inline]
pub fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// s a.
#[inline]
pub fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

/// The cross product a × b.
#[inline]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// The dot product a · b.
#[inline]
pub fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

/// The Euclidean length |a|.
#[inline]
pub fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// The Euclidean distance |a − b|.
#[inline]
pub fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    norm(sub(a, b))
}

/// a / |a| (non-finite for a = 0: callers that can meet 0 use [`unit_or_zero`]).
#[inline]
pub fn normalize(a: [f64; 3]) -> [f64; 3] {
    let n = norm(a);
    [a[0] / n, a[1] / n, a[2] / n]
}

/// a / |a|, or 0 when |a| is 0 (or NaN).
#[inline]
pub fn unit_or_zero(a: [f64; 3]) -> [f64; 3] {
    let n = norm(a);
    if n > 0.0 {
        [a[0] / n, a[1] / n, a[2] / n]
    } else {
        [0.0; 3]
    }
}

/// a + t (b − a).
#[inline]
pub fn lerp(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [
        a[0] + t * (b[0] - a[0]),
        a[1] + t * (b[1] - a[1]),
        a[2] + t * (b[2] - a[2]),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_values() {
        let (a, b) = ([1.0, 2.0, 3.0], [4.0, -5.0, 6.0]);
        assert_eq!(sub(a, b), [-3.0, 7.0, -3.0]);
        assert_eq!(add(a, b), [5.0, -3.0, 9.0]);
        assert_eq!(scale(a, -2.0), [-2.0, -4.0, -6.0]);
        // (2·6 − 3·(−5), 3·4 − 1·6, 1·(−5) − 2·4)
        assert_eq!(cross(a, b), [27.0, 6.0, -13.0]);
        assert_eq!(dot(a, b), 12.0);
        assert_eq!(dot(cross(a, b), a), 0.0);
        assert_eq!(norm([3.0, 4.0, 12.0]), 13.0);
        assert_eq!(distance([1.0, 1.0, 1.0], [4.0, 5.0, 13.0]), 13.0);
        assert_eq!(normalize([0.0, 3.0, 4.0]), [0.0, 0.6, 0.8]);
        assert_eq!(unit_or_zero([0.0; 3]), [0.0; 3]);
        assert_eq!(unit_or_zero([0.0, 0.0, -2.0]), [0.0, 0.0, -1.0]);
        assert_eq!(lerp(a, b, 0.5), [2.5, -1.5, 4.5]);
    }
}
