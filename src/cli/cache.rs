//! `shapeprint cache`: inspect and prune the content-addressed cache.

use anyhow::Context;
use clap::{Args, Subcommand};
use shapeprint::experiment::cache::Cache;
use std::collections::{BTreeMap, HashSet};
use std::path::PathBuf;
use std::process::ExitCode;

/// Inspect and prune the stage cache (layout: <cache>/<stage>/<2 hex>/<key>).
#[derive(Debug, Args)]
pub struct CacheArgs {
    /// Cache directory (default: SHAPEPRINT_CACHE, else ./cache).
    #[arg(long, value_name = "DIR", global = true)]
    pub cache: Option<PathBuf>,
    #[command(subcommand)]
    pub command: CacheCommand,
}

#[derive(Debug, Subcommand)]
pub enum CacheCommand {
    /// List entries: stage, key, size in bytes.
    Ls,
    /// Disk usage per stage and in total.
    Du,
    /// Read every entry and check its header and payload checksum; exit 1 if any is
    /// corrupt (a run recomputes corrupt entries by itself).
    Verify {
        /// Delete the corrupt entries found.
        #[arg(long)]
        remove: bool,
    },
    /// Delete entries the named experiments do not reach (oldest first). With
    /// --max-size, delete unreachable entries only until the cache fits.
    Gc {
        /// Experiments whose entries are kept.
        experiments: Vec<PathBuf>,
        /// Target size, e.g. 500M, 2G, 123456 (bytes).
        #[arg(long, value_name = "SIZE", value_parser = parse_size)]
        max_size: Option<u64>,
        /// Folder relative dataset paths resolve against.
        #[arg(long, value_name = "DIR")]
        data_root: Option<PathBuf>,
    },
}

fn parse_size(s: &str) -> Result<u64, String> {
    let s = s.trim();
    let (num, mult) = match s.chars().last().map(|c| c.to_ascii_uppercase()) {
        Some('K') => (&s[..s.len() - 1], 1u64 << 10),
        Some('M') => (&s[..s.len() - 1], 1 << 20),
        Some('G') => (&s[..s.len() - 1], 1 << 30),
        Some('T') => (&s[..s.len() - 1], 1 << 40),
        _ => (s, 1),
    };
    let n: f64 = num
        .parse()
        .map_err(|_| format!("expected a size like 500M or 2G, got `{s}`"))?;
    if !(n >= 0.0) {
        return Err(format!("expected a non-negative size, got `{s}`"));
    }
    Ok((n * mult as f64) as u64)
}

fn human(b: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut x = b as f64;
    let mut u = 0;
    while x >= 1024.0 && u + 1 < units.len() {
        x /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{b} B")
    } else {
        format!("{x:.1} {}", units[u])
    }
}

pub fn run(a: CacheArgs) -> anyhow::Result<ExitCode> {
    let dir = super::common::cache_dir(a.cache);
    let cache = Cache::existing(&dir);
    match a.command {
        CacheCommand::Ls => {
            for e in cache.list()? {
                outln!("{}\t{}\t{}", e.stage, e.key, e.size);
            }
        }
        CacheCommand::Du => {
            let mut per: BTreeMap<String, (usize, u64)> = BTreeMap::new();
            for e in cache.list()? {
                let x = per.entry(e.stage).or_default();
                x.0 += 1;
                x.1 += e.size;
            }
            let (mut n, mut b) = (0, 0);
            for (s, (k, sz)) in &per {
                outln!("{s:<14} {k:>8} entries {:>12}", human(*sz));
                n += k;
                b += sz;
            }
            outln!("{:<14} {n:>8} entries {:>12}", "total", human(b));
        }
        CacheCommand::Verify { remove } => {
            let list = cache.list()?;
            let mut bad = 0;
            for e in &list {
                if let Err(c) = cache.verify(e) {
                    bad += 1;
                    outln!("corrupt: {}: {c}", e.path.display());
                    if remove {
                        std::fs::remove_file(&e.path)
                            .with_context(|| format!("removing {}", e.path.display()))?;
                    }
                }
            }
            let tmp = cache.temporaries().len();
            outln!(
                "{} entries checked, {bad} corrupt{}",
                list.len(),
                if tmp > 0 {
                    format!(
                        ", {tmp} temporary file(s) of interrupted writes (ignored; gc removes them after an hour)"
                    )
                } else {
                    String::new()
                }
            );
            if bad > 0 {
                return Ok(ExitCode::from(1));
            }
        }
        CacheCommand::Gc {
            experiments,
            max_size,
            data_root,
        } => {
            if experiments.is_empty() && max_size.is_none() {
                anyhow::bail!(
                    "name the experiments whose entries to keep, or give --max-size (refusing to empty the cache)"
                );
            }
            let mut keep = HashSet::new();
            for f in &experiments {
                let Some(exp) = super::common::load(f, data_root.clone()) else {
                    return Ok(ExitCode::from(1));
                };
                let r = shapeprint::experiment::exec::reachable(&exp, &dir)
                    .with_context(|| format!("planning {}", f.display()))?;
                keep.extend(r);
            }
            let (n, b) = cache.gc(&keep, max_size)?;
            outln!("deleted {n} entries, {}", human(b));
        }
    }
    Ok(ExitCode::SUCCESS)
}
