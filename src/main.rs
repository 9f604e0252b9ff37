//! The `shapeprint` command line: argument parsing and calls into the library only.

mod cli;

/// The allocator of the binary (README, "Dependencies"): the library's per-solve buffers are
/// reused from its per-thread heaps instead of being returned to the OS and faulted back in.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn main() -> std::process::ExitCode {
    cli::main()
}
