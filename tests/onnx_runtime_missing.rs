//! Without a loadable ONNX Runtime the program returns an error naming where it
//! looked; it must not panic inside `ort`. (Its own test binary: the variable is
//! process-wide.)

#[test]
fn missing_runtime_is_an_error_naming_the_path() {
    std::env::set_var(
        sfgslam::infer::runtime::ORT_DYLIB_ENV,
        "/nonexistent/libonnxruntime.so",
    );
    let err = sfgslam::infer::PersonSegmenter::shipped(1)
        .err()
        .expect("must fail");
    let msg = err.to_string();
    assert!(msg.contains("/nonexistent/libonnxruntime.so"), "{msg}");
    assert!(msg.contains("ORT_DYLIB_PATH"), "{msg}");
}
