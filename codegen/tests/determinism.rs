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
    let line = source.lines().position(|l| l.contains("sinn(")).unwrap() + 1;
    assert!(
        text.contains(&format!("model-dsl/models/broken.model:{line}:")),
        "{text}"
    );
    assert!(text.contains("sinn"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
