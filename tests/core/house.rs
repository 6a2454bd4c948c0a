//! The house's shape: the crate's top-level modules (`src/<module>`) import each other
//! without a cycle, and the named layers do not reach up (the pure core imports no ROS, no
//! node); the controller's and modes' former cycles stay gone.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// `crate::<module>` references of every file under `src/<top>/` (comments skipped).
fn graph() -> BTreeMap<String, BTreeSet<String>> {
    fn walk(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    walk(&src, &mut files);
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        let top = rel
            .iter()
            .next()
            .unwrap()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if top == "lib" || top == "bin" {
            continue;
        }
        for line in std::fs::read_to_string(&f).unwrap().lines() {
            let code = line.split("//").next().unwrap_or("");
            for (i, _) in code.match_indices("crate::") {
                let rest = &code[i + 7..];
                let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                if !name.is_empty() && name != top {
                    g.entry(top.clone()).or_default().insert(name);
                }
            }
        }
    }
    g
}

#[test]
fn the_top_level_modules_have_no_import_cycle() {
    let g = graph();
    // depth-first search for a back edge
    fn visit<'a>(
        n: &'a str,
        g: &'a BTreeMap<String, BTreeSet<String>>,
        stack: &mut Vec<&'a str>,
        done: &mut BTreeSet<&'a str>,
    ) -> Option<Vec<String>> {
        if let Some(i) = stack.iter().position(|s| *s == n) {
            return Some(
                stack[i..]
                    .iter()
                    .map(|s| s.to_string())
                    .chain([n.to_string()])
                    .collect(),
            );
        }
        if !done.insert(n) {
            return None;
        }
        stack.push(n);
        for m in g.get(n).into_iter().flatten() {
            if let Some(c) = visit(m, g, stack, done) {
                return Some(c);
            }
        }
        stack.pop();
        None
    }
    let mut done = BTreeSet::new();
    for n in g.keys() {
        let cycle = visit(n, &g, &mut Vec::new(), &mut done);
        assert!(cycle.is_none(), "import cycle: {}", cycle.unwrap().join(" → "));
    }
    assert!(
        g.len() >= 8 && g["node"].contains("ros"),
        "the scan found the imports: {g:?}"
    );
}

#[test]
fn the_pure_core_reaches_no_ros_and_no_node() {
    let g = graph();
    for core in ["model", "control", "sim", "tune", "action", "params", "rt", "ident"] {
        for up in ["ros", "node", "record", "view"] {
            assert!(
                !g.get(core).is_some_and(|d| d.contains(up)),
                "src/{core} imports crate::{up}: {:?}",
                g.get(core)
            );
        }
    }
}
