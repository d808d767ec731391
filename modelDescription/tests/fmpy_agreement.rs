//! fmpy (the pinned version in the project's venv) reads what we write, and reads the exporter
//! fixtures, the same way we do: variable by variable, and ModelStructure by ModelStructure.
//! fmpy's own validation finds no problem in what we write.
//!
//! Needs `.venv` at the workspace root (made by tests/setup_venv.sh); without it the test says
//! so on stderr and checks nothing.

mod common;

use std::path::PathBuf;
use std::process::Command;

use common::fixtures::{BOUNCING_BALL, DYMOLA, OPENMODELICA};
use model_description::*;

const SCRIPT: &str = r#"
import sys
from fmpy.model_description import read_model_description
from fmpy.validation import validate_model_description
md = read_model_description(sys.argv[1], validate=False)
def esc(x):
    return str(x).replace('\\', '\\\\').replace('\n', '\\n').replace('|', '\\p')
for problem in validate_model_description(md):
    print('problem|' + problem.replace('\n', ' '))
print('guid|' + md.guid)
print('events|' + str(md.numberOfEventIndicators))
index = {id(v): i + 1 for i, v in enumerate(md.modelVariables)}
for v in md.modelVariables:
    unit = v.unit if v.unit is not None else (v.declaredType.unit if v.declaredType is not None else None)
    derivative = index[id(v.derivative)] if v.derivative is not None else None
    print('|'.join(esc(x) for x in ['var', v.name, v.valueReference, v.type, v.causality,
                                       v.variability, v.initial, v.start, unit, derivative]))
for kind, unknowns in [('outputs', md.outputs), ('derivatives', md.derivatives),
                       ('initial', md.initialUnknowns)]:
    for u in unknowns:
        deps = None if u.dependencies is None else ' '.join(str(index[id(d)]) for d in u.dependencies)
        print('|'.join(str(x) for x in [kind, index[id(u.variable)], deps]))
"#;

fn python() -> Option<PathBuf> {
    let python = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    python.exists().then_some(python)
}

/// fmpy's view of a file, one `kind|field|field...` line per item.
fn fmpy_view(python: &PathBuf, xml: &str) -> Vec<Vec<String>> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("modelDescription.xml");
    std::fs::write(&path, xml).unwrap();
    let out = Command::new(python)
        .args(["-c", SCRIPT])
        .arg(&path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "fmpy failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| l.split('|').map(str::to_owned).collect())
        .collect()
}

/// The escaping of the Python side: backslash, newline and `|` made printable.
fn esc(x: &str) -> String {
    x.replace('\\', "\\\\")
        .replace('\n', "\\n")
        .replace('|', "\\p")
}

fn opt<T: ToString>(x: Option<T>) -> String {
    x.map_or("None".to_owned(), |x| x.to_string())
}

/// Compares fmpy's view with ours. Returns fmpy's validation problems.
fn compare(python: &PathBuf, xml: &str) -> Vec<String> {
    let md = ModelDescription::from_xml(xml).unwrap();
    let view = fmpy_view(python, xml);
    let rows = |kind: &str| -> Vec<&Vec<String>> { view.iter().filter(|r| r[0] == kind).collect() };

    assert_eq!(rows("guid")[0][1], md.guid);
    assert_eq!(
        rows("events")[0][1],
        md.number_of_event_indicators.to_string()
    );

    let vars = rows("var");
    assert_eq!(vars.len(), md.model_variables.len());
    for (row, (v, index)) in vars.iter().zip(md.model_variables.iter().zip(1u32..)) {
        let at = format!("variable {index} {}", v.name);
        assert_eq!(row[1], v.name, "{at}");
        assert_eq!(row[2], v.value_reference.to_string(), "{at}");
        assert_eq!(row[3], v.type_name(), "{at}");
        assert_eq!(row[4], v.causality.as_str(), "{at}");
        // fmpy reads a missing variability as "continuous" even for non-Real variables, which
        // the standard forbids; we read it as "discrete" (see from_xml).
        if !(row[5] == "continuous" && v.type_name() != "Real") {
            assert_eq!(row[5], v.variability.as_str(), "{at}");
        }
        // fmpy gives inputs initial="exact" (an FMI 3.0 notion); FMI 2.0 gives them none.
        if v.causality != Causality::Input && row[5] == v.variability.as_str() {
            assert_eq!(row[6], opt(v.effective_initial()), "{at}");
        }
        match &v.kind {
            VariableKind::Real(r) => {
                let theirs = (row[7] != "None").then(|| row[7].parse::<f64>().unwrap());
                assert_eq!(
                    theirs.map(f64::to_bits),
                    r.start.map(f64::to_bits),
                    "{at} start"
                );
            }
            VariableKind::Integer(i) => assert_eq!(row[7], opt(i.start), "{at}"),
            VariableKind::Enumeration(e) => assert_eq!(row[7], opt(e.start), "{at}"),
            VariableKind::Boolean(b) => assert_eq!(row[7], opt(b.start), "{at}"),
            VariableKind::String(s) => assert_eq!(row[7], opt(s.start.as_deref().map(esc)), "{at}"),
        }
        assert_eq!(row[8], opt(md.unit_of(v)), "{at} unit");
        assert_eq!(row[9], opt(v.derivative_of()), "{at} derivative");
    }

    let s = &md.model_structure;
    for (kind, ours) in [
        ("outputs", &s.outputs),
        ("derivatives", &s.derivatives),
        ("initial", &s.initial_unknowns),
    ] {
        let theirs = rows(kind);
        assert_eq!(theirs.len(), ours.len(), "{kind}");
        for (row, unknown) in theirs.iter().zip(ours.iter()) {
            assert_eq!(row[1], unknown.index.to_string(), "{kind}");
            let deps = unknown
                .dependencies
                .as_ref()
                .map(|d| d.iter().map(u32::to_string).collect::<Vec<_>>().join(" "));
            assert_eq!(row[2], opt(deps), "{kind} {}", unknown.index);
        }
    }
    rows("problem").iter().map(|r| r[1].clone()).collect()
}

#[test]
fn fmpy_reads_our_output_and_the_fixtures_as_we_do() {
    let Some(python) = python() else {
        eprintln!("no .venv with fmpy at the workspace root: fmpy agreement not checked");
        return;
    };
    let ours = common::full_description().to_xml().unwrap();
    assert_eq!(compare(&python, &ours), Vec::<String>::new());
    assert_eq!(compare(&python, BOUNCING_BALL), Vec::<String>::new());
    assert_eq!(compare(&python, DYMOLA), Vec::<String>::new());
    // fmpy applies the schema default variability="continuous" to the Boolean "impact" and
    // then objects to it; that is the one difference.
    let problems = compare(&python, OPENMODELICA);
    assert_eq!(problems.len(), 1, "{problems:?}");
    assert!(problems[0].contains("\"impact\""), "{problems:?}");
    // Written back by us, the OpenModelica file satisfies fmpy too.
    let rewritten = ModelDescription::from_xml(OPENMODELICA)
        .unwrap()
        .to_xml()
        .unwrap();
    assert_eq!(compare(&python, &rewritten), Vec::<String>::new());
}
