//! The files of `ipc identify`'s arguments: files, folders and glob patterns, in natural order,
//! and the name each episode goes by.

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// The files named on the command line: a file as it is, a folder's `*.csv` files, a glob
/// pattern's matches (for a pattern the shell did not expand, e.g. quoted); folders and patterns
/// in natural order (Experiment-2 before Experiment-10). A file named twice is read once.
pub fn input_files(args: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = Vec::new();
    for arg in args {
        let text = arg.to_string_lossy();
        let mut found: Vec<PathBuf> = if arg.is_dir() {
            std::fs::read_dir(arg)
                .with_context(|| format!("cannot list {}", arg.display()))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file() && p.extension().is_some_and(|x| x.eq_ignore_ascii_case("csv")))
                .collect()
        } else if !arg.exists() && text.contains(['*', '?', '[']) {
            let paths = glob::glob(&text).with_context(|| format!("{text}: not a valid glob pattern"))?;
            paths.filter_map(|p| p.ok()).filter(|p| p.is_file()).collect()
        } else {
            vec![arg.clone()]
        };
        if found.is_empty() {
            bail!(
                "{}: no CSV file there (a folder is read for its *.csv files, a pattern for its matches)",
                arg.display()
            );
        }
        found.sort_by_cached_key(|p| natural_key(p));
        for f in found {
            if !files.contains(&f) {
                files.push(f);
            }
        }
    }
    Ok(files)
}

/// A path as text with its runs of digits compared as numbers.
fn natural_key(p: &Path) -> Vec<(String, u64)> {
    let s = p.to_string_lossy();
    let mut key = Vec::new();
    let mut text = String::new();
    let mut chars = s.chars().peekable();
    while let Some(c) = chars.next() {
        if c.is_ascii_digit() {
            let mut n = c.to_digit(10).unwrap() as u64;
            while let Some(d) = chars.peek().and_then(|d| d.to_digit(10)) {
                n = n.saturating_mul(10).saturating_add(d as u64);
                chars.next();
            }
            key.push((std::mem::take(&mut text), n));
        } else {
            text.push(c);
        }
    }
    key.push((text, u64::MAX));
    key
}

/// An episode's name: the file name, or the path as given when two files share a name.
pub fn episode_name(path: &Path, files: &[PathBuf]) -> String {
    let name = path.file_name().map(|n| n.to_string_lossy().to_string());
    match name {
        Some(n) if files.iter().filter(|f| f.file_name() == path.file_name()).count() == 1 => n,
        _ => path.display().to_string(),
    }
}

