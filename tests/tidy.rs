//! Tidy checks, as ordinary tests:
//!
//! - the repository stands alone: no source file refers to a path outside
//!   it. A bare clone must build, test and bench, so no test, bench,
//!   example or build file may read the steering directory beside the
//!   repository or any other path above the repository root. The one
//!   exception is `.ci/run`, which may start a test *service* from the
//!   tools directory beside the repository (tests that need the service say
//!   why they skip without it);
//! - every Rust source file starts with a module doc (`//!`);
//! - no fused multiply-add in dem-core (`mul_add`, FMA intrinsics): results
//!   are bit-identical across builds (native AVX2/AVX-512 and portable
//!   x86-64) because Rust never fuses a·b + c by itself, so an explicit FMA
//!   would have to be part of that contract — a line that means it says
//!   `bit-identity:` in a comment;
//! - one path per public item: no crate root both declares a module public
//!   and re-exports items from it (a module is either a namespace users
//!   name, or private behind the root's re-exports);
//! - docs/ARCHITECTURE.md names every module: each module a crate's
//!   `lib.rs` declares, and every module of the root package's tree (the
//!   library's and the `softshear` binary's), appears in a code span of it.

use std::path::{Component, Path, PathBuf};

/// Directories that hold no sources of the repository.
const SKIPPED_DIRS: [&str; 4] = ["target", ".git", "out", "node_modules"];

/// Extensions of the files that are checked.
const CHECKED_EXTENSIONS: [&str; 5] = ["rs", "toml", "sh", "md", "py"];

fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn source_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .collect();
    entries.sort();
    for p in entries {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if p.is_dir() {
            if !SKIPPED_DIRS.contains(&name) {
                source_files(&p, out);
            }
        } else {
            let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
            let is_ci_script = p.parent().and_then(|d| d.file_name()) == Some(".ci".as_ref());
            if CHECKED_EXTENSIONS.contains(&ext) || is_ci_script {
                out.push(p);
            }
        }
    }
}

/// The package root of `file`: `env!("CARGO_MANIFEST_DIR")`-relative
/// paths resolve against it (`include_bytes!` and `include_str!` paths
/// against the file's own directory).
fn package_dir(file: &Path, root: &Path) -> PathBuf {
    let mut dir = file.parent().expect("a file has a parent");
    loop {
        if dir.join("Cargo.toml").exists() || dir == root {
            return dir.to_path_buf();
        }
        dir = dir.parent().expect("inside the repository");
    }
}

/// Lexical normalisation (no file-system access): whether `base/rel` stays
/// inside `root`.
fn stays_inside(base: &Path, rel: &str, root: &Path) -> bool {
    let mut p = base.to_path_buf();
    for c in Path::new(rel).components() {
        match c {
            Component::ParentDir => {
                p.pop();
            }
            Component::Normal(x) => p.push(x),
            _ => {}
        }
    }
    p.starts_with(root)
}

/// Every run of parent-directory segments in `line` with what follows it up to a
/// quote, space or bracket.
fn parent_paths(line: &str) -> Vec<&str> {
    let up = ["..", "/"].concat();
    let up = up.as_str();
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = line[from..].find(up) {
        let start = from + i;
        // Only where a path starts: not the tail of `a/../b` already taken.
        let prev = line[..start].chars().last();
        let end = line[start..]
            .find(|c: char| c == '"' || c == '\'' || c == '`' || c.is_whitespace() || c == ')')
            .map_or(line.len(), |e| start + e);
        if prev != Some('.') && prev != Some('/') {
            out.push(&line[start..end]);
        }
        from = end.max(start + up.len());
    }
    out
}

/// What is wrong with `file`, as `path:line: reason`.
fn violations(file: &Path, root: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(file) else {
        return Vec::new(); // binary
    };
    let rel = file.strip_prefix(root).unwrap_or(file);
    let is_ci = rel.starts_with(".ci");
    // Spelled in pieces so that this file does not match itself.
    let steering = ["..", "/shared"].concat();
    let steering_data = ["shared", "/data/"].concat();
    let service = [steering.as_str(), "/tools/"].concat();
    let absolute = [["/wo", "rk/"].concat(), ["/ho", "me/"].concat()];
    let package = package_dir(file, root);
    let here = file.parent().expect("a file has a parent");
    let mut out = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let at = format!("{}:{}", rel.display(), k + 1);
        let mut bad = |why: String| out.push(format!("{at}: {why}: {}", line.trim()));
        if line.contains(&steering) && !(is_ci && line.contains(&service)) {
            bad("refers to the steering directory beside the repository".into());
        } else if line.contains(&steering_data) {
            bad("refers to the steering data directory".into());
        }
        // An absolute path that starts a string or a word.
        for a in &absolute {
            if line.contains(&format!("\"{a}")) || line.contains(&format!(" {a}")) {
                bad(format!("absolute path under {a}"));
            }
        }
        if rel.extension().is_some_and(|e| e == "rs") {
            // `include_*!` and `#[path]` are relative to the file itself.
            let base = if line.contains("include_") || line.contains("#[path") {
                here
            } else {
                package.as_path()
            };
            for p in parent_paths(line) {
                if !stays_inside(base, p, root) {
                    bad(format!("`{p}` leaves the repository"));
                }
            }
        }
    }
    out
}

#[test]
fn no_source_file_refers_outside_the_repository() {
    let root = repo_root();
    let mut files = Vec::new();
    source_files(&root, &mut files);
    assert!(
        files.iter().any(|f| f.ends_with("src/lib.rs")),
        "the walk found the sources"
    );
    let bad: Vec<String> = files.iter().flat_map(|f| violations(f, &root)).collect();
    assert!(
        bad.is_empty(),
        "paths outside the repository:\n{}",
        bad.join("\n")
    );
}

#[test]
fn the_check_catches_what_it_should() {
    let root = repo_root();
    let dir = root.join("target").join("self-contained-check");
    std::fs::create_dir_all(&dir).unwrap();
    let probe = dir.join("probe.rs");
    let steering = ["..", "/shared"].concat();
    let up = ["..", "/"].concat();
    let text = format!(
        "let a = Path::new(env!(\"CARGO_MANIFEST_DIR\")).join(\"{steering}/data/x\");\n\
         let b = Path::new(env!(\"CARGO_MANIFEST_DIR\")).join(\"{up}{up}{up}elsewhere/y\");\n\
         let c = Path::new(env!(\"CARGO_MANIFEST_DIR\")).join(\"tests/data/z\");\n\
         static F: &[u8] = include_bytes!(\"{up}{up}{up}{up}font.ttf\");\n\
         static G: &[u8] = include_bytes!(\"{up}{up}assets/font.ttf\");\n"
    );
    std::fs::write(&probe, text).unwrap();
    let v = violations(&probe, &root);
    std::fs::remove_file(&probe).unwrap();
    assert!(v.iter().any(|m| m.contains(":1:")), "{v:?}");
    assert!(
        v.iter().any(|m| m.contains(":2:") && m.contains("leaves")),
        "{v:?}"
    );
    assert!(
        v.iter().any(|m| m.contains(":4:") && m.contains("leaves")),
        "{v:?}"
    );
    assert!(
        !v.iter().any(|m| m.contains(":3:") || m.contains(":5:")),
        "{v:?}"
    );
}

#[test]
fn shipped_packings_are_in_the_repository() {
    let root = repo_root();
    for p in [
        "crates/dem-core/tests/data/pack2k.data",
        "benches/data/pack20k.data",
    ] {
        let meta = std::fs::metadata(root.join(p)).unwrap_or_else(|e| panic!("{p}: {e}"));
        assert!(meta.len() > 100_000, "{p} is {} bytes", meta.len());
    }
}

/// The Rust files of the repository.
fn rust_files() -> Vec<PathBuf> {
    let mut files = Vec::new();
    source_files(&repo_root(), &mut files);
    files.retain(|f| f.extension().is_some_and(|e| e == "rs"));
    files
}

/// Whether `text` starts, after blank lines, with a module doc.
fn starts_with_module_doc(text: &str) -> bool {
    text.lines()
        .find(|l| !l.trim().is_empty())
        .is_some_and(|l| l.trim_start().starts_with("//!"))
}

#[test]
fn every_rust_file_starts_with_a_module_doc() {
    let root = repo_root();
    let files = rust_files();
    assert!(files.len() > 50, "the walk found the sources");
    let bad: Vec<String> = files
        .iter()
        .filter(|f| !starts_with_module_doc(&std::fs::read_to_string(f).unwrap()))
        .map(|f| f.strip_prefix(&root).unwrap().display().to_string())
        .collect();
    assert!(bad.is_empty(), "without a module doc:\n{}", bad.join("\n"));
    assert!(starts_with_module_doc("\n//! What this is.\nuse x;"));
    assert!(!starts_with_module_doc("use x;\n//! late"));
    assert!(!starts_with_module_doc("/// an item doc\nfn f() {}"));
}

/// The lines of `text` that ask for a fused multiply-add without saying so.
fn fused_multiply_adds(text: &str) -> Vec<usize> {
    let needles = [
        ["mul", "_add("].concat(),
        ["_fm", "add"].concat(),
        [".f", "ma("].concat(),
    ];
    text.lines()
        .enumerate()
        .filter(|(_, l)| {
            needles.iter().any(|n| l.contains(n.as_str())) && !l.contains("bit-identity:")
        })
        .map(|(k, _)| k + 1)
        .collect()
}

#[test]
fn dem_core_has_no_undeclared_fused_multiply_add() {
    let root = repo_root();
    let kernel = root.join("crates/dem-core/src");
    let bad: Vec<String> = rust_files()
        .iter()
        .filter(|f| f.starts_with(&kernel))
        .flat_map(|f| {
            let rel = f.strip_prefix(&root).unwrap().display().to_string();
            fused_multiply_adds(&std::fs::read_to_string(f).unwrap())
                .into_iter()
                .map(move |k| format!("{rel}:{k}"))
        })
        .collect();
    assert!(bad.is_empty(), "fused multiply-adds:\n{}", bad.join("\n"));
    let fma = ["a.mul", "_add(b, c)"].concat();
    assert_eq!(
        fused_multiply_adds(&format!("x\nlet y = {fma};\n")),
        vec![2]
    );
    assert!(
        fused_multiply_adds(&format!("let y = {fma}; // bit-identity: both builds")).is_empty()
    );
}

/// Modules a crate root both declares `pub mod` and re-exports from
/// (`pub use module::…`): each such item would have two paths.
fn doubly_public_modules(lib: &str) -> Vec<String> {
    let public: Vec<&str> = lib
        .lines()
        .filter_map(|l| l.trim().strip_prefix("pub mod "))
        .map(|m| m.trim_end_matches(';').trim())
        .collect();
    lib.lines()
        .filter_map(|l| l.trim().strip_prefix("pub use "))
        .filter_map(|rest| rest.split("::").next())
        .filter(|m| public.contains(m))
        .map(String::from)
        .collect()
}

#[test]
fn every_public_item_has_one_path() {
    let root = repo_root();
    let mut libs = vec![root.join("src/lib.rs")];
    for e in std::fs::read_dir(root.join("crates")).expect("crates/") {
        libs.push(e.expect("crates/ entry").path().join("src/lib.rs"));
    }
    for lib in libs {
        let text =
            std::fs::read_to_string(&lib).unwrap_or_else(|e| panic!("{}: {e}", lib.display()));
        let doubled = doubly_public_modules(&text);
        assert!(
            doubled.is_empty(),
            "{}: modules both public and re-exported from: {doubled:?}",
            lib.display()
        );
    }
}

#[test]
fn the_one_path_check_catches_a_doubled_module() {
    let doubled = "pub mod a;\nmod b;\npub use a::X;\npub use b::Y;\n";
    assert_eq!(doubly_public_modules(doubled), ["a"]);
    assert!(doubly_public_modules("mod a;\npub use a::X;\npub mod c;\n").is_empty());
}

/// The file modules `text` declares (`mod m;`, any visibility and
/// attributes), test modules left out.
fn declared_modules(text: &str) -> Vec<String> {
    text.lines()
        .filter_map(|l| {
            let l = l.trim();
            let rest = l
                .strip_prefix("pub ")
                .or_else(|| l.strip_prefix("pub(crate) "))
                .or_else(|| l.strip_prefix("pub(super) "))
                .unwrap_or(l);
            let name = rest.strip_prefix("mod ")?.strip_suffix(';')?.trim();
            (name != "tests" && name.chars().all(|c| c == '_' || c.is_ascii_alphanumeric()))
                .then(|| name.to_string())
        })
        .collect()
}

/// Every module of the tree rooted at `file` (whose children live in
/// `dir`), as (declaring file, module name), following `mod m;` into
/// `m.rs` or `m/mod.rs`.
fn module_tree(file: &Path, dir: &Path, out: &mut Vec<(PathBuf, String)>) {
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
    for m in declared_modules(&text) {
        let flat = dir.join(format!("{m}.rs"));
        let nested = dir.join(&m).join("mod.rs");
        out.push((file.to_path_buf(), m.clone()));
        if flat.exists() {
            module_tree(&flat, &dir.join(&m), out);
        } else if nested.exists() {
            module_tree(&nested, &dir.join(&m), out);
        }
    }
}

/// The identifiers inside the code spans of a Markdown text (fence lines
/// dropped, so that the spans pair up).
fn code_span_words(markdown: &str) -> std::collections::BTreeSet<String> {
    let text: String = markdown
        .lines()
        .filter(|l| !l.trim_start().starts_with("```"))
        .collect::<Vec<_>>()
        .join("\n");
    text.split('`')
        .skip(1)
        .step_by(2)
        .flat_map(|span| span.split(|c: char| !(c == '_' || c.is_ascii_alphanumeric())))
        .filter(|w| !w.is_empty())
        .map(String::from)
        .collect()
}

#[test]
fn architecture_names_every_module() {
    let root = repo_root();
    let doc = std::fs::read_to_string(root.join("docs/ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let named = code_span_words(&doc);
    let mut modules = Vec::new();
    module_tree(&root.join("src/lib.rs"), &root.join("src"), &mut modules);
    let bin = root.join("src/bin/softshear");
    module_tree(&bin.join("main.rs"), &bin, &mut modules);
    let mut libs = vec![root.join("python/src/lib.rs")];
    for e in std::fs::read_dir(root.join("crates")).expect("crates/") {
        libs.push(e.expect("crates/ entry").path().join("src/lib.rs"));
    }
    for lib in libs {
        let text =
            std::fs::read_to_string(&lib).unwrap_or_else(|e| panic!("{}: {e}", lib.display()));
        modules.extend(
            declared_modules(&text)
                .into_iter()
                .map(|m| (lib.clone(), m)),
        );
    }
    assert!(
        modules.iter().any(|(_, m)| m == "simulation"),
        "the tree was read"
    );
    let missing: Vec<String> = modules
        .iter()
        .filter(|(_, m)| !named.contains(m))
        .map(|(f, m)| format!("{}: {m}", f.strip_prefix(&root).unwrap_or(f).display()))
        .collect();
    assert!(
        missing.is_empty(),
        "modules docs/ARCHITECTURE.md does not name: {missing:?}"
    );
}

#[test]
fn the_module_check_reads_declarations_and_spans() {
    let decl = "#[cfg(feature = \"x\")]\npub mod a;\nmod b;\npub(crate) mod c;\n#[cfg(test)]\nmod tests;\nmod inline {}\n";
    assert_eq!(declared_modules(decl), ["a", "b", "c"]);
    let words = code_span_words("the `store::audit` and\n```\nx `y`\n```\n`fit_joint`, not b");
    assert!(words.contains("audit") && words.contains("store") && words.contains("fit_joint"));
    assert!(!words.contains("not") && !words.contains("b"));
}
