//! Chessboard detection on Bouguet's `left01.jpg` (640×480, 9x6 inner
//! corners), from the decoded grey image to refined, ordered corners
//! (issue 4 item 4). OpenCV's `findChessboardCorners` + `cornerSubPix` on
//! the same image is timed by hand: `tools/opencv_chessboard.py --time`.

#![allow(missing_docs)] // criterion_group! generates an undocumented public fn
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::path::PathBuf;
use vbhas_calib::{detect_chessboard, read_gray, BoardSize, DetectParams};

fn detect(c: &mut Criterion) {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fixtures/calib/bouguet/left01.jpg");
    let img = read_gray(&path).expect("fixture decodes");
    let board = BoardSize { cols: 9, rows: 6 };
    let params = DetectParams::default();
    c.bench_function("detect_left01_9x6", |b| {
        b.iter(|| detect_chessboard(black_box(&img), board, &params).unwrap())
    });
}

criterion_group!(benches, detect);
criterion_main!(benches);
