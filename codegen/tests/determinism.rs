//! Same model, same bytes: generation does not depend on what the expression arena already holds,
//! on the thread, or on the order in which models are generated.

use std::path::PathBuf;

fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../model-dsl/models")
}

fn model_files() -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(models_dir())
        .expect("model directory")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "model"))
        .collect();
    files.sort();
    files
}

fn generate_all(files: &[PathBuf]) -> Vec<String> {
    files
        .iter()
        .map(|f| {
            codegen::generate_from_file(f, "model.model")
                .expect("the model generates")
                .code
        })
        .collect()
}

#[test]
fn generating_twice_gives_identical_bytes() {
    let files = model_files();
    assert!(files.len() >= 2, "expected the pendulum and the cart-pole");
    let first = generate_all(&files);
    let second = generate_all(&files);
    assert_eq!(first, second);

    // In a fresh thread (a fresh arena), in the reverse order.
    let reversed: Vec<PathBuf> = files.iter().rev().cloned().collect();
    let mut third = std::thread::spawn(move || generate_all(&reversed))
        .join()
        .expect("thread");
    third.reverse();
    assert_eq!(first, third);
}

#[test]
fn the_thread_count_does_not_change_a_byte() {
    for f in model_files() {
        let text = std::fs::read_to_string(&f).expect("model file");
        let one = codegen::generate_from_source(&text, "model.model", 1).expect("generates");
        // The single-threaded path on already derived equations, too.
        let model = model_dsl::parse_model(&text, "model.model").expect("parses");
        let eq = codegen::Equations::derive(&model).expect("derives");
        let direct = codegen::generate(&eq, "model.model");
        assert_eq!(one.code, direct.code, "{}", f.display());
        for threads in [2, 3, 8] {
            let many =
                codegen::generate_from_source(&text, "model.model", threads).expect("generates");
            assert_eq!(one.code, many.code, "{} on {threads} threads", f.display());
            let names = |g: &codegen::Generated| {
                g.stats
                    .iter()
                    .map(|s| (s.function.clone(), s.ops_emitted))
                    .collect::<Vec<_>>()
            };
            assert_eq!(names(&one), names(&many));
        }
    }
}

#[test]
fn a_model_error_reports_file_line_and_column() {
    let dir = std::env::temp_dir().join(format!("upright-codegen-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("broken.model");
    let source = std::fs::read_to_string(models_dir().join("cart_pole.model"))
        .unwrap()
        .replace("at [x + s * sin(theta)", "at [x + s * sinn(theta)");
    std::fs::write(&path, &source).unwrap();
    let err = codegen::generate_from_file(&path, "model-dsl/models/broken.model").unwrap_err();
    let text = err.to_string();
    // Every thread count reports the same error.
    for threads in [1, 2, 4] {
        let other =
            codegen::generate_from_source(&source, "model-dsl/models/broken.model", threads)
                .unwrap_err();
        assert_eq!(other.to_string(), text);
    }
    let line = source.lines().position(|l| l.contains("sinn(")).unwrap() + 1;
    assert!(
        text.contains(&format!("model-dsl/models/broken.model:{line}:")),
        "{text}"
    );
    assert!(text.contains("sinn"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
