#!/bin/sh
# Reconstruction accuracy on real CMU motions, full length (issue 7 item 6):
# 30 fps, 640x480, 50° HFOV, camera 4 m in front at chest height; exact 2D,
# 2 px Gaussian noise, and the default skeleton with no focal length; both
# solvers, MPJPE (root-aligned) and PA-MPJPE by vbhas_eval::eval_3d.
set -e
cd "$(dirname "$0")/.."
cargo build --release -q -p vbhas-recon --example recon_report
bin="${CARGO_TARGET_DIR:-target}/release/examples/recon_report"
"$bin" fixtures/cmu-misc/131_01.bvh "$@"
"$bin" fixtures/cmu-misc/131_03.bvh "$@"
"$bin" fixtures/cmu-misc/01_01.bvh "$@"
"$bin" fixtures/cmu86/86_01.amc --asf fixtures/cmu86/86.asf --frames 0:600 "$@"
