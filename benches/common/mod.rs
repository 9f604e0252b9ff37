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

/// The benchmark's command line: `--flag value` pairs and bare `--flag`s.
pub struct Args(Vec<String>);

impl Args {
    pub fn from_env() -> Args {
        Args(std::env::args().collect())
    }

    /// The value after `flag`, if the flag is given.
    pub fn value(&self, flag: &str) -> Option<String> {
        let i = self.0.iter().position(|a| a == flag)?;
        self.0.get(i + 1).cloned()
    }

    /// Whether the bare `flag` is given.
    #[allow(dead_code)] // not every benchmark has a bare flag
    pub fn has(&self, flag: &str) -> bool {
        self.0.iter().any(|a| a == flag)
    }
}
