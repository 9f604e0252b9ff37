//! Shared by the benchmarks that run a child process: the child prints progress, then
//! its result as one line of JSON.

/// The first line of `stdout` that starts with `{`, parsed (`{}` when there is none);
/// `what` names the child in the panic message when that line is not JSON.
pub fn json_line(stdout: &[u8], what: &str) -> serde_json::Value {
    let line = stdout
        .split(|&b| b == b'\n')
        .find(|l| l.starts_with(b"{"))
        .unwrap_or(b"{}");
    serde_json::from_slice(line)
        .unwrap_or_else(|e| panic!("{what}: the result line is not JSON: {e}"))
}
