//! The readable copies in `generated/equations/` are the code that is compiled, byte for byte.

use std::path::Path;

#[test]
fn committed_copies_are_fresh() {
    let out_dir = Path::new(env!("OUT_DIR"));
    let copies = Path::new(env!("CARGO_MANIFEST_DIR")).join("equations");
    let mut stale = Vec::new();
    for name in generated::MODEL_NAMES {
        let built = std::fs::read_to_string(out_dir.join(format!("{name}.rs")))
            .expect("the build script wrote it");
        let copy_path = copies.join(format!("{name}.rs"));
        let copy = std::fs::read_to_string(&copy_path).unwrap_or_default();
        if copy != built {
            std::fs::create_dir_all(&copies).expect("can create generated/equations");
            std::fs::write(&copy_path, &built).expect("can refresh the copy");
            stale.push(copy_path.display().to_string());
        }
    }
    assert!(
        stale.is_empty(),
        "stale generated copies were refreshed; commit them: {stale:?}"
    );
}
