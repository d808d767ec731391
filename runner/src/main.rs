fn main() {
    #[cfg(feature = "rerun")]
    let _ = rerun::RecordingStreamBuilder::new("warmup");
}
