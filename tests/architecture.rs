//! The architecture check: no import loop between the files of any workspace crate.
//!
//! `docs/architecture.md` says dependencies run one way, from the leaves up. This test
//! reads every crate's source tree the way the compiler finds it (`mod x;` declarations,
//! `#[path]` attributes, inline `mod x { … }` blocks), collects every module path a file
//! names — `use` trees, and `crate::` / `super::` / `self::` / child-module paths in code —
//! resolves each to the file that defines the module, and fails on any cycle of the
//! resulting file graph, printing the loop with the line that makes each edge.
//!
//! A `mod child;` declaration is not an import; `pub use child::Item` is. Test modules
//! count like any other code: a test that needs a loop shows a stage in the wrong place.
//!
//! Run alone: `cargo test --test architecture -- --nocapture` (prints the graph's size
//! and the longest dependency chain per crate; with `SPOT_ARCH_EDGES=1`, every edge).

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// One module of a crate: its path from the crate root and the file that holds it.
#[derive(Debug)]
struct Module {
    file: usize,
}

/// A reference from one file to a module path, with where it was written.
#[derive(Debug)]
struct Reference {
    from_file: usize,
    line: usize,
    target: Vec<String>,
}

#[derive(Debug, Default)]
struct CrateGraph {
    files: Vec<PathBuf>,
    modules: BTreeMap<Vec<String>, Module>,
    references: Vec<Reference>,
}

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Ident(String),
    Punct(&'static str),
    Open(char),
    Close(char),
    Str(String),
    Other,
}

/// A small Rust lexer: identifiers, `::`, brackets, string literals (kept, for
/// `#[path = "…"]`), everything else as `Other`. Comments are dropped. Each token
/// carries its line number.
fn lex(src: &str) -> Vec<(Tok, usize)> {
    let b = src.as_bytes();
    let mut out = Vec::new();
    let (mut i, mut line) = (0, 1);
    while i < b.len() {
        let c = b[i];
        let start_line = line;
        let (tok, next) = match c {
            b'\n' => (None, i + 1),
            b'/' if b.get(i + 1) == Some(&b'/') => (None, line_end(b, i)),
            b'/' if b.get(i + 1) == Some(&b'*') => (None, block_comment_end(b, i)),
            b'r' if matches!(b.get(i + 1), Some(b'"') | Some(b'#')) && raw_string_start(b, i) => {
                let (body, end) = raw_string(src, i);
                (Some(Tok::Str(body)), end)
            }
            b'"' => {
                let (body, end) = string(b, i);
                (Some(Tok::Str(body)), end)
            }
            b'\'' => (Some(Tok::Other), char_or_lifetime_end(src, i)),
            b':' if b.get(i + 1) == Some(&b':') => (Some(Tok::Punct("::")), i + 2),
            b';' => (Some(Tok::Punct(";")), i + 1),
            b',' => (Some(Tok::Punct(",")), i + 1),
            b'*' => (Some(Tok::Punct("*")), i + 1),
            b'=' => (Some(Tok::Punct("=")), i + 1),
            b'#' => (Some(Tok::Punct("#")), i + 1),
            b'{' | b'(' | b'[' => (Some(Tok::Open(c as char)), i + 1),
            b'}' | b')' | b']' => (Some(Tok::Close(c as char)), i + 1),
            _ if c == b'_' || c.is_ascii_alphabetic() => {
                let end = i + b[i..]
                    .iter()
                    .take_while(|&&x| x == b'_' || x.is_ascii_alphanumeric())
                    .count();
                (Some(Tok::Ident(src[i..end].to_string())), end)
            }
            _ if c.is_ascii_digit() => (Some(Tok::Other), number_end(b, i)),
            _ if c.is_ascii_whitespace() => (None, i + 1),
            // Anything else is one token; skip a whole UTF-8 character.
            _ => (
                Some(Tok::Other),
                i + src[i..].chars().next().map_or(1, char::len_utf8),
            ),
        };
        line += b[i..next.min(b.len())]
            .iter()
            .filter(|&&x| x == b'\n')
            .count();
        if let Some(t) = tok {
            out.push((t, start_line));
        }
        i = next;
    }
    out
}

fn line_end(b: &[u8], i: usize) -> usize {
    i + b[i..].iter().take_while(|&&x| x != b'\n').count()
}

/// The end of a (nested) block comment starting at `i`.
fn block_comment_end(b: &[u8], mut i: usize) -> usize {
    let mut depth = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            depth += 1;
            i += 2;
        } else if b[i] == b'*' && b.get(i + 1) == Some(&b'/') {
            depth -= 1;
            i += 2;
            if depth == 0 {
                break;
            }
        } else {
            i += 1;
        }
    }
    i.min(b.len())
}

/// The body and end of a raw string `r#"…"#` starting at `i`.
fn raw_string(src: &str, i: usize) -> (String, usize) {
    let b = src.as_bytes();
    let hashes = b[i + 1..].iter().take_while(|&&h| h == b'#').count();
    let body_start = i + 1 + hashes + 1;
    let mut j = body_start;
    while j < b.len()
        && !(b[j] == b'"'
            && b[j + 1..]
                .iter()
                .take(hashes)
                .filter(|&&h| h == b'#')
                .count()
                == hashes)
    {
        j += 1;
    }
    (
        src[body_start.min(j)..j].to_string(),
        (j + 1 + hashes).min(b.len()),
    )
}

/// The body and end of a string literal starting at `i` (escapes kept raw).
fn string(b: &[u8], i: usize) -> (String, usize) {
    let mut j = i + 1;
    let mut s = String::new();
    while j < b.len() && b[j] != b'"' {
        if b[j] == b'\\' {
            j += 1;
        }
        if j < b.len() {
            s.push(b[j] as char);
        }
        j += 1;
    }
    (s, (j + 1).min(b.len()))
}

/// A char literal ('a', '\n', '\'') closes within a few bytes; a lifetime ('a) does not.
fn char_or_lifetime_end(src: &str, i: usize) -> usize {
    let b = src.as_bytes();
    let close = if b.get(i + 1) == Some(&b'\\') {
        b[i + 2..]
            .iter()
            .position(|&x| x == b'\'')
            .map(|p| i + 2 + p)
    } else if b.get(i + 2) == Some(&b'\'') {
        Some(i + 2)
    } else {
        // A multi-byte UTF-8 char literal.
        src[i + 1..].chars().next().and_then(|ch| {
            let end = i + 1 + ch.len_utf8();
            (b.get(end) == Some(&b'\'') && ch.len_utf8() > 1).then_some(end)
        })
    };
    close.map_or(i + 1, |e| e + 1)
}

/// Numbers (with suffixes like 1u8 or 1e-3) are one token; `1..n` stops at the range.
fn number_end(b: &[u8], mut j: usize) -> usize {
    while j < b.len() && (b[j] == b'_' || b[j] == b'.' || b[j].is_ascii_alphanumeric()) {
        if b[j] == b'.' && b.get(j + 1) == Some(&b'.') {
            break;
        }
        j += 1;
    }
    j
}

/// `r"…"` or `r#"…"#` starts at `i` (and not an identifier such as `r#type` or `rx`).
fn raw_string_start(b: &[u8], i: usize) -> bool {
    if i > 0 && (b[i - 1] == b'_' || b[i - 1].is_ascii_alphanumeric()) {
        return false;
    }
    let mut j = i + 1;
    while j < b.len() && b[j] == b'#' {
        j += 1;
    }
    b.get(j) == Some(&b'"')
}

fn ident(t: Option<&(Tok, usize)>) -> Option<&str> {
    match t {
        Some((Tok::Ident(s), _)) => Some(s),
        _ => None,
    }
}

fn is(t: Option<&(Tok, usize)>, p: &str) -> bool {
    matches!(t, Some((Tok::Punct(q), _)) if *q == p)
}

/// Expands a `use` tree starting at `toks[i]` into full paths (without the
/// trailing `*`, `self` or alias). Returns the paths and the index after the tree.
fn use_tree(
    toks: &[(Tok, usize)],
    mut i: usize,
    prefix: &[String],
    out: &mut Vec<(Vec<String>, usize)>,
) -> usize {
    let mut path = prefix.to_vec();
    let line = toks.get(i).map_or(0, |t| t.1);
    loop {
        match toks.get(i) {
            Some((Tok::Ident(s), l)) if s == "as" => {
                out.push((path.clone(), *l));
                return i + 2;
            }
            Some((Tok::Ident(s), _)) if s == "self" && !path.is_empty() => {
                i += 1;
            }
            Some((Tok::Ident(s), _)) => {
                path.push(s.clone());
                i += 1;
            }
            Some((Tok::Punct("::"), _)) => i += 1,
            Some((Tok::Punct("*"), l)) => {
                out.push((path.clone(), *l));
                return i + 1;
            }
            Some((Tok::Open('{'), _)) => {
                i += 1;
                loop {
                    match toks.get(i) {
                        Some((Tok::Close('}'), _)) => return i + 1,
                        Some((Tok::Punct(","), _)) => i += 1,
                        None => return i,
                        _ => i = use_tree(toks, i, &path, out),
                    }
                }
            }
            _ => {
                out.push((path, line));
                return i;
            }
        }
    }
}

/// What one file declares and names.
#[derive(Debug, Default)]
struct FileScan {
    /// Module declarations `mod x;`: (module path, `#[path]` if given).
    file_mods: Vec<(Vec<String>, Option<String>)>,
    /// Inline modules `mod x { … }`.
    inline_mods: Vec<Vec<String>>,
    /// Paths named, relative to the module they were written in: (module, path, line).
    paths: Vec<(Vec<String>, Vec<String>, usize)>,
}

fn scan(src: &str, module: &[String]) -> FileScan {
    let toks = lex(src);
    let mut scan = FileScan::default();
    // The module we are in, with the brace depth at which each inline module opened.
    let mut stack: Vec<(String, usize)> = Vec::new();
    let mut depth = 0usize;
    let mut path_attr: Option<String> = None;
    let cur = |stack: &[(String, usize)]| -> Vec<String> {
        module
            .iter()
            .cloned()
            .chain(stack.iter().map(|s| s.0.clone()))
            .collect()
    };
    let mut i = 0;
    while i < toks.len() {
        match &toks[i].0 {
            Tok::Open('{') => depth += 1,
            Tok::Close('}') => {
                depth = depth.saturating_sub(1);
                if stack.last().is_some_and(|s| s.1 == depth) {
                    stack.pop();
                }
            }
            Tok::Punct("#") => {
                // #[path = "x.rs"]
                if let (Some((Tok::Open('['), _)), Some("path"), true, Some((Tok::Str(p), _))) = (
                    toks.get(i + 1),
                    ident(toks.get(i + 2)),
                    is(toks.get(i + 3), "="),
                    toks.get(i + 4),
                ) {
                    path_attr = Some(p.clone());
                }
            }
            Tok::Ident(kw) if kw == "mod" => {
                if let Some(name) = ident(toks.get(i + 1)) {
                    let mut m = cur(&stack);
                    m.push(name.to_string());
                    if is(toks.get(i + 2), ";") {
                        scan.file_mods.push((m, path_attr.take()));
                    } else if matches!(toks.get(i + 2), Some((Tok::Open('{'), _))) {
                        scan.inline_mods.push(m);
                        stack.push((name.to_string(), depth));
                        depth += 1;
                        i += 3;
                        continue;
                    }
                }
            }
            Tok::Ident(kw) if kw == "use" => {
                let mut found = Vec::new();
                let mut j = i + 1;
                if is(toks.get(j), "::") {
                    j += 1; // `use ::std::…`: an external crate
                } else {
                    j = use_tree(&toks, j, &[], &mut found);
                }
                for (p, line) in found {
                    scan.paths.push((cur(&stack), p, line));
                }
                i = j;
                continue;
            }
            Tok::Ident(first) => {
                let after_colons = i > 0 && is(toks.get(i - 1), "::");
                if !after_colons && is(toks.get(i + 1), "::") {
                    let line = toks[i].1;
                    let mut p = vec![first.clone()];
                    let mut j = i + 1;
                    while is(toks.get(j), "::") {
                        match ident(toks.get(j + 1)) {
                            Some(s) => p.push(s.to_string()),
                            None => break,
                        }
                        j += 2;
                    }
                    scan.paths.push((cur(&stack), p, line));
                    i = j;
                    continue;
                }
            }
            _ => {}
        }
        i += 1;
    }
    scan
}

/// Turns a path written in module `at` into an absolute module path, or `None` for
/// paths into other crates, types (`Self::`, `Vec::`) or local items.
fn absolute(graph: &CrateGraph, at: &[String], path: &[String]) -> Option<Vec<String>> {
    let mut base: Vec<String>;
    let mut rest = path;
    match path.first().map(String::as_str) {
        Some("crate") => {
            base = Vec::new();
            rest = &path[1..];
        }
        Some("self") => {
            base = at.to_vec();
            rest = &path[1..];
        }
        Some("super") => {
            base = at.to_vec();
            while rest.first().map(String::as_str) == Some("super") {
                base.pop()?;
                rest = &rest[1..];
            }
        }
        Some(first) => {
            // A child module named from its parent (`detector::Detector`).
            let mut child = at.to_vec();
            child.push(first.to_string());
            if !graph.modules.contains_key(&child) {
                return None;
            }
            base = at.to_vec();
        }
        None => return None,
    }
    base.extend(rest.iter().cloned());
    Some(base)
}

fn load_crate(src_dir: &Path) -> CrateGraph {
    let root = ["lib.rs", "main.rs"]
        .iter()
        .map(|f| src_dir.join(f))
        .find(|p| p.exists())
        .expect("crate root");
    let mut graph = CrateGraph::default();
    let mut scans = Vec::new();
    // (module path, file, directory for its children)
    let mut todo = vec![(Vec::<String>::new(), root.clone(), src_dir.to_path_buf())];
    while let Some((module, file, child_dir)) = todo.pop() {
        let src = fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e}", file.display()));
        let id = graph.files.len();
        graph.files.push(file.clone());
        graph.modules.insert(module.clone(), Module { file: id });
        let s = scan(&src, &module);
        for m in &s.inline_mods {
            graph.modules.insert(m.clone(), Module { file: id });
        }
        for (m, attr) in &s.file_mods {
            let name = m.last().unwrap();
            // Nested inline modules add their names to the child directory.
            let inline_depth = m.len() - module.len() - 1;
            let mut dir = child_dir.clone();
            for seg in &m[module.len()..module.len() + inline_depth] {
                dir.push(seg);
            }
            let (f, d) = match attr {
                Some(p) => {
                    let here = file.parent().unwrap().join(p);
                    let d = here.with_extension("");
                    (here, d)
                }
                None if dir.join(format!("{name}.rs")).exists() => {
                    (dir.join(format!("{name}.rs")), dir.join(name))
                }
                None => (dir.join(name).join("mod.rs"), dir.join(name)),
            };
            todo.push((m.clone(), f, d));
        }
        scans.push((id, s));
    }
    for (id, s) in scans {
        for (at, p, line) in s.paths {
            if let Some(target) = absolute(&graph, &at, &p) {
                graph.references.push(Reference {
                    from_file: id,
                    line,
                    target,
                });
            }
        }
    }
    graph
}

/// The file graph: for each file, the files it imports and one line per edge.
fn edges(graph: &CrateGraph) -> Vec<BTreeMap<usize, usize>> {
    let mut out = vec![BTreeMap::new(); graph.files.len()];
    for r in &graph.references {
        // The longest prefix of the path that names a module.
        let target = (1..=r.target.len())
            .rev()
            .find_map(|n| graph.modules.get(&r.target[..n]))
            .or_else(|| graph.modules.get(&Vec::new()));
        if let Some(m) = target
            && m.file != r.from_file
        {
            out[r.from_file].entry(m.file).or_insert(r.line);
        }
    }
    out
}

/// Tarjan's strongly connected components, iterative.
fn components(adj: &[BTreeMap<usize, usize>]) -> Vec<Vec<usize>> {
    let n = adj.len();
    let (mut index, mut low, mut on) = (vec![usize::MAX; n], vec![0; n], vec![false; n]);
    let (mut stack, mut out, mut next) = (Vec::new(), Vec::new(), 0);
    for s in 0..n {
        if index[s] != usize::MAX {
            continue;
        }
        let mut call: Vec<(usize, Vec<usize>)> = vec![(s, adj[s].keys().copied().collect())];
        index[s] = next;
        low[s] = next;
        next += 1;
        stack.push(s);
        on[s] = true;
        while let Some((v, succ)) = call.last_mut() {
            let v = *v;
            if let Some(w) = succ.pop() {
                if index[w] == usize::MAX {
                    index[w] = next;
                    low[w] = next;
                    next += 1;
                    stack.push(w);
                    on[w] = true;
                    call.push((w, adj[w].keys().copied().collect()));
                } else if on[w] {
                    low[v] = low[v].min(index[w]);
                }
            } else {
                call.pop();
                if let Some((u, _)) = call.last() {
                    low[*u] = low[*u].min(low[v]);
                }
                if low[v] == index[v] {
                    let mut comp = Vec::new();
                    while let Some(w) = stack.pop() {
                        on[w] = false;
                        comp.push(w);
                        if w == v {
                            break;
                        }
                    }
                    out.push(comp);
                }
            }
        }
    }
    out
}

/// A shortest cycle through `start` inside one component (breadth-first).
fn cycle_through(
    adj: &[BTreeMap<usize, usize>],
    comp: &BTreeSet<usize>,
    start: usize,
) -> Vec<usize> {
    let mut prev = BTreeMap::new();
    let mut queue = std::collections::VecDeque::from([start]);
    while let Some(v) = queue.pop_front() {
        for &w in adj[v].keys().filter(|w| comp.contains(w)) {
            if w == start {
                let mut path = vec![v];
                while let Some(&p) = prev.get(path.last().unwrap()) {
                    path.push(p);
                }
                path.reverse();
                return path;
            }
            if let std::collections::btree_map::Entry::Vacant(e) = prev.entry(w) {
                e.insert(v);
                queue.push_back(w);
            }
        }
    }
    vec![start]
}

/// Length of the longest import chain (the number of layers), for the summary.
fn depth(adj: &[BTreeMap<usize, usize>]) -> usize {
    fn go(v: usize, adj: &[BTreeMap<usize, usize>], memo: &mut [Option<usize>]) -> usize {
        if let Some(d) = memo[v] {
            return d;
        }
        memo[v] = Some(0); // guards against loops; only called on acyclic graphs
        let d = 1 + adj[v].keys().map(|&w| go(w, adj, memo)).max().unwrap_or(0);
        memo[v] = Some(d);
        d
    }
    let mut memo = vec![None; adj.len()];
    (0..adj.len())
        .map(|v| go(v, adj, &mut memo))
        .max()
        .unwrap_or(0)
}

fn workspace() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn crates() -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = fs::read_dir(workspace().join("crates"))
        .expect("crates/")
        .map(|e| e.unwrap().path().join("src"))
        .filter(|p| p.is_dir())
        .collect();
    out.sort();
    out
}

fn rel(p: &Path) -> String {
    p.strip_prefix(workspace())
        .unwrap_or(p)
        .display()
        .to_string()
}

/// Every loop of one crate, printed with the import line of each edge.
fn loops(graph: &CrateGraph) -> Vec<String> {
    let adj = edges(graph);
    let mut out = Vec::new();
    for comp in components(&adj).into_iter().filter(|c| c.len() > 1) {
        let set: BTreeSet<usize> = comp.iter().copied().collect();
        let start = *set.iter().next().unwrap();
        let cyc = cycle_through(&adj, &set, start);
        let mut text = format!("{} files import each other:", comp.len());
        for f in &set {
            text += &format!("\n    {}", rel(&graph.files[*f]));
        }
        text += "\n  for example:";
        for k in 0..cyc.len() {
            let (a, b) = (cyc[k], cyc[(k + 1) % cyc.len()]);
            text += &format!(
                "\n    {}:{} imports {}",
                rel(&graph.files[a]),
                adj[a][&b],
                rel(&graph.files[b])
            );
        }
        out.push(text);
    }
    out
}

#[test]
fn no_import_loop_in_any_crate() {
    let mut failures = Vec::new();
    for src in crates() {
        let graph = load_crate(&src);
        let adj = edges(&graph);
        let found = loops(&graph);
        let n_edges: usize = adj.iter().map(BTreeMap::len).sum();
        if found.is_empty() {
            println!(
                "{}: {} files, {} import edges, no loop; longest import chain {} files",
                rel(&src),
                graph.files.len(),
                n_edges,
                depth(&adj)
            );
        } else {
            println!(
                "{}: {} files, {} import edges, {} loop(s)",
                rel(&src),
                graph.files.len(),
                n_edges,
                found.len()
            );
        }
        if std::env::var_os("SPOT_ARCH_EDGES").is_some() {
            for (a, targets) in adj.iter().enumerate() {
                let names: Vec<String> = targets.keys().map(|&b| rel(&graph.files[b])).collect();
                println!("  {} -> {}", rel(&graph.files[a]), names.join(" "));
            }
        }
        for l in found {
            failures.push(format!("{}: {l}", rel(&src)));
        }
    }
    assert!(
        failures.is_empty(),
        "import loops:\n{}",
        failures.join("\n")
    );
}

/// The layers of `docs/architecture.md`, lowest first, by path below
/// `crates/spot-core/src` (the longest matching prefix decides). A file may import
/// its own layer and the layers below; only test files (`tests.rs`, `*_tests.rs`),
/// which drive the stages end to end, may reach up.
const CORE_LAYERS: &[(&str, u8)] = &[
    ("geom.rs", 0),
    ("math/", 0),
    ("error.rs", 0),
    ("image.rs", 0),
    ("spot.rs", 0),
    ("trace.rs", 0),
    ("config.rs", 0),
    ("io.rs", 0),
    ("testutil.rs", 0),
    ("locator.rs", 1),
    ("detect/", 2),
    ("baselines/", 3),
    // Paper 1's ROI model (eqs. 16–19): the tracker runs it, and the adaptive
    // pipeline reads its Δ to record the measured ROI in its trace.
    ("track/roi.rs", 3),
    ("adaptive/", 4),
    ("fpga/", 4),
    // `auto` chooses per spot between paper 1's disc model and its own fits.
    ("auto/", 5),
    ("track/", 6),
    ("sim/", 7),
    ("eval/", 8),
    ("registry.rs", 9),
    ("lib.rs", 10),
];

fn core_layer(rel_path: &str) -> Option<u8> {
    CORE_LAYERS
        .iter()
        .filter(|(prefix, _)| rel_path.starts_with(prefix))
        .max_by_key(|(prefix, _)| prefix.len())
        .map(|&(_, layer)| layer)
}

#[test]
fn spot_core_layers_run_one_way() {
    let src = workspace().join("crates/spot-core/src");
    let graph = load_crate(&src);
    let adj = edges(&graph);
    let name = |f: usize| {
        graph.files[f]
            .strip_prefix(&src)
            .unwrap()
            .display()
            .to_string()
    };
    let mut wrong = Vec::new();
    for (a, targets) in adj.iter().enumerate() {
        let from = name(a);
        let is_test = from.ends_with("/tests.rs") || from.ends_with("_tests.rs");
        let la = core_layer(&from).unwrap_or_else(|| panic!("{from}: no layer in CORE_LAYERS"));
        for (&b, line) in targets {
            let to = name(b);
            let lb = core_layer(&to).unwrap_or_else(|| panic!("{to}: no layer in CORE_LAYERS"));
            if lb > la && !is_test {
                wrong.push(format!(
                    "  {from}:{line} (layer {la}) imports {to} (layer {lb})"
                ));
            }
        }
    }
    println!(
        "crates/spot-core/src: {} files in {} layers; {} upward imports",
        graph.files.len(),
        10,
        wrong.len()
    );
    assert!(
        wrong.is_empty(),
        "imports against the layers of docs/architecture.md:\n{}",
        wrong.join("\n")
    );
}

/// The checker itself finds a loop it is shown, and none where there is none.
#[test]
fn checker_finds_a_planted_loop() {
    let dir = std::env::temp_dir().join(format!("spot-arch-{}", std::process::id()));
    let src = dir.join("src");
    fs::create_dir_all(src.join("b")).unwrap();
    fs::write(src.join("lib.rs"), "pub mod a;\npub mod b;\npub mod c;\n").unwrap();
    fs::write(
        src.join("a.rs"),
        "use crate::b::inner::X;\n/* use crate::c; */\n",
    )
    .unwrap();
    fs::write(src.join("b/mod.rs"), "pub mod inner;\n").unwrap();
    fs::write(
        src.join("b/inner.rs"),
        "pub struct X;\nfn f() { let _ = crate::c::g(); }\n",
    )
    .unwrap();
    fs::write(
        src.join("c.rs"),
        "pub fn g() {}\n#[cfg(test)]\nmod tests { use super::g; }\n",
    )
    .unwrap();
    assert!(loops(&load_crate(&src)).is_empty(), "no loop yet");

    fs::write(
        src.join("c.rs"),
        "use crate::{a, b::inner};\npub fn g() {}\n",
    )
    .unwrap();
    let found = loops(&load_crate(&src));
    fs::remove_dir_all(&dir).ok();
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(
        found[0].starts_with("3 files import each other"),
        "{}",
        found[0]
    );
}
